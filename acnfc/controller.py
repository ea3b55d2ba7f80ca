"""The ACNFC: one adaptive critic-based neurofuzzy controller per degree of freedom (Fig. 3).

`ACNFC.step(t, e, e_dot)` runs the critic (r), the TSK network (Eqs. 8-10) and the learning
rule (Eq. 18) and returns the control effort. It knows nothing about the plant beyond the sign of
its Jacobian. `make_controller` builds the paper's configuration of one axis from Tables 2-7.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass
from typing import Any, Callable, Union

import numpy as np
from numpy.typing import ArrayLike, NDArray

from acnfc.kernels import fastpath as _fastpath
from acnfc.critics import Critic, FuzzyCritic, MamdaniOptions, PDCritic
from acnfc.learning import (
    LearningRateMode,
    LearningRateSchedule,
    UpdateOrder,
    dead_zone,
    normalised_gain,
    rate_factor,
)
from acnfc.tables import (
    FUZZY_CRITIC_TABLES,
    JACOBIAN_SIGNS,
    LEARNING_RATES,
    NETWORK_INPUTS,
    PD_CRITIC_GAINS,
    Axis,
)
from acnfc.tsk import TSKNetwork

FloatArray = NDArray[np.float64]

ConsequentInit = Union[None, ArrayLike, Callable[[int], ArrayLike]]
"""Initial consequents: None (all zero), an (n_rules, 3) array, or a callable n_rules -> array."""


@dataclass(frozen=True)
class PDSeed:
    """Initial consequents that make the network the PD law f = kp e + kd e_dot + bias.

    Every rule gets (a_i, b_i, c_i) = (kp, kd, bias); the normalised firing strengths sum to 1
    (Eq. 9), so Eq. 10 gives exactly that law until learning moves the rules apart.
    """

    kp: float  # effort per unit of e
    kd: float  # effort per unit of e_dot
    bias: float = 0.0  # effort

    def __post_init__(self) -> None:
        for name in ("kp", "kd", "bias"):
            value = getattr(self, name)
            if not math.isfinite(value):
                raise ValueError(f"PDSeed.{name} must be finite, got {value!r}")

    def __call__(self, n_rules: int) -> FloatArray:
        """(n_rules, 3) consequents, columns (a, b, c)."""
        return np.tile(np.array([self.kp, self.kd, self.bias], dtype=np.float64), (n_rules, 1))


@dataclass(frozen=True, eq=False)
class StepDiagnostics:
    """What one `ACNFC.step` did, for recordings and tests.

    Attributes:
        t: time of the step, s.
        error: e.
        error_rate: e_dot.
        critic_signal: r, the reinforcement signal.
        learning_rate: eta(t) of the schedule (Table 7), before any dt scaling.
        firing_strengths: normalised firing strengths u_i (Eq. 9), (n_rules,), read-only.
        consequent_norm: Frobenius norm of the (n_rules, 3) consequents after this step.
        effort: the returned control effort, output_scale * f.
    """

    t: float
    error: float
    error_rate: float
    critic_signal: float
    learning_rate: float
    firing_strengths: FloatArray
    consequent_norm: float
    effort: float

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, StepDiagnostics):
            return NotImplemented
        return (
            (self.t, self.error, self.error_rate, self.critic_signal, self.learning_rate)
            == (other.t, other.error, other.error_rate, other.critic_signal, other.learning_rate)
            and np.array_equal(self.firing_strengths, other.firing_strengths)
            and (self.consequent_norm, self.effort) == (other.consequent_norm, other.effort)
        )

    __hash__ = None  # type: ignore[assignment]


def _resolve_consequents(init: ConsequentInit, n_rules: int) -> FloatArray:
    if init is None:
        values = np.zeros((n_rules, 3))
    elif callable(init):
        values = np.asarray(init(n_rules), dtype=np.float64)
    else:
        values = np.asarray(init, dtype=np.float64)
    if values.shape != (n_rules, 3):
        raise ValueError(
            f"initial consequents must have shape (n_rules, 3) = ({n_rules}, 3), columns "
            f"(a, b, c), got {values.shape}"
        )
    if not np.all(np.isfinite(values)):
        raise ValueError("initial consequents must all be finite")
    return values


class ACNFC:
    """One adaptive critic-based neurofuzzy controller (Fig. 3): network, critic and learning.

    Each `step(t, e, e_dot)`:
      1. eta = schedule(t) (Table 7); r = critic(e, e_dot) (PD: Table 3; fuzzy: Tables 4-6);
      2. u = normalised firing strengths of the network at (e, e_dot) (Eqs. 8-9);
      3. f = sum_i u_i (a_i e + b_i e_dot + c_i) (Eq. 10);
      4. a_i += g e u_i, b_i += g e_dot u_i, c_i += g u_i with g = sign(J) eta kappa r (Eq. 18),
         kappa = 1 (per sample) or dt (per second); steps 3 and 4 in the order `update_order`;
      5. returns effort = output_scale * f.
    The robust modifications (all off by default, the paper's rule; see ``acnfc.learning``): a dead-zone
    on r, a normalised gain, no update at all while ``step(..., adapt=False)``, and after the update a
    leakage toward the initial consequents and a projection onto a ball around them.
    The learned state is the consequents alone; the same configuration and consequents give the
    same outputs, bit for bit.
    """

    __slots__ = (
        "_network",
        "_critic",
        "_schedule",
        "_sign",
        "_mode",
        "_dt",
        "_output_scale",
        "_update_order",
        "_axis",
        "_initial",
        "_n_error",
        "_n_rate",
        "_mf",
        "_w",
        "_firing",
        "_mu",
        "_k1",
        "_k2",
        "_critic_args",
        "_rates",
        "_breaks",
        "_kappa",
        "_update_first",
        "_last",
        "_diagnostics",
        "_leakage",
        "_dead_zone",
        "_projection_radius",
        "_normalisation",
        "_shaped",
        "_regularised",
        "_seed",
    )

    def __init__(
        self,
        network: TSKNetwork,
        critic: PDCritic | FuzzyCritic,
        learning_rate: LearningRateSchedule,
        *,
        jacobian_sign: int,
        initial_consequents: ConsequentInit = None,
        learning_rate_mode: LearningRateMode = LearningRateMode.PER_SAMPLE,
        dt: float = 0.01,
        output_scale: float = 1.0,
        update_order: UpdateOrder = UpdateOrder.ACT_THEN_UPDATE,
        axis: Axis | None = None,
        leakage: float = 0.0,
        dead_zone: float = 0.0,
        projection_radius: float = 0.0,
        normalisation: tuple[float, float] | None = None,
    ) -> None:
        """Build a controller.

        Args:
            network: the TSK structure (input partitions, Table 2).
            critic: a `PDCritic` or `FuzzyCritic`.
            learning_rate: eta(t), Table 7.
            jacobian_sign: sign of the plant Jacobian dO/df, +1 or -1 (-1 for y in the paper).
            initial_consequents: None for zeros, an (n_rules, 3) array, or a callable such as
                `PDSeed(kp, kd)` taking n_rules. The paper does not state them.
            learning_rate_mode: eta per sample (the paper's wording) or per second (eta dt).
            dt: control period, s; used by PER_SECOND only, must be > 0.
            output_scale: fixed positive gain after the network, effort = output_scale * f. The
                update still uses df/dw (Eq. 18): a gain between f and the plant only scales the
                Jacobian, whose magnitude the paper already drops.
            update_order: whether the returned effort uses the consequents before (default) or
                after this step's update.
            axis: label of the degree of freedom, for reports only.
            leakage: fraction per step in [0, 1) by which the consequents relax toward the initial ones
                after each update (sigma-modification, sigma dt); 0: off.
            dead_zone: half-width of the dead-zone on the critic signal, in the critic's units; 0: off.
            projection_radius: Frobenius radius of the ball around the initial consequents the
                consequents are projected onto after each update; 0: off.
            normalisation: (e_0, e_dot_0) of the normalised gain g / (1 + (e/e_0)^2 + (e_dot/e_dot_0)^2);
                None: off.

        Raises:
            ValueError: for any argument outside the ranges above.
        """
        if not isinstance(network, TSKNetwork):
            raise ValueError(f"network must be a TSKNetwork, got {type(network).__name__}")
        if not isinstance(critic, (PDCritic, FuzzyCritic)):
            raise ValueError(f"critic must be a PDCritic or FuzzyCritic, got {type(critic).__name__}")
        if not isinstance(learning_rate, LearningRateSchedule):
            raise ValueError(
                f"learning_rate must be a LearningRateSchedule (e.g. LearningRateSchedule."
                f"constant(0.1)), got {type(learning_rate).__name__}"
            )
        if isinstance(jacobian_sign, bool) or jacobian_sign not in (1, -1):
            raise ValueError(f"jacobian_sign must be +1 or -1, got {jacobian_sign!r}")
        if not isinstance(learning_rate_mode, LearningRateMode):
            raise ValueError(
                f"learning_rate_mode must be a LearningRateMode, got {learning_rate_mode!r}"
            )
        if not isinstance(update_order, UpdateOrder):
            raise ValueError(f"update_order must be an UpdateOrder, got {update_order!r}")
        if not (math.isfinite(dt) and dt > 0.0):
            raise ValueError(f"dt must be a positive finite time step in s, got {dt!r}")
        if not (math.isfinite(output_scale) and output_scale > 0.0):
            raise ValueError(
                f"output_scale must be positive and finite, got {output_scale!r} (flip the "
                f"effort's sign through jacobian_sign and the plant, not the scale)"
            )
        if axis is not None and not isinstance(axis, Axis):
            raise ValueError(f"axis must be an Axis or None, got {axis!r}")
        if not (math.isfinite(leakage) and 0.0 <= leakage < 1.0):
            raise ValueError(f"leakage must be a fraction per step in [0, 1), got {leakage!r}")
        for name, value in (("dead_zone", dead_zone), ("projection_radius", projection_radius)):
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"{name} must be finite and >= 0 (0 turns it off), got {value!r}")
        if normalisation is not None and not (
            len(normalisation) == 2 and all(math.isfinite(v) and v > 0.0 for v in normalisation)
        ):
            raise ValueError(f"normalisation must be None or two positive scales (e_0, e_dot_0), got {normalisation!r}")
        initial = _resolve_consequents(initial_consequents, network.n_rules)

        self._network = network
        self._critic = critic
        self._schedule = learning_rate
        self._sign = float(jacobian_sign)
        self._mode = learning_rate_mode
        self._dt = float(dt)
        self._output_scale = float(output_scale)
        self._update_order = update_order
        self._axis = axis
        self._initial: tuple[float, ...] = tuple(initial.ravel().tolist())

        # Precomputed, container-matched inputs of the compiled kernels (see _fastpath).
        self._n_error = len(network.inputs.error)
        self._n_rate = len(network.inputs.error_rate)
        self._mf = _fastpath.buffer(
            _fastpath.encode_partition(network.inputs.error)
            + _fastpath.encode_partition(network.inputs.error_rate)
        )
        self._w = _fastpath.buffer(self._initial)
        self._firing = _fastpath.buffer(np.zeros(network.n_rules))
        self._mu = _fastpath.buffer(np.zeros(self._n_error + self._n_rate))
        if isinstance(critic, PDCritic):
            self._k1, self._k2 = critic.gains.k1, critic.gains.k2
            self._critic_args: tuple[Any, ...] | None = None
        else:
            self._k1 = self._k2 = math.nan
            self._critic_args = critic.kernel_arguments()
        self._rates = learning_rate.rates
        self._breaks = learning_rate.breakpoints_s
        self._kappa = rate_factor(learning_rate_mode, self._dt)
        self._update_first = update_order is UpdateOrder.UPDATE_THEN_ACT
        self._last: tuple[float, float, float, float, float, float] | None = None
        self._diagnostics: StepDiagnostics | None = None
        self._leakage = float(leakage)
        self._dead_zone = float(dead_zone)
        self._projection_radius = float(projection_radius)
        self._normalisation = None if normalisation is None else (float(normalisation[0]), float(normalisation[1]))
        # The paper's path tests two flags and nothing else, so it stays bit for bit what it was.
        self._shaped = self._dead_zone > 0.0 or self._normalisation is not None
        self._regularised = self._leakage > 0.0 or self._projection_radius > 0.0
        self._seed = _fastpath.buffer(self._initial)  # read-only: the leakage target and projection centre

    # --- the hot path -----------------------------------------------------------------------

    def step(self, t: float, e: float, e_dot: float, adapt: bool = True) -> float:
        """Run one control step and learn from it; returns the control effort.

        Args:
            t: time, s (selects eta in the Table 7 schedule).
            e: error, reference minus output.
            e_dot: derivative of the error.
            adapt: False to act without learning this step (Eq. 18's update skipped; the leakage and
                projection still apply): the cascade freezes adaptation while the rotors saturate.

        Returns:
            output_scale * f (Eq. 10), computed before or after this step's update
            according to `update_order`.

        Raises:
            ValueError: if t, e or e_dot is not finite, or if no rule fires at (e, e_dot).
                The learned state is unchanged then.
        """
        if not (math.isfinite(t) and math.isfinite(e) and math.isfinite(e_dot)):
            raise ValueError(
                f"ACNFC.step needs finite inputs, got t={t!r}, e={e!r}, e_dot={e_dot!r}"
            )
        e = float(e)  # an int would make numba compile another specialisation
        e_dot = float(e_dot)
        eta = self._rates[bisect.bisect_right(self._breaks, t)]
        critic_args = self._critic_args
        if critic_args is None:
            r = self._k1 * e + self._k2 * e_dot
        else:
            r = _fastpath.fuzzy_critic_signal(e, e_dot, *critic_args)
            if r != r:
                self._last = self._diagnostics = None
                raise self._critic.no_rule_fires(e, e_dot)  # type: ignore[union-attr]
        if self._shaped:
            shaped = dead_zone(r, self._dead_zone)
            gain = self._sign * eta * self._kappa * shaped
            if self._normalisation is not None:
                gain = normalised_gain(gain, e, e_dot, self._normalisation)
        else:
            gain = self._sign * eta * self._kappa * r
        if not adapt:
            gain = 0.0
        f = _fastpath.tsk_step(
            e,
            e_dot,
            gain,
            self._update_first,
            self._mf,
            self._n_error,
            self._n_rate,
            self._w,
            self._firing,
            self._mu,
        )
        if f != f:
            self._last = self._diagnostics = None
            raise ValueError(
                f"no rule of the network fires at e={e!r}, e_dot={e_dot!r}: every membership of "
                f"{self._network.inputs.error.source} or {self._network.inputs.error_rate.source} "
                f"is 0 there"
            )
        if self._regularised:
            _fastpath.leak_and_project(self._w, self._seed, len(self._w), self._leakage, self._projection_radius)
        effort = self._output_scale * f
        self._last = (float(t), e, e_dot, r, eta, effort)
        self._diagnostics = None  # built on demand: the simulation need not pay for it
        return effort

    # --- state --------------------------------------------------------------------------------

    @property
    def diagnostics(self) -> StepDiagnostics | None:
        """What the last step did, or None before the first step and after `reset()`."""
        if self._last is None:
            return None
        if self._diagnostics is None:
            firing = np.array(self._firing)  # a copy: the buffer changes at the next step
            firing.flags.writeable = False
            t, e, e_dot, r, eta, effort = self._last
            # Positional, in field order: this runs once per step when a recorder reads it.
            self._diagnostics = StepDiagnostics(
                t, e, e_dot, r, eta, firing, math.sqrt(_fastpath.squared_norm(self._w, len(self._w))), effort
            )
        return self._diagnostics

    def learning_signals(self) -> tuple[float, float, float]:
        """(critic signal r, learning rate eta, consequent norm) of the last step, without building the
        full ``diagnostics`` (no firing-strength copy): what a recorder needs every step.

        Raises:
            ValueError: before the first step or after ``reset()``.
        """
        if self._last is None:
            raise ValueError("no step taken since the controller was built or reset")
        return self._last[3], self._last[4], math.sqrt(_fastpath.squared_norm(self._w, len(self._w)))

    @property
    def consequents(self) -> FloatArray:
        """A copy of the learned consequents, (n_rules, 3), columns (a, b, c)."""
        return np.array(self._w, dtype=np.float64).reshape(self.n_rules, 3)

    @property
    def initial_consequents(self) -> FloatArray:
        """A copy of the consequents `reset()` returns to, (n_rules, 3)."""
        return np.array(self._initial, dtype=np.float64).reshape(self.n_rules, 3)

    def reset(self) -> None:
        """Forget all learning: back to the initial consequents, no diagnostics."""
        self._w[:] = self._initial
        self._last = None
        self._diagnostics = None

    def copy(self) -> "ACNFC":
        """An independent controller with the same configuration, state and diagnostics."""
        twin = object.__new__(ACNFC)
        for name in ACNFC.__slots__:
            object.__setattr__(twin, name, getattr(self, name))
        # The mutable buffers must not be shared; the configuration is immutable and may be.
        twin._w = self._w.copy()
        twin._firing = self._firing.copy()
        twin._mu = self._mu.copy()
        if isinstance(self._critic, FuzzyCritic):
            twin._critic_args = self._critic.kernel_arguments()
        return twin

    def _configuration(self) -> tuple[Any, ...]:
        return (
            self._network,
            self._critic,
            self._schedule,
            self._sign,
            self._mode,
            self._dt,
            self._output_scale,
            self._update_order,
            self._axis,
            self._initial,
            self._leakage,
            self._dead_zone,
            self._projection_radius,
            self._normalisation,
        )

    def __eq__(self, other: object) -> bool:
        """Same configuration (including initial consequents) and equal learned consequents."""
        if not isinstance(other, ACNFC):
            return NotImplemented
        return self._configuration() == other._configuration() and np.array_equal(
            np.asarray(self._w), np.asarray(other._w)
        )

    __hash__ = None  # type: ignore[assignment]  # mutable: learning changes it

    def __repr__(self) -> str:
        critic = "PD" if isinstance(self._critic, PDCritic) else "fuzzy"
        axis = self._axis.name if self._axis is not None else None
        return (
            f"ACNFC(axis={axis}, critic={critic}, n_rules={self.n_rules}, "
            f"jacobian_sign={int(self._sign):+d}, mode={self._mode.name})"
        )

    # --- configuration (read-only) ------------------------------------------------------------

    @property
    def n_rules(self) -> int:
        """Number of TSK rules."""
        return self._network.n_rules

    @property
    def network(self) -> TSKNetwork:
        """The TSK structure."""
        return self._network

    @property
    def critic(self) -> PDCritic | FuzzyCritic:
        """The critic."""
        return self._critic

    @property
    def learning_rate(self) -> LearningRateSchedule:
        """The eta(t) schedule."""
        return self._schedule

    @property
    def jacobian_sign(self) -> int:
        """+1 or -1."""
        return int(self._sign)

    @property
    def learning_rate_mode(self) -> LearningRateMode:
        """Per sample or per second."""
        return self._mode

    @property
    def dt(self) -> float:
        """Control period, s."""
        return self._dt

    @property
    def output_scale(self) -> float:
        """effort = output_scale * f."""
        return self._output_scale

    @property
    def update_order(self) -> UpdateOrder:
        """Whether the effort uses the consequents before or after the step's update."""
        return self._update_order

    @property
    def axis(self) -> Axis | None:
        """The degree of freedom, if given."""
        return self._axis


def make_critic(
    axis: Axis, critic: Critic, *, mamdani: MamdaniOptions = MamdaniOptions()
) -> PDCritic | FuzzyCritic:
    """The paper's critic of one axis: PD with Table 3's gains or fuzzy with Tables 4-6."""
    if not isinstance(axis, Axis):
        raise ValueError(f"axis must be an Axis (Axis.X ... Axis.PSI), got {axis!r}")
    if critic is Critic.PD:
        return PDCritic(PD_CRITIC_GAINS[axis])
    if critic is Critic.FUZZY:
        return FuzzyCritic(FUZZY_CRITIC_TABLES[axis], mamdani)
    raise ValueError(f"critic must be Critic.PD or Critic.FUZZY, got {critic!r}")


def make_controller(
    axis: Axis,
    critic: Critic,
    *,
    initial_consequents: ConsequentInit = None,
    learning_rate_mode: LearningRateMode = LearningRateMode.PER_SAMPLE,
    dt: float = 0.01,
    output_scale: float = 1.0,
    update_order: UpdateOrder = UpdateOrder.ACT_THEN_UPDATE,
    mamdani: MamdaniOptions = MamdaniOptions(),
    learning_rate: LearningRateSchedule | None = None,
) -> ACNFC:
    """The paper's ACNFC for one axis, from Tables 2-7 and the Jacobian signs of section 2.2.

    Args:
        axis: the degree of freedom.
        critic: Critic.PD (Table 3) or Critic.FUZZY (Tables 4-6).
        initial_consequents: None (zeros), an (n_rules, 3) array or a callable such as
            `PDSeed(kp, kd)`; n_rules is 15 for PHI and THETA, 9 otherwise.
        learning_rate_mode, dt, output_scale, update_order: see `ACNFC`.
        mamdani: inference choices of the fuzzy critic (ignored for PD).
        learning_rate: replaces Table 7's schedule if given.

    Returns:
        A fresh controller.
    """
    chosen_critic = make_critic(axis, critic, mamdani=mamdani)
    return ACNFC(
        TSKNetwork(NETWORK_INPUTS[axis]),
        chosen_critic,
        LEARNING_RATES[axis] if learning_rate is None else learning_rate,
        jacobian_sign=JACOBIAN_SIGNS[axis],
        initial_consequents=initial_consequents,
        learning_rate_mode=learning_rate_mode,
        dt=dt,
        output_scale=output_scale,
        update_order=update_order,
        axis=axis,
    )
