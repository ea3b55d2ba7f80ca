"""Divergence detection, shared by the flight loop and the environments: every bound, every state component,
MuJoCo's own bad-state error for real, and the dm_env episode ending at a large tilt."""

import logging
import math

import dm_env
import numpy as np
import pytest

from acnfc.interface import Command
from models import QuadrotorParams
from models.analytic import STATE_NAMES
from models.state import State
from sims.envs.dm import SpiralTrackingTask, make_spiral_environment
from sims.effects.plan import EffectPlan
from sims.flight.loop import fly
from sims.config.limits import DivergenceLimits
from sims.plant import PlantDivergedError, QuadrotorPlant
from sims.flight.result import Outcome
from sims.trajectory import Hover

PARAMS = QuadrotorParams()
LIMIT = math.radians(80.0)
EPS = 1e-6


def state(**values) -> State:
    fields = dict.fromkeys(STATE_NAMES, 0.0)
    fields.update(values)
    return State(**fields)


@pytest.mark.parametrize("name", STATE_NAMES)
@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_any_non_finite_component_is_divergence(name, bad):
    assert DivergenceLimits().check(state(**{name: bad}), (0.0, 0.0, 0.0)) == "non-finite state"


def test_a_non_finite_target_is_no_reason_to_ignore_a_finite_state():
    # the check measures the state; a NaN distance must not read as "within the limit"
    assert DivergenceLimits().check(state(x=math.nan), (1.0, 2.0, 3.0)) == "non-finite state"


@pytest.mark.parametrize("name", ["phi", "theta"])
@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_each_tilt_angle_on_its_own_crosses_the_bound(name, sign):
    limits = DivergenceLimits()
    assert limits.check(state(**{name: sign * (LIMIT - EPS)}), (0, 0, 0)) is None
    assert limits.check(state(**{name: sign * LIMIT}), (0, 0, 0)) is None  # "beyond": the bound itself is in
    reason = limits.check(state(**{name: sign * (LIMIT + EPS)}), (0, 0, 0))
    assert reason is not None and reason.startswith("tilt beyond 80 deg")
    other = "theta" if name == "phi" else "phi"
    assert f"{name} {sign * (LIMIT + EPS):.2f}" in reason and f"{other} 0.00" in reason


def test_yaw_and_rates_are_never_divergence():
    assert DivergenceLimits().check(state(psi=math.pi, p=50.0, q=-50.0, r=50.0, vx=30.0), (0, 0, 0)) is None


@pytest.mark.parametrize("axis", [0, 1, 2])
def test_the_position_bound_on_each_axis_from_the_reference(axis):
    limits = DivergenceLimits()
    target = (3.0, -4.0, 5.0)
    inside, outside = list(target), list(target)
    inside[axis] += 10.0 - EPS
    outside[axis] -= 10.0 + EPS
    assert limits.check(state(x=inside[0], y=inside[1], z=inside[2]), target) is None
    assert limits.check(state(x=target[0], y=target[1], z=target[2]), target) is None
    exact = list(target)
    exact[axis] += 10.0  # "beyond": exactly 10 m is still in (3 + 10, -4 + 10 and 5 + 10 are exact in binary)
    assert limits.check(state(x=exact[0], y=exact[1], z=exact[2]), target) is None
    reason = limits.check(state(x=outside[0], y=outside[1], z=outside[2]), target)
    assert reason == "position error 10.0 m beyond 10 m"


def test_the_position_bound_is_the_euclidean_distance():
    # 6, 6, 6 is 10.39 m away although no axis is beyond 10 m; 5.7 on each axis is 9.87 m
    assert DivergenceLimits().check(state(x=6.0, y=6.0, z=6.0), (0, 0, 0)) == "position error 10.4 m beyond 10 m"
    assert DivergenceLimits().check(state(x=5.7, y=5.7, z=5.7), (0, 0, 0)) is None


def test_both_bounds_are_the_fields_given():
    limits = DivergenceLimits(max_tilt=0.2, max_position_error=0.5)
    assert limits.check(state(theta=0.2 + EPS), (0, 0, 0)).startswith("tilt beyond 11 deg")
    assert limits.check(state(theta=0.2 - EPS), (0, 0, 0)) is None
    assert limits.check(state(z=0.5 + EPS), (0, 0, 0)) == "position error 0.5 m beyond 0.5 m"
    assert limits.check(state(z=0.5 - EPS), (0, 0, 0)) is None


