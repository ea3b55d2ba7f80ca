"""The cascade's options: every choice the paper leaves open, as one frozen dataclass and its enums.

``CascadeOptions()`` is the reading this project measured to reproduce Tables 8-10 best,
``CascadeOptions.literal()`` the most literal reading of the text, ``CascadeOptions.robust()`` a variant that
tolerates far stronger disturbances and ``CascadeOptions.flight()`` the preset a practitioner would fly
(docs/reproduction.md, docs/robust.md). In a module of its own because both the interpreted cascade
(``acnfc.cascade``) and its compiled period (``acnfc.kernels.fused``) read them, and neither imports the other's
side.
"""

from __future__ import annotations

import enum
import functools
import math
from dataclasses import dataclass, field, fields, replace
from typing import Any

from acnfc.critics import MamdaniOptions
from acnfc.learning import LearningRateMode
from acnfc.tables import Axis
from models.validation import check_enum_fields

#: m/s^2: the flight preset's re-join bound (``CascadeOptions.rejoin``): 90 % of what its 45 deg tilt limit gives at
#: hover lift (g tan 45 deg), the rest left to the feedback.
REJOIN_ACCELERATION = 0.9 * 9.81 * math.tan(math.radians(45.0))

__all__ = ["AttitudeOutput", "CascadeOptions", "ErrorRate", "LoopGains", "NoiseFloor", "PositionOutput", "Seed",
           "ThrustOutput", "YJacobian"]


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

    @classmethod
    @functools.lru_cache(maxsize=16)  # ~3 s of bisections over loop margins; every flight builds a cascade
    def for_delay(
        cls,
        *,
        control_period: float = 0.01,
        delay: int = 2,
        phase_margin_deg: float = 45.0,
        attitude_reference_filter: float | None = 0.2,
        dampings: tuple[float, float, float, float] = (1.0, 1.0, 0.9, 1.0),
        separation: float = 5.0,
        gravity: float = 9.81,
    ) -> LoopGains:
        """The fastest seed gains that keep ``phase_margin_deg`` on every loop with ``delay`` periods between
        measurement and rotors (default: 45 deg at 2 periods, 20 ms).

        Each loop keeps its damping (``dampings``: position, altitude, attitude, yaw); its natural
        frequency is the largest for which the sampled loops (acnfc.baselines.linear_hover), delayed, keep
        the margin: x/y as the cascade broken at the acceleration command and at the attitude command
        (position at w_att / ``separation``, the other loop closed, with the ACNFC's attitude e_dot: the
        reference's rate through the first-order filter of time constant ``attitude_reference_filter``,
        minus the measured rate); z and yaw as delayed double integrators.
        """
        from acnfc.baselines.linear_hover import CascadeAxisGains, cascade_axis_loop, double_integrator_loop, \
            fastest_for_margin

        t, d, pm = control_period, delay, phase_margin_deg
        z_pos, z_alt, z_att, z_yaw = dampings

        def single(zeta: float):
            return lambda w: [(double_integrator_loop(w * w, 2.0 * zeta * w, period=t, delay=d), pm)]

        w_alt = fastest_for_margin(single(z_alt), t, low=0.5, high=0.6 / t)
        w_yaw = fastest_for_margin(single(z_yaw), t, low=0.5, high=0.6 / t)
        tau = attitude_reference_filter
        alpha = 0.0 if tau is None else tau / (tau + t)

        def cascade(w_att: float):
            w = w_att / separation
            gains = CascadeAxisGains(outer_kp=w * w, outer_kd=2.0 * z_pos * w, inner_kp=w_att * w_att,
                                     inner_kd=2.0 * z_att * w_att, reference_rate_weight=1.0,
                                     reference_rate_filter=alpha)
            return [(cascade_axis_loop(gains, period=t, delay=d, gravity=gravity, broken_at=where), pm)
                    for where in ("outer", "inner")]

        w_att = fastest_for_margin(cascade, t, low=0.5, high=0.6 / t)
        w_pos = w_att / separation
        return cls(position=(w_pos, z_pos), altitude=(w_alt, z_alt), attitude=(w_att, z_att), yaw=(w_yaw, z_yaw))

    def pd(self, axis: Axis) -> tuple[float, float]:
        """(kp, kd) in acceleration units (1/s^2, 1/s) for one axis."""
        omega, zeta = {
            Axis.X: self.position, Axis.Y: self.position, Axis.Z: self.altitude,
            Axis.PHI: self.attitude, Axis.THETA: self.attitude, Axis.PSI: self.yaw,
        }[axis]
        return omega * omega, 2.0 * zeta * omega


