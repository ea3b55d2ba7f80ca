"""The flight loop's result, array by array, against what went in (found by mutation testing of sims/flight/loop.py)."""

import math

import numpy as np
import pytest

from acnfc.interface import Command
from models import QuadrotorParams
from sims.effects.plan import EffectPlan
from sims.flight.loop import fly
from sims.plant import QuadrotorPlant
from sims.flight.result import Outcome
from sims.trajectory import Reference, Spiral

PARAMS = QuadrotorParams()


class _Recorder:
    """Hover thrust, and remembers every (t, measured state, reference) it was given."""

    name = "recorder"

    def __init__(self, controls=None):
        self.seen = []
        self.controls = controls

    def reset(self):
        self.seen.clear()

    def step(self, t, measured, reference):
        self.seen.append((t, measured, reference))
        return Command(self.controls or (PARAMS.hover_thrust, 0.0, 0.0, 0.0), (0.01 * t, -0.02 * t, 0.03 * t))


@pytest.mark.parametrize("delay", [-1, 1.5, True, "1", None])
def test_a_control_delay_that_is_not_a_whole_number_of_periods_is_refused(delay):
    with pytest.raises(ValueError, match=r"control_delay must be a whole number of periods >= 0, got"):
        EffectPlan(control_delay=delay)


def test_zero_and_positive_delays_are_accepted():
    assert EffectPlan(control_delay=0).control_delay == 0 and EffectPlan(control_delay=3).control_delay == 3


def test_every_array_of_the_result_is_what_went_in():
    n = 50
    rng = np.random.default_rng(1)
    noise = rng.normal(scale=1e-3, size=(n, 12))
    wind = rng.normal(size=(n, 3))
    torque = rng.normal(scale=1e-5, size=(n, 3))
    spiral = Spiral()
    controller = _Recorder()
    result = fly(QuadrotorPlant(), controller, spiral, duration=0.5,
                 inputs=EffectPlan(disturbance_torque=torque, measurement_noise=noise, wind_velocity=wind))
    assert result.outcome is Outcome.COMPLETED and result.n_periods == n
    np.testing.assert_array_equal(result.time, np.arange(n) * 0.01)
    # the loop asks for period k's reference at t_(k-1) + period (also the divergence check's target)
    asked = [0.0] + [(k - 1) * 0.01 + 0.01 for k in range(1, n)]
    np.testing.assert_array_equal(result.reference_position, [spiral(t).position for t in asked])
    np.testing.assert_array_equal(result.reference_velocity, [spiral(t).velocity for t in asked])
    np.testing.assert_array_equal(result.measured_state, result.state + noise)
    np.testing.assert_array_equal(result.wind_velocity, wind)
    np.testing.assert_array_equal(result.disturbance_torque, torque)
    np.testing.assert_array_equal(result.attitude_reference,
                                  [(0.01 * t, -0.02 * t, 0.03 * t) for t in result.time])
    # the controller saw the noisy state (STATE_NAMES order) and the reference of its own period
    for k, (t, measured, reference) in enumerate(controller.seen):
        assert t == result.time[k]
        np.testing.assert_array_equal(measured.as_array(), result.measured_state[k])
        assert reference.position == tuple(result.reference_position[k])


def test_without_noise_or_wind_those_arrays_are_absent():
    result = fly(QuadrotorPlant(), _Recorder(), Spiral(), duration=0.1)
    assert result.measured_state is None and result.wind_velocity is None
    assert result.critic_signal is None and result.learning_rate is None and result.consequent_norm is None
    np.testing.assert_array_equal(result.disturbance_torque, np.zeros((10, 3)))


