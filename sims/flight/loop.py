"""The closed loop: a controller flies the MuJoCo plant along a reference; returns a ``FlightResult``.

The loop is the only place where the controller and the plant meet. It knows neither's internals: the
controller sees a ``models.State`` and a reference, the plant sees U1..U4 and a disturbance torque.

Between the two sit the stages of ``sims.effects.plan`` (all off by default): the controller may see a noisy
measurement of the state, its commands may reach the rotors some periods late, and the plant may fly through
wind and a disturbance torque. The result always records the true state.
"""

from __future__ import annotations

import math
import operator
import time
from typing import TYPE_CHECKING, Callable

import numpy as np

from acnfc.interface import Controller
from models.analytic import STATE_NAMES
from models.state import State
from sims.config.limits import DivergenceLimits
from sims.effects.plan import EffectPlan, EffectStages
from sims.flight.monitor import Monitor
from sims.flight.result import FlightResult, Outcome
from sims.trajectory import Reference

if TYPE_CHECKING:
    from sims.plant import QuadrotorPlant

__all__ = ["fly"]


def fly(
    plant: QuadrotorPlant,
    controller: Controller,
    reference: Callable[[float], Reference],
    *,
    duration: float,
    inputs: EffectPlan = EffectPlan(),
    initial_state: State | None = None,
    limits: DivergenceLimits = DivergenceLimits(),
    progress: Callable[[int, int], None] | None = None,
    monitor: Monitor | None = None,
    info: dict | None = None,
) -> FlightResult:
    """Flies ``duration`` seconds and returns every control period's data.

    Args:
      plant: the MuJoCo plant; it is reset to ``initial_state`` (default: hovering at the reference's
        start position, at rest).
      controller: anything implementing ``acnfc.interface.Controller``; it is reset first.
      reference: ``reference(t)`` for t in s (a ``sims.trajectory.Trajectory`` or any such callable).
      duration: flight time in s; rounded to whole control periods.
      inputs: disturbance, sensor noise, control delay and wind (``sims.effects.plan.EffectPlan``; default:
        none), applied by ``EffectStages`` here and by the same stages compiled in ``sims.flight.compiled``.
      limits: what counts as divergence (``DivergenceLimits.check``): only the plant's state crossing them,
        a non-finite command or MuJoCo's own bad-state error end a flight as DIVERGED. An exception raised
        by the controller is a bug and propagates with its traceback.
      progress: called as ``progress(done, total)`` every 100 periods and at the end.
      monitor: gets the flight in chunks as it flies (``Monitor``), and the last chunk at the end.
      info: copied into the result (what was flown: the configuration's flat form).
    """
    # Here, not at the top: the plant module brings MuJoCo, dm_control and numba, which a --help must not
    # wait for.
    from sims.plant import PlantDivergedError

    period = plant.control_period
    n = int(round(duration / period))
    inputs.check(n)
    control_delay = inputs.control_delay
    disturbance_torque = inputs.disturbance_torque if inputs.disturbance_torque is not None else np.zeros((n, 3))
    measurement_noise, wind_velocity = inputs.measurement_noise, inputs.wind_velocity

    if initial_state is None:
        initial_state = State.hover(*reference(0.0).position)
    plant.reset(initial_state)
    controller.reset()
    state = plant.state

    every = monitor.every if monitor is not None else 0
    if monitor is not None and (isinstance(every, bool) or not isinstance(every, int) or every < 1):
        raise ValueError(f"monitor.every must be a whole number of periods >= 1, got {every!r}")

    # The same loop compiled, with MuJoCo's C mj_step inside (sims/flight/compiled.py), where it implements this
    # flight exactly; everything else flies the loop below. SIMS_INTERPRETED_LOOP=1 forces the loop below.
    from sims.flight import compiled as fastloop

    compiled = fastloop.plan(plant, controller, reference, n=n, measurement_noise=measurement_noise,
                             wind_velocity=wind_velocity, control_delay=control_delay,
                             disturbance_torque=disturbance_torque, limits=limits)
    if compiled is not None:
        return fastloop.fly_compiled(compiled, plant, n=n, period=period, disturbance_torque=disturbance_torque,
                                     limits=limits, progress=progress, monitor=monitor, every=every, info=info)

    times, states, ref_pos, ref_vel, att_ref, controls, speeds, clipped = [], [], [], [], [], [], [], []
    critic, rate, norm = [], [], []
    lists = (times, states, ref_pos, ref_vel, att_ref, controls, speeds, clipped, critic, rate, norm)
    outcome, message, diverged_at = Outcome.COMPLETED, f"flew {n * period:g} s", None
    check = limits.check
    stages = EffectStages(inputs, (plant.params.hover_thrust, 0.0, 0.0, 0.0))
    measure, transmit, torque, wind = stages.measure, stages.transmit, stages.torque, stages.wind
    logged = 0
    isfinite = math.isfinite

    ref = reference(0.0)
    clock = time.perf_counter
    controller_seconds = 0.0
    for k in range(n):
        t = k * period
        measured = measure(k, state)
        began = clock()
        command = controller.step(t, measured, ref)
        if k:  # the first step may load or compile kernels (numba): not what a step costs
            controller_seconds += clock() - began
        times.append(t)
        states.append(state)
        ref_pos.append(ref.position)
        ref_vel.append(ref.velocity)
        att_ref.append(command.attitude_reference)
        controls.append(command.controls)
        learning = command.learning
        if learning is not None:
            critic.append(learning.critic_signal)
            rate.append(learning.learning_rate)
            norm.append(learning.consequent_norm)
        applied = command.controls
        u1, u2, u3, u4 = applied
        if not (isfinite(u1) and isfinite(u2) and isfinite(u3) and isfinite(u4)):
            # The controller has lost the vehicle numerically: its divergence, not a user error.
            outcome, message, diverged_at = Outcome.DIVERGED, f"non-finite command at t = {t:.2f} s", t
            _drop_last(times, states, ref_pos, ref_vel, att_ref, controls, critic, rate, norm)
            break
        applied = transmit(applied)
        try:
            clipped.append(plant.step_controls(applied, disturbance_torque=torque(k), wind_velocity=wind(k)))
        except PlantDivergedError as error:
            outcome, message, diverged_at = Outcome.DIVERGED, str(error), t
            _drop_last(times, states, ref_pos, ref_vel, att_ref, controls, critic, rate, norm)
            break
        speeds.append(plant.rotor_speed_values)
        state = plant.state
        ref = reference(t + period)  # next period's reference, also the divergence check's target
        reason = check(state, ref.position)
        if reason is not None:
            outcome, message, diverged_at = Outcome.DIVERGED, f"{reason} at t = {t + period:.2f} s", t + period
            break
        if progress is not None and (k + 1) % 100 == 0:
            progress(k + 1, n)
        if every and (k + 1) % every == 0:
            monitor.log(_assemble(lists, logged, k + 1, disturbance_torque, measurement_noise, wind_velocity,
                                  period, outcome, message, diverged_at, {}))
            logged = k + 1
    if progress is not None:
        progress(len(times), n)

    count = len(times)
    if monitor is not None and count > logged:
        monitor.log(_assemble(lists, logged, count, disturbance_torque, measurement_noise, wind_velocity, period,
                              outcome, message, diverged_at, {}))
    result = _assemble(lists, 0, count, disturbance_torque, measurement_noise, wind_velocity, period, outcome,
                       message, diverged_at, dict(info or {}))
    # Wall-clock time inside controller.step per period after the first: what the controller costs,
    # without the plant. Kept apart from ``info`` so that two flights of one configuration compare equal.
    result.timing["controller_us_per_step"] = controller_seconds / max(count - 1, 1) * 1e6
    result.timing["loop"] = "interpreted"
    return result


