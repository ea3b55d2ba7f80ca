"""The fixed-gain baselines in the compiled flight loop (acnfc/kernels/baselines.py) against fly's interpreted loop.

Each flight is flown twice from fresh objects, interpreted (SIMS_INTERPRETED_LOOP=1) and compiled: the
``FlightResult``\\ s must be equal (every array ``==``), and so must the controller the flight leaves behind
(every attribute of its memory, and the command a further ``step`` gives). Every fixed-gain name the benchmark
flies, and each effect the compiled loop implements (sensor noise, control delay, wind, a disturbance torque,
rotor lag, a mismatched controller model); what it does not implement flies interpreted.
"""

from __future__ import annotations

import math
from typing import Any, Callable

import numpy as np
import pytest

from acnfc.baselines import Baseline, make_baseline
from acnfc.baselines.geometric import GeometricController, GeometricGains
from acnfc.baselines.indi import INDIController, INDIGains
from acnfc.baselines.l1 import ForceCompensation, L1AdaptiveGeometric, L1Parameters
from acnfc.baselines.pid import CascadedPID, PIDGains
from acnfc.kernels import baselines as kernels
from acnfc.kernels import fastpath as _fastpath
from models.params import QuadrotorParams
from models.state import State
from sims.config.limits import DivergenceLimits
from sims.config.tree import BaselineController, FlightConfig
from sims.effects.disturbance import WhiteNoiseRollMoment
from sims.effects.plan import EffectPlan
from sims.effects.realism import ModelMismatch, Realism, SensorNoise
from sims.effects.wind import LowAltitudeGust, Wind
from sims.flight import compiled as fastloop
from sims.flight.loop import fly
from sims.flight.result import Outcome
from sims.flight.run import run_flight
from sims.plant import PlantOptions, QuadrotorPlant
from sims.trajectory import Circle, Spiral, Waypoints, smooth_start

from flights import interpreted  # noqa: F401  (a fixture)

pytestmark = pytest.mark.skipif(not _fastpath.COMPILED, reason="the compiled loop needs numba")

#: The benchmark's fixed-gain rows (the MPC's: tests/test_mpc_kernel.py; the RL policy flies interpreted).
NAMES = ("pid", "pid-tuned", "geometric-instant", "geometric-delay", "geometric-tuned", "indi", "indi-tuned", "l1",
         "l1-tuned")
LAWS = ("pid", "geometric", "indi", "l1")


def _memory(controller: Any) -> dict[str, Any]:
    """Every attribute of ``controller`` and of the objects it holds from acnfc.baselines and models
    (compensators, filters, the INDI inner loop, L1's geometric baseline, the mixer), numbers as floats; the
    MPC's ``memory()`` (its kernel's arrays hold DAQP's addresses and timings and the last inputs, not memory)."""
    from acnfc.baselines.mpc import LinearMPC

    if isinstance(controller, LinearMPC):
        return controller.memory()

    def plain(value: Any) -> Any:
        if isinstance(value, (tuple, list)):
            return type(value)(plain(v) for v in value)
        if isinstance(value, (float, np.floating)):
            return float(value)
        if isinstance(value, np.ndarray):
            return value.tolist()
        if type(value).__module__.startswith(("acnfc.baselines", "models.")):
            return {key: plain(v) for key, v in vars(value).items()} if hasattr(value, "__dict__") else value
        return value
    return plain(controller)


def _same_after(slow: Any, fast: Any, *, step: bool = True) -> None:
    """The two controllers hold the same memory (repr: every bit, NaN and the zero's sign included), and step
    the same command from it."""
    assert repr(_memory(slow)) == repr(_memory(fast))
    if not step:
        return
    state = State(0.1, -0.2, 1.0, 0.3, 0.1, -0.1, 0.05, -0.03, 0.2, 0.1, -0.2, 0.05)
    reference = Circle()(1.234)
    assert slow.step(1.0, state, reference) == fast.step(1.0, state, reference)


