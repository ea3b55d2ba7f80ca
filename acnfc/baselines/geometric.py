"""Geometric tracking control on SE(3) (Lee, Leok and McClamroch, 2010), with the reference's feed-forward.

T. Lee, M. Leok, N. H. McClamroch, "Geometric tracking control of a quadrotor UAV on SE(3)", 49th IEEE
Conference on Decision and Control, 2010, pp. 5420-5425 (arXiv:1003.2005). The controller of RotorPy's
``SE3Control``, of the Crazyflie firmware's Mellinger/Lee controllers and of PX4-style geometric stacks.
Written here for z up (the paper's e3 points down, so its thrust -f R e3 becomes +f R e3):

    e_x = x - x_d,  e_v = v - v_d                                                   (paper Eq. 6, 7)
    F = -k_x e_x - k_v e_v + m g e3 + m x_d''          (desired thrust vector, feed-forward m x_d'')
    f = F . R e3                                                                   (paper Eq. 15)
    b3_d = F / |F|,  b2_d = b3_d x b1_c / |b3_d x b1_c|,  R_d = [b2_d x b3_d, b2_d, b3_d]   (Eq. 12-14)
    e_R = (R_d^T R - R^T R_d)^v / 2,  e_W = W - R^T R_d W_d                            (Eq. 10, 11)
    M = -k_R e_R - k_W e_W + W x J W - J (W^ R^T R_d W_d - R^T R_d W_d')               (Eq. 16)

with b1_c = (cos psi_d, sin psi_d, 0). The reference gives position, velocity, acceleration and yaw, not jerk
or snap, so W_d and W_d' cannot be formed from the derivatives of R_d; as in RotorPy's SE3Control they
are W_d = (0, 0, psi_d') and W_d' = 0. A reference that carries a ``jerk`` (m/s^3) adds the rate at which
the feed-forward turns b3_d, b3_d' = (I - b3_d b3_d^T) m x_d^(3) / |F|, as W_d's x and y components
(-b2_d . b3_d', b1_d . b3_d'), except while the tilt limit is active; W_d' stays 0. With the delay design's
slower attitude loop (``GeometricGains.for_delay``) that term keeps the attitude from lagging a turning
thrust vector. On Eq. 20's spiral R_d turns at about 0.12 rad/s, so what is
dropped is small against the attitude loop's 30 rad/s.

Gains: the paper's numerical example (Section V) flies m = 4.34 kg, J = diag(0.0820, 0.0845, 0.1377) kg m^2
with k_x = 16 m, k_v = 5.6 m, k_R = 8.81, k_W = 2.54 (``PAPER_EXAMPLE``). Scaled to this vehicle with the
same closed-loop time constants (``GeometricGains.scaled_from_paper``: k_x / m = 16 s^-2, k_v / m = 5.6 s^-1,
k_R / Ix = 107 s^-2, k_W / Ix = 31 s^-1) they do not fly it: linearised at hover, the roll (or pitch) axis of
the law is the quartic

    s^4 + (k_W/J) s^3 + (k_R/J) s^2 + (k_R/J)(k_v/m) s + (k_R/J)(k_x/m),

whose Routh condition a3 a2 a1 > a1^2 + a3^2 a0 fails by 0.5 % (the attitude loop's slow pole, -4.1 rad/s,
sits on the position loop's 4 rad/s), and the 10 ms hold tips it into a growing 0.8 Hz roll oscillation
(tests/test_baselines.py shows both). The default gains (``GeometricGains.pole_placement``) keep the
paper's law and choose its four scalar gains so that this quartic has the poles the PID's cascade uses:
a position pair at w_pos = 6 rad/s and an attitude pair at w_att = 30 rad/s (w_att T = 0.3, w_pos =
w_att / 5, see acnfc/baselines/pid.py), both with zeta = 1/sqrt(2). Matching coefficients gives
k_W/J = 2 zeta (w_pos + w_att), k_R/J = w_pos^2 + w_att^2 + 4 zeta^2 w_pos w_att, and k_v, k_x from the
last two. Nothing was tuned on the spiral.

Limits: Lee et al. bound nothing. Eq. 20's spiral starts 5.1 m/s ahead of a vehicle at rest, and the
unbounded law asks for a 75 degree tilt at t = 0 and rolls past the 80 degree divergence limit within
0.1 s. As PX4 and the Crazyflie firmware do, F is limited to 45 degrees from the vertical (PX4's
MPC_TILTMAX_AIR default, the PID's limit too) with its vertical part kept, and F_z >= 0.05 m g. The
controller does not limit U1..U4 further: the plant's mixer clips the rotor speeds. U4 goes
through ``YawReactionCompensator`` so that U4 plus the rotor-inertia reaction of Eq. 5 gives the yaw
moment M_z the law asks for (a property of this plant, not of the control law).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

from acnfc.baselines.linear_hover import (
    DESIGN_DELAY,
    DESIGN_PHASE_MARGIN_DEG,
    CascadeAxisGains,
    YawReactionCompensator,
    cascade_axis_loop,
    double_integrator_loop,
    fastest_for_margin,
)
from acnfc.interface import Command, ReferenceLike
from models.params import QuadrotorParams
from models.state import State

__all__ = ["GeometricController", "GeometricGains", "PAPER_EXAMPLE"]


@dataclass(frozen=True)
class GeometricGains:
    """The four scalar gains of Lee et al. (2010), Eq. 15-16, in this vehicle's units."""

    position: float  # k_x, N/m
    velocity: float  # k_v, N/(m/s)
    attitude: float  # k_R, N m (per unit of e_R, which is sin-like, dimensionless)
    rate: float  # k_W, N m/(rad/s)

    def __post_init__(self) -> None:
        for name in ("position", "velocity", "attitude", "rate"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"geometric gain {name} must be a positive finite number, got {value!r}")

    @classmethod
    def scaled_from_paper(cls, params: QuadrotorParams) -> GeometricGains:
        """The paper's Section V gains with the same closed-loop time constants on this vehicle (module doc)."""
        paper = PAPER_EXAMPLE
        mass_ratio = params.mass / paper.mass
        inertia_ratio = params.inertia_x / paper.inertia_x
        return cls(position=paper.gains.position * mass_ratio, velocity=paper.gains.velocity * mass_ratio,
                   attitude=paper.gains.attitude * inertia_ratio, rate=paper.gains.rate * inertia_ratio)

    @classmethod
    def pole_placement(
        cls,
        params: QuadrotorParams,
        control_period: float,
        *,
        attitude_pole_times_period: float = 0.3,
        separation: float = 5.0,
        damping: float = math.sqrt(0.5),
    ) -> GeometricGains:
        """Gains that put the roll/pitch quartic's poles at two pairs (w_pos, zeta), (w_att, zeta) (module doc).

        J is the roll inertia Ix (Iy = Ix for Table 1). The yaw axis, with the same scalar gains as in the
        paper, gets k_R / Iz and k_W / Iz: 25.6 rad/s with zeta = 0.5 for Table 1 (Iz = 1.97 Ix).
        """
        if not (math.isfinite(control_period) and control_period > 0.0):
            raise ValueError(f"control_period must be a positive number of seconds, got {control_period!r}")
        if not (math.isfinite(attitude_pole_times_period) and 0.0 < attitude_pole_times_period < 2.0):
            raise ValueError(f"attitude_pole_times_period (w T) must be in (0, 2), got {attitude_pole_times_period!r}")
        if not (math.isfinite(separation) and separation >= 1.0):
            raise ValueError(f"separation (attitude / position bandwidth) must be >= 1, got {separation!r}")
        if not (math.isfinite(damping) and damping > 0.0):
            raise ValueError(f"damping must be a positive number, got {damping!r}")
        w_att = attitude_pole_times_period / control_period
        w_pos = w_att / separation
        z = damping
        rate_per_j = 2.0 * z * (w_pos + w_att)  # a3
        attitude_per_j = w_pos**2 + w_att**2 + 4.0 * z * z * w_pos * w_att  # a2
        a1 = 2.0 * z * w_pos * w_att * (w_pos + w_att)
        a0 = (w_pos * w_att) ** 2
        j, m = params.inertia_x, params.mass
        return cls(position=m * a0 / attitude_per_j, velocity=m * a1 / attitude_per_j,
                   attitude=j * attitude_per_j, rate=j * rate_per_j)

    @classmethod
    @functools.lru_cache(maxsize=32)
    def for_delay(
        cls,
        params: QuadrotorParams,
        control_period: float,
        *,
        delay: int = DESIGN_DELAY,
        phase_margin_deg: float = DESIGN_PHASE_MARGIN_DEG,
        separation: float = 5.0,
        damping: float = math.sqrt(0.5),
    ) -> GeometricGains:
        """``pole_placement`` at the fastest w_att that keeps ``phase_margin_deg`` on every loop with ``delay``
        periods of latency (default 45 deg at 2 periods, 20 ms).

        Linearised at hover the law is a PD cascade: a = -(k_x/m) e_x - (k_v/m) e_v, theta_d = a / g, and
        alpha = -(k_R/J)(theta - theta_d) - (k_W/J) omega; z is the PD (k_x/m, k_v/m) alone. The margins are
        checked on those sampled loops (``linear_hover.cascade_axis_loop``), broken at the attitude and at the
        acceleration command. Yaw shares k_R and k_W (over Iz, the law's structure) and is not part of the
        search: it keeps 41 deg at 2 periods (``python -m sims.experiments.reports.robust --margins``).
        """
        w_att = _delay_bandwidth(float(control_period), int(delay), float(phase_margin_deg), float(separation),
                                 float(damping), float(params.gravity))
        return cls.pole_placement(params, control_period, attitude_pole_times_period=w_att * control_period,
                                  separation=separation, damping=damping)

    def roll_characteristic_polynomial(self, params: QuadrotorParams) -> tuple[float, float, float, float, float]:
        """Coefficients (1, a3, a2, a1, a0) of the roll axis's closed loop linearised at hover (module doc)."""
        a = self.attitude / params.inertia_x
        return (1.0, self.rate / params.inertia_x, a, a * self.velocity / params.mass,
                a * self.position / params.mass)