def test_integers_from_a_reference_or_a_controller_become_float_arrays():
    """A user's reference may return integers: the result's arrays are float64 all the same."""

    class IntegerCommands(_Recorder):
        def step(self, t, measured, reference):
            return Command((0, 0, 0, 0), (0, 0, 0))

    def integer_reference(t):
        return Reference(position=(0, 0, 1), velocity=(0, 0, 0), acceleration=(0, 0, 0), yaw=0)

    result = fly(QuadrotorPlant(), IntegerCommands(), integer_reference, duration=0.05)
    for name in ("time", "state", "reference_position", "reference_velocity", "attitude_reference", "controls",
                 "rotor_speeds", "disturbance_torque"):
        assert getattr(result, name).dtype == np.float64, name
    assert result.controls.tolist() == [[0.0] * 4] * 5


def test_learning_signals_are_stacked_per_period_for_a_learning_controller():
    from acnfc.cascade import ACNFCCascade
    from acnfc.critics import Critic

    result = fly(QuadrotorPlant(), ACNFCCascade(Critic.FUZZY, params=PARAMS), Spiral(), duration=0.3)
    for name in ("critic_signal", "learning_rate", "consequent_norm"):
        values = getattr(result, name)
        assert values.shape == (30, 6) and values.dtype == np.float64 and np.all(np.isfinite(values)), name
    assert len(np.unique(result.critic_signal)) > 1 and len(np.unique(result.consequent_norm)) > 1


def test_a_control_delay_holds_the_hover_command_then_flies_each_command_late():
    commands = [(PARAMS.hover_thrust * (1.0 + 0.01 * k), 0.0, 0.0, 0.0) for k in range(20)]

    class Scripted(_Recorder):
        def step(self, t, measured, reference):
            return Command(commands[round(t / 0.01)], (0.0, 0.0, 0.0))

    plain = fly(QuadrotorPlant(), Scripted(), Spiral(radius=0.0, climb_rate=0.0), duration=0.2)
    late = fly(QuadrotorPlant(), Scripted(), Spiral(radius=0.0, climb_rate=0.0), duration=0.2,
               inputs=EffectPlan(control_delay=3))
    hover = math.sqrt(PARAMS.hover_thrust / (4 * PARAMS.thrust_coefficient))
    np.testing.assert_allclose(late.rotor_speeds[:3], hover, rtol=1e-12)
    np.testing.assert_array_equal(late.rotor_speeds[3:], plain.rotor_speeds[:-3])
    np.testing.assert_array_equal(late.controls, plain.controls)  # the result records what was asked


def test_input_arrays_of_the_wrong_shape_are_refused_naming_them():
    for name, good in (("disturbance_torque", 3), ("measurement_noise", 12), ("wind_velocity", 3)):
        EffectPlan(**{name: np.zeros((10, good))}).check(10)
        with pytest.raises(ValueError, match=rf"{name} must have shape \(10, {good}\), got \(10, {good + 1}\)"):
            EffectPlan(**{name: np.zeros((10, good + 1))}).check(10)
        with pytest.raises(ValueError, match=rf"{name} must have shape \(10, {good}\), got \(9, {good}\)"):
            fly(QuadrotorPlant(), _Recorder(), Spiral(), duration=0.1, inputs=EffectPlan(**{name: np.zeros((9, good))}))


def test_unknown_keywords_are_a_type_error_naming_them():
    # fly() takes no loose effect arrays (they come in one EffectPlan), so Python itself names the keyword
    with pytest.raises(TypeError, match=r"unexpected keyword argument 'noise'"):
        fly(QuadrotorPlant(), _Recorder(), Spiral(), duration=0.1, noise=1, bogus=2)


class _Monitor:
    def __init__(self, every):
        self.every, self.chunks = every, []

    def log(self, chunk):
        self.chunks.append(chunk)


@pytest.mark.parametrize("every", [0, -1, True, 1.5])
def test_a_monitor_needs_a_whole_number_of_periods(every):
    with pytest.raises(ValueError, match=r"monitor.every must be a whole number of periods >= 1, got"):
        fly(QuadrotorPlant(), _Recorder(), Spiral(), duration=0.1, monitor=_Monitor(every))