@dataclass(frozen=True)
class NoiseFloor:
    """The sensor noise the critic dead-zone is sized to (standard deviations of the measured state)."""

    position: float = field(default=0.01, metadata={"unit": "m", "help": "position noise std"})
    velocity: float = field(default=0.02, metadata={"unit": "m/s", "help": "velocity noise std"})
    attitude: float = field(default=0.005, metadata={"unit": "rad", "help": "attitude noise std"})
    rate: float = field(default=0.05, metadata={"unit": "rad/s", "help": "body-rate noise std"})

    def __post_init__(self) -> None:
        for name in ("position", "velocity", "attitude", "rate"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"NoiseFloor.{name} must be a non-negative standard deviation, got {value!r}")

    def of(self, axis: Axis) -> tuple[float, float]:
        """(std of e, std of e_dot) of one loop's inputs."""
        if axis in (Axis.X, Axis.Y, Axis.Z):
            return self.position, self.velocity
        return self.attitude, self.rate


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
    # --- robust adaptive control (docs/robust.md); every one off here, each on in ``flight()`` -----------------
    jerk_feedforward: bool = field(default=False, metadata={
        "help": "add the reference jerk's tilt rate (j / g) to the attitude e_dot"})
    attitude_reference_filter: float | None = field(default=None, metadata={
        "unit": "s", "help": "low-pass time constant on the attitude reference's differenced rate in e_dot (with "
                             "jerk_feedforward, on its feedback part only); none: plain difference"})
    leakage: float = field(default=0.0, metadata={
        "unit": "1/s", "help": "sigma-modification: consequents relax toward the seed at this rate; 0: off"})
    critic_dead_zone: float = field(default=0.0, metadata={
        "unit": "std", "help": "dead-zone half-width on r, in standard deviations of r under noise_floor; 0: off"})
    noise_floor: NoiseFloor = field(default_factory=NoiseFloor, metadata={
        "help": "the sensor noise critic_dead_zone is sized to"})
    consequent_bound: float = field(default=0.0, metadata={
        "unit": "", "help": "projection radius around the seed, as a fraction of the seed's norm; 0: off"})
    normalised_learning: bool = field(default=False, metadata={
        "help": "Eq. 18's gain divided by 1 + (e/e_0)^2 + (e_dot/e_dot_0)^2 (normalisation_scales)"})
    normalisation_scales: tuple[float, float, float, float] = field(default=(0.1, 0.5, 0.1, 1.0), metadata={
        "unit": "m, m/s, rad, rad/s", "help": "e_0 and e_dot_0 of the position loops, then of the attitude loops"})
    saturation_freeze: bool = field(default=False, metadata={
        "help": "no Eq. 18 update while the last U1..U4 needed a rotor outside its limits"})
    # --- precision (docs/robust.md, "Precision on the development set"); off here, each on in ``flight()`` -------
    # omit_default (sims.config.options.flatten): off, they fly what every flight flew before they existed, and the
    # committed digests of flights' flat forms (study definitions, the benchmark's test set) stay valid.
    exact_tilt: bool = field(default=False, metadata={
        "omit_default": True, "help": "the acceleration feed-forward's tilt from the exact inverse of Eq. 3 (theta = atan(a_x / (g + a_z)), "
                "phi = atan(-a_y cos theta / (g + a_z)), yaw frame, a the reference's) in place of its small-angle "
                "a / g, the feedback's tilt added as before; with jerk_feedforward its rate exact too"})
    drag_feedforward: bool = field(default=False, metadata={
        "omit_default": True, "help": "add Eq. 4's drag at the reference velocity (k_i v_i |v_i| / m, k_i = rho Cd A_i / 2) to the "
                "acceleration feed-forward, and its derivative to the jerk's"})
    tilt_acceleration_feedforward: bool = field(default=False, metadata={
        "omit_default": True, "help": "add I_x phi_d'' and I_y theta_d'' of the feed-forward tilt (its jerk rate differenced over one "
                "period: s / g about hover) to U2, U3 (Eq. 5's I p' = U2 at hover); needs jerk_feedforward"})
    # --- disturbance observers (docs/robust.md, "Disturbance observers on the development set"); off here -------
    acceleration_observer: float | None = field(default=None, metadata={
        "omit_default": True, "unit": "s",
        "help": "time constant of a first-order disturbance observer on the translational acceleration: the "
                "measured acceleration (differenced velocity) minus what the last U1 and the attitude give by Eq. 3 "
                "(the horizontal part with the measured lift, mass-free), low-passed and taken off the acceleration "
                "feed-forward; needs reference_feedforward; none: off"})
    moment_observer: float | None = field(default=None, metadata={
        "omit_default": True, "unit": "s",
        "help": "time constant of a first-order disturbance observer on the angular acceleration: the differenced "
                "body rates minus Eq. 5's (U2..U4 as the rotors can realise them, plus the inertia coupling), "
                "low-passed and its moment I d taken off U2..U4; none: off"})
    undelayed_moment_observer: float | None = field(default=None, metadata={
        "omit_default": True, "unit": "s",
        "help": "time constant of the roll and pitch moment observer while the controls act without delay "
                "(acnfc/delay_test.py: from the second period on, given up for good if within the first second the "
                "rates do not show the controls acting without delay); without moment_observer it does nothing; "
                "none: off"})
    undelayed_acceleration_observer: float | None = field(default=None, metadata={
        "omit_default": True, "unit": "s",
        "help": "time constant of the translational observer while the controls act without delay (the same "
                "test as undelayed_moment_observer's; without it, or without acceleration_observer, it does "
                "nothing); none: off"})
    body_feedforward: bool = field(default=False, metadata={
        "omit_default": True,
        "help": "the attitude feed-forward in the body frame (acnfc/body_feedforward.py), in place of "
                "tilt_acceleration_feedforward's: I w' of the reference's body rates w (Eq. 6 inverted at the "
                "feed-forward tilt, with its jerk tilt rates and the reference yaw rate; differenced and extrapolated "
                "half a period) in U2..U4, and Eq. 5's inertia coupling of those rates cancelled; nothing measured "
                "enters"})
    rejoin: float | None = field(default=None, metadata={
        "omit_default": True, "unit": "m/s^2",
        "help": "a re-join reference model (acnfc/rejoin.py) for flights that start off the reference: the loops "
                "track the reference plus an offset that starts at the vehicle's position and velocity error and "
                "returns to zero by a square-root (time-optimal) law, its acceleration and jerk fed forward; the "
                "value bounds the offset's horizontal acceleration; the loops' margins are unchanged, and a flight "
                "that starts on the reference flies as without it; none: off"})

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
        tau = self.attitude_reference_filter
        if tau is not None and not (math.isfinite(tau) and tau > 0.0):
            raise ValueError(f"attitude_reference_filter must be a positive time constant in s or None, got {tau!r}")
        for name in ("acceleration_observer", "moment_observer", "undelayed_moment_observer",
                     "undelayed_acceleration_observer"):
            tau = getattr(self, name)
            if tau is not None and not (isinstance(tau, (int, float)) and math.isfinite(tau) and tau > 0.0):
                raise ValueError(f"{name} must be a positive time constant in s or None, got {tau!r}")
        bound = self.rejoin
        if bound is not None and not (isinstance(bound, (int, float)) and math.isfinite(bound) and bound > 0.0):
            raise ValueError(f"rejoin must be a positive acceleration bound in m/s^2 or None, got {bound!r}")
        for name in ("leakage", "critic_dead_zone", "consequent_bound"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"{name} must be finite and >= 0 (0 turns it off), got {value!r}")
        if len(self.normalisation_scales) != 4 or not all(
                math.isfinite(v) and v > 0.0 for v in self.normalisation_scales):
            raise ValueError(f"normalisation_scales needs four positive scales (e_0, e_dot_0 for position, then "
                             f"for attitude), got {self.normalisation_scales!r}")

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

    @classmethod
    def flight(cls) -> CascadeOptions:
        """The preset to fly (docs/robust.md): the reproduction default plus every robust switch on.

        Angle outputs for x/y and torque for the attitude loops as in the default; tilt references limited
        to 45 deg, the baselines' limit (PX4's MPC_TILTMAX_AIR; at the default 1 rad, 2 of 10 spiral flights
        with every effect combined diverged in the first 1.4 s, at 0.9 rad none); U1's tilt compensation
        1 / (cos phi cos theta) capped at 1 / cos 45 deg (``thrust_tilt_floor``: a roll overshooting the
        limit otherwise asks for up to 5 times the thrust, saturates all four rotors and loses roll authority;
        measured: 1 of 30 benchmark spirals with a 30 ms rotor lag rolled past 80 deg at 1.2 s per critic,
        none with the cap); the x/y commands rotated
        into the yaw frame (a gust or a saturated start can turn the vehicle: measured, without it 1 of 20
        combined-effect spiral flights diverged after the yaw reached -2.7 rad); acceleration feed-forward
        and the jerk's tilt rate; e_dot of the attitude loops from the gyros and the attitude reference's
        rate (its feedback part) filtered with 0.2 s; seed gains for 45 deg of phase margin at 2 periods of delay
        (``LoopGains.for_delay``); leakage 0.2 /s toward the seed; a dead-zone of 2 noise-floor standard
        deviations on r; the consequents kept within 50 % of the seed's norm of it; normalised learning;
        adaptation frozen while the commanded U1..U4 would saturate a rotor; and the feed-forward made
        model-exact: the tilt from the exact inverse of Eq. 3 (``exact_tilt``), Eq. 4's drag at the reference
        velocity (``drag_feedforward``) and the feed-forward tilt's angular acceleration in U2, U3
        (``tilt_acceleration_feedforward``). These three were measured on the development set only: on the
        nominal circle, figure-eight and minimum-snap path with the tuned fuzzy critic, together, 24-55 times
        more accurate (15.96 / 8.11 / 7.63 mm to 0.67 / 0.21 / 0.14 mm); every other dev cell as accurate or
        more, but for rotor-loss-30's flights, lost either way (-0.3 to +3.9 %); no new divergence
        (docs/robust.md, "Precision on the development set"). Then the two disturbance observers
        (``acceleration_observer`` 0.1 s, ``moment_observer`` 0.05 s: first-order low-passes of the measured
        minus the modelled translational and angular acceleration, taken off the feed-forward and off U2..U4),
        chosen and measured on the development set only (docs/robust.md, "Disturbance observers on the
        development set"): faster moment observers (0.03, 0.02 s) or a faster translational one (0.05 s)
        diverged on the mismatch+30, nominal or delay-3 flights (or nearly, 0.32 m). With them, the tuned fuzzy
        critic on the dev cells: mismatch +-30 % and the 20 g payload 8-11 times more accurate, roll-moment noise
        4.5-5.6, gusts 2.1-2.4, delay and lag 1.2-3.3; rotor-loss-30 and the off-centre payload from metres (or
        lost) to 13-25 mm; the sensor-noise cells 7-11 % and the spiral up to 17 % (delay-3) less accurate;
        nominal unchanged; 0 of 764 flights diverged (3 before). Then the re-join reference model
        (``rejoin``, ``REJOIN_ACCELERATION``; acnfc/rejoin.py) for flights that start off the reference, chosen
        and measured on the development set only (docs/robust.md, "A re-join model for the catch-up"). Then
        the attitude feed-forward in the body frame (``body_feedforward``; acnfc/body_feedforward.py), measured on
        the development set only (docs/robust.md, "The attitude feed-forward in the body frame"). Then faster
        observers where the controls act without delay (``undelayed_moment_observer`` 0.01 s for roll and pitch,
        ``undelayed_acceleration_observer`` 0.05 s; acnfc/delay_test.py's test gives them up within the first
        second wherever a delay or a rotor lag shows), chosen and measured on the development set only
        (docs/robust.md, "Faster observers where the controls act without delay").
        """
        return cls(
            tilt_limit=math.radians(45.0), thrust_tilt_floor=math.cos(math.radians(45.0)), yaw_rotation=True,
            reference_feedforward=True, jerk_feedforward=True, attitude_reference_filter=0.2,
            gains=LoopGains.for_delay(attitude_reference_filter=0.2), leakage=0.2, critic_dead_zone=2.0,
            consequent_bound=0.5, normalised_learning=True, saturation_freeze=True,
            exact_tilt=True, drag_feedforward=True, tilt_acceleration_feedforward=True,
            acceleration_observer=0.1, moment_observer=0.05, rejoin=REJOIN_ACCELERATION, body_feedforward=True,
            undelayed_moment_observer=0.01, undelayed_acceleration_observer=0.05,
        )

    def without(self, name: str) -> CascadeOptions:
        """A copy with the field ``name`` back at its ``CascadeOptions()`` value (the ablation of one switch)."""
        defaults = {f.name: f for f in fields(self)}
        if name not in defaults:
            raise ValueError(f"CascadeOptions has no field {name!r}; fields: {', '.join(defaults)}")
        return replace(self, **{name: getattr(CascadeOptions(), name)})

    def replace(self, **changes: Any) -> CascadeOptions:
        """A copy with some fields changed (for sensitivity studies)."""
        return replace(self, **changes)
