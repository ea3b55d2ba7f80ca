"""Incremental nonlinear dynamic inversion (INDI) of the acceleration and attitude loops.

E. J. J. Smeur, Q. P. Chu, G. C. H. E. de Croon, "Adaptive incremental nonlinear dynamic inversion for
attitude control of micro air vehicles", J. Guidance, Control, and Dynamics 39(3), 2016 (the inner loop);
E. Tal, S. Karaman, "Accurate tracking of aggressive quadrotor trajectories using incremental nonlinear
dynamic inversion and differential flatness", IEEE Trans. Control Systems Technology 29(3), 2021 (the
outer loop). Instead of inverting a model of the whole dynamics, INDI inverts only the input's effect
and takes everything else (gravity, drag, gyroscopic torques, mass and inertia errors, disturbances) from
the measured acceleration:

    angular:  M_c = M_f + J (nu - Wdot_f)              (Smeur et al., control effectiveness G = J^-1 in moments)
    linear:   F_c = F_f + m (a_ref - a_f)              (Tal & Karaman, written for the thrust vector in N)

where nu is the wanted angular acceleration, a_ref the wanted linear acceleration, Wdot_f and a_f the
measured accelerations and M_f, F_f the moments and thrust vector that produced them, all four through the
same low-pass filter H (the synchronisation both papers insist on: the increment is taken between an input
and the acceleration it caused, so both must carry the same filter lag). With the right J the loop from
nu to the achieved acceleration is the identity whatever H is, and disturbances are rejected through H;
with J_model = J / rho the increment still converges to nu when |1 - rho| |H| < 1, i.e. for any
0 < rho < 2 with a filter whose gain never exceeds 1 (a Butterworth). That is the method's robustness to
a wrong control effectiveness, and the test of its defining property.

Sensing assumption (stated, because ``models.State`` carries no accelerations): the controller estimates
both accelerations by differencing what it measures once per control period T, Wdot[k] = (W[k] - W[k-1])
/ T and a[k] = (v[k] - v[k-1]) / T. Under the plant's zero-order hold these are the mean accelerations over
the period k-1, during which the input of period k-1 acted, so the input samples are aligned one period
back: M[k-1] and F[k-1] = U1[k-1] (b3[k-1] + b3[k]) / 2 (the mean thrust direction over the period, to
second order). The inputs are the controls the rotors can realise: the command passed through Eq. 7, its
clipping to [0, Omega_max] and back (``RealisedControls``; INDI implementations feed back the actuators'
actual state, from an actuator model or measured rotor speeds, for the same reason: a clipped rotor must
not let the increment wind up), the yaw moment with the rotor-inertia
reaction of this plant (``linear_hover.yaw_reaction_ratio``), which plays the role of Smeur's G2 term.

Filter: ``ButterworthLowPass``, a second-order Butterworth low-pass discretised by the bilinear transform
with the cutoff prewarped (gain exactly 1/sqrt(2) at the cutoff, 1 at DC, 0 at Nyquist), cutoff
w_f = 30 rad/s (4.8 Hz; w_f T = 0.3, the rule every inner loop of these baselines uses). Both papers
low-pass the differentiated measurements and pass the inputs through the same filter; the cutoff sets how
fast disturbances are rejected and how much measurement noise enters, not the nominal response (above).

Gains: the law around the increments is the geometric controller's (Lee et al., acnfc/baselines/geometric.py)
written per unit of mass and inertia, because INDI makes each axis a double integrator:

    a_ref = x_d'' - k_x e_x - k_v e_v,   b3_d = F_c / |F_c|,   R_d, e_R, e_W as in geometric.py,
    nu = -k_R e_R - k_W e_W     (rad/s^2; W_d = (0, 0, psi_d'), as in geometric.py)

with (k_x, k_v, k_R, k_W) = the geometric controller's gains divided by m and Ix, so that roll and pitch,
linearised at hover, have the same quartic and the same poles as the geometric baseline. The default is
its delay design (``INDIGains.for_delay``: 45 deg of phase margin with 2 periods of delay, docs/robust.md):
1.43 s^-2, 1.69 s^-1, 74.0 s^-2, 12.2 s^-1, poles 1.43 and 7.17 rad/s with zeta = 1/sqrt(2); yaw (no
position coupling) s^2 + 12.2 s + 74.0: 8.6 rad/s, zeta = 0.71. The instant-loop design
(``INDIGains.pole_placement``: 25.0 s^-2, 7.07 s^-1, 1296 s^-2, 50.9 s^-1, poles 6 and 30 rad/s) tracks
tighter and diverged on every flight of the benchmark's 2-period delay and 30 ms rotor-lag cells. Tal & Karaman also feed the reference's jerk and snap
forward through differential flatness (W_d, W_d'): when the reference has a ``jerk`` (m/s^3), W_d includes
the rotation of the thrust direction it implies, m (j - (b3_d . j) b3_d) / |F_c| (Mellinger & Kumar's
h_w); without one (``sims.trajectory.Reference`` has none today) W_d is the yaw rate only. W_d' (snap) is
not fed forward. Limits as the geometric controller: F_c within 45 degrees of
the vertical, F_c,z >= 0.05 m g; the plant's mixer clips the rotors.

Mass enters only to scale the increment (m (a_ref - a_f)); a wrong mass is a wrong control effectiveness,
so INDI holds hover with zero steady error under a mass error, unlike the geometric law.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from acnfc.baselines.geometric import GeometricGains
from acnfc.baselines.linear_hover import YawReactionCompensator, yaw_reaction_ratio
from acnfc.interface import Command, ReferenceLike
from models.mixing import Mixer
from models.params import QuadrotorParams
from models.state import State

__all__ = ["ButterworthLowPass", "INDIController", "INDIGains", "AngularAccelerationINDI", "RealisedControls"]

Vector3 = tuple[float, float, float]


class ButterworthLowPass:
    """Second-order Butterworth low-pass, bilinear transform with prewarping, on several channels at once.

    H(s) = w^2 / (s^2 + sqrt(2) w s + w^2) with w = (2 / T) tan(w_c T / 2), mapped by s = (2/T)(z-1)/(z+1):

        H(z) = (b0 + b1 z^-1 + b2 z^-2) / (1 + a1 z^-1 + a2 z^-2),  K = tan(w_c T / 2),
        b0 = b2 = K^2 / n, b1 = 2 b0, a1 = 2 (K^2 - 1) / n, a2 = (1 - sqrt(2) K + K^2) / n,
        n = 1 + sqrt(2) K + K^2,

    run in transposed direct form II. ``reset(values)`` puts every channel at rest at ``values`` (the
    output equal to a constant input), so a filter started at the steady state does not ring.
    """

    def __init__(self, cutoff: float, period: float, channels: int) -> None:
        if not (math.isfinite(period) and period > 0.0):
            raise ValueError(f"filter period must be a positive number of seconds, got {period!r}")
        if not (math.isfinite(cutoff) and 0.0 < cutoff < math.pi / period):
            raise ValueError(f"filter cutoff must be in (0, pi / T) = (0, {math.pi / period:.4g}) rad/s, got {cutoff!r}")
        if not (isinstance(channels, int) and channels >= 1):
            raise ValueError(f"channels must be a whole number >= 1, got {channels!r}")
        k = math.tan(0.5 * cutoff * period)
        n = 1.0 + math.sqrt(2.0) * k + k * k
        self.cutoff = float(cutoff)
        self.period = float(period)
        self.b0 = k * k / n
        self.b1 = 2.0 * self.b0
        self.b2 = self.b0
        self.a1 = 2.0 * (k * k - 1.0) / n
        self.a2 = (1.0 - math.sqrt(2.0) * k + k * k) / n
        self.channels = channels
        self.reset((0.0,) * channels)

    def reset(self, values: tuple[float, ...]) -> None:
        """Every channel at rest at ``values`` (output = input = value)."""
        if len(values) != self.channels:
            raise ValueError(f"the filter has {self.channels} channels, got {len(values)} values")
        self._s2 = [(self.b2 - self.a2) * v for v in values]
        self._s1 = [(self.b1 - self.a1) * v + s2 for v, s2 in zip(values, self._s2)]

    def step(self, values: tuple[float, ...]) -> tuple[float, ...]:
        """One sample in per channel, one filtered sample out per channel."""
        b0, b1, b2, a1, a2 = self.b0, self.b1, self.b2, self.a1, self.a2
        s1, s2 = self._s1, self._s2
        out = []
        for i, x in enumerate(values):
            y = b0 * x + s1[i]
            s1[i] = b1 * x - a1 * y + s2[i]
            s2[i] = b2 * x - a2 * y
            out.append(y)
        return tuple(out)


class RealisedControls:
    """The (U1..U4) the rotors give for a command: Eq. 7 inverted, clipped to [0, Omega_max], Eq. 7 again.

    Equal to the command when no rotor saturates. The same clipping the plant's mixer does; a controller
    may compute it because it knows Eq. 7 and the rotor limit (``models.mixing``), not MuJoCo.
    """

    def __init__(self, params: QuadrotorParams) -> None:
        self._mixer = Mixer(params)
        self._rows = tuple(tuple(float(v) for v in row) for row in self._mixer.matrix)

    def __call__(self, controls: tuple[float, float, float, float]) -> tuple[float, float, float, float]:
        speeds, clipped = self._mixer.clipped_rotor_speeds(controls)
        if not clipped:
            return controls
        s1, s2, s3, s4 = (w * w for w in speeds)
        r1, r2, r3, r4 = self._rows
        return (r1[0] * s1 + r1[1] * s2 + r1[2] * s3 + r1[3] * s4, r2[0] * s1 + r2[1] * s2 + r2[2] * s3 + r2[3] * s4,
                r3[0] * s1 + r3[1] * s2 + r3[2] * s3 + r3[3] * s4, r4[0] * s1 + r4[1] * s2 + r4[2] * s3 + r4[3] * s4)


@dataclass(frozen=True)
class INDIGains:
    """The law around the increments (module docstring), per unit of mass and inertia."""

    position: float  # k_x, 1/s^2 (m/s^2 per m)
    velocity: float  # k_v, 1/s (m/s^2 per m/s)
    attitude: float  # k_R, 1/s^2 (rad/s^2 per unit of e_R)
    rate: float  # k_W, 1/s (rad/s^2 per rad/s)
    filter_cutoff: float = 30.0  # w_f, rad/s: second-order Butterworth on accelerations and inputs

    def __post_init__(self) -> None:
        for name in ("position", "velocity", "attitude", "rate", "filter_cutoff"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"INDI gain {name} must be a positive finite number, got {value!r}")

    @classmethod
    def pole_placement(cls, control_period: float, *, filter_cutoff_times_period: float = 0.3) -> INDIGains:
        """The geometric controller's pole-placed gains per unit mass and inertia; w_f T = 0.3 by default."""
        return cls._per_unit(GeometricGains.pole_placement, control_period, filter_cutoff_times_period)

    @classmethod
    def for_delay(cls, control_period: float, *, filter_cutoff_times_period: float = 0.3) -> INDIGains:
        """``GeometricGains.for_delay`` per unit mass and inertia (45 deg of phase margin at 2 periods of delay
        on the law's hover linearisation, docs/robust.md); the default since the benchmark's delay cells.

        With a right J the increments make each axis the double integrator the geometric law's
        linearisation assumes, so the geometric delay design's margins are the law's margins here; the
        filter's lag (w_f T = 0.3) is outside that model and is what the 2-period flights test.
        """
        return cls._per_unit(GeometricGains.for_delay, control_period, filter_cutoff_times_period)

    @classmethod
    def _per_unit(cls, design: Any, control_period: float, filter_cutoff_times_period: float) -> INDIGains:
        """A ``GeometricGains`` design (``pole_placement``, ``for_delay``) per unit mass and inertia."""
        if not (math.isfinite(filter_cutoff_times_period) and 0.0 < filter_cutoff_times_period < math.pi):
            raise ValueError(f"filter_cutoff_times_period (w_f T) must be in (0, pi), got {filter_cutoff_times_period!r}")
        # The per-unit coefficients do not depend on the vehicle: any params give the same ratios.
        unit = QuadrotorParams(mass=1.0, inertia_x=1.0, inertia_y=1.0, inertia_z=1.0)
        g = design(unit, control_period)
        return cls(position=g.position, velocity=g.velocity, attitude=g.attitude, rate=g.rate,
                   filter_cutoff=filter_cutoff_times_period / control_period)


