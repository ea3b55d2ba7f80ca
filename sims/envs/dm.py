"""A dm_env environment for spiral tracking on exactly the plant the controllers fly.

``make_spiral_environment()`` returns a ``dm_control.rl.control.Environment`` over ``QuadrotorPlant``'s own
``dm_control`` Physics, with ``SpiralTrackingTask`` as its task:

* action: the four rotor thrusts T_i = b Omega_i^2 in N, ``BoundedArray`` (4,) in [0, b Omega_max^2]
  (0.3056 N for Table 1); outside values are clipped, as the plant clips rotor speeds, and counted in
  ``plant.saturation_count``;
* observation (an ``OrderedDict`` of float64 arrays): ``position_error`` (3,) = p_ref - p in m,
  ``velocity_error`` (3,) = v_ref - v in m/s, ``euler`` (3,) = (phi, theta, psi) in rad, ``body_rates``
  (3,) = (p, q, r) in rad/s;
* reward: minus the Euclidean position error |p_ref - p| in m after the step (0 is perfect tracking);
* termination: the flight loop's ``DivergenceLimits`` (tilt beyond 80 degrees, position error beyond 10 m,
  or a non-finite state) end the episode with discount 0; the time limit (default 40 s, Eq. 20's flight)
  ends it with discount 1.

Identical dynamics: the task applies an action through ``QuadrotorPlant.set_inputs`` (the same path as
``QuadrotorPlant.step``: ZOH rotor speeds, the -Jp Omega_dot yaw reaction, the disturbance torque) and the
environment then advances the very Physics the plant owns with ``mj_step`` (``legacy_step=False``: no
extra ``mj_step1``). The Eq. 4 drag and gyroscopic terms are added inside every RK4 stage by the plant's
passive callback, which MuJoCo calls for that MjData whoever steps it. tests/test_env.py checks that an
episode and ``QuadrotorPlant.step`` with the same actions give bit-identical states.

Randomness: only the white-noise roll moment (``WhiteNoiseRollMoment``), drawn at each episode's start
from the ``numpy.random.Generator`` the task was given, in the same way as ``sims.flight.loop`` scenarios draw
it (``samples(n, rng)``), so seed s here and in a scenario give the same m_x sequence.
"""

from __future__ import annotations

import collections
import math

import numpy as np
from dm_control.rl import control
from dm_env import specs

from models.state import State
from sims.effects.disturbance import WhiteNoiseRollMoment
from sims.effects.plan import EffectPlan, EffectStages
from sims.config.limits import DivergenceLimits
from sims.plant import QuadrotorPlant
from sims.trajectory import Reference, Spiral

__all__ = ["OBSERVATION_NAMES", "SpiralTrackingTask", "make_spiral_environment"]

#: Keys of the observation dict, in order; each is a (3,) float64 array.
OBSERVATION_NAMES: tuple[str, ...] = ("position_error", "velocity_error", "euler", "body_rates")


