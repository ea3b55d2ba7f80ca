"""A reinforcement-learned tracking controller: a PPO policy flown with plain numpy (no deep-learning library).

The policy is the controller (not a residual on another one). Every control period it maps an observation
of the tracking task to a collective thrust and three body rates; a fixed proportional rate loop turns
the rates into the moments U2..U4 (Eq. 7's inputs). This module holds everything the controller and the
training environment (``sims.envs.gym``) must agree on, so that they cannot drift apart:

* ``observe``: the (21,) observation, in the body frame (so the policy is independent of the heading):

  ====  =========================================================================================
  0:3   R^T (p_ref - p), m, with its norm clipped to ``ActionScale.max_position_error``
  3:6   R^T (v_ref - v), m/s, norm clipped to ``ActionScale.max_velocity_error``
  6:9   R^T a_ref, m/s^2: the reference's feed-forward (what a tracker needs besides the errors)
  9:12  R^T e3: the world's up direction in the body frame (roll and pitch, without Euler singularities)
  12:14 sin and cos of the yaw error psi_ref - psi
  14:17 body rates (p, q, r), rad/s
  17:21 the previous action (the policy sees what it asked for last period)
  ====  =========================================================================================

  R is Eq. 1's rotation Rz(psi) Ry(theta) Rx(phi) from the body to the inertial frame, z up.

* ``RateLoop``: action a in [-1, 1]^4 to (U1..U4). U1 = m g (1 + a_0 thrust_range); the body-rate command
  w_c = (a_1, a_2) max_roll_pitch_rate, a_3 max_yaw_rate; moments M = J k (w_c - w) + w x J w (the
  Euler equation of Eq. 5 solved for the moment that closes the rate error at rate k), and U4 through
  ``YawReactionCompensator`` so that U4 plus the rotor-inertia reaction gives the yaw moment asked for.

* ``MlpPolicy``: the saved network, observation normalisation included: a = clip(mu(clip((o - mean) /
  sqrt(var + eps), -c, c)), -1, 1), mu a tanh multilayer perceptron (the deterministic mean of PPO's
  Gaussian policy). Its weights and provenance are one ``.npz`` file (``rl_policy.npz`` beside this
  module, written by ``python -m sims.train_rl``).

Why collective thrust and body rates rather than four rotor thrusts: the rate loop removes the fast,
stiff part of the dynamics (the roll time constant of this 40 g vehicle is milliseconds), so the policy
learns the slow task (where to point the thrust) and learns it in minutes on a CPU; it is also the
interface flight stacks expose (PX4's and Betaflight's rate mode) and the one the learned quadrotor
trackers of the literature use (Kaufmann et al. 2023; RotorPy's ``cmd_ctbr``).
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from acnfc.baselines.linear_hover import YawReactionCompensator
from acnfc.interface import Command, ReferenceLike
from models.analytic import rotation_entries
from models.params import QuadrotorParams
from models.state import State

__all__ = ["ACTION_SIZE", "DEFAULT_POLICY_PATH", "OBSERVATION_SIZE", "ActionScale", "MlpPolicy", "RLController",
           "RateLoop", "observe"]

OBSERVATION_SIZE = 21
ACTION_SIZE = 4

#: The shipped policy (trained by ``python -m sims.train_rl``; its provenance is inside the file).
DEFAULT_POLICY_PATH = Path(__file__).with_name("rl_policy.npz")


@dataclass(frozen=True)
class ActionScale:
    """How an action in [-1, 1]^4 becomes U1..U4, and the observation's clipping (module docstring)."""

    thrust_range: float = 1.0  # fraction of m g per unit action: a_0 = -1 is no thrust, +1 is 2 m g
    max_roll_pitch_rate: float = 8.0  # rad/s, body rate p, q commanded by a_1, a_2 = +-1
    max_yaw_rate: float = 3.0  # rad/s, body rate r commanded by a_3 = +-1
    rate_gain: float = 40.0  # 1/s, k of the rate loop: k T = 0.4 at the 10 ms period, well inside k T < 1
    max_position_error: float = 2.0  # m, norm the observed position error is clipped to
    max_velocity_error: float = 8.0  # m/s, norm the observed velocity error is clipped to

    def __post_init__(self) -> None:
        for name in ("thrust_range", "max_roll_pitch_rate", "max_yaw_rate", "rate_gain", "max_position_error",
                     "max_velocity_error"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"ActionScale.{name} must be a positive finite number, got {value!r}")


def _clip_norm(x: float, y: float, z: float, limit: float) -> tuple[float, float, float]:
    norm = math.sqrt(x * x + y * y + z * z)
    if norm > limit:
        scale = limit / norm
        return x * scale, y * scale, z * scale
    return x, y, z


