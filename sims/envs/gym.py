"""A Gymnasium environment for trajectory tracking on exactly the plant the controllers fly.

``QuadrotorTrackingEnv`` (registered as ``acnfc/QuadrotorTracking-v0``) wraps ``sims.plant.QuadrotorPlant``:
the same MJCF, the same in-stage Eq. 4 drag and gyroscopic forces, the same ``PlantOptions`` (rotor lag,
...) and the realism effects of ``sims.effects.realism`` (sensor noise, control delay, wind) and the paper's
white-noise roll moment, applied the way ``sims.flight.loop.fly`` applies them.

* action: (4,) float32 in [-1, 1]: collective thrust and body rates, turned into U1..U4 by
  ``acnfc.baselines.rl.RateLoop`` (why this and not rotor thrusts: that module's docstring);
* observation: (21,) float32, ``acnfc.baselines.rl.observe`` of the state the controller would see (noisy
  when sensor noise is on): body-frame tracking errors, feed-forward acceleration, attitude, rates, the
  previous action;
* reward (``RewardWeights``, after each step, true state): exp(-|e_p| / position_scale)
  [+ fine exp(-|e_p| / fine_scale), off by default] + velocity exp(-|e_v| / velocity_scale) - rate |w|
  - smoothness |a - a_prev|^2 [- tilt max(0, max(|phi|, |theta|) - tilt_free), off by default], and
  ``crash`` once at a divergence. It is positive while flying, so ending an episode early never pays;
* termination: ``sims.config.limits.DivergenceLimits.check`` (the flight loop's test: tilt beyond 80 degrees,
  position error beyond 10 m, non-finite state) or a plant/command error; truncation at the episode's
  duration;
* each episode's trajectory and start come from ``task``: a fixed ``Task``, or a sampler drawing one from
  the episode's generator (default ``TrainingTasks``); or give ``trajectory=``: any callable
  ``reference(t)`` giving ``.position``, ``.velocity``, ``.acceleration``, ``.yaw``, ``.yaw_rate``, flown
  from rest at its start;
* realism effects either fixed (``realism=``, ``roll_disturbance=``) or drawn afresh for every episode
  (``effects=``, an ``Effects``: domain randomisation over control delay, sensor noise, rotor lag, the
  rate loop's assumed mass and inertia, Dryden gusts and the roll-moment noise);
* randomness only from ``reset(seed=...)``'s generator (``self.np_random``).

``make_vector_env`` builds the vectorised form (Gymnasium's ``SyncVectorEnv``); training uses
Stable-Baselines3's own vectorisation of the same registered id (``sims.train_rl``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any, Callable, Protocol

import gymnasium
import numpy as np
from gymnasium import spaces

from acnfc.baselines.rl import ACTION_SIZE, OBSERVATION_SIZE, ActionScale, RateLoop, observe
from acnfc.interface import ReferenceLike
from models.params import QuadrotorParams
from models.vehicle import VehicleSpec, load_vehicle
from models.state import State
from sims.effects.disturbance import WhiteNoiseRollMoment
from sims.effects.plan import EffectPlan, EffectStages
from sims.config.limits import DivergenceLimits
from sims.plant import PlantDivergedError, PlantOptions, QuadrotorPlant
from sims.effects.randomisation import Effects, EpisodeEffects
from sims.effects.realism import Realism
from sims.trajectory import Reference, Spiral

__all__ = ["ENV_ID", "EVALUATION_TASKS", "EpisodeEffects", "Effects", "FigureEight", "Hover", "MinimumJerkPath", "QuadrotorTrackingEnv",
           "RewardWeights", "Rotated", "Task", "TrainingTasks", "make_vector_env"]

ENV_ID = "acnfc/QuadrotorTracking-v0"

Trajectory = Callable[[float], ReferenceLike]


@dataclass(frozen=True)
class Task:
    """One episode's reference and the vehicle's start."""

    trajectory: Trajectory
    start: State
    name: str = ""


class TaskSampler(Protocol):
    """Draws an episode's task from the episode's generator."""

    def __call__(self, rng: np.random.Generator) -> Task: ...


@dataclass(frozen=True)
class RewardWeights:
    """The per-step reward (module docstring); scales in m and m/s, weights per unit."""

    position_scale: float = 0.5  # m: exp(-|e_p| / scale), slope 2 per m at zero error
    # Weight of an optional sharp term exp(-|e_p| / position_fine_scale); off in the shipped policy's training.
    position_fine: float = 0.0
    position_fine_scale: float = 0.1  # m
    velocity: float = 0.25  # weight of exp(-|e_v| / velocity_scale)
    velocity_scale: float = 1.0  # m/s
    rate: float = 0.005  # per rad/s of |w|: discourages spinning
    smoothness: float = 0.05  # per unit^2 of |a - a_prev|^2: discourages bang-bang commands
    crash: float = -10.0  # once, at a divergence
    # Per rad of roll or pitch beyond tilt_free (the larger of the two): keeps the catch-up away from the
    # 80 degree divergence limit. 0 (off) in the first stages of the shipped policy's training.
    tilt: float = 0.0
    tilt_free: float = math.radians(50.0)  # rad

    def __post_init__(self) -> None:
        for name in ("position_scale", "position_fine_scale", "velocity_scale"):
            if not (math.isfinite(getattr(self, name)) and getattr(self, name) > 0.0):
                raise ValueError(f"RewardWeights.{name} must be positive, got {getattr(self, name)!r}")
        for name in ("position_fine", "velocity", "rate", "smoothness", "tilt", "tilt_free"):
            if not (math.isfinite(getattr(self, name)) and getattr(self, name) >= 0.0):
                raise ValueError(f"RewardWeights.{name} must be >= 0, got {getattr(self, name)!r}")
        if not (math.isfinite(self.crash) and self.crash <= 0.0):
            raise ValueError(f"RewardWeights.crash must be <= 0 (a penalty), got {self.crash!r}")


# --------------------------------------------------------------------------------------------------
# The training distribution's own trajectories. The shipped policy (acnfc/baselines/rl_policy.npz) was trained
# on exactly these, and its provenance names them, so they stay as they are; they follow the library's
# protocol (``reference(t)`` -> ``Reference``). The policy is judged on the library's trajectories
# (sims.trajectory) elsewhere: tests/test_fly.py flies it on every built-in one from rest, and the benchmark.
# --------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Hover:
    """Hold a point with a constant yaw."""

    position: tuple[float, float, float] = (0.0, 0.0, 0.0)  # m
    yaw: float = 0.0  # rad

    def __call__(self, t: float) -> Reference:
        return Reference(position=self.position, velocity=(0.0, 0.0, 0.0), acceleration=(0.0, 0.0, 0.0),
                         yaw=self.yaw)


@dataclass(frozen=True)
class FigureEight:
    """A lemniscate of Gerono: x = A sin(w t), y = (B / 2) sin(2 w t), z = c t; starts at the origin."""

    amplitude_x: float = 2.0  # A, m
    amplitude_y: float = 2.0  # B, m
    angular_rate: float = 0.6  # w, rad/s
    climb_rate: float = 0.0  # c, m/s

    def __call__(self, t: float) -> Reference:
        a, b, w = self.amplitude_x, self.amplitude_y, self.angular_rate
        s1, c1 = math.sin(w * t), math.cos(w * t)
        s2, c2 = math.sin(2.0 * w * t), math.cos(2.0 * w * t)
        return Reference(position=(a * s1, 0.5 * b * s2, self.climb_rate * t),
                         velocity=(a * w * c1, b * w * c2, self.climb_rate),
                         acceleration=(-a * w * w * s1, -2.0 * b * w * w * s2, 0.0))


@dataclass(frozen=True)
class MinimumJerkPath:
    """Rest-to-rest through ``waypoints`` (m), each leg a quintic minimum-jerk segment of ``leg_duration`` s.

    s(u) = 10 u^3 - 15 u^4 + 6 u^5 on each leg (zero velocity and acceleration at every waypoint); holds
    the last waypoint afterwards. A stand-in for the library's minimum-snap ``Waypoints``.
    """

    waypoints: tuple[tuple[float, float, float], ...] = ((0.0, 0.0, 0.0), (2.0, 0.0, 1.0), (2.0, 2.0, 1.0),
                                                         (0.0, 2.0, 0.0), (0.0, 0.0, 0.0))
    leg_duration: float = 2.5  # s

    def __post_init__(self) -> None:
        if len(self.waypoints) < 2:
            raise ValueError("a path needs at least two waypoints")
        if not (math.isfinite(self.leg_duration) and self.leg_duration > 0.0):
            raise ValueError(f"leg_duration must be a positive number of seconds, got {self.leg_duration!r}")

    def __call__(self, t: float) -> Reference:
        legs = len(self.waypoints) - 1
        big_t = self.leg_duration
        leg = min(int(t // big_t), legs - 1) if t > 0.0 else 0
        u = min(max((t - leg * big_t) / big_t, 0.0), 1.0)
        s = u * u * u * (10.0 - 15.0 * u + 6.0 * u * u)
        ds = 30.0 * u * u * (1.0 - u) ** 2 / big_t
        dds = 60.0 * u * (1.0 - u) * (1.0 - 2.0 * u) / (big_t * big_t)
        a, b = self.waypoints[leg], self.waypoints[leg + 1]
        d = (b[0] - a[0], b[1] - a[1], b[2] - a[2])
        return Reference(position=(a[0] + s * d[0], a[1] + s * d[1], a[2] + s * d[2]),
                         velocity=(ds * d[0], ds * d[1], ds * d[2]), acceleration=(dds * d[0], dds * d[1], dds * d[2]))


@dataclass(frozen=True)
class Rotated:
    """``trajectory`` turned by ``heading`` rad about the vertical through its start, then shifted by ``offset``."""

    trajectory: Trajectory
    heading: float = 0.0  # rad
    offset: tuple[float, float, float] = (0.0, 0.0, 0.0)  # m

    def __call__(self, t: float) -> Reference:
        ref = self.trajectory(t)
        c, s = math.cos(self.heading), math.sin(self.heading)
        x0, y0, z0 = self.trajectory(0.0).position

        def turn(v: tuple[float, float, float]) -> tuple[float, float, float]:
            return (c * v[0] - s * v[1], s * v[0] + c * v[1], v[2])

        px, py, pz = turn((ref.position[0] - x0, ref.position[1] - y0, ref.position[2] - z0))
        ox, oy, oz = self.offset
        return Reference(position=(x0 + px + ox, y0 + py + oy, z0 + pz + oz), velocity=turn(ref.velocity),
                         acceleration=turn(ref.acceleration), yaw=ref.yaw, yaw_rate=ref.yaw_rate)


def _at_rest(trajectory: Trajectory, yaw: float = 0.0) -> State:
    x, y, z = trajectory(0.0).position
    return State(x, y, z, 0.0, 0.0, 0.0, 0.0, 0.0, yaw, 0.0, 0.0, 0.0)


#: The built-in trajectories flown from rest for evaluation (nominal plant); the same list the docs report.
EVALUATION_TASKS: tuple[tuple[str, Trajectory, float], ...] = (
    ("hover", Hover((0.0, 0.0, 1.0)), 10.0),
    ("circle r2 0.2Hz", Spiral(radius=2.0, angular_rate=2.0 * math.pi * 0.2, climb_rate=0.0), 20.0),
    ("helix r2 0.2Hz 0.5m/s", Spiral(radius=2.0, angular_rate=2.0 * math.pi * 0.2, climb_rate=0.5), 20.0),
    ("figure-eight", FigureEight(), 20.0),
    ("spiral Eq. 20", Spiral(), 40.0),
    ("minimum-jerk path", MinimumJerkPath(), 12.0),
)


@dataclass(frozen=True)
class TrainingTasks:
    """The training distribution: hover recoveries, circles and spirals, figure-eights, point-to-point legs.

    Each is flown from rest at the reference's start (as ``sims.flight.loop.fly`` starts) except the hover
    recoveries, which start displaced, moving and tilted. Trajectories are turned by a random heading so
    that every direction is seen. Probabilities are normalised.
    """

    hover: float = 0.25
    spiral: float = 0.4
    figure_eight: float = 0.15
    path: float = 0.2
    # Spirals whose reference starts fast (from catch_up_speed to max_speed), flown from rest: the catch-up
    # of Eq. 20's spiral (5.1 m/s behind at the start). 0 in the first policy's training; being last among the
    # weights, a 0 leaves the other kinds' draws as they were.
    catch_up: float = 0.0
    max_speed: float = 6.0  # m/s, largest reference speed drawn (Eq. 20's spiral: 5.1 m/s)
    max_radius: float = 10.0  # m, largest circle or spiral radius drawn (Eq. 20's: 10 m)
    start_spread: float = 1.0  # scale of the hover recoveries' initial offsets (0: start on the point)
    catch_up_speed: float = 3.5  # m/s, the catch-up spirals' slowest reference speed

    def __post_init__(self) -> None:
        weights = (self.hover, self.spiral, self.figure_eight, self.path, self.catch_up)
        if not all(math.isfinite(w) and w >= 0.0 for w in weights) or sum(weights) <= 0.0:
            raise ValueError(f"TrainingTasks' weights must be >= 0 and not all 0, got {weights!r}")
        if self.catch_up and not 0.0 < self.catch_up_speed <= self.max_speed:
            raise ValueError(f"catch_up_speed must be in (0, max_speed = {self.max_speed}] m/s, got "
                             f"{self.catch_up_speed!r}")

    def __call__(self, rng: np.random.Generator) -> Task:
        weights = np.array([self.hover, self.spiral, self.figure_eight, self.path, self.catch_up], dtype=float)
        kind = int(rng.choice(5, p=weights / weights.sum()))
        heading = float(rng.uniform(-math.pi, math.pi))
        if kind == 0:
            point = tuple(float(v) for v in rng.uniform(-3.0, 3.0, 3))
            yaw = float(rng.uniform(-math.pi, math.pi)) if rng.random() < 0.3 else 0.0
            s = self.start_spread
            dp = rng.uniform(-1.5, 1.5, 3) * s
            dv = rng.uniform(-1.5, 1.5, 3) * s
            tilt = rng.uniform(-0.4, 0.4, 2) * s
            rates = rng.uniform(-2.0, 2.0, 3) * s
            start = State(point[0] + dp[0], point[1] + dp[1], point[2] + dp[2], *dv, tilt[0], tilt[1],
                          yaw + float(rng.uniform(-0.5, 0.5)) * s, *rates)
            return Task(Hover(point, yaw), start, "hover")
        if kind == 1:
            radius = float(rng.uniform(0.5, self.max_radius))
            rate = float(rng.uniform(0.2, min(1.6, self.max_speed / radius)))
            rate *= 1.0 if rng.random() < 0.5 else -1.0
            climb = float(rng.uniform(-1.0, 1.2)) if rng.random() < 0.7 else 0.0
            trajectory: Trajectory = Rotated(Spiral(radius=radius, angular_rate=rate, climb_rate=climb), heading)
            return Task(trajectory, _at_rest(trajectory), "spiral")
        if kind == 2:
            ax, ay = (float(v) for v in rng.uniform(0.5, 4.0, 2))
            rate = float(rng.uniform(0.3, min(1.2, 0.5 * self.max_speed / max(ax, ay))))
            climb = float(rng.uniform(-0.5, 0.5)) if rng.random() < 0.5 else 0.0
            trajectory = Rotated(FigureEight(ax, ay, rate, climb), heading)
            return Task(trajectory, _at_rest(trajectory), "figure-eight")
        if kind == 4:
            speed = float(rng.uniform(self.catch_up_speed, self.max_speed))
            climb = float(rng.uniform(-1.0, 1.2)) if rng.random() < 0.7 else 0.0
            climb = max(-0.5 * speed, min(climb, 0.5 * speed))
            radius = float(rng.uniform(min(4.0, self.max_radius), self.max_radius))
            rate = math.sqrt(speed * speed - climb * climb) / radius
            rate *= 1.0 if rng.random() < 0.5 else -1.0
            trajectory = Rotated(Spiral(radius=radius, angular_rate=rate, climb_rate=climb), heading)
            return Task(trajectory, _at_rest(trajectory), "catch-up")
        legs = int(rng.integers(1, 5))
        points = [(0.0, 0.0, 0.0)]
        for _ in range(legs):
            step = rng.uniform(-3.0, 3.0, 3) * np.array([1.0, 1.0, 0.5])
            points.append(tuple(float(a + b) for a, b in zip(points[-1], step)))
        trajectory = Rotated(MinimumJerkPath(tuple(points), float(rng.uniform(1.2, 4.0))), heading)
        return Task(trajectory, _at_rest(trajectory), "path")


class QuadrotorTrackingEnv(gymnasium.Env):
    """Track a reference with collective thrust and body rates on the MuJoCo plant (module docstring).

    Args:
      task: a fixed ``Task``, or a sampler ``rng -> Task`` called at every reset (default ``TrainingTasks()``).
      trajectory: instead of ``task``, any ``reference(t)``, flown from rest at its start.
      duration: episode length in s (truncation); rounded to whole control periods.
      plant_options: the plant's effects (``PlantOptions``; the paper's plant by default).
      realism: sensor noise, control delay and wind (``sims.effects.realism.Realism``; all off by default). The
        controller-side model mismatch is not applied: the rate loop assumes ``params``.
      roll_disturbance: the paper's white-noise roll moment m_x, or None.
      effects: instead of fixed ``realism`` and ``roll_disturbance``, the effects drawn for every episode
        (``Effects``; the drawn values are in ``reset``'s info under ``"effects"``). Its mass and inertia
        errors are applied as a flown controller's are: the rate loop assumes them.
      params: the vehicle's parameters, flown on the paper's model (Table 1 by default).
      vehicle: instead of ``params``, a vehicle (a built-in's name, a vehicle file, or a
        ``models.vehicle.VehicleSpec``; ``FlightConfig.vehicle``): its model, parameters and motor lag.
      limits: the divergence check.
      reward: the reward's weights.
      scale: the action's ranges and the observation's clipping (must match the policy that flies it).
      render_mode: only None (Gymnasium's keyword; flights are viewed through ``sims.output.recording``).
    """

    metadata: dict[str, Any] = {"render_modes": []}

    def __init__(
        self,
        task: Task | TaskSampler | None = None,
        *,
        trajectory: Trajectory | None = None,
        duration: float = 10.0,
        plant_options: PlantOptions = PlantOptions(),
        realism: Realism = Realism(),
        roll_disturbance: WhiteNoiseRollMoment | None = None,
        effects: Effects = Effects(),
        params: QuadrotorParams | None = None,
        limits: DivergenceLimits = DivergenceLimits(),
        reward: RewardWeights = RewardWeights(),
        scale: ActionScale = ActionScale(),
        render_mode: str | None = None,
        vehicle: str | VehicleSpec | None = None,
    ) -> None:
        super().__init__()
        if render_mode is not None:
            raise ValueError(f"the environment does not render (render_mode {render_mode!r}); record a flight "
                             f"with sims.output.recording instead")
        self.render_mode = None
        if vehicle is not None and params is not None:
            raise ValueError("give the environment a vehicle (its model and parameters) or params, not both")
        # The vehicle: a built-in's name or a vehicle file, as FlightConfig.vehicle (--vehicle) takes it.
        self.vehicle = load_vehicle(vehicle) if isinstance(vehicle, str) else vehicle
        self.params = (self.vehicle.params if self.vehicle is not None
                       else params if params is not None else QuadrotorParams())
        self.plant = self._new_plant(plant_options)
        self.period = self.plant.control_period
        # One plant per rotor time constant the effects draw (ROTOR_LAG_STEP apart), built when first drawn.
        self._plants = {plant_options.rotor_time_constant: self.plant}
        self._plant_options = plant_options
        if not (math.isfinite(duration) and duration >= self.period):
            raise ValueError(f"duration must be at least one control period ({self.period} s), got {duration!r}")
        self.n_steps = int(round(duration / self.period))
        if realism.mismatch.active:
            raise ValueError("model mismatch is a controller-side effect; the environment flies the true plant "
                             "(give the controller other params instead)")
        if not realism.wind.calm and not plant_options.drag:
            raise ValueError("wind acts through Eq. 4 drag; it needs PlantOptions(drag=True)")
        if effects.active:
            if realism.active or roll_disturbance is not None:
                raise ValueError("give either fixed effects (realism, roll_disturbance) or effects drawn per "
                                 "episode (effects), not both")
            if effects.max_rotor_time_constant and plant_options.rotor_time_constant is not None:
                raise ValueError("effects draw the rotor time constant: leave PlantOptions.rotor_time_constant None")
            if effects.max_gust_w20 and not plant_options.drag:
                raise ValueError("gusts act through Eq. 4 drag; they need PlantOptions(drag=True)")
        self.effects = effects
        self.episode_effects = EpisodeEffects()
        if trajectory is not None:
            if task is not None:
                raise ValueError("give either task or trajectory, not both")
            task = Task(trajectory, _at_rest(trajectory))
        if isinstance(task, Task):
            self._sample: TaskSampler = lambda rng, fixed=task: fixed
        else:
            self._sample = task if task is not None else TrainingTasks()
        self.realism = realism
        self.roll_disturbance = roll_disturbance
        self.limits = limits
        self.reward_weights = reward
        self.scale = scale
        self.rate_loop = RateLoop(self.params, control_period=self.period, scale=scale)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(ACTION_SIZE,), dtype=np.float32)
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(OBSERVATION_SIZE,), dtype=np.float32)
        self.task: Task | None = None
        self._k = 0

    # ------------------------------------------------------------------------------------- Gymnasium
    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[np.ndarray, dict]:
        """Draws the episode's task and effects from the episode's generator; the vehicle at its start.

        ``options={"plan": EffectPlan}`` flies that plan instead of the drawn roll moment, noise, delay and
        wind (a flight's own, ``EffectPlan.draw``: the episode then meets exactly what ``run_flight`` would
        give the same seed; its rows must cover the episode, noise rows past them measure the true state).
        """
        super().reset(seed=seed)
        given = (options or {}).get("plan")
        if given is not None and not isinstance(given, EffectPlan):
            raise ValueError(f"options['plan'] must be an EffectPlan, got {type(given).__name__}")
        rng = self.np_random
        self.task = self._sample(rng)
        n = self.n_steps
        roll, noise, wind, delay = self.roll_disturbance, self.realism.sensor_noise, self.realism.wind, \
            self.realism.control_delay
        info: dict[str, Any] = {"task": self.task.name}
        if self.effects.active:
            drawn = self.episode_effects = self.effects.draw(rng, self.plant.timestep)
            roll, noise, delay, wind = drawn.roll_moment(), drawn.sensor_noise, drawn.control_delay, drawn.wind()
            self.plant = self._plant_for(drawn.rotor_time_constant)
            self.rate_loop = RateLoop(drawn.assumed(self.params), control_period=self.period, scale=self.scale)
            info["effects"] = drawn.describe()
        # One row of noise more than periods: the observation after the last period is measured too.
        plan = EffectPlan(disturbance_torque=roll.samples(n, rng) if roll is not None else None,
                          measurement_noise=noise.samples(n + 1, rng) if noise.active else None,
                          control_delay=delay,
                          wind_velocity=wind.samples(n, self.period, rng) if not wind.calm else None)
        self._stages = EffectStages(plan if given is None else given, (self.params.hover_thrust, 0.0, 0.0, 0.0))
        self.plant.reset(self.task.start)
        self.rate_loop.reset()
        self._previous_action = np.zeros(ACTION_SIZE)
        self._k = 0
        self._reference = self.task.trajectory(0.0)
        self._measured = self._stages.measure(0, self.plant.state)
        return self._observation(), info

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict]:
        """One control period: the action through the rate loop to the plant, then reward and checks."""
        if self.task is None:
            raise RuntimeError("call reset() before step()")
        action = np.clip(np.asarray(action, dtype=float).reshape(ACTION_SIZE), -1.0, 1.0)
        k = self._k
        stages = self._stages
        controls = stages.transmit(self.rate_loop.controls(action, self._measured))
        info: dict[str, Any] = {"task": self.task.name}
        try:
            self.plant.step_controls(controls, disturbance_torque=stages.torque(k), wind_velocity=stages.wind(k))
        except (PlantDivergedError, ValueError) as error:
            info["divergence"] = str(error)
            return self._observation(), float(self.reward_weights.crash), True, False, info
        self._k = k + 1
        state = self.plant.state
        self._reference = self.task.trajectory(self._k * self.period)
        reason = self.limits.check(state, self._reference.position)
        reward = self._reward(state, action)
        self._previous_action = action
        self._measured = stages.measure(self._k, state)
        if reason is not None:
            info["divergence"] = reason
            return self._observation(), reward + self.reward_weights.crash, True, False, info
        return self._observation(), reward, False, self._k >= self.n_steps, info

    # ------------------------------------------------------------------------------------- internals
    def _plant_for(self, rotor_time_constant: float | None) -> QuadrotorPlant:
        plant = self._plants.get(rotor_time_constant)
        if plant is None:
            options = replace(self._plant_options, rotor_time_constant=rotor_time_constant)
            plant = self._plants[rotor_time_constant] = self._new_plant(options)
        return plant

    def _new_plant(self, options: PlantOptions) -> QuadrotorPlant:
        if self.vehicle is not None:
            return QuadrotorPlant(vehicle=self.vehicle, options=options)
        return QuadrotorPlant(params=self.params, options=options)

    def _observation(self) -> np.ndarray:
        return observe(self._measured, self._reference, self._previous_action, self.scale).astype(np.float32)

    def _reward(self, state: State, action: np.ndarray) -> float:
        w, ref = self.reward_weights, self._reference
        position_error = math.dist((state.x, state.y, state.z), ref.position)
        velocity_error = math.dist((state.vx, state.vy, state.vz), ref.velocity)
        rate = math.sqrt(state.p * state.p + state.q * state.q + state.r * state.r)
        change = action - self._previous_action
        return (math.exp(-position_error / w.position_scale)
                + w.position_fine * math.exp(-position_error / w.position_fine_scale)
                + w.velocity * math.exp(-velocity_error / w.velocity_scale)
                - w.rate * rate - w.smoothness * float(change @ change)
                - w.tilt * max(0.0, max(abs(state.phi), abs(state.theta)) - w.tilt_free))


def make_vector_env(num_envs: int, **kwargs: Any) -> gymnasium.vector.SyncVectorEnv:
    """``num_envs`` copies of ``QuadrotorTrackingEnv(**kwargs)`` stepped together (Gymnasium's sync vector env).

    Seed them with ``reset(seed=s)``: copy i gets seed s + i.
    """
    if not (isinstance(num_envs, int) and num_envs >= 1):
        raise ValueError(f"num_envs must be a whole number >= 1, got {num_envs!r}")
    return gymnasium.vector.SyncVectorEnv([lambda: QuadrotorTrackingEnv(**kwargs) for _ in range(num_envs)])


if ENV_ID not in gymnasium.registry:
    gymnasium.register(id=ENV_ID, entry_point="sims.envs.gym:QuadrotorTrackingEnv", max_episode_steps=None)
