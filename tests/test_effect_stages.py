"""Every effect is applied by exactly one stage (``sims.effects.plan``): the flight loop, the Gymnasium env and
the dm_env meet a flight's noise, delay, disturbance and wind through the same ``EffectStages``, drawn once
by ``EffectPlan.draw``; the same plan gives the same trajectory bit for bit."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from acnfc.baselines.rl import RateLoop
from acnfc.interface import Command
from models.params import QuadrotorParams
from models.state import State
from sims.config.tree import FlightConfig
from sims.effects.disturbance import WhiteNoiseRollMoment
from sims.effects.plan import EffectPlan, EffectStages
from sims.effects.realism import Realism, SensorNoise
from sims.effects.wind import LowAltitudeGust, Wind
from sims.envs.dm import make_spiral_environment
from sims.envs.gym import QuadrotorTrackingEnv, Task
from sims.flight.loop import fly
from sims.flight.run import initial_state, make_controller, reference_of, run_flight
from sims.plant import QuadrotorPlant
from sims.trajectory import Circle, Spiral

ROOT = Path(__file__).resolve().parents[1]
N = 150  # periods: 1.5 s
REALISM = Realism(control_delay=2, sensor_noise=SensorNoise(position_std=0.01, velocity_std=0.02, attitude_std=0.005,
                                                              rate_std=0.05),
                  wind=Wind(steady=(1.0, -0.5, 0.0), gust=LowAltitudeGust(7.7)))


def _plan(seed: int = 7) -> EffectPlan:
    return EffectPlan.draw(N, 0.01, seed=seed, disturbance=WhiteNoiseRollMoment(), realism=REALISM)


def _actions(n: int) -> np.ndarray:
    # Smooth, in range, away from hover and within the tilt limit: every effect changes what the vehicle does.
    t = np.arange(n) * 0.01
    return 0.2 * np.column_stack([0.05 * np.sin(3 * t), 0.3 * np.sin(2 * t), 0.2 * np.cos(1.5 * t), 0.1 * np.sin(t)])


class _Scripted:
    """A controller flying fixed rate-loop actions: what the Gymnasium env's agent does, as a Controller."""

    name = "scripted"

    def __init__(self, actions: np.ndarray) -> None:
        self.actions, self.rate_loop, self.k = actions, RateLoop(QuadrotorParams(), control_period=0.01), 0

    def reset(self) -> None:
        self.rate_loop.reset()
        self.k = 0

    def step(self, t: float, state: State, reference) -> Command:
        controls = self.rate_loop.controls(self.actions[self.k], state)
        self.k += 1
        return Command(controls=controls, attitude_reference=(0.0, 0.0, 0.0))


def test_the_gymnasium_env_and_the_flight_loop_fly_one_plan_to_the_same_trajectory_bit_for_bit():
    plan, actions, trajectory = _plan(), _actions(N), Circle()
    start = State.hover(*trajectory(0.0).position)
    env = QuadrotorTrackingEnv(Task(trajectory, start), duration=N * 0.01, realism=REALISM)
    env.reset(seed=0, options={"plan": plan})
    states = [env.plant.state_vector().copy()]
    for k in range(N - 1):
        _, _, terminated, truncated, _ = env.step(actions[k])
        assert not terminated
        states.append(env.plant.state_vector().copy())
    flown = fly(QuadrotorPlant(), _Scripted(actions), trajectory, duration=N * 0.01, inputs=plan, initial_state=start)
    assert flown.n_periods == N
    np.testing.assert_array_equal(np.array(states), flown.state)
    # And each effect mattered: without the plan the same actions fly elsewhere.
    calm = fly(QuadrotorPlant(), _Scripted(actions), trajectory, duration=N * 0.01, initial_state=start)
    assert np.abs(calm.state[-1] - flown.state[-1]).max() > 1e-3


def test_run_flight_draws_its_effects_with_the_plan_and_flies_them_through_the_loop():
    config = FlightConfig(trajectory=Spiral(), controller=FlightConfig().controller, duration=N * 0.01, seed=11,
                          disturbance=WhiteNoiseRollMoment(), realism=REALISM)
    result = run_flight(config)
    plan = EffectPlan.draw(N, 0.01, seed=11, disturbance=config.disturbance, realism=config.realism)
    np.testing.assert_array_equal(result.disturbance_torque, plan.disturbance_torque)
    np.testing.assert_array_equal(result.measured_state, result.state + plan.measurement_noise)
    np.testing.assert_array_equal(result.wind_velocity, plan.wind_velocity)
    reference = reference_of(config)
    again = fly(QuadrotorPlant(), make_controller(config, QuadrotorParams(), 0.01), reference, duration=N * 0.01,
                inputs=plan, initial_state=initial_state(config, reference), limits=config.limits)
    np.testing.assert_array_equal(again.state, result.state)


def test_the_dm_env_draws_the_disturbance_a_flight_of_the_same_seed_draws():
    env = make_spiral_environment(disturbance=WhiteNoiseRollMoment(), seed=5, time_limit=N * 0.01)
    env.reset()
    plan = EffectPlan.draw(N, 0.01, seed=5, disturbance=WhiteNoiseRollMoment(), realism=Realism())
    np.testing.assert_array_equal(env.task.disturbance_torque, plan.disturbance_torque)


def test_the_stages_apply_noise_delay_torque_and_wind_as_declared():
    plan = EffectPlan(disturbance_torque=np.arange(9.0).reshape(3, 3), measurement_noise=np.full((3, 12), 0.5),
                      control_delay=2, wind_velocity=np.ones((3, 3)))
    stages = EffectStages(plan, (1.0, 0.0, 0.0, 0.0))
    state = State(*range(12))
    assert stages.measure(1, state) == State(*(v + 0.5 for v in range(12)))
    assert stages.measure(3, state) is state  # past the rows: the true state
    assert [stages.transmit((float(i), 0.0, 0.0, 0.0))[0] for i in range(4)] == [1.0, 1.0, 0.0, 1.0]
    assert stages.torque(2) == [6.0, 7.0, 8.0] and stages.wind(0) == [1.0, 1.0, 1.0]
    none = EffectStages(EffectPlan(), (1.0, 0.0, 0.0, 0.0))
    assert none.transmit((2.0, 0.0, 0.0, 0.0)) == (2.0, 0.0, 0.0, 0.0) and none.wind(0) is None
    assert none.torque(5) == (0.0, 0.0, 0.0) and none.measure(0, state) is state


@pytest.mark.parametrize("pattern, what", [
    (r"deque\(", "a command queue (the control delay)"),
    (r"\.samples\(\s*n\b", "a flight's random rows drawn"),
])
def test_no_module_but_the_plan_applies_or_draws_an_effect_by_hand(pattern, what):
    # The environments' own episode draws (their generator is the episode's) and the effect classes that
    # define `samples` are the exceptions, each named here with why.
    allowed = {"sims/effects/plan.py", "sims/envs/gym.py", "sims/envs/dm.py", "sims/experiments/train_rl.py",
               "sims/effects/disturbance.py", "sims/effects/realism.py", "sims/effects/wind.py"}
    found = []
    for path in sorted((ROOT / "sims").rglob("*.py")):
        name = path.relative_to(ROOT).as_posix()
        for number, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
            if re.search(pattern, line) and name not in allowed:
                found.append(f"{name}:{number}")
    assert not found, f"{what} outside sims/effects/plan.py: {', '.join(found)}"
