"""One flight's outcome as stacked arrays: the single object the recorder, the metrics and tests read."""

from __future__ import annotations

import enum
from dataclasses import dataclass, field, fields

import numpy as np

__all__ = ["FlightResult", "Outcome"]


class Outcome(enum.Enum):
    """How a flight ended."""

    COMPLETED = "completed"
    DIVERGED = "diverged"


@dataclass(frozen=True, eq=False)
class FlightResult:
    """A flight sampled once per control period; row k is the period starting at ``time[k]``.

    Attributes (n = number of periods flown):
      time: (n,) start of each period, s.
      state: (n, 12) plant state at ``time`` in ``models.STATE_NAMES`` order.
      reference_position, reference_velocity: (n, 3) the trajectory at ``time``, m and m/s.
      attitude_reference: (n, 3) phi_d, theta_d, psi_d the controller asked for, rad.
      controls: (n, 4) U1 (N), U2..U4 (N m) requested by the controller (before rotor clipping).
      rotor_speeds: (n, 4) Omega_1..Omega_4 actually flown over the period (after clipping), rad/s.
      rotors_saturated: (n,) how many rotors were clipped in the period.
      disturbance_torque: (n, 3) body torque m_b applied over the period, N m.
      critic_signal, learning_rate, consequent_norm: (n, 6) per-axis learning diagnostics in
        ``acnfc.interface.AXIS_ORDER``; None for controllers that do not learn.
      outcome: COMPLETED, or DIVERGED with ``message`` and ``diverged_at`` (s) saying when and why.
      info: what was flown (the configuration's flat form, ``sims.config.options.flatten``), for metrics and
        recordings; nothing in it depends on how fast the machine is.
      measured_state: (n, 12) the state the controller was given, with sensor noise; None without noise.
      wind_velocity: (n, 3) inertial wind over each period, m/s; None in still air.
      timing: wall-clock figures (controller cost per step, wall time, warm-up); not compared by ``==``.

    Two results compare equal when every array is identical (NaN equal to NaN) and the outcome, message
    and info agree: the same configuration and seed fly to equal results.
    """

    time: np.ndarray
    state: np.ndarray
    reference_position: np.ndarray
    reference_velocity: np.ndarray
    attitude_reference: np.ndarray
    controls: np.ndarray
    rotor_speeds: np.ndarray
    rotors_saturated: np.ndarray
    disturbance_torque: np.ndarray
    critic_signal: np.ndarray | None
    learning_rate: np.ndarray | None
    consequent_norm: np.ndarray | None
    outcome: Outcome
    message: str
    diverged_at: float | None
    control_period: float
    info: dict = field(default_factory=dict)
    measured_state: np.ndarray | None = None
    wind_velocity: np.ndarray | None = None
    timing: dict = field(default_factory=dict, compare=False)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, FlightResult):
            return NotImplemented
        for f in fields(self):
            if not f.compare:
                continue
            a, b = getattr(self, f.name), getattr(other, f.name)
            if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
                if a is None or b is None or a.shape != b.shape or a.dtype != b.dtype:
                    return False
                if not np.array_equal(a, b, equal_nan=a.dtype.kind == "f"):
                    return False
            elif a != b:
                return False
        return True

    __hash__ = None  # type: ignore[assignment]  # mutable arrays inside

    @property
    def n_periods(self) -> int:
        """How many control periods were flown."""
        return int(self.time.shape[0])

    @property
    def position(self) -> np.ndarray:
        """(n, 3) flown position, m."""
        return self.state[:, 0:3]

    @property
    def euler(self) -> np.ndarray:
        """(n, 3) flown ZYX Euler angles, rad."""
        return self.state[:, 6:9]

    @property
    def position_error(self) -> np.ndarray:
        """(n, 3) reference minus flown position, m (the controllers' e for x, y, z)."""
        return self.reference_position - self.position

    @property
    def flown_duration(self) -> float:
        """Simulated time covered, s."""
        return self.n_periods * self.control_period
