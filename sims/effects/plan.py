"""The effects of one flight, drawn once (``EffectPlan``) and applied period by period (``EffectStages``).

Everything that acts between the controller and the plant is one of four stages, each written once here:

1. sensor noise: the controller sees ``state + noise[k]`` (``models.STATE_NAMES`` order); the result records
   the true state;
2. control delay: a command reaches the rotors ``control_delay`` periods after the measurement it was
   computed from; until the first one arrives the rotors hold the hover command (U1 = m g, U2..U4 = 0);
3. the disturbance torque m_b of the period (the paper's white-noise roll moment, Fig. 18, in column 0);
4. the wind velocity of the period, which the plant turns into Eq. 4 drag on the airspeed.

The interpreted flight loop (``sims.flight.loop.fly``) and the environments (``sims.envs.gym``,
``sims.envs.dm``) apply a plan through ``EffectStages``; the compiled loop (``sims.flight.compiled``) compiles
the same four stages from the same plan's arrays. ``EffectPlan.draw`` is the one place a flight's random
rows are drawn (``sims.flight.run.run_flight`` calls it), each effect from its own stream of the flight's seed.
"""

from __future__ import annotations

import operator
from collections import deque
from dataclasses import dataclass
from typing import TYPE_CHECKING, Sequence

import numpy as np

from models.state import State

if TYPE_CHECKING:
    from sims.effects.disturbance import WhiteNoiseRollMoment
    from sims.effects.realism import Realism

__all__ = ["EffectPlan", "EffectStages", "effect_stream"]

# Stream numbers of the realism effects under a flight's seed (the disturbance draws from the seed itself).
SENSOR_NOISE_STREAM, WIND_STREAM, MISMATCH_STREAM = 1, 2, 3


def effect_stream(seed: int, effect: int) -> np.random.Generator:
    """The generator of one realism effect of the flight seeded ``seed``, independent of the others
    (``numpy.random.SeedSequence`` spawn keys): switching one effect on changes no other effect's draws."""
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(effect,)))


@dataclass(frozen=True)
class EffectPlan:
    """What acts on a flight besides the controller, one row per control period.

    Attributes (n = number of periods):
      disturbance_torque: (n, 3) body torques m_b in N m (the paper's m_x is column 0); None: none.
      measurement_noise: (n, 12) noise added to the true state (``models.STATE_NAMES`` order) before the
        controller sees it; None: perfect measurements.
      control_delay: periods between a measurement and the rotors flying the command computed from it.
      wind_velocity: (n, 3) inertial wind in m/s (``QuadrotorPlant.step``); None: still air.
    """

    disturbance_torque: np.ndarray | None = None
    measurement_noise: np.ndarray | None = None
    control_delay: int = 0
    wind_velocity: np.ndarray | None = None

    def __post_init__(self) -> None:
        delay = self.control_delay
        if isinstance(delay, bool) or not isinstance(delay, int) or delay < 0:
            raise ValueError(f"control_delay must be a whole number of periods >= 0, got {delay!r}")

    def check(self, n: int) -> None:
        """Raises ``ValueError`` unless every array has ``n`` rows of the right width."""
        for name, width in (("disturbance_torque", 3), ("measurement_noise", 12), ("wind_velocity", 3)):
            value = getattr(self, name)
            if value is not None and np.shape(value) != (n, width):
                raise ValueError(f"{name} must have shape ({n}, {width}), got {np.shape(value)}")

    @classmethod
    def draw(cls, n: int, period: float, *, seed: int, disturbance: WhiteNoiseRollMoment | None,
             realism: Realism) -> EffectPlan:
        """The plan of ``n`` periods of ``period`` s for the flight seeded ``seed``: the disturbance from
        ``numpy.random.default_rng(seed)``, sensor noise and wind each from its own ``effect_stream``."""
        torques = disturbance.samples(n, np.random.default_rng(seed)) if disturbance is not None else None
        noise = (realism.sensor_noise.samples(n, effect_stream(seed, SENSOR_NOISE_STREAM))
                 if realism.sensor_noise.active else None)
        wind = realism.wind.samples(n, period, effect_stream(seed, WIND_STREAM)) if not realism.wind.calm else None
        return cls(disturbance_torque=torques, measurement_noise=noise, control_delay=realism.control_delay,
                   wind_velocity=wind)


_STATE_FIELDS = operator.attrgetter("x", "y", "z", "vx", "vy", "vz", "phi", "theta", "psi", "p", "q", "r")
_NO_TORQUE = (0.0, 0.0, 0.0)


class EffectStages:
    """An ``EffectPlan`` applied period by period: the sensor-noise, delay, torque and wind stages.

    Plain Python floats and a deque: the interpreted loop calls these every control period.
    ``measure`` may be asked for a period past the plan's noise rows (an environment's observation after
    its last period): the state is then returned unchanged.
    """

    def __init__(self, plan: EffectPlan, hover_command: Sequence[float]) -> None:
        self.plan = plan
        self._noise = plan.measurement_noise.tolist() if plan.measurement_noise is not None else None
        self._torques = plan.disturbance_torque.tolist() if plan.disturbance_torque is not None else None
        self._winds = plan.wind_velocity.tolist() if plan.wind_velocity is not None else None
        self._delay = plan.control_delay
        self._in_transit = deque([tuple(hover_command)] * plan.control_delay)

    def measure(self, k: int, state: State) -> State:
        """What the controller sees in period ``k``: the true state plus that period's noise."""
        noise = self._noise
        if noise is None or k >= len(noise):
            return state
        return State(*map(operator.add, _STATE_FIELDS(state), noise[k]))

    def transmit(self, controls: Sequence[float]) -> Sequence[float]:
        """The command that reaches the rotors now, ``controls`` being the one just computed."""
        if not self._delay:
            return controls
        self._in_transit.append(controls)
        return self._in_transit.popleft()

    def torque(self, k: int) -> Sequence[float]:
        """Period ``k``'s disturbance torque m_b in N m (body frame)."""
        return self._torques[k] if self._torques is not None else _NO_TORQUE

    def wind(self, k: int) -> Sequence[float] | None:
        """Period ``k``'s inertial wind in m/s, or None in still air."""
        return self._winds[k] if self._winds is not None else None
