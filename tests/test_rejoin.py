"""The re-join reference model (``CascadeOptions.rejoin``, acnfc/rejoin.py): the model alone, and flown.

The model must bring a start gap back to zero within its bounds, with a jerk that starts at zero; a flight that
starts on the reference must fly bit for bit as without it; the spiral's catch-up from rest (Eq. 20, the vehicle
5 m/s behind) must be faster; and the fused kernel must fly it as the interpreted cascade does."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from acnfc import rejoin
from acnfc.body_feedforward import SIZE as BODY_SIZE, attitude_moment
from acnfc.cascade import CascadeOptions
from acnfc.kernels import fused
from acnfc.options import REJOIN_ACCELERATION
from acnfc.critics import Critic
from sims.flight.metrics import summary
from sims.flight.run import run_flight
from sims.trajectory import Circle

from flights import spiral_config

FLIGHT = CascadeOptions.flight()
WITHOUT = FLIGHT.replace(rejoin=None)


def _run_model(gap_velocity: tuple[float, float, float], seconds: float, dt: float = 0.01) -> np.ndarray:
    """The model's state (periods x 12) from a velocity gap, the flight preset's bound."""
    m = [0.0, 0.0, 0.0, *gap_velocity] + [0.0] * 6
    rows = [list(m)]
    for _ in range(round(seconds / dt)):
        rejoin.rejoin_update(m, REJOIN_ACCELERATION, dt)
        rows.append(list(m))
    return np.array(rows)


def test_the_model_brings_the_spirals_start_gap_to_zero_within_its_bounds() -> None:
    rows = _run_model((0.0, -5.0, -1.0), 4.0)  # Eq. 20's spiral at t = 0: the reference 5 m/s ahead, 1 m/s up
    horizontal = np.hypot(rows[:, 6], rows[:, 7])
    # The critically damped filter averages the commanded acceleration with non-negative weights, so the bound holds;
    # 1e-9 m/s^2 is rounding.
    assert horizontal.max() <= REJOIN_ACCELERATION + 1e-9
    assert horizontal.max() > 0.95 * REJOIN_ACCELERATION  # a 5 m/s gap is closed at (near) the bound
    assert np.abs(rows[:, 8]).max() <= rejoin.VERTICAL + 1e-9
    assert np.array_equal(rows[0, 6:], np.zeros(6))  # no acceleration or jerk at the start: the tilt starts level
    end = rows[-1]
    assert np.abs(end[:3]).max() < 1e-3 and np.abs(end[3:6]).max() < 1e-2  # back on the reference after 4 s
    # The gap is closed, not overshot by more than a centimetre (the square-root law brakes in time).
    assert rows[:, 1].min() > -2.0 and rows[:, 1].max() < 0.01


def test_a_zero_start_gap_stays_zero() -> None:
    rows = _run_model((0.0, 0.0, 0.0), 1.0)
    assert not rows.any()


@pytest.mark.parametrize("bad", [0.0, -1.0, math.nan, math.inf, "8"])
def test_a_bound_that_is_not_a_positive_acceleration_is_refused(bad) -> None:
    with pytest.raises(ValueError, match="rejoin must be a positive acceleration bound"):
        CascadeOptions(rejoin=bad)


def _circle_config(cascade: CascadeOptions, **fields):
    """The circle from rest at its start (a smooth start: the reference's velocity is zero at t = 0)."""
    return spiral_config(Critic.FUZZY, cascade=cascade, trajectory=Circle(), smooth_start=2.0, duration=6.0,
                         **fields)


def _same_flight(a, b) -> bool:
    """Equal results but for ``info`` (which records the option itself)."""
    return dataclasses.replace(a, info={}) == dataclasses.replace(b, info={})


def test_a_flight_that_starts_on_the_reference_flies_as_without_the_model() -> None:
    assert _same_flight(run_flight(_circle_config(FLIGHT)), run_flight(_circle_config(WITHOUT)))


def test_sensor_noise_at_the_first_sample_does_not_start_the_model() -> None:
    from sims.effects.realism import Realism, SensorNoise

    # The benchmark's noise cell (1 cm, 2 cm/s, ...): its first sample is within 5 deviations on every axis.
    noise = SensorNoise(position_std=0.01, velocity_std=0.02, attitude_std=0.005, rate_std=0.05)
    noisy = {"realism": Realism(sensor_noise=noise), "seed": 3}
    assert _same_flight(run_flight(_circle_config(FLIGHT, **noisy)), run_flight(_circle_config(WITHOUT, **noisy)))
    # A flight that does differ is told apart (the comparison is not vacuous): the start 0.2 m off the reference.
    off = run_flight(_circle_config(FLIGHT, start_offset=(0.2, 0.0, 0.0)))
    assert not _same_flight(off, run_flight(_circle_config(WITHOUT, start_offset=(0.2, 0.0, 0.0))))


def test_the_spirals_catch_up_from_rest_is_faster() -> None:
    with_model = run_flight(spiral_config(Critic.FUZZY, cascade=FLIGHT, duration=15.0))
    without = run_flight(spiral_config(Critic.FUZZY, cascade=WITHOUT, duration=15.0))
    assert with_model.outcome is without.outcome
    faster, slower = summary(with_model)["rmse_3d_m"], summary(without)["rmse_3d_m"]
    assert faster < 0.75 * slower  # measured 0.38 against 0.57 m
    # ... because the gap is closed sooner: from 2 s on the error is a fraction of what it was.
    late = with_model.time >= 2.0
    error = np.linalg.norm(with_model.state[:, :3] - with_model.reference_position, axis=1)
    error_without = np.linalg.norm(without.state[:, :3] - without.reference_position, axis=1)
    assert error[late].max() < 0.5 * error_without[late].max()


def test_the_fused_kernel_flies_the_model_as_the_interpreted_cascade(monkeypatch) -> None:
    if not fused._fastpath.COMPILED:
        pytest.skip("the fused kernel needs numba")
    config = spiral_config(Critic.FUZZY, cascade=FLIGHT, duration=3.0, disturbed=True, seed=5)
    compiled = run_flight(config)
    monkeypatch.setattr(fused, "build", lambda cascade: None)
    assert run_flight(config) == compiled


# ------------------------------------------------------------------ the attitude feed-forward in the body frame

_INERTIA = (2.093e-5, 2.093e-5, 4.122e-5)


def test_a_ramp_of_body_rates_gets_its_exact_acceleration_and_the_coupling_is_cancelled() -> None:
    memory = [0.0] * BODY_SIZE
    dt, slope = 0.01, 0.7  # theta' growing at 0.7 rad/s^2, level roll, no yaw rate: q = theta', p = r = 0
    moments = [attitude_moment(memory, 0.0, 0.2, 0.0, slope * k * dt, 0.0, *_INERTIA, dt) for k in range(5)]
    assert moments[0] == (0.0, 0.0, 0.0)  # no earlier rates: no acceleration yet
    for m in moments[1:]:  # backward difference (first) then extrapolated: both exact for a ramp
        assert m[0] == 0.0 and m[2] == 0.0
        assert m[1] == pytest.approx(_INERTIA[1] * slope, rel=1e-9)
    # Eq. 5's coupling of the reference's own body rates (level: w = (phi', theta', psi')), cancelled:
    # -(I_y - I_z) q r in U2, -(I_z - I_x) p r in U3, -(I_x - I_y) p q in U4.
    fresh = [0.0] * BODY_SIZE
    u2, u3, u4 = attitude_moment(fresh, 0.0, 0.0, 0.5, 0.4, -0.3, *_INERTIA, dt)
    ix, iy, iz = _INERTIA
    assert (u2, u3, u4) == (-(iy - iz) * 0.4 * -0.3, -(iz - ix) * 0.5 * -0.3, -(ix - iy) * 0.5 * 0.4)


def test_the_extrapolation_leads_a_changing_acceleration_by_half_a_period() -> None:
    # theta' = c t^2 / 2: its backward difference at t_k is c (t_k - dt / 2); LEAD = 0.5 period ahead, c t_k.
    from acnfc.body_feedforward import LEAD

    memory, dt, c = [0.0] * BODY_SIZE, 0.01, 3.0
    for k in range(6):
        _, u3, _ = attitude_moment(memory, 0.0, 0.0, 0.0, c * (k * dt) ** 2 / 2.0, 0.0, *_INERTIA, dt)
    t = 5 * dt
    assert u3 == pytest.approx(_INERTIA[1] * c * (t - dt / 2.0 + LEAD * dt), rel=1e-9)


def test_the_moments_depend_on_the_reference_alone() -> None:
    # No measured quantity enters (the loops' transfer functions stay the same): the signature has none.
    import inspect

    assert list(inspect.signature(attitude_moment).parameters) == [
        "memory", "phi", "theta", "phi_dot", "theta_dot", "psi_dot", "ix", "iy", "iz", "dt"]


def test_holding_the_yaw_while_pitching_and_rolling_asks_the_yaw_loop_for_its_body_rate() -> None:
    # Eq. 6 inverted: with psi' = 0, r = -theta' sin phi; a growing theta' needs a yaw moment I_z r'.
    memory = [0.0] * BODY_SIZE
    phi, dt = 0.3, 0.01
    for k in range(3):
        u2, u3, u4 = attitude_moment(memory, phi, 0.0, 0.0, 0.5 * k * dt, 0.0, *_INERTIA, dt)
    wq, wr = 0.5 * 2 * dt * math.cos(phi), -0.5 * 2 * dt * math.sin(phi)  # the rates at the last call
    ix, iy, iz = _INERTIA
    assert u4 == pytest.approx(-iz * 0.5 * math.sin(phi), rel=1e-9)
    assert u3 == pytest.approx(iy * 0.5 * math.cos(phi), rel=1e-9)
    assert u2 == pytest.approx(-(iy - iz) * wq * wr, rel=1e-9)


def _circle_errors(cascade: CascadeOptions) -> tuple[float, float]:
    """(roll tracking error, y position error) rms after 4 s of the circle from a smooth start, rad and m."""
    result = run_flight(spiral_config(Critic.FUZZY, cascade=cascade, trajectory=Circle(), smooth_start=2.0,
                                      duration=10.0))
    late = result.time >= 4.0
    roll = result.attitude_reference[late, 0] - result.state[late, 6]
    y = result.state[late, 1] - result.reference_position[late, 1]
    return float(np.sqrt(np.mean(roll ** 2))), float(np.sqrt(np.mean(y ** 2)))


def test_the_body_frame_feed_forward_removes_the_circles_roll_error() -> None:
    roll, y = _circle_errors(FLIGHT)
    roll_before, y_before = _circle_errors(FLIGHT.replace(body_feedforward=False))
    assert roll < 0.2 * roll_before  # measured 0.02 against 0.31 mrad (the q r coupling, mostly)
    assert y < 0.4 * y_before  # measured 0.09 against 0.51 mm