@pytest.mark.parametrize("kwargs", [dict(max_tilt=0.0), dict(max_tilt=-0.1), dict(max_tilt=math.pi / 2 + 1e-9),
                                    dict(max_tilt=math.nan), dict(max_position_error=0.0),
                                    dict(max_position_error=-1.0), dict(max_position_error=math.inf),
                                    dict(max_position_error=math.nan), dict(max_tilt="1")])
def test_impossible_limits_are_refused(kwargs):
    with pytest.raises(ValueError, match=next(iter(kwargs))):
        DivergenceLimits(**kwargs)


def test_the_widest_limits_are_accepted():
    assert DivergenceLimits(max_tilt=math.pi / 2, max_position_error=1e6).max_tilt == math.pi / 2


# ---------------------------------------------------------------------------------------- the flight loop
class _Thrust:
    """U1 = ``factor`` m g, no torques: an open-loop climb with a known acceleration."""

    name = "thrust"

    def __init__(self, factor):
        self.factor = factor

    def reset(self):
        pass

    def step(self, t, measured, reference):
        return Command((self.factor * PARAMS.hover_thrust, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0))


@pytest.mark.parametrize("bound", [0.05, 0.2])
def test_the_loop_stops_when_the_position_bound_is_crossed(bound):
    """Physical oracle: U1 = 1.1 m g climbs at 0.1 g, so z = 0.981 t^2 / 2 reaches the bound at sqrt(2 b / a)."""
    limits = DivergenceLimits(max_position_error=bound)
    result = fly(QuadrotorPlant(), _Thrust(1.1), Hover(position=(0.0, 0.0, 0.0)), duration=2.0, limits=limits)
    assert result.outcome is Outcome.DIVERGED and result.message.startswith("position error")
    expected = math.sqrt(2.0 * bound / (0.1 * PARAMS.gravity))
    # within 2 periods: the check runs once per 0.01 s period, and the drag of the slow climb is tiny
    assert result.diverged_at == pytest.approx(expected, abs=0.02)
    assert result.n_periods == round(result.diverged_at / 0.01)
    assert abs(result.state[-1, 2]) <= bound  # the recorded states all lie within the limits


def test_a_hover_command_does_not_diverge_within_default_limits():
    result = fly(QuadrotorPlant(), _Thrust(1.0), Hover(position=(0.0, 0.0, 0.0)), duration=1.0)
    assert result.outcome is Outcome.COMPLETED and result.n_periods == 100


def test_the_plants_bad_state_error_is_real_and_keeps_mujocos_warning_off_the_terminal(caplog):
    """An absurd wind makes MuJoCo's accelerations blow up: the plant raises rather than let MuJoCo reset."""
    plant = QuadrotorPlant()
    plant.reset(State.hover(1.0, 2.0, 3.0))
    hover = (PARAMS.hover_rotor_speed,) * 4
    with caplog.at_level(logging.DEBUG):
        plant.step(hover)  # a sane period first: no error
        with pytest.raises(PlantDivergedError, match="invalid accelerations at t = 0.020 s"):
            plant.step(hover, wind_velocity=(1e12, 0.0, 0.0))
    assert not any("QACC" in record.getMessage() for record in caplog.records)
    # the error is one-shot: after a reset the plant flies again
    plant.reset(State.hover())
    plant.step(hover)
    assert plant.state.z == pytest.approx(0.0, abs=1e-6)


def test_the_absl_filter_drops_only_mujocos_bad_state_warning(caplog):
    QuadrotorPlant()  # installs the filter
    with caplog.at_level(logging.WARNING):
        logging.getLogger("absl").warning("Nan, Inf or huge value in QACC at DOF 0. The simulation is unstable.")
        logging.getLogger("absl").warning("another MuJoCo warning")
    assert [r.getMessage() for r in caplog.records] == ["another MuJoCo warning"]


