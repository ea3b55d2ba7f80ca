"""The Fig. 2 cascade: the paper's claims that this project reproduces, and the cascade's own contracts."""

import numpy as np
import pytest

from acnfc import Axis, Critic
from acnfc.cascade import ACNFCCascade, CascadeOptions, PositionOutput, Seed
from models import QuadrotorParams, State
from sims.flight.metrics import PAPER_RMSE_M, rmse
from sims.flight.result import Outcome
from sims.flight.run import run_flight
from sims.trajectory import Spiral

from flights import spiral_config

PARAMS = QuadrotorParams()


@pytest.fixture(scope="module")
def four_cases():
    """The paper's four 40 s cases with the reproduction defaults (about 2 s in all)."""
    results = {}
    for critic in (Critic.PD, Critic.FUZZY):
        for disturbed in (False, True):
            results[(critic, disturbed)] = run_flight(spiral_config(critic, disturbed=disturbed))
    return results


def test_both_critics_complete_every_case(four_cases):
    for key, result in four_cases.items():
        assert result.outcome is Outcome.COMPLETED, (key, result.message)
        assert result.n_periods == 4000


def test_fuzzy_critic_beats_pd_in_x_and_y(four_cases):
    for disturbed in (False, True):
        pd, fuzzy = rmse(four_cases[(Critic.PD, disturbed)]), rmse(four_cases[(Critic.FUZZY, disturbed)])
        assert fuzzy[0] < pd[0] and fuzzy[1] < pd[1], (disturbed, pd, fuzzy)


def test_every_rmse_within_a_factor_two_of_the_paper(four_cases):
    for (critic, disturbed), result in four_cases.items():
        ratio = rmse(result) / np.array(PAPER_RMSE_M[(critic.value, disturbed)])
        assert np.all((ratio > 0.5) & (ratio < 2.0)), (critic, disturbed, ratio)


@pytest.mark.parametrize("critic", [Critic.PD, Critic.FUZZY])
def test_literal_reading_diverges_within_a_second(critic):
    result = run_flight(spiral_config(critic, cascade=CascadeOptions.literal(), duration=2.0))
    assert result.outcome is Outcome.DIVERGED
    assert result.diverged_at < 0.5


def test_seeded_cascade_starts_as_its_pole_placement_law():
    """With Seed.POLE_PLACEMENT every network equals its PD law until learning moves the rules apart."""
    options = CascadeOptions()
    cascade = ACNFCCascade(Critic.FUZZY, options)
    # Moving with the reference (e_dot = 0 in x, y, z), small position errors, level.
    state = State(0.01, -0.02, 0.03, 0.0, 5.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    command = cascade.step(0.0, state, Spiral()(0.0))
    kp, _ = options.gains.pd(Axis.X)
    kp_z, _ = options.gains.pd(Axis.Z)
    # ANGLE outputs: theta_d = kp e_x / g and phi_d = -kp e_y / g (the y network's sign is -1).
    assert command.attitude_reference[1] == pytest.approx(kp * -0.01 / PARAMS.gravity, rel=1e-12)
    assert command.attitude_reference[0] == pytest.approx(-kp * 0.02 / PARAMS.gravity, rel=1e-12)
    # ACCELERATION thrust: U1 = m (g + kp_z e_z), level.
    assert command.controls[0] == pytest.approx(PARAMS.mass * (PARAMS.gravity + kp_z * -0.03), rel=1e-12)


def test_reset_replays_bit_for_bit():
    config = spiral_config(disturbed=True, duration=3.0, seed=4)
    a, b = run_flight(config), run_flight(config)
    np.testing.assert_array_equal(a.state, b.state)
    np.testing.assert_array_equal(a.critic_signal, b.critic_signal)


def test_learning_diagnostics_are_recorded(four_cases):
    result = four_cases[(Critic.FUZZY, False)]
    assert result.critic_signal.shape == (4000, 6)
    # Table 7: x and y learning rates 0.1 / 0.25 / 1 switching at 10 s and 20 s.
    rates = result.learning_rate[:, 0]
    assert rates[0] == 0.1 and rates[1000] == 0.25 and rates[2000] == 1.0
    # The networks learn: the consequents move away from their seed.
    assert np.all(np.abs(result.consequent_norm[-1] - result.consequent_norm[0]) > 0)


def test_position_output_acceleration_flips_the_y_sign():
    angle = ACNFCCascade(Critic.PD, CascadeOptions())
    acceleration = ACNFCCascade(Critic.PD, CascadeOptions(position_output=PositionOutput.ACCELERATION))
    assert angle.loops[Axis.Y].jacobian_sign == -1
    assert acceleration.loops[Axis.Y].jacobian_sign == 1


def test_bad_options_are_refused():
    with pytest.raises(ValueError, match="tilt_limit"):
        CascadeOptions(tilt_limit=2.0)
    with pytest.raises(ValueError, match="critic"):
        ACNFCCascade("fuzzy", CascadeOptions())  # type: ignore[arg-type]
    assert CascadeOptions.literal().seed is Seed.ZERO
