"""The closed loop: a controller flies the MuJoCo plant along a reference; returns a ``FlightResult``.

The loop is the only place where the controller and the plant meet. It knows neither's internals: the
controller sees a ``models.State`` and a reference, the plant sees U1..U4 and a disturbance torque.

Between the two sit the realism options of ``sims.realism`` (all off by default): the controller may see a
noisy measurement of the state, its commands may reach the rotors some periods late, and the plant may fly
through wind. The result always records the true state.
"""

from __future__ import annotations

import math
import operator
import time
from collections import deque
from dataclasses import dataclass
from typing import Callable

import numpy as np

from acnfc.interface import Controller
from models.analytic import STATE_NAMES
from models.state import State
from sims.plant import PlantDivergedError, QuadrotorPlant
from sims.result import FlightResult, Outcome
from sims.trajectory import Reference

__all__ = ["DivergenceLimits", "fly"]


@dataclass(frozen=True)
class DivergenceLimits:
    """When a flight counts as diverged (and stops): any bound crossed, or a non-finite state.

    A roll or pitch beyond 80 degrees means the attitude loop has lost the vehicle (the Eq. 6 kinematics
    are singular at 90); a position error beyond 10 m is the spiral's whole radius.
    """

    max_tilt: float = math.radians(80.0)  # rad, |phi| or |theta|
    max_position_error: float = 10.0  # m, Euclidean distance from the reference

    def __post_init__(self) -> None:
        if not (0.0 < self.max_tilt <= math.pi / 2):
            raise ValueError(f"max_tilt must be in (0, pi/2] rad, got {self.max_tilt!r}")
        if not (self.max_position_error > 0.0):
            raise ValueError(f"max_position_error must be > 0 m, got {self.max_position_error!r}")

    def check(self, state: State, target_position: tuple[float, float, float]) -> str | None:
        """None while ``state`` is within the limits around ``target_position`` (m), else the reason."""
        return _divergence(state, target_position, self.max_tilt, self.max_position_error)