class AngularAccelerationINDI:
    """Smeur et al.'s inner loop: the moments that give the wanted angular acceleration nu.

    ``moments(body_rates, nu)`` returns M_c = M_f + J (nu - Wdot_f) (module docstring); the caller reports
    the moments the rotors realised with ``applied(moments)`` before the next call.

    Args:
      inertia: (Ix, Iy, Iz) the loop assumes, kg m^2.
      period: control period T, s.
      cutoff: the Butterworth's cutoff w_f, rad/s.
    """

    def __init__(self, inertia: Vector3, period: float, cutoff: float) -> None:
        self.inertia = tuple(float(v) for v in inertia)
        self.period = float(period)
        self._filter = ButterworthLowPass(cutoff, period, 6)  # (Wdot_x, Wdot_y, Wdot_z, M_x, M_y, M_z)
        self.reset()

    def reset(self) -> None:
        """At rest: no previous rate, no moment applied, filter at zero."""
        self._filter.reset((0.0,) * 6)
        self._previous_rates: Vector3 | None = None
        self._applied: Vector3 = (0.0, 0.0, 0.0)
        self.measured_acceleration: Vector3 = (0.0, 0.0, 0.0)  # rad/s^2, unfiltered difference of the last call

    def applied(self, moments: Vector3) -> None:
        """The body moments (N m) that act over the coming period, for the next increment."""
        self._applied = moments

    def moments(self, body_rates: Vector3, nu: Vector3) -> Vector3:
        """M_c in N m for the wanted angular acceleration ``nu`` (rad/s^2) given the measured rates (rad/s)."""
        p, q, r = body_rates
        if self._previous_rates is None:
            raw = (0.0, 0.0, 0.0)
        else:
            p0, q0, r0 = self._previous_rates
            t = self.period
            raw = ((p - p0) / t, (q - q0) / t, (r - r0) / t)
        self._previous_rates = body_rates
        self.measured_acceleration = raw
        ax, ay, az, mx, my, mz = self._filter.step(raw + self._applied)
        jx, jy, jz = self.inertia
        return (mx + jx * (nu[0] - ax), my + jy * (nu[1] - ay), mz + jz * (nu[2] - az))