def test_a_monitor_every_period_sees_each_period_once():
    monitor = _Monitor(1)
    result = fly(QuadrotorPlant(), _Recorder(), Spiral(), duration=0.05, monitor=monitor)
    assert [c.n_periods for c in monitor.chunks] == [1] * 5
    np.testing.assert_array_equal(np.concatenate([c.state for c in monitor.chunks]), result.state)


def test_the_message_and_the_controller_cost_per_step():
    import time

    class Slow(_Recorder):
        def step(self, t, measured, reference):
            time.sleep(0.002)
            return super().step(t, measured, reference)

    result = fly(QuadrotorPlant(), Slow(), Spiral(), duration=0.2)
    assert result.message == "flew 0.2 s" and result.diverged_at is None
    # at least the 2 ms slept per step; at most 50 ms even on a loaded machine (the total over the 19 steps
    # after the first, divided by 19: a sum that kept only the last step, started from 1 s or was multiplied
    # by the count would fall out)
    assert 2000.0 <= result.timing["controller_us_per_step"] <= 50000.0
    two = fly(QuadrotorPlant(), Slow(), Spiral(), duration=0.02)  # one timed step, divided by one
    assert 2000.0 <= two.timing["controller_us_per_step"] <= 50000.0


def test_the_start_the_clip_counts_the_period_and_the_info():
    spiral = Spiral()
    assert spiral(1.0).position != spiral(0.0).position
    saturating = _Recorder(controls=(100.0 * PARAMS.hover_thrust, 0.0, 0.0, 0.0))  # every rotor beyond Omega_max
    result = fly(QuadrotorPlant(), saturating, spiral, duration=0.03, info={"what": "test"})
    np.testing.assert_array_equal(result.state[0, 0:3], spiral(0.0).position)  # hovering at the reference's start
    np.testing.assert_array_equal(result.state[0, 3:12], 0.0)
    assert result.rotors_saturated.tolist() == [4, 4, 4]
    assert result.control_period == 0.01 and result.info == {"what": "test"}
    calm = fly(QuadrotorPlant(), _Recorder(), spiral, duration=0.03)
    assert calm.rotors_saturated.tolist() == [0, 0, 0] and calm.info == {}


@pytest.mark.parametrize("bad", [0, 1, 2, 3])
def test_a_non_finite_command_in_any_control_ends_the_flight_before_that_period(bad):
    """U_bad is NaN at period 5: diverged at t = 0.05 s, every array (learning signals too) holds 5 rows."""
    from acnfc.interface import LearningDiagnostics

    class Failing(_Recorder):
        def step(self, t, measured, reference):
            k = round(t / 0.01)
            controls = [PARAMS.hover_thrust, 0.0, 0.0, 0.0]
            if k == 5:
                controls[bad] = math.nan
            return Command(tuple(controls), (0.0, 0.0, 0.0),
                           LearningDiagnostics((float(k),) * 6, (0.1,) * 6, (1.0 + k,) * 6))

    result = fly(QuadrotorPlant(), Failing(), Spiral(), duration=0.2)
    assert result.outcome is Outcome.DIVERGED and result.message == "non-finite command at t = 0.05 s"
    assert result.diverged_at == 0.05 and result.n_periods == 5
    for name in ("time", "state", "reference_position", "reference_velocity", "attitude_reference", "controls",
                 "rotor_speeds", "rotors_saturated", "critic_signal", "learning_rate", "consequent_norm"):
        assert len(getattr(result, name)) == 5, name
    assert np.all(np.isfinite(result.controls))
    np.testing.assert_array_equal(result.critic_signal[:, 0], [0, 1, 2, 3, 4])


def test_progress_is_reported_every_100_periods_and_at_the_end():
    calls = []
    fly(QuadrotorPlant(), _Recorder(), Spiral(radius=0.0, climb_rate=0.0), duration=2.5, progress=lambda done, total: calls.append((done, total)))
    assert calls == [(100, 250), (200, 250), (250, 250)]