def _fly_both(interpreted, name: str, flight: Callable[[QuadrotorPlant, Any], Any], *,
              plant_options: PlantOptions | None = None, controller: Callable[[], Any] | None = None,
              step_after: bool = True):
    """``flight(plant, controller)`` on both paths from fresh objects: (interpreted, compiled) outcomes (the
    result or the exception raised), after checking what the flight left in the controller and the plant."""
    def run() -> tuple[Any, Any]:
        plant = QuadrotorPlant(options=plant_options)
        made = controller() if controller is not None else make_baseline(name)
        try:
            outcome = flight(plant, made)
        except Exception as error:  # noqa: BLE001 - compared below
            outcome = error
        return outcome, (made, plant)

    slow, (slow_controller, slow_plant) = interpreted(run)
    fast, (fast_controller, fast_plant) = run()
    _same_after(slow_controller, fast_controller, step=step_after)
    assert slow_plant.state == fast_plant.state and slow_plant.time == fast_plant.time
    assert np.array_equal(slow_plant.rotor_speeds, fast_plant.rotor_speeds)
    assert slow_plant.saturation_count == fast_plant.saturation_count and slow_plant._wind == fast_plant._wind
    assert (slow_plant._lag_start, slow_plant._lag_command, slow_plant._lag_t0) == (
        fast_plant._lag_start, fast_plant._lag_command, fast_plant._lag_t0)
    return slow, fast


# ----------------------------------------------------------------------------- every name, bit for bit
@pytest.mark.parametrize("name", NAMES)
def test_every_fixed_gain_baseline_flies_compiled_bit_for_bit(interpreted, name):
    for reference in (smooth_start(Spiral(), 1.0), Waypoints()):
        slow, fast = _fly_both(interpreted, name, lambda p, c: fly(p, c, reference, duration=3.0))
        assert slow.timing["loop"] == "interpreted" and fast.timing["loop"] == "compiled"
        assert fast == slow and fast.outcome is Outcome.COMPLETED
        assert fast.critic_signal is None and fast.learning_rate is None and fast.consequent_norm is None


def _instant_design(law: str) -> Any:
    """The law at its textbook instant-loop gains (faster than the shipped delay designs)."""
    params = QuadrotorParams()
    if law == "pid":
        return CascadedPID(params, gains=PIDGains.derive(params, 0.01))
    if law == "geometric":
        return GeometricController(params, gains=GeometricGains.pole_placement(params, 0.01))
    if law == "indi":
        return INDIController(params, gains=INDIGains.pole_placement(0.01))
    return L1AdaptiveGeometric(params, gains=GeometricGains.pole_placement(params, 0.01))


@pytest.mark.parametrize("law", LAWS)
def test_the_spiral_from_rest_at_the_instant_gains_flies_compiled_bit_for_bit(interpreted, law):
    # Eq. 20's spiral starts 5.1 m/s ahead of the vehicle: the tilt limits act, the rotors clip (and with them
    # the integrators' holds and the INDI and L1 realised controls).
    slow, fast = _fly_both(interpreted, law, lambda p, c: fly(p, c, Spiral(), duration=4.0),
                           controller=lambda: _instant_design(law))
    assert fast == slow and fast.timing["loop"] == "compiled"
    assert fast.rotors_saturated.any()


# ------------------------------------------------------------------------------------------ the effects
NOISE = SensorNoise(position_std=0.01, velocity_std=0.02, attitude_std=0.005, rate_std=0.05)
EFFECTS = {
    "sensor noise": dict(realism=Realism(sensor_noise=NOISE)),
    "control delay": dict(realism=Realism(control_delay=2)),
    "wind": dict(realism=Realism(wind=Wind(steady=(2.0, -1.0, 0.5), gust=LowAltitudeGust(w20=10.0)))),
    "disturbance": dict(disturbance=WhiteNoiseRollMoment()),
    "rotor lag": dict(plant=PlantOptions(rotor_time_constant=0.02)),
    "mismatch": dict(realism=Realism(mismatch=ModelMismatch(mass_error=0.15, inertia_error=-0.1))),
    "all at once": dict(realism=Realism(sensor_noise=NOISE, control_delay=1, wind=Wind(steady=(1.0, 0.0, 0.0)),
                                        mismatch=ModelMismatch(mass_error=0.1)),
                        disturbance=WhiteNoiseRollMoment(), plant=PlantOptions(rotor_time_constant=0.01)),
}


@pytest.mark.parametrize("effect", EFFECTS)
@pytest.mark.parametrize("law", LAWS)
def test_each_effect_flies_compiled_bit_for_bit(interpreted, law, effect):
    effect_flies_compiled_bit_for_bit(interpreted, law, effect)