def test_a_real_bad_state_mid_flight_ends_the_flight_as_diverged_at_that_period(caplog):
    n = 100
    wind = np.zeros((n, 3))
    wind[30:] = (1e12, 0.0, 0.0)
    with caplog.at_level(logging.DEBUG):
        result = fly(QuadrotorPlant(), _Thrust(1.0), Hover(position=(0.0, 0.0, 1.0)), duration=1.0,
                     inputs=EffectPlan(wind_velocity=wind))
    assert result.outcome is Outcome.DIVERGED and "invalid accelerations" in result.message
    assert result.n_periods == 30 and result.diverged_at == pytest.approx(0.30)
    assert np.all(np.isfinite(result.state))  # the reset state MuJoCo wrote is not recorded
    assert result.state[-1, 2] == pytest.approx(1.0, abs=1e-3)
    assert not any("QACC" in record.getMessage() for record in caplog.records)


# ------------------------------------------------------------------------------------- the environment
def test_the_environment_ends_an_episode_at_a_large_tilt():
    hover = np.full(4, PARAMS.hover_thrust / 4.0)
    for phi, terminal in ((math.radians(75.0), False), (math.radians(85.0), True),
                          (-math.radians(85.0), True)):
        env = make_spiral_environment(time_limit=1.0, reference=Hover(position=(0.0, 0.0, 0.0)),
                                      initial_state=State(0, 0, 0, 0, 0, 0, phi, 0, 0, 0, 0, 0))
        env.reset()
        step = env.step(hover)
        assert step.last() is terminal, phi
        if terminal:
            assert step.discount == 0.0 and step.step_type is dm_env.StepType.LAST
    # pitch too
    env = make_spiral_environment(time_limit=1.0, reference=Hover(position=(0.0, 0.0, 0.0)),
                                  initial_state=State(0, 0, 0, 0, 0, 0, 0, math.radians(85.0), 0, 0, 0, 0))
    env.reset()
    assert env.step(hover).discount == 0.0


def test_the_environment_uses_the_limits_it_is_given():
    plant = QuadrotorPlant()
    task = SpiralTrackingTask(plant, Hover(position=(0.0, 0.0, 0.0)), time_limit=1.0,
                              limits=DivergenceLimits(max_position_error=0.3),
                              initial_state=State.hover(0.0, 0.0, 0.29))
    task.initialize_episode(plant.physics)
    assert task.get_termination(plant.physics) is None
    plant.reset(State.hover(0.0, 0.0, 0.31))
    assert task.get_termination(plant.physics) == 0.0
    with pytest.raises(ValueError, match="finite"):
        plant.reset(State(0, 0, 0, 0, 0, 0, 0, 0, 0, math.nan, 0, 0))


def test_the_environment_observes_errors_as_reference_minus_state_and_rewards_minus_the_distance():
    """Found by mutation testing of sims/envs/dm.py: signs, indices and the saturation count, at a state off the
    reference where each component differs."""
    start = State(1.0, -2.0, 3.5, 0.1, -0.2, 0.3, 0.05, -0.04, 0.3, 0.2, -0.1, 0.4)
    reference = Hover(position=(0.5, 0.25, 2.0))
    env = make_spiral_environment(time_limit=1.0, reference=reference, initial_state=start)
    first = env.reset()
    np.testing.assert_allclose(first.observation["position_error"], (-0.5, 2.25, -1.5), atol=1e-12)
    np.testing.assert_allclose(first.observation["velocity_error"], (-0.1, 0.2, -0.3), atol=1e-12)
    np.testing.assert_allclose(first.observation["euler"], (0.05, -0.04, 0.3), atol=1e-12)
    np.testing.assert_allclose(first.observation["body_rates"], (0.2, -0.1, 0.4), atol=1e-12)
    assert env.observation_spec()["body_rates"].name == "body_rates"
    thrust_max = PARAMS.thrust_max
    step = env.step(np.array([thrust_max, 0.0, 2.0 * thrust_max, -1.0]))  # two beyond the bounds, two at them
    x = env.task.plant.state_vector()
    assert step.reward == pytest.approx(-math.dist(reference.position, x[0:3]), rel=1e-12)
    np.testing.assert_allclose(step.observation["position_error"], np.subtract(reference.position, x[0:3]),
                               atol=1e-12)
    assert env.task.plant.saturation_count == 2
    env.step(np.array([2.0 * thrust_max] * 4))
    assert env.task.plant.saturation_count == 6  # counted over the episode