def test_monitor_chunks_put_together_are_the_result_field_by_field():
    from acnfc.interface import LearningDiagnostics
    from sims.config.limits import DivergenceLimits

    class Learning(_Recorder):
        def step(self, t, measured, reference):
            k = round(t / 0.01)
            return Command((1.5 * PARAMS.hover_thrust, 0.0, 0.0, 0.0), (0.0, 0.001 * k, 0.0),
                           LearningDiagnostics((float(k),) * 6, (0.1 * k,) * 6, (1.0 + k,) * 6))

    n = 40
    rng = np.random.default_rng(2)
    inputs = EffectPlan(measurement_noise=rng.normal(scale=1e-3, size=(n, 12)), wind_velocity=rng.normal(size=(n, 3)),
                          disturbance_torque=rng.normal(scale=1e-6, size=(n, 3)))
    monitor = _Monitor(8)
    # U1 = 1.5 m g climbs at g / 2: beyond 0.1 m after sqrt(0.4 / g) = 0.2 s, mid-chunk
    result = fly(QuadrotorPlant(), Learning(), Spiral(radius=0.0, climb_rate=0.0), duration=n * 0.01, inputs=inputs,
                 monitor=monitor, limits=DivergenceLimits(max_position_error=0.1))
    assert result.outcome is Outcome.DIVERGED and result.n_periods % 8 != 0
    assert result.message == f"position error 0.1 m beyond 0.1 m at t = {result.diverged_at:.2f} s"
    assert [c.n_periods for c in monitor.chunks[:-1]] == [8] * (len(monitor.chunks) - 1)
    for name in ("time", "state", "reference_position", "reference_velocity", "attitude_reference", "controls",
                 "rotor_speeds", "rotors_saturated", "disturbance_torque", "critic_signal", "learning_rate",
                 "consequent_norm", "measured_state", "wind_velocity"):
        np.testing.assert_array_equal(np.concatenate([getattr(c, name) for c in monitor.chunks]),
                                      getattr(result, name), err_msg=name)
    last = monitor.chunks[-1]
    assert (last.outcome, last.message, last.diverged_at) == (result.outcome, result.message, result.diverged_at)
    for chunk in monitor.chunks[:-1]:  # while it flies, every chunk is a completed stretch
        assert (chunk.outcome, chunk.diverged_at, chunk.info) == (Outcome.COMPLETED, None, {})
        assert chunk.message.startswith("flew ")
    assert last.info == {}
    assert all(c.control_period == 0.01 for c in monitor.chunks)


@pytest.mark.parametrize("windy", [False, True])
def test_the_disturbance_torque_acts_with_and_without_wind(windy):
    """A constant roll torque of 1e-5 N m (J_x about 2e-5 kg m^2) rolls the vehicle: phi grows as m t^2 / (2 J)."""
    n = 20
    wind = np.zeros((n, 3)) if windy else None
    torque = np.tile([1e-5, 0.0, 0.0], (n, 1))
    hover = Spiral(radius=0.0, climb_rate=0.0)
    pushed = fly(QuadrotorPlant(), _Recorder(), hover, duration=0.2,
                 inputs=EffectPlan(disturbance_torque=torque, wind_velocity=wind))
    calm = fly(QuadrotorPlant(), _Recorder(), hover, duration=0.2, inputs=EffectPlan(wind_velocity=wind))
    phi = pushed.state[-1, 6]
    expected = 1e-5 * (0.19 ** 2) / (2.0 * PARAMS.inertia_x)
    assert abs(calm.state[-1, 6]) < 1e-12 and phi == pytest.approx(expected, rel=0.05)  # drag-free roll