def effect_flies_compiled_bit_for_bit(interpreted, name: str, effect: str) -> None:
    """A 2 s circle of the baseline ``name`` with ``EFFECTS[effect]``: the compiled loop's flight is the
    interpreted one's, and the effect acted (not the flight without it). tests/test_mpc_kernel.py calls it too."""
    plain = FlightConfig(controller=BaselineController(Baseline(name)), trajectory=Circle(), smooth_start=1.0,
                         duration=2.0, seed=3)
    config = plain.replace(**EFFECTS[effect])
    slow, fast = interpreted(lambda: run_flight(config)), run_flight(config)
    assert slow.timing["loop"] == "interpreted" and fast.timing["loop"] == "compiled"
    assert fast == slow
    assert not np.array_equal(fast.state, run_flight(plain).state)


def test_what_noise_delay_wind_and_lag_leave_in_the_controller_is_the_same(interpreted):
    n = 200
    rng = np.random.default_rng(5)
    inputs = EffectPlan(measurement_noise=rng.normal(0.0, 0.002, (n, 12)), control_delay=1,
                        wind_velocity=np.repeat([[1.0, 0.0, 0.0], [0.5, 0.5, 0.0]], n // 2, axis=0),
                        disturbance_torque=rng.normal(0.0, 0.01, (n, 3)))
    for law in LAWS:
        slow, fast = _fly_both(interpreted, law, lambda p, c: fly(p, c, Circle(), duration=n * 0.01, inputs=inputs),
                               plant_options=PlantOptions(rotor_time_constant=0.02))
        assert fast == slow and fast.timing["loop"] == "compiled"


class _Monitor:
    def __init__(self, every: int) -> None:
        self.every, self.chunks = every, []

    def log(self, chunk: Any) -> None:
        self.chunks.append(chunk)


@pytest.mark.parametrize("every", [7, 100, 160])
def test_the_monitor_and_the_progress_see_the_same_chunks_on_a_tabulated_trajectory(interpreted, every):
    # The waypoints' table is filled in chunks of 128, 256, ... periods: they must not show in the callbacks.
    def flight(plant: QuadrotorPlant, controller: Any) -> Any:
        monitor, log = _Monitor(every), []
        result = fly(plant, controller, Waypoints(), duration=6.05, monitor=monitor,
                     progress=lambda done, total: log.append((done, total)))
        return result, monitor.chunks, log

    (slow, slow_chunks, slow_log), (fast, fast_chunks, fast_log) = _fly_both(interpreted, "geometric", flight)
    assert fast == slow and fast.timing["loop"] == "compiled"
    assert fast_log == slow_log and slow_log[-1] == (605, 605)
    assert len(fast_chunks) == len(slow_chunks) > 1 and all(a == b for a, b in zip(fast_chunks, slow_chunks))


# --------------------------------------------------------------------------- divergence and errors
@pytest.mark.parametrize("law", LAWS)
def test_a_diverging_flight_ends_at_the_same_period_with_the_same_message(interpreted, law):
    limits = DivergenceLimits(max_position_error=0.5)  # the spiral from rest leaves 0.5 m behind within 1 s
    slow, fast = _fly_both(interpreted, law, lambda p, c: fly(p, c, Spiral(), duration=3.0, limits=limits))
    assert slow.outcome is Outcome.DIVERGED and "position error" in slow.message
    assert fast == slow and fast.message == slow.message and fast.timing["loop"] == "compiled"


@pytest.mark.parametrize("law", ["indi", "l1"])
def test_a_controller_error_raises_the_same_error_and_leaves_the_same_controller(interpreted, law):
    # A measured roll rate of 1e307 rad/s makes the INDI increment (and L1's estimate) overflow: the realised
    # controls' mixer refuses the non-finite command with ValueError, in period 40, on both paths.
    noise = np.zeros((100, 12))
    noise[40, 9] = 1e307
    inputs = EffectPlan(measurement_noise=noise)
    slow, fast = _fly_both(interpreted, law, lambda p, c: fly(p, c, Circle(), duration=1.0, inputs=inputs),
                           step_after=False)  # (its memory holds infinities and NaN now: a step raises again)
    assert isinstance(slow, ValueError) and "must be finite" in str(slow)
    assert type(fast) is type(slow) and str(fast) == str(slow)


@pytest.mark.parametrize("law", ["pid", "l1"])
def test_a_trajectory_that_raises_mid_flight_raises_after_the_same_period(interpreted, monkeypatch, law):
    # The compiled loop tabulates a spline's references in chunks ahead of the periods: a call that raises must
    # surface where fly's own call raises it, after the period before (plant and controller as the interpreted
    # loop leaves them); 1.375 s is inside the second chunk.
    call = Waypoints.__call__

    def raising(self: Waypoints, t: float):
        if t > 1.375:
            raise ArithmeticError(f"no reference at t = {t}")
        return call(self, t)

    monkeypatch.setattr(Waypoints, "__call__", raising)
    original, flown = fastloop.fly_compiled, []

    def spy(*args: Any, **kwargs: Any) -> Any:
        flown.append(True)
        return original(*args, **kwargs)

    monkeypatch.setattr(fastloop, "fly_compiled", spy)
    slow, fast = _fly_both(interpreted, law, lambda p, c: fly(p, c, Waypoints(), duration=3.0))
    assert isinstance(slow, ArithmeticError) and type(fast) is type(slow) and str(fast) == str(slow)
    assert flown == [True]  # the second flight flew compiled


def test_the_kernel_reports_where_step_raises_and_keeps_its_memory():
    controller = CascadedPID()
    kernel = kernels.build(controller)
    work, fdata, idata, rows, buffers = kernel.kernel_arguments()
    work[kernels.WORK_STATE:kernels.WORK_STATE + 12] = (0.0,) * 6 + (math.inf,) + (0.0,) * 5
    work[kernels.WORK_REFERENCE:kernels.WORK_REFERENCE + 14] = (0.1,) * 14
    before = kernel._memory.copy()
    assert kernels.step(0.0, work, fdata, idata, rows, buffers) == 0
    assert np.array_equal(kernel._memory, before)
    with pytest.raises(ValueError):  # math.cos(inf): what the kernel reported
        controller.step(0.0, State(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, math.inf, 0.0, 0.0, 0.0, 0.0, 0.0), Circle()(0.0))


# ------------------------------------------------------------------------- CPython's own arithmetic
def test_the_kernels_hypot_and_remainder_are_pythons_bit_for_bit():
    rng = np.random.default_rng(11)
    n = 20000
    x = (rng.uniform(-1.0, 1.0, n) * 10.0 ** rng.uniform(-8.0, 4.0, n)).tolist()
    y = (rng.uniform(-1.0, 1.0, n) * 10.0 ** rng.uniform(-8.0, 4.0, n)).tolist()
    assert all(kernels.python_hypot(a, b) == math.hypot(a, b) for a, b in zip(x, y))
    # libm's hypot is not Python's: the port is needed (a few of these pairs differ in the last bit)
    assert any(float(np.hypot(a, b)) != math.hypot(a, b) for a, b in zip(x, y))
    for a, b in ((0.0, 0.0), (-0.0, 3.0), (1e-310, 2e-310), (5e-324, 0.0), (1e308, 1e308), (math.inf, math.nan)):
        assert kernels.python_hypot(a, b) == math.hypot(a, b)
    assert math.isnan(kernels.python_hypot(math.nan, 1.0))
    tau = 2.0 * math.pi
    for a in [v * 100.0 for v in x[:5000]] + [math.pi, -math.pi, 3 * math.pi, -3 * math.pi, 0.0, -0.0, 1e300]:
        mine, theirs = kernels.python_remainder(a, tau), math.remainder(a, tau)
        assert mine == theirs and math.copysign(1.0, mine) == math.copysign(1.0, theirs)


# ---------------------------------------------------------------------------------------- the fallback
def test_what_the_kernels_do_not_implement_flies_interpreted():
    class PID(CascadedPID):
        pass

    assert fly(QuadrotorPlant(), PID(), Circle(), duration=0.2).timing["loop"] == "interpreted"
    full = L1AdaptiveGeometric(adaptation=L1Parameters(force_compensation=ForceCompensation.FULL))
    assert fly(QuadrotorPlant(), full, Circle(), duration=0.2).timing["loop"] == "interpreted"
    assert fly(QuadrotorPlant(), CascadedPID(), lambda t: Circle()(t), duration=0.2).timing["loop"] == "interpreted"
    assert fly(QuadrotorPlant(), CascadedPID(), Circle(), duration=0.2).timing["loop"] == "compiled"
