"""Fig. 2's control structure: six ACNFCs in a cascade that turns position errors into U1..U4.

The x loop gives the pitch reference theta_d, the y loop the roll reference phi_d, the z loop U1, and the
phi, theta, psi loops U2, U3, U4 (Eq. 7 then gives the rotor speeds, outside this module).

The paper leaves open how the pieces meet (units, seeds, limits, how e_dot is obtained). Each such
choice is a field of ``CascadeOptions``; ``CascadeOptions()`` is the default this project measured to
reproduce Tables 8-10 best, ``CascadeOptions.literal()`` the most literal reading of the text, and
``CascadeOptions.robust()`` a variant that tolerates far stronger disturbances. docs/reproduction.md
gives the measurements behind every choice.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any

from acnfc.critics import Critic, MamdaniOptions
from acnfc.interface import Command, LearningDiagnostics, ReferenceLike
from acnfc.learning import LearningRateMode
from acnfc.tables import LEARNING_RATES, NETWORK_INPUTS, Axis
from acnfc.tsk import TSKNetwork
from models.params import QuadrotorParams
from models.validation import check_enum_fields
from models.state import State

if TYPE_CHECKING:
    from acnfc._fused import FusedCascade
    from acnfc.controller import ACNFC

__all__ = [
    "ACNFCCascade",
    "AttitudeOutput",
    "CascadeOptions",
    "ErrorRate",
    "LoopGains",
    "PositionOutput",
    "Seed",
    "ThrustOutput",
    "YJacobian",
]


class Seed(enum.Enum):
    """Initial TSK consequents (the paper does not state them)."""

    ZERO = "zero"  # a_i = b_i = c_i = 0: the networks start with no control at all
    POLE_PLACEMENT = "pole-placement"  # a_i = kp, b_i = kd, c_i = 0: each network starts as a PD law


class PositionOutput(enum.Enum):
    """What the x and y networks output."""

    ANGLE = "angle"  # theta_d and phi_d in rad, as Fig. 2 draws it (y Jacobian sign -1)
    ACCELERATION = "acceleration"  # a_x, a_y in m/s^2; theta_d = a_x / g, phi_d = -a_y / g


class ThrustOutput(enum.Enum):
    """What the z network outputs."""

    FORCE = "force"  # U1 in N directly
    ACCELERATION = "acceleration"  # a_z in m/s^2; U1 = m (g + a_z) / max(floor, cos phi cos theta)


class AttitudeOutput(enum.Enum):
    """What the phi, theta, psi networks output."""

    TORQUE = "torque"  # U2, U3, U4 in N m directly
    ANGULAR_ACCELERATION = "angular-acceleration"  # rad/s^2; U = I f (Table 1 inertia)


class ErrorRate(enum.Enum):
    """How each loop obtains e_dot."""

    ANALYTIC = "analytic"  # v_d - v for x, y, z; (reference change)/dt - Eq. 6 Euler rate for attitude
    FINITE_DIFFERENCE = "finite-difference"  # (e_k - e_{k-1}) / dt, 0 at the first step


class YJacobian(enum.Enum):
    """Which sign the y network's update uses (Eq. 17)."""

    PAPER = "paper"  # -1 always, as section 2.2 states
    CONSISTENT = "consistent"  # the sign of dy/df for the chosen output: -1 for ANGLE, +1 for ACCELERATION