@functools.lru_cache(maxsize=32)  # ~0.4 s of bisection over loop margins; flights build controllers
def _delay_bandwidth(control_period: float, delay: int, phase_margin_deg: float, separation: float,
                     damping: float, gravity: float) -> float:
    """``GeometricGains.for_delay``'s w_att in rad/s. The linearised loops depend on the gains only through
    k_x/m, k_v/m, k_R/J and k_W/J, which ``pole_placement`` makes functions of the poles alone, so the
    bandwidth depends on neither mass nor inertia: one bisection serves every vehicle a benchmark assumes
    (its mismatch cells draw a vehicle per flight)."""
    z = damping

    def loops(w_att: float) -> list:
        # pole_placement's per-mass and per-inertia gains, as the loops see them (its closed forms, with its
        # rounding of w T / T)
        w_att = (w_att * control_period) / control_period
        w_pos = w_att / separation
        rate_per_j = 2.0 * z * (w_pos + w_att)
        attitude_per_j = w_pos**2 + w_att**2 + 4.0 * z * z * w_pos * w_att
        a1 = 2.0 * z * w_pos * w_att * (w_pos + w_att)
        a0 = (w_pos * w_att) ** 2
        kx, kv = a0 / attitude_per_j, a1 / attitude_per_j
        gains = CascadeAxisGains(outer_kp=kx, outer_kd=kv, inner_kp=attitude_per_j, inner_kd=rate_per_j)
        return [(cascade_axis_loop(gains, period=control_period, delay=delay, gravity=gravity, broken_at=where),
                 phase_margin_deg) for where in ("inner", "outer")] + [
            (double_integrator_loop(kx, kv, period=control_period, delay=delay), phase_margin_deg)]

    return fastest_for_margin(loops, control_period, low=0.5, high=0.6 / control_period)