def observe(state: State, reference: ReferenceLike, previous_action: np.ndarray | tuple[float, ...],
            scale: ActionScale = ActionScale()) -> np.ndarray:
    """The (21,) float64 observation of the tracking task (table in the module docstring)."""
    r11, r12, r13, r21, r22, r23, r31, r32, r33 = rotation_entries(state.phi, state.theta, state.psi)
    (xd, yd, zd), (vxd, vyd, vzd), (axd, ayd, azd) = reference.position, reference.velocity, reference.acceleration
    ex, ey, ez = _clip_norm(xd - state.x, yd - state.y, zd - state.z, scale.max_position_error)
    vx, vy, vz = _clip_norm(vxd - state.vx, vyd - state.vy, vzd - state.vz, scale.max_velocity_error)
    yaw_error = reference.yaw - state.psi
    # R^T u has components (column_i . u); column i of R is (r1i, r2i, r3i).
    return np.array([
        r11 * ex + r21 * ey + r31 * ez, r12 * ex + r22 * ey + r32 * ez, r13 * ex + r23 * ey + r33 * ez,
        r11 * vx + r21 * vy + r31 * vz, r12 * vx + r22 * vy + r32 * vz, r13 * vx + r23 * vy + r33 * vz,
        r11 * axd + r21 * ayd + r31 * azd, r12 * axd + r22 * ayd + r32 * azd, r13 * axd + r23 * ayd + r33 * azd,
        r31, r32, r33,
        math.sin(yaw_error), math.cos(yaw_error),
        state.p, state.q, state.r,
        *(float(a) for a in previous_action),
    ])


class RateLoop:
    """Collective thrust and body rates (an action in [-1, 1]^4) to U1..U4 (module docstring).

    Args:
      params: mass and inertia of the law (Table 1 by default).
      control_period: T in s, for the yaw-reaction compensation.
      scale: the action's ranges and the rate gain.
    """

    def __init__(self, params: QuadrotorParams | None = None, *, control_period: float = 0.01,
                 scale: ActionScale = ActionScale()) -> None:
        self.params = params if params is not None else QuadrotorParams()
        self.scale = scale
        self._yaw = YawReactionCompensator(self.params, control_period)

    def reset(self) -> None:
        """Forgets the last U4 (the yaw-reaction compensator's memory)."""
        self._yaw.reset()

    def controls(self, action: np.ndarray | tuple[float, ...], state: State) -> tuple[float, float, float, float]:
        """(U1 in N, U2..U4 in N m) for ``action`` (clipped to [-1, 1]) at ``state``."""
        a0, a1, a2, a3 = (float(a) for a in action)
        a0 = -1.0 if a0 < -1.0 else (1.0 if a0 > 1.0 else a0)
        a1 = -1.0 if a1 < -1.0 else (1.0 if a1 > 1.0 else a1)
        a2 = -1.0 if a2 < -1.0 else (1.0 if a2 > 1.0 else a2)
        a3 = -1.0 if a3 < -1.0 else (1.0 if a3 > 1.0 else a3)
        s, m, g = self.scale, self.params.mass, self.params.gravity
        jx, jy, jz = self.params.inertia
        k = s.rate_gain
        p, q, r = state.p, state.q, state.r
        u1 = m * g * (1.0 + s.thrust_range * a0)
        mx = jx * k * (a1 * s.max_roll_pitch_rate - p) + (jz - jy) * q * r
        my = jy * k * (a2 * s.max_roll_pitch_rate - q) + (jx - jz) * p * r
        mz = jz * k * (a3 * s.max_yaw_rate - r) + (jy - jx) * p * q
        return (u1, mx, my, self._yaw.u4(mz))