@dataclass(frozen=True)
class LoopGains:
    """Natural frequency (rad/s) and damping of each loop, for the pole-placement seed.

    Each loop is treated as a double integrator (the linearised hover model: x'' = g theta,
    y'' = -g phi, z'' = U1/m - g, I phi'' = U2, ...); kp = omega^2 and kd = 2 zeta omega in acceleration
    units, converted to each network's output unit. The attitude loops are an order of magnitude faster
    than the position loops they serve, the usual separation for a cascade.
    """

    position: tuple[float, float] = field(default=(2.0, 0.7), metadata={
        "unit": "rad/s, 1", "help": "natural frequency and damping of the x and y loops"})
    altitude: tuple[float, float] = field(default=(9.0, 1.0), metadata={
        "unit": "rad/s, 1", "help": "natural frequency and damping of the z loop"})
    attitude: tuple[float, float] = field(default=(25.0, 0.9), metadata={
        "unit": "rad/s, 1", "help": "natural frequency and damping of the phi and theta loops"})
    yaw: tuple[float, float] = field(default=(8.0, 1.0), metadata={
        "unit": "rad/s, 1", "help": "natural frequency and damping of the psi loop"})

    def __post_init__(self) -> None:
        for name in ("position", "altitude", "attitude", "yaw"):
            omega, zeta = getattr(self, name)
            if not (math.isfinite(omega) and omega > 0.0 and math.isfinite(zeta) and zeta >= 0.0):
                raise ValueError(f"LoopGains.{name} needs omega > 0 and zeta >= 0, got {(omega, zeta)}")

    def pd(self, axis: Axis) -> tuple[float, float]:
        """(kp, kd) in acceleration units (1/s^2, 1/s) for one axis."""
        omega, zeta = {
            Axis.X: self.position, Axis.Y: self.position, Axis.Z: self.altitude,
            Axis.PHI: self.attitude, Axis.THETA: self.attitude, Axis.PSI: self.yaw,
        }[axis]
        return omega * omega, 2.0 * zeta * omega


@dataclass(frozen=True)
class CascadeOptions:
    """Every choice the paper leaves open in Fig. 2, as a named switch.

    The defaults are the measured best reproduction of Tables 8-10 (docs/reproduction.md).
    """

    seed: Seed = field(default=Seed.POLE_PLACEMENT, metadata={
        "help": "initial TSK consequents: zero, or each network starting as a pole-placed PD law"})
    position_output: PositionOutput = field(default=PositionOutput.ANGLE, metadata={
        "help": "what the x and y networks output: tilt angles (Fig. 2) or accelerations"})
    thrust_output: ThrustOutput = field(default=ThrustOutput.ACCELERATION, metadata={
        "help": "what the z network outputs: U1 in N, or an acceleration with gravity and tilt compensation"})
    attitude_output: AttitudeOutput = field(default=AttitudeOutput.TORQUE, metadata={
        "help": "what the phi, theta, psi networks output: torques, or angular accelerations scaled by I"})
    tilt_limit: float | None = field(default=1.0, metadata={
        "unit": "rad", "help": "clip on theta_d and phi_d; none: no limit"})
    thrust_tilt_floor: float = field(default=0.2, metadata={
        "unit": "", "help": "lower bound of cos(phi) cos(theta) in the U1 tilt compensation"})
    yaw_rotation: bool = field(default=False, metadata={"help": "rotate the x/y commands into the yaw frame"})
    reference_feedforward: bool = field(default=False, metadata={
        "help": "add the reference acceleration to the x, y, z commands"})
    position_learning: LearningRateMode = field(default=LearningRateMode.PER_SAMPLE, metadata={
        "help": "how Table 7's eta scales an update of the x, y, z networks"})
    attitude_learning: LearningRateMode = field(default=LearningRateMode.PER_SECOND, metadata={
        "help": "how Table 7's eta scales an update of the phi, theta, psi networks"})
    error_rate: ErrorRate = field(default=ErrorRate.ANALYTIC, metadata={
        "help": "how each loop obtains e_dot: from the reference and measured rates, or by finite difference"})
    y_jacobian: YJacobian = field(default=YJacobian.CONSISTENT, metadata={
        "help": "sign of the y network's Eq. 17 Jacobian: the paper's -1, or consistent with the output"})
    gains: LoopGains = field(default_factory=LoopGains, metadata={"help": "pole-placement seed of each loop"})
    mamdani: MamdaniOptions = field(default_factory=MamdaniOptions, metadata={
        "help": "the fuzzy critics' Mamdani inference"})

    def __post_init__(self) -> None:
        check_enum_fields(self)  # a string such as "acceleration" would take different branches in different places
        if not isinstance(self.gains, LoopGains):
            raise ValueError(f"CascadeOptions.gains must be a LoopGains, got {self.gains!r}")
        if not isinstance(self.mamdani, MamdaniOptions):
            raise ValueError(f"CascadeOptions.mamdani must be a MamdaniOptions, got {self.mamdani!r}")
        if self.tilt_limit is not None and not (0.0 < self.tilt_limit < math.pi / 2):
            raise ValueError(f"tilt_limit must be in (0, pi/2) rad or None, got {self.tilt_limit!r}")
        if not (0.0 < self.thrust_tilt_floor <= 1.0):
            raise ValueError(f"thrust_tilt_floor must be in (0, 1], got {self.thrust_tilt_floor!r}")

    @classmethod
    def literal(cls) -> CascadeOptions:
        """The most literal reading of section 2.2: zero consequents, outputs in rad, N and N m, no gravity
        feed-forward, no limits, per-sample learning everywhere, e_dot by finite difference, the paper's
        y sign. It diverges within a fraction of a second (docs/reproduction.md)."""
        return cls(
            seed=Seed.ZERO, position_output=PositionOutput.ANGLE, thrust_output=ThrustOutput.FORCE,
            attitude_output=AttitudeOutput.TORQUE, tilt_limit=None, reference_feedforward=False,
            position_learning=LearningRateMode.PER_SAMPLE, attitude_learning=LearningRateMode.PER_SAMPLE,
            error_rate=ErrorRate.FINITE_DIFFERENCE, y_jacobian=YJacobian.PAPER,
        )

    @classmethod
    def robust(cls) -> CascadeOptions:
        """The default with attitude networks in angular acceleration learning per sample: the attitude
        learning is then scaled by 1/I and negligible, and the cascade survives far stronger roll noise."""
        return cls(attitude_output=AttitudeOutput.ANGULAR_ACCELERATION,
                   attitude_learning=LearningRateMode.PER_SAMPLE)

    def replace(self, **changes: Any) -> CascadeOptions:
        """A copy with some fields changed (for sensitivity studies)."""
        return replace(self, **changes)