def fly(
    plant: QuadrotorPlant,
    controller: Controller,
    reference: Callable[[float], Reference],
    *,
    duration: float,
    initial_state: State | None = None,
    disturbance_torque: np.ndarray | None = None,
    measurement_noise: np.ndarray | None = None,
    control_delay: int = 0,
    wind_velocity: np.ndarray | None = None,
    limits: DivergenceLimits = DivergenceLimits(),
    progress: Callable[[int, int], None] | None = None,
    info: dict | None = None,
) -> FlightResult:
    """Flies ``duration`` seconds and returns every control period's data.

    Args:
      plant: the MuJoCo plant; it is reset to ``initial_state`` (default: hovering at the reference's
        start position, at rest).
      controller: anything implementing ``acnfc.interface.Controller``; it is reset first.
      reference: ``reference(t)`` for t in s.
      duration: flight time in s; rounded to whole control periods.
      disturbance_torque: optional (n, 3) body torques, one row per control period (the paper's m_x).
      measurement_noise: optional (n, 12) noise added to the true state (``models.STATE_NAMES`` order)
        before the controller sees it, one row per period; the result records the true state.
      control_delay: periods between a measurement and the rotors flying the command computed from it;
        until the first command arrives the rotors hold the hover command (U1 = m g, U2..U4 = 0).
      wind_velocity: optional (n, 3) inertial wind in m/s, one row per period (``QuadrotorPlant.step``).
      limits: what counts as divergence.
      progress: called as ``progress(done, total)`` every 100 periods and at the end.
      info: copied into the result (what was flown: controller, critic, seed, ...).
    """
    period = plant.control_period
    n = int(round(duration / period))
    if disturbance_torque is None:
        disturbance_torque = np.zeros((n, 3))
    elif disturbance_torque.shape != (n, 3):
        raise ValueError(f"disturbance_torque must have shape ({n}, 3), got {disturbance_torque.shape}")
    if measurement_noise is not None and measurement_noise.shape != (n, 12):
        raise ValueError(f"measurement_noise must have shape ({n}, 12), got {measurement_noise.shape}")
    if wind_velocity is not None and wind_velocity.shape != (n, 3):
        raise ValueError(f"wind_velocity must have shape ({n}, 3), got {wind_velocity.shape}")
    if isinstance(control_delay, bool) or not isinstance(control_delay, int) or control_delay < 0:
        raise ValueError(f"control_delay must be a whole number of periods >= 0, got {control_delay!r}")

    if initial_state is None:
        initial_state = State.hover(*reference(0.0).position)
    plant.reset(initial_state)
    controller.reset()
    state = plant.state

    times, states, ref_pos, ref_vel, att_ref, controls, speeds, clipped = [], [], [], [], [], [], [], []
    critic, rate, norm = [], [], []
    outcome, message, diverged_at = Outcome.COMPLETED, f"flew {n * period:g} s", None
    max_tilt, max_error = limits.max_tilt, limits.max_position_error
    torques = disturbance_torque.tolist()
    noise = measurement_noise.tolist() if measurement_noise is not None else None
    winds = wind_velocity.tolist() if wind_velocity is not None else None
    in_transit = deque([(plant.params.hover_thrust, 0.0, 0.0, 0.0)] * control_delay)

    ref = reference(0.0)
    clock = time.perf_counter
    controller_seconds = 0.0
    for k in range(n):
        t = k * period
        measured = state if noise is None else State(*map(operator.add, _state_values(state), noise[k]))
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
        if control_delay:
            in_transit.append(applied)
            applied = in_transit.popleft()
        try:
            if winds is None:
                clipped.append(plant.step_controls(applied, disturbance_torque=torques[k]))
            else:
                clipped.append(plant.step_controls(applied, disturbance_torque=torques[k], wind_velocity=winds[k]))
        except (PlantDivergedError, ValueError) as error:
            # A non-finite command is the controller's divergence, not a user error.
            outcome, message, diverged_at = Outcome.DIVERGED, str(error), t
            _drop_last(times, states, ref_pos, ref_vel, att_ref, controls, critic, rate, norm)
            break
        speeds.append(plant.rotor_speeds)
        state = plant.state
        ref = reference(t + period)  # next period's reference, also the divergence check's target
        reason = _divergence(state, ref.position, max_tilt, max_error)
        if reason is not None:
            outcome, message, diverged_at = Outcome.DIVERGED, f"{reason} at t = {t + period:.2f} s", t + period
            break
        if progress is not None and (k + 1) % 100 == 0:
            progress(k + 1, n)
    if progress is not None:
        progress(len(times), n)

    count = len(times)
    info = dict(info or {})
    # Wall-clock time inside controller.step per period after the first: what the controller costs,
    # without the plant.
    info["controller_us_per_step"] = controller_seconds / max(count - 1, 1) * 1e6
    true_state = np.array([_state_values(s) for s in states], dtype=float).reshape(count, 12)
    return FlightResult(
        time=np.array(times, dtype=float),
        state=true_state,
        reference_position=np.array(ref_pos, dtype=float).reshape(count, 3),
        reference_velocity=np.array(ref_vel, dtype=float).reshape(count, 3),
        attitude_reference=np.array(att_ref, dtype=float).reshape(count, 3),
        controls=np.array(controls, dtype=float).reshape(count, 4),
        rotor_speeds=np.array(speeds, dtype=float).reshape(count, 4),
        rotors_saturated=np.array(clipped, dtype=int).reshape(count),
        disturbance_torque=np.array(disturbance_torque[:count], dtype=float).reshape(count, 3),
        critic_signal=np.array(critic, dtype=float).reshape(count, 6) if critic else None,
        learning_rate=np.array(rate, dtype=float).reshape(count, 6) if rate else None,
        consequent_norm=np.array(norm, dtype=float).reshape(count, 6) if norm else None,
        outcome=outcome,
        message=message,
        diverged_at=diverged_at,
        control_period=period,
        info=info,
        # What the controller saw (the same noise rows it was given) and the wind, when present.
        measured_state=true_state + measurement_noise[:count] if measurement_noise is not None else None,
        wind_velocity=np.array(wind_velocity[:count], dtype=float) if wind_velocity is not None else None,
    )


def _divergence(state: State, target: tuple[float, float, float], max_tilt: float, max_error: float) -> str | None:
    values = (state.x, state.y, state.z, state.phi, state.theta, state.psi, state.p, state.q, state.r)
    if not all(math.isfinite(v) for v in values):
        return "non-finite state"
    if abs(state.phi) > max_tilt or abs(state.theta) > max_tilt:
        return f"tilt beyond {math.degrees(max_tilt):.0f} deg (phi {state.phi:.2f}, theta {state.theta:.2f} rad)"
    error = math.dist((state.x, state.y, state.z), target)
    if error > max_error:
        return f"position error {error:.1f} m beyond {max_error:g} m"
    return None


_state_values = operator.attrgetter(*STATE_NAMES)


def _drop_last(*lists: list) -> None:
    for items in lists:
        if items:
            items.pop()