@dataclass(frozen=True)
class _PaperExample:
    """Lee, Leok and McClamroch (2010), Section V: the vehicle and the gains of the numerical example."""

    mass: float  # kg
    inertia_x: float  # kg m^2
    gains: GeometricGains


#: The published example: m = 4.34 kg, Jxx = 0.0820 kg m^2, k_x = 16 m, k_v = 5.6 m, k_R = 8.81, k_W = 2.54.
PAPER_EXAMPLE = _PaperExample(mass=4.34, inertia_x=0.0820,
                              gains=GeometricGains(position=16.0 * 4.34, velocity=5.6 * 4.34,
                                                   attitude=8.81, rate=2.54))


class GeometricController:
    """Lee et al.'s SE(3) tracking controller (module docstring) for the vehicle ``params``.

    Args:
      params: mass and inertia used in the law (Table 1 by default).
      control_period: T in s, for the default gains and the yaw-reaction compensation.
      gains: default ``GeometricGains.for_delay(params, control_period)`` (45 deg of phase margin at 2 periods
        of delay); ``GeometricGains.pole_placement(params, control_period)`` is the faster instant-loop design.
      max_tilt: largest angle in rad between the desired thrust vector F and the vertical (default 45 deg).
      name: what the controller is called in results (``acnfc.baselines.make_baseline`` passes the design's name).
    """

    def __init__(self, params: QuadrotorParams | None = None, *, control_period: float = 0.01,
                 gains: GeometricGains | None = None, max_tilt: float = math.radians(45.0),
                 name: str = "geometric") -> None:
        self.name = name
        if not (math.isfinite(control_period) and control_period > 0.0):
            raise ValueError(f"control_period must be a positive number of seconds, got {control_period!r}")
        self.params = params if params is not None else QuadrotorParams()
        self.control_period = float(control_period)
        self.gains = gains if gains is not None else GeometricGains.for_delay(self.params, self.control_period)
        if not (0.0 < max_tilt < math.pi / 2):
            raise ValueError(f"max_tilt must be in (0, pi/2) rad, got {max_tilt!r}")
        self.max_tilt = float(max_tilt)
        self._tan_max_tilt = math.tan(self.max_tilt)
        self._min_vertical_force = 0.05 * self.params.mass * self.params.gravity
        self._yaw = YawReactionCompensator(self.params, self.control_period)

    def reset(self) -> None:
        """The law has no memory; only the yaw-reaction compensator is reset."""
        self._yaw.reset()

    def step(self, t: float, state: State, reference: ReferenceLike) -> Command:
        """U1..U4 from Eqs. 15-16 of Lee et al. (module docstring); plain-float 3x3 algebra for speed."""
        m, g = self.params.mass, self.params.gravity
        jx, jy, jz = self.params.inertia
        kx, kv, kr, kw = self.gains.position, self.gains.velocity, self.gains.attitude, self.gains.rate
        (xd, yd, zd), (vxd, vyd, vzd), (axd, ayd, azd) = reference.position, reference.velocity, reference.acceleration

        # Desired thrust vector F (inertial, N).
        fx = -kx * (state.x - xd) - kv * (state.vx - vxd) + m * axd
        fy = -kx * (state.y - yd) - kv * (state.vy - vyd) + m * ayd
        fz = -kx * (state.z - zd) - kv * (state.vz - vzd) + m * (g + azd)
        # Tilt limit on the desired thrust vector (see the module docstring), keeping its vertical part.
        limited = fz < self._min_vertical_force
        fz = max(fz, self._min_vertical_force)
        horizontal = math.hypot(fx, fy)
        horizontal_max = fz * self._tan_max_tilt
        if horizontal > horizontal_max:
            limited = True
            fx, fy = fx * horizontal_max / horizontal, fy * horizontal_max / horizontal

        # R (Eq. 1), columns r_1, r_2, r_3.
        cf, sf = math.cos(state.phi), math.sin(state.phi)
        ct, st = math.cos(state.theta), math.sin(state.theta)
        cp, sp = math.cos(state.psi), math.sin(state.psi)
        r11, r12, r13 = ct * cp, sf * st * cp - cf * sp, cf * st * cp + sf * sp
        r21, r22, r23 = ct * sp, sf * st * sp + cf * cp, cf * st * sp - sf * cp
        r31, r32, r33 = -st, sf * ct, cf * ct
        thrust = fx * r13 + fy * r23 + fz * r33  # f = F . R e3

        # R_d from b3_d = F / |F| and the yaw direction b1_c.
        norm = math.sqrt(fx * fx + fy * fy + fz * fz)
        if norm < 1e-12:  # free fall commanded: keep the current attitude as the desired one
            b3 = (r13, r23, r33)
        else:
            b3 = (fx / norm, fy / norm, fz / norm)
        psi_d = reference.yaw
        c1 = (math.cos(psi_d), math.sin(psi_d), 0.0)
        b2 = _cross(b3, c1)
        n2 = math.sqrt(b2[0] * b2[0] + b2[1] * b2[1] + b2[2] * b2[2])
        b2 = (b2[0] / n2, b2[1] / n2, b2[2] / n2)
        b1 = _cross(b2, b3)

        # e_R = vee(R_d^T R - R^T R_d) / 2. With E = R_d^T R, vee(E - E^T) = (E32 - E23, E13 - E31, E21 - E12).
        col1, col2, col3 = (r11, r21, r31), (r12, r22, r32), (r13, r23, r33)
        e12, e13 = _dot(b1, col2), _dot(b1, col3)
        e21, e23 = _dot(b2, col1), _dot(b2, col3)
        e31, e32 = _dot(b3, col1), _dot(b3, col2)
        er = (0.5 * (e32 - e23), 0.5 * (e13 - e31), 0.5 * (e21 - e12))

        # W_d = (0, 0, psi_d') in the desired frame, seen in the body frame: R^T R_d W_d = psi_d' R^T b3_d;
        # with the reference's jerk also the tilt rate of b3_d (module docstring).
        yaw_rate = reference.yaw_rate
        wd = (yaw_rate * e31, yaw_rate * e32, yaw_rate * _dot(b3, col3))
        jerk = getattr(reference, "jerk", None)
        if jerk is not None and norm >= 1e-12 and not limited:
            # b3_d' = (F' - (b3_d . F') b3_d) / |F| with F' = m x_d^(3) (the feed-forward part of F); its
            # rotation rate in the desired frame is W_d,x = -b2_d . b3_d', W_d,y = b1_d . b3_d'.
            dfx, dfy, dfz = m * jerk[0], m * jerk[1], m * jerk[2]
            along = b3[0] * dfx + b3[1] * dfy + b3[2] * dfz
            db3 = ((dfx - along * b3[0]) / norm, (dfy - along * b3[1]) / norm, (dfz - along * b3[2]) / norm)
            w1, w2 = -_dot(b2, db3), _dot(b1, db3)
            e11, e22 = _dot(b1, col1), _dot(b2, col2)
            wd = (wd[0] + w1 * e11 + w2 * e21, wd[1] + w1 * e12 + w2 * e22, wd[2] + w1 * e13 + w2 * e23)
        p, q, r = state.p, state.q, state.r
        ew = (p - wd[0], q - wd[1], r - wd[2])
        # W x J W and J (W x (R^T R_d W_d)) of Eq. 16, with W_d' = 0.
        gyro = ((jz - jy) * q * r, (jx - jz) * p * r, (jy - jx) * p * q)
        w_cross_wd = (q * wd[2] - r * wd[1], r * wd[0] - p * wd[2], p * wd[1] - q * wd[0])
        mx = -kr * er[0] - kw * ew[0] + gyro[0] - jx * w_cross_wd[0]
        my = -kr * er[1] - kw * ew[1] + gyro[1] - jy * w_cross_wd[1]
        mz = -kr * er[2] - kw * ew[2] + gyro[2] - jz * w_cross_wd[2]

        u4 = self._yaw.u4(mz)
        attitude = _euler_zyx(b1, b2, b3)
        return Command(controls=(thrust, mx, my, u4), attitude_reference=attitude)


def _cross(a: tuple[float, float, float], b: tuple[float, float, float]) -> tuple[float, float, float]:
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def _dot(a: tuple[float, float, float], b: tuple[float, float, float]) -> float:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _euler_zyx(b1: tuple[float, float, float], b2: tuple[float, float, float],
               b3: tuple[float, float, float]) -> tuple[float, float, float]:
    """(phi, theta, psi) of Eq. 1 for the rotation with columns b1, b2, b3."""
    sin_theta = max(-1.0, min(1.0, -b1[2]))
    return (math.atan2(b2[2], b3[2]), math.asin(sin_theta), math.atan2(b1[1], b1[0]))