_AXES = (Axis.X, Axis.Y, Axis.Z, Axis.PHI, Axis.THETA, Axis.PSI)


class ACNFCCascade:
    """Six ACNFCs wired as in Fig. 2; implements ``acnfc.interface.Controller``.

    Args:
      critic: Critic.PD (Table 3) or Critic.FUZZY (Tables 4-6) for all six loops.
      options: the open choices (default: the measured reproduction).
      params: the vehicle the controller assumes (mass, inertia, gravity).
      control_period: s, the sample time (the paper's 0.01 s).
    """

    def __init__(
        self,
        critic: Critic,
        options: CascadeOptions | None = None,
        *,
        params: QuadrotorParams | None = None,
        control_period: float = 0.01,
    ) -> None:
        # Imported here, not at the top: the controllers load numba's kernels, and the CLIs import this module
        # for CascadeOptions alone (a --help must not start numba).
        from acnfc import _fused
        from acnfc.controller import ACNFC, PDSeed, make_critic

        if not isinstance(critic, Critic):
            raise ValueError(f"critic must be Critic.PD or Critic.FUZZY, got {critic!r}")
        if not (math.isfinite(control_period) and control_period > 0.0):
            raise ValueError(f"control_period must be a positive number of seconds, got {control_period!r}")
        self.critic = critic
        self.options = options if options is not None else CascadeOptions()
        self.params = params if params is not None else QuadrotorParams()
        self.control_period = float(control_period)
        self.name = f"acnfc-{critic.value}"
        o, p = self.options, self.params
        g = p.gravity

        # Unit of each network's output relative to "acceleration" (what the PD gains are in), and the
        # sign of d(output of the plant)/d(network output) that Eq. 17 uses.
        angle = o.position_output is PositionOutput.ANGLE
        self._scale = {
            Axis.X: 1.0 / g if angle else 1.0,
            Axis.Y: -1.0 / g if angle else 1.0,
            Axis.Z: p.mass if o.thrust_output is ThrustOutput.FORCE else 1.0,
            Axis.PHI: p.inertia_x if o.attitude_output is AttitudeOutput.TORQUE else 1.0,
            Axis.THETA: p.inertia_y if o.attitude_output is AttitudeOutput.TORQUE else 1.0,
            Axis.PSI: p.inertia_z if o.attitude_output is AttitudeOutput.TORQUE else 1.0,
        }
        y_sign = -1 if (o.y_jacobian is YJacobian.PAPER or angle) else 1
        self.loops: dict[Axis, ACNFC] = {}
        for axis in _AXES:
            kp, kd = o.gains.pd(axis)
            scale = self._scale[axis]
            seed = PDSeed(kp * scale, kd * scale) if o.seed is Seed.POLE_PLACEMENT else None
            attitude = axis in (Axis.PHI, Axis.THETA, Axis.PSI)
            self.loops[axis] = ACNFC(
                TSKNetwork(NETWORK_INPUTS[axis]),
                make_critic(axis, critic, mamdani=o.mamdani),
                LEARNING_RATES[axis],
                jacobian_sign=y_sign if axis is Axis.Y else 1,
                initial_consequents=seed,
                learning_rate_mode=o.attitude_learning if attitude else o.position_learning,
                dt=self.control_period,
                axis=axis,
            )
        self._ordered = tuple(self.loops[axis] for axis in _AXES)
        # The whole period as one compiled call (acnfc/_fused.py) when the kernel implements every option;
        # None: the interpreted path below, which stays the reference the fused kernel is tested against.
        self._fused: FusedCascade | None = _fused.build(self)
        self.reset()

    def reset(self) -> None:
        """Back to the initial consequents and no memory of earlier errors."""
        for loop in self._ordered:
            loop.reset()
        self._previous_error: list[float] | None = None  # x, y, z, phi, theta, psi at the last step
        self._previous_attitude_reference: tuple[float, float, float] | None = None
        if self._fused is not None:
            self._fused.reset()

    def step(self, t: float, state: State, reference: ReferenceLike) -> Command:
        """One control period of Fig. 2: position loops, then attitude loops; returns U1..U4."""
        if self._fused is not None:  # the same operations compiled into one call (acnfc/_fused.py)
            return self._fused.step(t, state, reference)
        # This runs every 10 ms of flight: the options are read once into locals, and the arithmetic is
        # plain floats (benchmarks/bench_spiral.py measures the whole loop).
        o, p = self.options, self.params
        dt, g = self.control_period, p.gravity
        (xd, yd, zd), (vxd, vyd, vzd), (axd, ayd, azd) = reference.position, reference.velocity, \
            reference.acceleration
        ex, ey, ez = xd - state.x, yd - state.y, zd - state.z
        finite_difference = o.error_rate is ErrorRate.FINITE_DIFFERENCE
        if finite_difference:
            ex_dot, ey_dot, ez_dot = self._differences((ex, ey, ez), 0)
        else:
            ex_dot, ey_dot, ez_dot = vxd - state.vx, vyd - state.vy, vzd - state.vz

        loop_x, loop_y, loop_z, loop_phi, loop_theta, loop_psi = self._ordered
        fx = loop_x.step(t, ex, ex_dot)
        fy = loop_y.step(t, ey, ey_dot)
        fz = loop_z.step(t, ez, ez_dot)

        # x and y outputs -> attitude references (theta_d from x, phi_d from y, as Fig. 2 draws).
        feedforward = o.reference_feedforward
        if o.position_output is PositionOutput.ACCELERATION:
            if feedforward:
                fx, fy = fx + axd, fy + ayd
            theta_d, phi_d = fx / g, -fy / g
        else:
            theta_d, phi_d = fx, fy
            if feedforward:
                theta_d, phi_d = theta_d + axd / g, phi_d - ayd / g
        if o.yaw_rotation:
            # Small-angle inverse of Eq. 3's yaw rotation: the commands are inertial, the tilts body-level.
            c, s = math.cos(state.psi), math.sin(state.psi)
            theta_d, phi_d = theta_d * c - phi_d * s, theta_d * s + phi_d * c
        limit = o.tilt_limit
        if limit is not None:
            theta_d = -limit if theta_d < -limit else (limit if theta_d > limit else theta_d)
            phi_d = -limit if phi_d < -limit else (limit if phi_d > limit else phi_d)
        psi_d = reference.yaw

        phi, theta = state.phi, state.theta
        cphi, sphi, ctheta = math.cos(phi), math.sin(phi), math.cos(theta)
        if o.thrust_output is ThrustOutput.ACCELERATION:
            if feedforward:
                fz += azd
            tilt = cphi * ctheta
            floor = o.thrust_tilt_floor
            u1 = p.mass * (g + fz) / (tilt if tilt > floor else floor)
        else:
            u1 = fz + (p.mass * azd if feedforward else 0.0)

        # Attitude loops. e = reference - measured Euler angle; e_dot from the reference's change over
        # the last period minus the Euler rates of Eq. 6 (what a rate gyro and Eq. 6 give), or by
        # finite difference of e.
        e_phi, e_theta, e_psi = phi_d - phi, theta_d - theta, psi_d - state.psi
        if finite_difference:
            e_phi_dot, e_theta_dot, e_psi_dot = self._differences((e_phi, e_theta, e_psi), 3)
        else:
            q, r = state.q, state.r
            ttheta = math.tan(theta)
            previous = self._previous_attitude_reference
            yaw_rate = reference.yaw_rate
            if previous is None:
                phi_d_rate = theta_d_rate = 0.0
            else:
                phi_d_rate, theta_d_rate = (phi_d - previous[0]) / dt, (theta_d - previous[1]) / dt
            e_phi_dot = phi_d_rate - (state.p + sphi * ttheta * q + cphi * ttheta * r)
            e_theta_dot = theta_d_rate - (cphi * q - sphi * r)
            e_psi_dot = yaw_rate - (sphi * q + cphi * r) / ctheta
        self._previous_attitude_reference = (phi_d, theta_d, psi_d)

        u2 = loop_phi.step(t, e_phi, e_phi_dot)
        u3 = loop_theta.step(t, e_theta, e_theta_dot)
        u4 = loop_psi.step(t, e_psi, e_psi_dot)
        if o.attitude_output is AttitudeOutput.ANGULAR_ACCELERATION:
            u2, u3, u4 = p.inertia_x * u2, p.inertia_y * u3, p.inertia_z * u4

        return Command((u1, u2, u3, u4), (phi_d, theta_d, psi_d), self._learning())

    def _differences(self, errors: tuple[float, float, float], offset: int) -> list[float]:
        previous = self._previous_error
        if previous is None:
            previous = self._previous_error = [math.nan] * 6
        rates = []
        for i, e in enumerate(errors):
            before = previous[offset + i]
            rates.append(0.0 if before != before else (e - before) / self.control_period)
            previous[offset + i] = e
        return rates

    def _learning(self) -> LearningDiagnostics:
        # zip(*) turns six (r, eta, norm) triples into the three per-axis tuples.
        critic_signal, learning_rate, consequent_norm = zip(*[loop.learning_signals() for loop in self._ordered])
        return LearningDiagnostics(critic_signal, learning_rate, consequent_norm)