def _assemble(lists: tuple[list, ...], start: int, stop: int, disturbance_torque: np.ndarray,
              measurement_noise: np.ndarray | None, wind_velocity: np.ndarray | None, period: float,
              outcome: Outcome, message: str, diverged_at: float | None, info: dict) -> FlightResult:
    """The periods ``start:stop`` of the loop's lists as a ``FlightResult``."""
    times, states, ref_pos, ref_vel, att_ref, controls, speeds, clipped, critic, rate, norm = lists
    count = stop - start
    true_state = np.array([_state_values(s) for s in states[start:stop]], dtype=float).reshape(count, 12)
    learning = bool(critic)
    return FlightResult(
        time=np.array(times[start:stop], dtype=float),
        state=true_state,
        reference_position=np.array(ref_pos[start:stop], dtype=float).reshape(count, 3),
        reference_velocity=np.array(ref_vel[start:stop], dtype=float).reshape(count, 3),
        attitude_reference=np.array(att_ref[start:stop], dtype=float).reshape(count, 3),
        controls=np.array(controls[start:stop], dtype=float).reshape(count, 4),
        rotor_speeds=np.array(speeds[start:stop], dtype=float).reshape(count, 4),
        rotors_saturated=np.array(clipped[start:stop], dtype=int).reshape(count),
        disturbance_torque=np.array(disturbance_torque[start:stop], dtype=float).reshape(count, 3),
        critic_signal=np.array(critic[start:stop], dtype=float).reshape(count, 6) if learning else None,
        learning_rate=np.array(rate[start:stop], dtype=float).reshape(count, 6) if learning else None,
        consequent_norm=np.array(norm[start:stop], dtype=float).reshape(count, 6) if learning else None,
        outcome=outcome,
        message=message,
        diverged_at=diverged_at,
        control_period=period,
        info=info,
        # What the controller saw (the same noise rows it was given) and the wind, when present.
        measured_state=true_state + measurement_noise[start:stop] if measurement_noise is not None else None,
        wind_velocity=np.array(wind_velocity[start:stop], dtype=float) if wind_velocity is not None else None,
    )


_state_values = operator.attrgetter(*STATE_NAMES)


def _drop_last(*lists: list) -> None:
    for items in lists:
        if items:
            items.pop()
