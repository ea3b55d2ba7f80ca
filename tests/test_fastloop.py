"""The compiled flight loop (sims/flight/compiled.py) against fly's interpreted loop, bit for bit.

Each flight is flown twice, interpreted (SIMS_INTERPRETED_LOOP=1) and compiled, from fresh objects: the
``FlightResult``\\ s must be equal (every array ``==``, outcome, message, divergence time), and so must what
the flight leaves behind: each loop's learned consequents and last step, the plant's state and bookkeeping
(the wind it last wrote and the rotor lag's state included). Sensor noise, control delay, wind and rotor lag
fly compiled; configurations the compiled loop does not implement must fly interpreted.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Any, Callable

import numpy as np
import pytest

from acnfc.kernels import fastpath as _fastpath
from acnfc.cascade import ACNFCCascade, CascadeOptions
from acnfc.critics import Critic
from sims.flight import compiled as fastloop
from sims.config.tree import ACNFCController, BaselineController, FlightConfig
from sims.effects.disturbance import WhiteNoiseRollMoment
from sims.plant.faults import Faults, Payload
from sims.effects.plan import EffectPlan
from sims.flight.loop import fly
from sims.config.limits import DivergenceLimits
from sims.plant import PlantOptions, QuadrotorPlant
from sims.effects.realism import ModelMismatch, Realism, SensorNoise
from sims.flight.result import Outcome
from sims.flight.run import PlantCache, run_flight
from sims.trajectory import Circle, FigureEight, Helix, Hover, Spiral, Waypoints, smooth_start
from sims.effects.wind import LowAltitudeGust, Wind
from acnfc.baselines import Baseline

from flights import interpreted, spiral_config  # noqa: F401  (interpreted: a fixture)

pytestmark = pytest.mark.skipif(not _fastpath.COMPILED, reason="the compiled loop needs numba")


def _spiral_config(critic: Critic, seed: int, duration: float = 40.0, **fields: Any) -> FlightConfig:
    """Eq. 20's spiral with Table 9's roll moment (``flights.spiral_config``), ``fields`` replaced."""
    return spiral_config(critic, disturbed=True, seed=seed, duration=duration, **fields)


def _same_after(a: tuple[ACNFCCascade, QuadrotorPlant], b: tuple[ACNFCCascade, QuadrotorPlant]) -> None:
    """What a flight leaves in its controller and plant is the same on both paths."""
    (cascade_a, plant_a), (cascade_b, plant_b) = a, b
    for loop_a, loop_b in zip(cascade_a._ordered, cascade_b._ordered):
        assert np.array_equal(loop_a.consequents, loop_b.consequents, equal_nan=True)
        assert np.array_equal(loop_a._firing, loop_b._firing, equal_nan=True)
        assert (loop_a._last is None) == (loop_b._last is None)
        if loop_a._last is not None:
            assert np.array_equal(loop_a._last, loop_b._last, equal_nan=True)
    assert np.array_equal(cascade_a._fused._memory, cascade_b._fused._memory, equal_nan=True)
    assert plant_a.state == plant_b.state
    assert np.array_equal(plant_a.rotor_speeds, plant_b.rotor_speeds)
    assert plant_a._rotor_sum == plant_b._rotor_sum
    assert plant_a.saturation_count == plant_b.saturation_count
    assert plant_a._badqacc_seen == plant_b._badqacc_seen
    assert plant_a.time == plant_b.time
    assert plant_a._wind == plant_b._wind
    assert (plant_a._lag_start, plant_a._lag_command, plant_a._lag_t0) == (
        plant_b._lag_start, plant_b._lag_command, plant_b._lag_t0)


def _fly_both(interpreted, flight: Callable[[QuadrotorPlant, ACNFCCascade], Any], *,
              critic: Critic = Critic.FUZZY, options: CascadeOptions | None = None,
              plant_options: PlantOptions | None = None):
    """``flight(plant, cascade)`` on both paths from fresh objects: (interpreted, compiled) outcomes, where an
    outcome is the result or the exception raised, after checking what the flight left behind."""
    def run() -> tuple[Any, tuple[ACNFCCascade, QuadrotorPlant]]:
        plant, cascade = QuadrotorPlant(options=plant_options), ACNFCCascade(critic, options)
        try:
            outcome = flight(plant, cascade)
        except BaseException as error:  # noqa: BLE001 - compared below (a callback may interrupt)
            outcome = error
        return outcome, (cascade, plant)

    slow, slow_left = interpreted(run)
    fast, fast_left = run()
    _same_after(slow_left, fast_left)
    return slow, fast


# --------------------------------------------------------------------------------- the paper's flights
@pytest.mark.parametrize("critic", [Critic.FUZZY, Critic.PD])
@pytest.mark.parametrize("seed, duration", [(0, 40.0), (1, 12.0), (7, 12.0)])
def test_the_papers_disturbed_spiral_is_the_interpreted_flight_bit_for_bit(interpreted, critic, seed, duration):
    config = _spiral_config(critic, seed, duration)
    slow = interpreted(lambda: run_flight(config))
    fast = run_flight(config)
    assert slow.timing["loop"] == "interpreted" and fast.timing["loop"] == "compiled"
    assert fast == slow
    assert fast.outcome is Outcome.COMPLETED and fast.n_periods == round(duration / 0.01)
    assert np.array_equal(fast.disturbance_torque, slow.disturbance_torque)  # Table 9's draws, in order
    assert fast.disturbance_torque[:, 0].std() > 0.0


@pytest.mark.parametrize("critic", [Critic.FUZZY, Critic.PD])
def test_the_nominal_spiral_and_what_the_flight_leaves_behind(interpreted, critic):
    slow, fast = _fly_both(interpreted, lambda plant, cascade: fly(plant, cascade, Spiral(), duration=10.0),
                           critic=critic)
    assert fast == slow and fast.timing["loop"] == "compiled"
    assert 0.0 < fast.timing["controller_us_per_step"] < 1e5


def test_a_reused_plant_flies_the_same_compiled_flight(interpreted):
    config = _spiral_config(Critic.FUZZY, 3, 5.0)
    cache = PlantCache()
    first, second = run_flight(config, plants=cache), run_flight(config, plants=cache)
    assert first == second == interpreted(lambda: run_flight(config))
    assert second.timing["loop"] == "compiled"


def test_a_model_error_changes_only_the_controller_and_flies_compiled(interpreted):
    realism = Realism(mismatch=ModelMismatch(mass_error=0.2, inertia_error=-0.1))
    config = _spiral_config(Critic.FUZZY, 2, 5.0, realism=realism)
    fast = run_flight(config)
    assert fast.timing["loop"] == "compiled" and fast == interpreted(lambda: run_flight(config))


# ----------------------------------------------------------------------------------- diverging flights
def _noise(n: int, std: float, seed: int) -> np.ndarray:
    torques = np.zeros((n, 3))
    torques[:, 0] = np.random.default_rng(seed).normal(0.0, std, n)
    return torques


DIVERGING = {
    "tilt": (lambda p, c: fly(p, c, Spiral(), duration=5.0, limits=DivergenceLimits(max_tilt=0.05)),
             "tilt beyond 3 deg"),
    "position": (lambda p, c: fly(p, c, Spiral(), duration=5.0,
                                  limits=DivergenceLimits(max_position_error=0.3)), "position error 0.3 m"),
    "strong noise": (lambda p, c: fly(p, c, Spiral(), duration=10.0,
                                      inputs=EffectPlan(disturbance_torque=_noise(1000, 0.3, 1))),
                     "tilt beyond 80 deg"),
    "mujoco bad state": (lambda p, c: fly(p, c, Spiral(), duration=1.0, inputs=EffectPlan(
        disturbance_torque=np.array([[0.0, 0.0, 0.0]] * 30 + [[1e300, 0.0, 0.0]] * 70))),
        "MuJoCo reported invalid accelerations at t = 0.310 s (in the period from 0.300 s)"),
}


@pytest.mark.parametrize("case", DIVERGING)
def test_a_diverging_flight_ends_at_the_same_period_with_the_same_message(interpreted, case):
    flight, message = DIVERGING[case]
    slow, fast = _fly_both(interpreted, flight)
    assert slow.outcome is Outcome.DIVERGED and message in slow.message
    assert fast == slow and fast.timing["loop"] == "compiled"
    assert fast.diverged_at == slow.diverged_at and fast.message == slow.message


def test_a_false_alarm_of_the_compiled_check_resumes_the_flight(interpreted, monkeypatch):
    # The compiled loop hands a position error within a small band below the limit to DivergenceLimits.check
    # (math.dist decides). A limit just above the error's peak: periods near the peak are handed over, the
    # exact check finds them within the limit, and the flight goes on from there, to the same result.
    peak = float(np.linalg.norm(fly(QuadrotorPlant(), ACNFCCascade(Critic.FUZZY), Spiral(), duration=3.0)
                                .position_error, axis=1).max())
    limits = DivergenceLimits(max_position_error=peak * (1.0 + 0.25 * fastloop._POSITION_MARGIN))
    verdicts: list[str | None] = []
    check = DivergenceLimits.check

    def counted(self, state, target):
        verdicts.append(check(self, state, target))
        return verdicts[-1]

    monkeypatch.setattr(DivergenceLimits, "check", counted)
    slow, fast = _fly_both(interpreted, lambda p, c: fly(p, c, Spiral(), duration=3.0, limits=limits))
    compiled_verdicts = verdicts[slow.n_periods:]  # the interpreted loop checks every period
    assert fast == slow and fast.outcome is Outcome.COMPLETED and fast.timing["loop"] == "compiled"
    assert len(compiled_verdicts) >= 2 and set(compiled_verdicts) == {None}


def test_a_controller_error_raises_the_same_error_and_leaves_the_same_loops(interpreted):
    # A circle of absurd radius: the position networks' outputs overflow until no rule gives a finite output.
    limits = DivergenceLimits(max_position_error=1.7e308, max_tilt=math.pi / 2)
    slow, fast = _fly_both(interpreted, lambda p, c: fly(p, c, Circle(radius=1e200, angular_rate=0.5),
                                                         duration=1.0, limits=limits))
    assert isinstance(slow, ValueError) and "no rule of the network fires" in str(slow)
    assert type(fast) is type(slow) and str(fast) == str(slow)


# ------------------------------------------------------------------------------ callbacks and trajectories
class _Monitor:
    def __init__(self, every: int) -> None:
        self.every, self.chunks = every, []

    def log(self, chunk) -> None:
        self.chunks.append(chunk)


@pytest.mark.parametrize("every, limits", [(7, DivergenceLimits()), (100, DivergenceLimits()),
                                           (3, DivergenceLimits(max_position_error=0.5))])
def test_the_monitor_and_the_progress_see_the_same_chunks(interpreted, every, limits):
    def flight(plant, cascade, log):
        monitor = _Monitor(every)
        result = fly(plant, cascade, Spiral(), duration=3.05, monitor=monitor, limits=limits,
                     progress=lambda done, total: log.append((done, total)))
        return result, monitor.chunks, list(log)

    (slow, slow_chunks, slow_progress), (fast, fast_chunks, fast_progress) = _fly_both(
        interpreted, lambda p, c: flight(p, c, []))
    assert fast == slow and fast.timing["loop"] == "compiled"
    assert fast_progress == slow_progress and slow_progress[-1] == (fast.n_periods, 305)
    assert len(fast_chunks) == len(slow_chunks) > 1 and all(a == b for a, b in zip(fast_chunks, slow_chunks))


def test_a_callback_that_raises_leaves_the_same_plant_and_controller(interpreted):
    def progress(done: int, total: int) -> None:
        if done == 200:
            raise KeyboardInterrupt

    slow, fast = _fly_both(interpreted, lambda p, c: fly(p, c, Spiral(), duration=3.0, progress=progress))
    assert isinstance(slow, KeyboardInterrupt) and isinstance(fast, KeyboardInterrupt)


TRAJECTORIES = {
    "hover": Hover(position=(0.5, -0.5, 1.0)), "circle": Circle(), "helix": Helix(), "figure-eight": FigureEight(),
    "waypoints": Waypoints(), "smooth spiral": smooth_start(Spiral(), 2.0), "smooth circle": smooth_start(Circle(), 1.0),
    "spiral, other parameters": Spiral(radius=3.0, angular_rate=-0.8, climb_rate=0.3, yaw=0.4),
}


@pytest.mark.parametrize("name", TRAJECTORIES)
def test_every_library_trajectory_flies_compiled_bit_for_bit(interpreted, name):
    reference = TRAJECTORIES[name]
    slow, fast = _fly_both(interpreted, lambda p, c: fly(p, c, reference, duration=4.0), critic=Critic.PD)
    assert fast == slow and fast.timing["loop"] == "compiled"


@pytest.mark.parametrize("name", [n for n in TRAJECTORIES if n != "waypoints"]
                         + ["smooth helix", "smooth figure-eight", "smooth hover"])
def test_the_closed_forms_evaluated_in_the_loop_are_the_trajectorys_own_values(name):
    reference = {"smooth helix": smooth_start(Helix(climb_rate=-0.3, yaw=0.2), 1.5),
                 "smooth figure-eight": smooth_start(FigureEight(period=5.0), 2.0),
                 "smooth hover": smooth_start(Hover(position=(1.0, 2.0, 3.0), yaw=-0.5), 1.0)}.get(name) \
        or TRAJECTORIES[name]
    mode, params = fastloop._reference_kind(reference)
    assert mode != fastloop._REF_TABLE
    period, row = 0.01, np.empty(fastloop._REFERENCE_SIZE)
    for k in list(range(0, 400)) + [1234, 4000]:  # the smooth starts' warp, its end, and long after
        fastloop._reference_at(k, period, mode, np.array(params), np.zeros((0, fastloop._REFERENCE_SIZE)), row)
        ref = reference(0.0 if k == 0 else (k - 1) * period + period)  # fly's times
        expected = (*ref.position, *ref.velocity, *ref.acceleration, ref.yaw, ref.yaw_rate, *ref.jerk)
        assert [repr(v) for v in row.tolist()] == [repr(float(v)) for v in expected]  # every bit, -0.0 too


def test_other_cascade_options_fly_compiled_bit_for_bit(interpreted):
    for options in (CascadeOptions.literal(), CascadeOptions.robust()):
        slow, fast = _fly_both(interpreted, lambda p, c: fly(p, c, Circle(), duration=3.0), options=options)
        assert fast == slow and fast.timing["loop"] == "compiled"


# ------------------------------------------------------------------- sensor noise, delay, wind, rotor lag
FULL_NOISE = SensorNoise(position_std=0.01, velocity_std=0.02, attitude_std=0.005, rate_std=0.05)
LAG = dict(plant=PlantOptions(rotor_time_constant=0.015))
EFFECTS = {
    "sensor noise": dict(realism=Realism(sensor_noise=FULL_NOISE)),
    "control delay 1": dict(realism=Realism(control_delay=1)),
    "control delay 3": dict(realism=Realism(control_delay=3)),
    "steady wind": dict(realism=Realism(wind=Wind(steady=(2.0, -1.0, 0.5)))),
    "gusts": dict(realism=Realism(wind=Wind(gust=LowAltitudeGust(w20=15.0)))),
    "rotor lag": LAG,
    "rotor lag, fine timestep": dict(plant=PlantOptions(rotor_time_constant=0.03, timestep=0.002)),
    "all at once": dict(realism=Realism(sensor_noise=FULL_NOISE, control_delay=2,
                                        wind=Wind(steady=(1.0, 0.0, 0.0), gust=LowAltitudeGust(w20=7.7)),
                                        mismatch=ModelMismatch(mass_error=0.2)), **LAG),
}


@pytest.mark.parametrize("case", EFFECTS)
def test_noise_delay_wind_and_rotor_lag_fly_compiled_bit_for_bit(interpreted, case):
    config = _spiral_config(Critic.FUZZY, 4, 3.0, **EFFECTS[case])
    slow, fast = interpreted(lambda: run_flight(config)), run_flight(config)
    assert slow.timing["loop"] == "interpreted" and fast.timing["loop"] == "compiled"
    assert fast == slow  # the paper's cascade diverges at 3 periods of delay: there, up to the same period
    # the effect acted: not the flight without it
    assert not np.array_equal(fast.state, run_flight(_spiral_config(Critic.FUZZY, 4, 3.0)).state)


def test_what_noise_delay_wind_and_lag_leave_behind_is_the_same(interpreted):
    n = 300
    rng = np.random.default_rng(5)
    inputs = EffectPlan(measurement_noise=rng.normal(0.0, 0.001, (n, 12)), control_delay=1,
                          wind_velocity=np.repeat([[1.0, 0.0, 0.0], [0.5, 0.5, 0.0], [0.5, 0.5, 0.0]], n // 3, axis=0))
    reference = smooth_start(Spiral(), 2.0)
    slow, fast = _fly_both(interpreted, lambda p, c: fly(p, c, reference, duration=n * 0.01, inputs=inputs),
                           plant_options=PlantOptions(rotor_time_constant=0.02))
    assert fast == slow and fast.timing["loop"] == "compiled"
    assert fast.n_periods > 200  # the paper's cascade diverges at 2.3 s under all four: the same period on both
    flown = fast.n_periods
    assert np.array_equal(fast.measured_state, fast.state + inputs.measurement_noise[:flown])
    assert np.array_equal(fast.wind_velocity, inputs.wind_velocity[:flown])


def test_diverging_with_noise_and_delay_ends_as_interpreted(interpreted):
    # The divergence check sees the true state, not the measured one: a position bound the noisy measurement
    # would cross earlier (noise of 0.2 m against a 0.3 m bound) must end the flight where fly ends it.
    n = 500
    noise = np.random.default_rng(2).normal(0.0, 0.2, (n, 12))
    inputs = EffectPlan(measurement_noise=noise, control_delay=2)
    slow, fast = _fly_both(interpreted, lambda p, c: fly(p, c, Spiral(), duration=n * 0.01, inputs=inputs,
                                                         limits=DivergenceLimits(max_position_error=0.3)))
    assert slow.outcome is Outcome.DIVERGED and "position error" in slow.message
    assert fast == slow and fast.timing["loop"] == "compiled" and fast.message == slow.message


def test_wind_without_drag_raises_where_the_interpreted_loop_raises():
    inputs = EffectPlan(wind_velocity=np.ones((20, 3)))
    with pytest.raises(ValueError, match="wind acts through Eq. 4 drag"):
        fly(QuadrotorPlant(options=PlantOptions(drag=False)), ACNFCCascade(Critic.PD), Spiral(), duration=0.2,
            inputs=inputs)


# ------------------------------------------------------------------------------------------ the flight preset
CRITIC_FILES = Path(__file__).resolve().parents[1] / "critics"


@pytest.mark.parametrize("rejoin", [True, False])
def test_the_flight_preset_flies_compiled_bit_for_bit_and_leaves_the_same_controller(interpreted, rejoin):
    # From rest 5.1 m/s behind Eq. 20's spiral (in-place reference with its jerk), with a roll-moment noise: the
    # re-join model acts; without it the rotors saturate (the freeze acts).
    options = CascadeOptions.flight() if rejoin else CascadeOptions.flight().replace(rejoin=None)
    slow, fast = _fly_both(interpreted, lambda p, c: fly(p, c, Spiral(), duration=3.0, inputs=EffectPlan(
        disturbance_torque=_noise(300, 0.002, 4))), options=options)
    assert fast == slow and fast.timing["loop"] == "compiled" and slow.timing["loop"] == "interpreted"
    assert fast.outcome is Outcome.COMPLETED and (rejoin or fast.rotors_saturated.any())


@pytest.mark.parametrize("critic", [Critic.FUZZY, Critic.PD])
def test_the_flight_preset_with_its_tuned_critic_flies_compiled_bit_for_bit(interpreted, critic):
    # What the flight studies fly: acnfc-<critic>-flight with critics/<critic>-tuned.toml, here on a smoothly
    # started circle (a tabulated reference: the jerk comes from the table) with the Table 9 disturbance.
    config = FlightConfig(trajectory=Circle(), smooth_start=1.0, disturbance=WhiteNoiseRollMoment(), duration=3.0,
                          seed=2, controller=ACNFCController(critic, CascadeOptions.flight(),
                                                             critic_params=str(CRITIC_FILES / f"{critic.value}-tuned.toml")))
    slow = interpreted(lambda: run_flight(config))
    fast = run_flight(config)
    assert fast == slow and fast.timing["loop"] == "compiled" and slow.timing["loop"] == "interpreted"
    assert fast.outcome is Outcome.COMPLETED and fast.n_periods == 300


def test_every_ablation_of_the_flight_preset_flies_compiled_bit_for_bit(interpreted):
    flight = CascadeOptions.flight()
    switches = [f.name for f in dataclasses.fields(CascadeOptions)
                if getattr(flight, f.name) != getattr(CascadeOptions(), f.name)]
    assert len(switches) >= 11
    for name in switches:  # acnfc-fuzzy-flight~<name>: the preset with one switch back at its default
        slow, fast = _fly_both(interpreted, lambda p, c: fly(p, c, Spiral(), duration=1.5),
                               options=flight.without(name))
        assert fast == slow and fast.timing["loop"] == "compiled", name


# ---------------------------------------------------------------------------------------- the fallback
def _user_trajectory(t: float):
    return Spiral()(t)


FALLBACK = {
    "payload": dict(faults=Faults(payload=Payload(mass=0.1))),
    # (the fixed-gain baselines and the MPC fly compiled: tests/test_fastloop_baselines.py, test_mpc_kernel.py)
}


@pytest.mark.parametrize("case", FALLBACK)
def test_what_the_compiled_loop_does_not_implement_flies_interpreted(case):
    result = run_flight(_spiral_config(Critic.FUZZY, 0, 0.5, **FALLBACK[case]))
    assert result.timing["loop"] == "interpreted"


def test_a_users_trajectory_a_subclass_and_the_switch_fly_interpreted(monkeypatch):
    assert fly(QuadrotorPlant(), ACNFCCascade(Critic.PD), _user_trajectory, duration=0.2).timing["loop"] == "interpreted"

    class Cascade(ACNFCCascade):
        pass

    assert fly(QuadrotorPlant(), Cascade(Critic.PD), Spiral(), duration=0.2).timing["loop"] == "interpreted"
    assert fly(QuadrotorPlant(), ACNFCCascade(Critic.PD), Spiral(), duration=0.2).timing["loop"] == "compiled"
    monkeypatch.setenv(fastloop.ENV_INTERPRETED, "1")
    assert fly(QuadrotorPlant(), ACNFCCascade(Critic.PD), Spiral(), duration=0.2).timing["loop"] == "interpreted"


def test_a_non_finite_disturbance_raises_where_the_interpreted_loop_raises():
    torques = np.zeros((20, 3))
    torques[5, 0] = math.nan
    with pytest.raises(ValueError, match="disturbance torque must be finite"):
        fly(QuadrotorPlant(), ACNFCCascade(Critic.PD), Spiral(), duration=0.2,
            inputs=EffectPlan(disturbance_torque=torques))


def test_the_loaded_loop_was_compiled_with_the_current_fused_kernel():
    # numba's cache would keep a loop compiled with an older acnfc/kernels/fused.py; fastloop recompiles it then.
    native = fastloop._compiled()
    assert fastloop._probe(native.run) == fastloop._dependency_digest()
    assert WhiteNoiseRollMoment().std > 0.0  # (the Table 9 disturbance the flights above fly)