@dataclass(frozen=True)
class MlpPolicy:
    """A saved policy: observation normalisation and a tanh MLP's weights (module docstring).

    ``weights[i]`` is (n_out, n_in) and ``biases[i]`` (n_out,), as torch's ``nn.Linear`` stores them; tanh
    after every layer but the last.
    """

    obs_mean: np.ndarray  # (21,)
    obs_var: np.ndarray  # (21,)
    clip_obs: float  # the normalised observation is clipped to [-clip_obs, clip_obs]
    epsilon: float  # added to the variance before the square root
    weights: tuple[np.ndarray, ...]
    biases: tuple[np.ndarray, ...]
    scale: ActionScale = field(default_factory=ActionScale)
    provenance: dict = field(default_factory=dict)  # command, seed, steps, code version, date

    def __post_init__(self) -> None:
        if self.obs_mean.shape != (OBSERVATION_SIZE,) or self.obs_var.shape != (OBSERVATION_SIZE,):
            raise ValueError(f"observation statistics must have shape ({OBSERVATION_SIZE},), got "
                             f"{self.obs_mean.shape} and {self.obs_var.shape}")
        if len(self.weights) != len(self.biases) or not self.weights:
            raise ValueError("a policy needs one bias vector per weight matrix, and at least one layer")
        n_in = OBSERVATION_SIZE
        for w, b in zip(self.weights, self.biases):
            if w.ndim != 2 or w.shape[1] != n_in or b.shape != (w.shape[0],):
                raise ValueError(f"layer shapes do not chain: weight {w.shape}, bias {b.shape}, input {n_in}")
            n_in = w.shape[0]
        if n_in != ACTION_SIZE:
            raise ValueError(f"the last layer must give {ACTION_SIZE} actions, gives {n_in}")
        # Per-step precomputation (the policy runs every 10 ms): the reciprocal standard deviation and
        # contiguous transposed weights. np.minimum/np.maximum instead of np.clip: several us less per call.
        object.__setattr__(self, "_inv_std", 1.0 / np.sqrt(self.obs_var + self.epsilon))
        object.__setattr__(self, "_layers", tuple((np.ascontiguousarray(w.T), b.copy())
                                                  for w, b in zip(self.weights, self.biases)))

    def normalise(self, observation: np.ndarray) -> np.ndarray:
        """(..., 21) observations as the network sees them."""
        z = (observation - self.obs_mean) * self._inv_std
        return np.minimum(np.maximum(z, -self.clip_obs), self.clip_obs)

    def mean_action(self, observation: np.ndarray) -> np.ndarray:
        """(..., 4) the network's output for (..., 21) raw observations, before clipping to [-1, 1]."""
        h = self.normalise(observation)
        *hidden, (w_out, b_out) = self._layers
        for w, b in hidden:
            h = np.tanh(h @ w + b)
        return h @ w_out + b_out

    def __call__(self, observation: np.ndarray) -> np.ndarray:
        """(..., 4) the action in [-1, 1] for (..., 21) raw observations."""
        return np.minimum(np.maximum(self.mean_action(observation), -1.0), 1.0)

    def save(self, path: str | Path) -> None:
        """Writes the policy as one ``.npz`` (arrays plus a JSON string of the scale and the provenance)."""
        arrays = {"obs_mean": self.obs_mean, "obs_var": self.obs_var,
                  "clip_obs": np.float64(self.clip_obs), "epsilon": np.float64(self.epsilon)}
        for i, (w, b) in enumerate(zip(self.weights, self.biases)):
            arrays[f"weight_{i}"], arrays[f"bias_{i}"] = w, b
        meta = {"scale": asdict(self.scale), "provenance": self.provenance}
        np.savez_compressed(path, meta=np.array(json.dumps(meta, sort_keys=True)), **arrays)

    @classmethod
    def load(cls, path: str | Path = DEFAULT_POLICY_PATH) -> MlpPolicy:
        """Reads a policy written by ``save``.

        Raises:
          FileNotFoundError: with the command that trains one, when ``path`` does not exist.
        """
        path = Path(path)
        if not path.exists():
            raise FileNotFoundError(f"no RL policy at {path}; train one with: python -m sims.train_rl --out {path}")
        with np.load(path, allow_pickle=False) as data:
            n_layers = sum(1 for key in data.files if key.startswith("weight_"))
            meta = json.loads(str(data["meta"]))
            return cls(obs_mean=data["obs_mean"], obs_var=data["obs_var"], clip_obs=float(data["clip_obs"]),
                       epsilon=float(data["epsilon"]),
                       weights=tuple(data[f"weight_{i}"] for i in range(n_layers)),
                       biases=tuple(data[f"bias_{i}"] for i in range(n_layers)),
                       scale=ActionScale(**meta["scale"]), provenance=meta["provenance"])


class RLController:
    """The learned controller: ``MlpPolicy`` then ``RateLoop`` (module docstring); an ``acnfc.interface.Controller``.

    Args:
      params: the vehicle the rate loop assumes (Table 1 by default).
      control_period: T in s; the policy was trained at the plant's 10 ms.
      policy: the policy, default the shipped ``rl_policy.npz``.
    """

    name = "rl"

    def __init__(self, params: QuadrotorParams | None = None, *, control_period: float = 0.01,
                 policy: MlpPolicy | None = None) -> None:
        self.policy = policy if policy is not None else MlpPolicy.load()
        trained = self.policy.provenance.get("control_period", control_period)
        if not math.isclose(control_period, trained, rel_tol=1e-9):
            raise ValueError(f"the RL policy was trained at a {trained} s control period; it cannot fly at "
                             f"{control_period} s (train one at that period with python -m sims.train_rl)")
        self.rate_loop = RateLoop(params, control_period=control_period, scale=self.policy.scale)
        self._previous_action = np.zeros(ACTION_SIZE)

    def reset(self) -> None:
        """Back to the start: no previous action, the rate loop's yaw memory cleared (the policy is fixed)."""
        self._previous_action = np.zeros(ACTION_SIZE)
        self.rate_loop.reset()

    def step(self, t: float, state: State, reference: ReferenceLike) -> Command:
        """U1..U4 for this period from the policy's action (the attitude reference is not formed: NaN)."""
        action = self.policy(observe(state, reference, self._previous_action, self.policy.scale))
        self._previous_action = action
        return Command(controls=self.rate_loop.controls(action, state),
                       attitude_reference=(math.nan, math.nan, math.nan))