class INDIController:
    """INDI of the acceleration and attitude loops (module docstring) for the vehicle ``params``.

    Args:
      params: mass and inertia the increments are scaled with (Table 1 by default), and Eq. 7 for the
        realised controls.
      control_period: T in s.
      gains: default ``INDIGains.for_delay(control_period)`` (45 deg at 2 periods of delay);
        ``INDIGains.pole_placement(control_period)`` is the faster instant-loop design, which diverges there.
      max_tilt: largest angle between F_c and the vertical, rad (default 45 deg, as the geometric law).

    After each ``step``: ``angular_acceleration_command`` (nu, rad/s^2) and ``linear_acceleration_command``
    (a_ref, m/s^2) of that step; ``measured_angular_acceleration`` and ``measured_linear_acceleration``, the
    unfiltered differences it took (rad/s^2, m/s^2).
    """

    name = "indi"

    def __init__(self, params: QuadrotorParams | None = None, *, control_period: float = 0.01,
                 gains: INDIGains | None = None, max_tilt: float = math.radians(45.0)) -> None:
        if not (math.isfinite(control_period) and control_period > 0.0):
            raise ValueError(f"control_period must be a positive number of seconds, got {control_period!r}")
        if not (0.0 < max_tilt < math.pi / 2):
            raise ValueError(f"max_tilt must be in (0, pi/2) rad, got {max_tilt!r}")
        self.params = params if params is not None else QuadrotorParams()
        self.control_period = float(control_period)
        self.gains = gains if gains is not None else INDIGains.for_delay(self.control_period)
        self.max_tilt = float(max_tilt)
        self._tan_max_tilt = math.tan(self.max_tilt)
        self._min_vertical_force = 0.05 * self.params.mass * self.params.gravity
        self._realised = RealisedControls(self.params)
        self._reaction = yaw_reaction_ratio(self.params, self.control_period)
        self._yaw = YawReactionCompensator(self.params, self.control_period)
        self._inner = AngularAccelerationINDI(self.params.inertia, self.control_period, self.gains.filter_cutoff)
        self._outer_filter = ButterworthLowPass(self.gains.filter_cutoff, self.control_period, 6)  # (a, F)
        self.reset()

    def reset(self) -> None:
        """Back to hover: the rotors hold m g (as the plant starts), nothing measured yet."""
        self._yaw.reset()
        self._inner.reset()
        hover = self.params.mass * self.params.gravity
        self._outer_filter.reset((0.0, 0.0, 0.0, 0.0, 0.0, hover))
        self._previous_velocity: Vector3 | None = None
        self._previous_b3: Vector3 = (0.0, 0.0, 1.0)
        self._applied_thrust = hover
        self._previous_u4 = 0.0
        self.angular_acceleration_command: Vector3 = (0.0, 0.0, 0.0)
        self.linear_acceleration_command: Vector3 = (0.0, 0.0, 0.0)
        self.measured_linear_acceleration: Vector3 = (0.0, 0.0, 0.0)

    @property
    def measured_angular_acceleration(self) -> Vector3:
        """(W[k] - W[k-1]) / T of the last step, rad/s^2 (before filtering)."""
        return self._inner.measured_acceleration

    def step(self, t: float, state: State, reference: ReferenceLike) -> Command:
        """U1..U4 from the two increments (module docstring)."""
        m = self.params.mass
        g = self.gains
        period = self.control_period

        # R (Eq. 1).
        cf, sf = math.cos(state.phi), math.sin(state.phi)
        ct, st = math.cos(state.theta), math.sin(state.theta)
        cp, sp = math.cos(state.psi), math.sin(state.psi)
        r11, r12, r13 = ct * cp, sf * st * cp - cf * sp, cf * st * cp + sf * sp
        r21, r22, r23 = ct * sp, sf * st * sp + cf * cp, cf * st * sp - sf * cp
        r31, r32, r33 = -st, sf * ct, cf * ct

        # Outer increment: measured acceleration over the last period and the thrust vector that made it.
        velocity = (state.vx, state.vy, state.vz)
        if self._previous_velocity is None:
            raw_a = (0.0, 0.0, 0.0)
        else:
            v0 = self._previous_velocity
            raw_a = ((velocity[0] - v0[0]) / period, (velocity[1] - v0[1]) / period, (velocity[2] - v0[2]) / period)
        self._previous_velocity = velocity
        self.measured_linear_acceleration = raw_a
        b0 = self._previous_b3
        half_u1 = 0.5 * self._applied_thrust
        applied_force = (half_u1 * (b0[0] + r13), half_u1 * (b0[1] + r23), half_u1 * (b0[2] + r33))
        self._previous_b3 = (r13, r23, r33)
        axf, ayf, azf, fxf, fyf, fzf = self._outer_filter.step(raw_a + applied_force)

        (xd, yd, zd), (vxd, vyd, vzd), (axd, ayd, azd) = reference.position, reference.velocity, reference.acceleration
        a_ref = (axd - g.position * (state.x - xd) - g.velocity * (state.vx - vxd),
                 ayd - g.position * (state.y - yd) - g.velocity * (state.vy - vyd),
                 azd - g.position * (state.z - zd) - g.velocity * (state.vz - vzd))
        self.linear_acceleration_command = a_ref
        fx = fxf + m * (a_ref[0] - axf)
        fy = fyf + m * (a_ref[1] - ayf)
        fz = fzf + m * (a_ref[2] - azf)
        fz = max(fz, self._min_vertical_force)
        horizontal = math.hypot(fx, fy)
        horizontal_max = fz * self._tan_max_tilt
        if horizontal > horizontal_max:
            fx, fy = fx * horizontal_max / horizontal, fy * horizontal_max / horizontal
        thrust = fx * r13 + fy * r23 + fz * r33

        # R_d and the attitude errors, as in geometric.py.
        norm = math.sqrt(fx * fx + fy * fy + fz * fz)
        b3 = (fx / norm, fy / norm, fz / norm)
        c1 = (math.cos(reference.yaw), math.sin(reference.yaw), 0.0)
        b2 = _cross(b3, c1)
        n2 = math.sqrt(_dot(b2, b2))
        b2 = (b2[0] / n2, b2[1] / n2, b2[2] / n2)
        b1 = _cross(b2, b3)
        col1, col2, col3 = (r11, r21, r31), (r12, r22, r32), (r13, r23, r33)
        e12, e13 = _dot(b1, col2), _dot(b1, col3)
        e21, e23 = _dot(b2, col1), _dot(b2, col3)
        e31, e32 = _dot(b3, col1), _dot(b3, col2)
        er = (0.5 * (e32 - e23), 0.5 * (e13 - e31), 0.5 * (e21 - e12))
        # W_d (world frame): the yaw rate about b3_d and, when the reference carries a jerk, Tal & Karaman's
        # flatness feed-forward of the thrust direction's rotation, h = m (j - (b3_d . j) b3_d) / |F_c|,
        # W_d = (-h . b2_d) b1_d + (h . b1_d) b2_d. Then seen in the body frame (R^T R_d W_d).
        yaw_rate = reference.yaw_rate
        jerk = getattr(reference, "jerk", None)
        if jerk is None:
            w_world = (yaw_rate * b3[0], yaw_rate * b3[1], yaw_rate * b3[2])
        else:
            along = _dot(b3, jerk)
            scale = m / norm
            h = (scale * (jerk[0] - along * b3[0]), scale * (jerk[1] - along * b3[1]), scale * (jerk[2] - along * b3[2]))
            w1, w2 = -_dot(h, b2), _dot(h, b1)
            w_world = (w1 * b1[0] + w2 * b2[0] + yaw_rate * b3[0], w1 * b1[1] + w2 * b2[1] + yaw_rate * b3[1],
                       w1 * b1[2] + w2 * b2[2] + yaw_rate * b3[2])
        wd = (_dot(col1, w_world), _dot(col2, w_world), _dot(col3, w_world))
        nu = (-g.attitude * er[0] - g.rate * (state.p - wd[0]),
              -g.attitude * er[1] - g.rate * (state.q - wd[1]),
              -g.attitude * er[2] - g.rate * (state.r - wd[2]))
        self.angular_acceleration_command = nu

        # Inner increment.
        mx, my, mz = self._inner.moments((state.p, state.q, state.r), nu)
        u4 = self._yaw.u4(mz)
        controls = (thrust, mx, my, u4)

        # What the rotors will realise over the coming period, for the next increments.
        u1r, u2r, u3r, u4r = self._realised(controls)
        yaw_moment = u4r + self._reaction * (u4r - self._previous_u4)
        self._previous_u4 = u4r
        self._applied_thrust = u1r
        self._inner.applied((u2r, u3r, yaw_moment))
        return Command(controls=controls, attitude_reference=_euler_zyx(b1, b2, b3))


def _cross(a: Vector3, b: Vector3) -> Vector3:
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def _dot(a: Vector3, b: Vector3) -> float:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _euler_zyx(b1: Vector3, b2: Vector3, b3: Vector3) -> Vector3:
    """(phi, theta, psi) of Eq. 1 for the rotation with columns b1, b2, b3."""
    sin_theta = max(-1.0, min(1.0, -b1[2]))
    return (math.atan2(b2[2], b3[2]), math.asin(sin_theta), math.atan2(b1[1], b1[0]))