class SpiralTrackingTask(control.Task):
    """Track ``reference`` with the plant's rotor thrusts (module docstring for specs, reward, termination).

    Args:
      plant: the plant whose Physics the environment steps.
      reference: ``reference(t)`` (default Eq. 20's ``Spiral()``).
      disturbance: white-noise roll moment, or None for the nominal case.
      random: the Generator the disturbance is drawn from (an int seeds a new one; None: seed 0).
      time_limit: episode length in s; the disturbance is drawn for this many periods.
      initial_state: start of every episode (default: at rest, level, at reference(0)).
      limits: what counts as divergence (default: the flight loop's).
    """

    def __init__(
        self,
        plant: QuadrotorPlant,
        reference=None,
        *,
        disturbance: WhiteNoiseRollMoment | None = None,
        random: np.random.Generator | int | None = None,
        time_limit: float = 40.0,
        initial_state: State | None = None,
        limits: DivergenceLimits | None = None,
    ) -> None:
        if not (math.isfinite(time_limit) and time_limit > 0.0):
            raise ValueError(f"time_limit must be a positive number of seconds, got {time_limit!r}")
        if isinstance(random, np.random.Generator):
            self._rng = random
        elif random is None or isinstance(random, (int, np.integer)):
            self._rng = np.random.default_rng(0 if random is None else int(random))
        else:
            raise ValueError(f"random must be a numpy Generator, an int seed or None, got {type(random).__name__}")
        self.plant = plant
        self.reference = reference if reference is not None else Spiral()
        self.disturbance = disturbance
        self.initial_state = initial_state
        self.limits = limits if limits is not None else DivergenceLimits()
        self._n_periods = int(round(time_limit / plant.control_period))
        self._thrust_max = plant.params.thrust_max
        self._b = plant.params.thrust_coefficient
        self._stages = EffectStages(EffectPlan(), (plant.params.hover_thrust, 0.0, 0.0, 0.0))
        self._period_index = 0
        self._action_spec = specs.BoundedArray(shape=(4,), dtype=np.float64, minimum=np.zeros(4),
                                               maximum=np.full(4, self._thrust_max), name="rotor_thrusts")
        self._observation_spec = collections.OrderedDict(
            (name, specs.Array(shape=(3,), dtype=np.float64, name=name)) for name in OBSERVATION_NAMES)

    # --------------------------------------------------------------------------------- episode
    def initialize_episode(self, physics) -> None:
        """Puts the vehicle at the initial state and draws this episode's disturbance."""
        start = self.initial_state if self.initial_state is not None else State.hover(*self.reference(0.0).position)
        self.plant.reset(start)
        self._period_index = 0
        torques = self.disturbance.samples(self._n_periods, self._rng) if self.disturbance is not None else None
        self._stages = EffectStages(EffectPlan(disturbance_torque=torques), (self.plant.params.hover_thrust, 0.0, 0.0, 0.0))

    @property
    def disturbance_torque(self) -> np.ndarray:
        """(n, 3) this episode's disturbance torques m_b in N m, one row per period (zeros without one)."""
        torques = self._stages.plan.disturbance_torque
        return torques.copy() if torques is not None else np.zeros((self._n_periods, 3))

    def before_step(self, action, physics) -> None:
        """Writes the rotor speeds for ``action`` (thrusts in N) and this period's disturbance."""
        thrusts = np.asarray(action, dtype=np.float64)
        if thrusts.shape != (4,):
            raise ValueError(f"action must be the 4 rotor thrusts in N, shape (4,), got shape {thrusts.shape}")
        if not np.all(np.isfinite(thrusts)):
            raise ValueError(f"rotor thrusts must be finite, got {thrusts.tolist()} N")
        clipped = int(np.count_nonzero((thrusts < 0.0) | (thrusts > self._thrust_max)))
        speeds = np.sqrt(np.clip(thrusts, 0.0, self._thrust_max) / self._b)
        k = min(self._period_index, self._n_periods - 1)
        self.plant.set_inputs(speeds, disturbance_torque=self._stages.torque(k))
        self.plant.saturation_count += clipped

    def after_step(self, physics) -> None:
        self._period_index += 1

    # ------------------------------------------------------------------------------------ specs
    def action_spec(self, physics) -> specs.BoundedArray:
        """(4,) rotor thrusts in N, each in [0, b Omega_max^2]."""
        return self._action_spec

    def observation_spec(self, physics) -> collections.OrderedDict:
        """Four (3,) float64 arrays, ``OBSERVATION_NAMES``."""
        return self._observation_spec

    # ------------------------------------------------------------------------ observation, reward
    def _reference_now(self, physics) -> Reference:
        return self.reference(self._period_index * self.plant.control_period)

    def get_observation(self, physics) -> collections.OrderedDict:
        """Tracking errors, Euler angles and body rates at the current time."""
        x = self.plant.state_vector()
        ref = self._reference_now(physics)
        obs = collections.OrderedDict()
        obs["position_error"] = np.asarray(ref.position, dtype=np.float64) - x[0:3]
        obs["velocity_error"] = np.asarray(ref.velocity, dtype=np.float64) - x[3:6]
        obs["euler"] = x[6:9].copy()
        obs["body_rates"] = x[9:12].copy()
        return obs

    def get_reward(self, physics) -> float:
        """-|p_ref - p| in m."""
        x = self.plant.state_vector()
        return -math.dist(self._reference_now(physics).position, (x[0], x[1], x[2]))

    def get_termination(self, physics) -> float | None:
        """0.0 (terminal) when the flight has diverged by ``limits`` (``DivergenceLimits.check``), else None."""
        if self.limits.check(self.plant.state, self._reference_now(physics).position) is not None:
            return 0.0
        return None


def make_spiral_environment(
    *,
    disturbance: WhiteNoiseRollMoment | None = None,
    seed: np.random.Generator | int | None = None,
    time_limit: float = 40.0,
    plant: QuadrotorPlant | None = None,
    reference=None,
    initial_state: State | None = None,
) -> control.Environment:
    """The spiral-tracking ``dm_env`` environment (module docstring).

    Args:
      disturbance: the roll-moment noise (``WhiteNoiseRollMoment()`` for the paper's disturbed case), or
        None for the nominal one.
      seed: Generator or int seed for the disturbance (None: 0).
      time_limit: episode length in s (default 40, Eq. 20's flight).
      plant: the plant to step (default a new ``QuadrotorPlant()``).
      reference, initial_state: see ``SpiralTrackingTask``.
    """
    plant = plant if plant is not None else QuadrotorPlant()
    task = SpiralTrackingTask(plant, reference, disturbance=disturbance, random=seed, time_limit=time_limit,
                              initial_state=initial_state)
    return control.Environment(plant.physics, task, time_limit=time_limit,
                               control_timestep=plant.control_period, legacy_step=False)