def test_the_controller_cost_is_the_clock_inside_step_averaged_over_the_steps_after_the_first(monkeypatch):
    """A fake clock that only the controller advances, 1 ms per step: 1000 us per step exactly (the first
    step, 50 ms to stand for numba's compile, left out), and the interpreted loop says it flew."""
    import types

    import sims.flight.loop as flight

    now = [0.0]

    class Timed(_Recorder):
        def step(self, t, measured, reference):
            now[0] += 0.05 if t == 0.0 else 1e-3
            return super().step(t, measured, reference)

    monkeypatch.setattr(flight, "time", types.SimpleNamespace(perf_counter=lambda: now[0]))
    for duration, steps in ((0.05, 5), (0.03, 3)):
        result = fly(QuadrotorPlant(), Timed(), Spiral(), duration=duration)
        assert result.n_periods == steps
        assert result.timing == {"controller_us_per_step": pytest.approx(1000.0, rel=1e-9), "loop": "interpreted"}


def test_a_flight_that_diverges_at_its_first_command_has_empty_arrays_of_the_right_types():
    class Lost(_Recorder):
        def step(self, t, measured, reference):
            return Command((math.nan, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0))

    result = fly(QuadrotorPlant(), Lost(), Spiral(), duration=0.1)
    assert result.outcome is Outcome.DIVERGED and result.diverged_at == 0.0 and result.n_periods == 0
    shapes = {"time": (0,), "state": (0, 12), "reference_position": (0, 3), "controls": (0, 4),
              "rotor_speeds": (0, 4), "rotors_saturated": (0,), "disturbance_torque": (0, 3)}
    for name, shape in shapes.items():
        assert getattr(result, name).shape == shape, name
    assert result.rotors_saturated.dtype.kind == "i"  # clip counts stay whole numbers, even none of them
    assert result.time.dtype == np.float64


def test_integer_inputs_and_integer_learning_signals_become_float_arrays():
    """Wind, torque and a user controller's learning diagnostics given as integers: float64 in the result."""
    from acnfc.interface import LearningDiagnostics

    class IntegerLearning(_Recorder):
        def step(self, t, measured, reference):
            k = round(t / 0.01)
            return Command((PARAMS.hover_thrust, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0),
                           LearningDiagnostics((k,) * 6, (2,) * 6, (k + 1,) * 6))

    n = 5
    wind = np.tile(np.array([1, -2, 0]), (n, 1))
    torque = np.zeros((n, 3), dtype=int)
    result = fly(QuadrotorPlant(), IntegerLearning(), Spiral(), duration=0.05,
                 inputs=EffectPlan(disturbance_torque=torque, wind_velocity=wind))
    for name in ("disturbance_torque", "wind_velocity", "critic_signal", "learning_rate", "consequent_norm"):
        assert getattr(result, name).dtype == np.float64, name
    assert result.wind_velocity.tolist() == [[1.0, -2.0, 0.0]] * n
    assert result.critic_signal[:, 0].tolist() == [0.0, 1.0, 2.0, 3.0, 4.0]
    assert result.consequent_norm[:, 5].tolist() == [1.0, 2.0, 3.0, 4.0, 5.0]


def test_a_cascade_flies_the_compiled_loop_with_the_progress_the_monitor_and_the_info():
    """The ACNFC cascade on the spiral flies sims/flight/compiled.py, handed every callback and the info."""
    from acnfc.cascade import ACNFCCascade
    from acnfc.critics import Critic

    calls, monitor = [], _Monitor(50)
    result = fly(QuadrotorPlant(), ACNFCCascade(Critic.PD, params=PARAMS), Spiral(), duration=2.0,
                 progress=lambda done, total: calls.append((done, total)), monitor=monitor, info={"run": 7})
    assert result.timing["loop"] == "compiled" and result.outcome is Outcome.COMPLETED
    assert calls == [(100, 200), (200, 200), (200, 200)]
    assert [c.n_periods for c in monitor.chunks] == [50, 50, 50, 50]
    np.testing.assert_array_equal(np.concatenate([c.state for c in monitor.chunks]), result.state)
    assert result.info == {"run": 7}
