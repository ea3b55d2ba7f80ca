"""Cascaded PID: position PID -> attitude references -> attitude PID -> U1..U4 (the paper's Section 1 baseline).

The structure is Fig. 2's cascade with a PID in every box instead of an ACNFC:

* three position PIDs (x, y, z) turn the position error e = p_ref - p and its rate e_dot = v_ref - v
  into a commanded acceleration a (m/s^2);
* a is turned into a thrust U1 and the roll/pitch references by inverting Eq. 3 at the current yaw
  (the thrust vector m (a + g e3) must lie along the body z axis of Eq. 1);
* three attitude PIDs (phi, theta, psi) turn the Euler-angle errors and the Euler rates of Eq. 6 into
  U2, U3, U4.

There is no acceleration feed-forward: a conventional PID sees only the error and its rate (the reference
velocity enters through e_dot). The derivative acts on the measured rate, never on a differenced signal.

Gains (``PIDGains.derive``) come from pole placement on the linearised hover model, nothing else:
each loop is a sampled double integrator (``linear_hover``), and ``discrete_pid_pole_placement`` puts its
three closed-loop poles exactly at z = exp(-w T) for the ZOH period T. The pole magnitudes follow two
textbook rules, never the spiral's RMSE:

* inner (attitude) loops: w_att T = 0.3, i.e. w_att = 30 rad/s at T = 0.01 s, inside the range
  w T = 0.1-0.6 that Astrom & Wittenmark (Computer-Controlled Systems, ch. 7) give for sampled loops;
* outer (position) loops: w_pos = w_att / 5, the usual time-scale separation of a cascade (the inner loop
  is then close to ideal at the outer loop's bandwidth). z shares the outer value so that the position
  response is the same on all three axes.

Yaw: U4 goes through ``YawReactionCompensator`` so that U4 plus the rotor-inertia reaction -Jp Omega_dot of
Eq. 5 gives the yaw moment the psi PID asks for; without it the first period after each yaw command sees
2.56 times the Eq. 7 torque and the psi loop, at this bandwidth, oscillates at the Nyquist frequency
(measured: 37 s of rotor saturation on the 40 s spiral).

Limits: the tilt reference is limited to 45 degrees (PX4's default MPC_TILTMAX_AIR), U1 to [0, 4 T_max];
the plant clips the rotor speeds (the controller does not redistribute moments). Integrators use
conditional integration: an outer integrator holds while its acceleration command is limited, the
attitude integrators hold while the mixer would clip a rotor.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from acnfc.baselines.linear_hover import (
    DESIGN_DELAY,
    DESIGN_PHASE_MARGIN_DEG,
    CascadeAxisGains,
    YawReactionCompensator,
    cascade_axis_loop,
    discrete_pid_pole_placement,
    double_integrator_loop,
    fastest_for_margin,
)
from acnfc.interface import Command, ReferenceLike
from models.mixing import mixing_matrix
from models.params import QuadrotorParams
from models.state import State

__all__ = ["AxisPID", "CascadedPID", "PIDGains"]


@dataclass(frozen=True)
class AxisPID:
    """One loop's gains: u = kp e + ki integral(e) + kd e_dot."""

    kp: float  # u per unit of error
    ki: float  # u per unit of error * s
    kd: float  # u per unit of error / s

    def __post_init__(self) -> None:
        for name in ("kp", "ki", "kd"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"PID gain {name} must be a non-negative finite number, got {value!r}")


@dataclass(frozen=True)
class PIDGains:
    """The six loops' gains and the limits of the cascade.

    Position loops output an acceleration (m/s^2), attitude loops a torque (N m).
    """

    x: AxisPID  # (m/s^2)/m, (m/s^2)/(m s), (m/s^2)/(m/s)
    y: AxisPID
    z: AxisPID
    phi: AxisPID  # N m/rad, N m/(rad s), N m/(rad/s)
    theta: AxisPID
    psi: AxisPID
    max_tilt: float = math.radians(45.0)  # rad, limit on the roll/pitch references (PX4 MPC_TILTMAX_AIR)
    attitude_pole: float = 30.0  # rad/s, the inner loops' triple pole (recorded for the docs)
    position_pole: float = 6.0  # rad/s, the outer loops' triple pole

    def __post_init__(self) -> None:
        if not (0.0 < self.max_tilt < math.pi / 2):
            raise ValueError(f"max_tilt must be in (0, pi/2) rad, got {self.max_tilt!r}")

    @classmethod
    def derive(
        cls,
        params: QuadrotorParams,
        control_period: float,
        *,
        attitude_pole_times_period: float = 0.3,
        separation: float = 5.0,
        yaw_pole_ratio: float = 1.0,
    ) -> PIDGains:
        """Pole placement on the sampled hover model (module docstring): w_att = 0.3 / T, w_pos = w_att / 5,
        the yaw pole ``yaw_pole_ratio`` w_att."""
        if not (math.isfinite(attitude_pole_times_period) and 0.0 < attitude_pole_times_period < 2.0):
            raise ValueError(f"attitude_pole_times_period (w T) must be in (0, 2), got {attitude_pole_times_period!r}")
        if not (math.isfinite(separation) and separation >= 1.0):
            raise ValueError(f"separation (inner / outer bandwidth) must be >= 1, got {separation!r}")
        w_att = attitude_pole_times_period / control_period
        w_pos = w_att / separation

        def loop(gain: float, pole: float) -> AxisPID:
            kp, ki, kd = discrete_pid_pole_placement(gain, pole, control_period)
            return AxisPID(kp, ki, kd)

        position = loop(1.0, w_pos)
        ix, iy, iz = params.inertia
        return cls(x=position, y=position, z=position, phi=loop(1.0 / ix, w_att), theta=loop(1.0 / iy, w_att),
                   psi=loop(1.0 / iz, yaw_pole_ratio * w_att), attitude_pole=w_att, position_pole=w_pos)

    @classmethod
    @functools.lru_cache(maxsize=32)
    def for_delay(
        cls,
        params: QuadrotorParams,
        control_period: float,
        *,
        delay: int = DESIGN_DELAY,
        phase_margin_deg: float = DESIGN_PHASE_MARGIN_DEG,
        outer_phase_margin_deg: float = 25.0,
        separation: float = 5.0,
    ) -> PIDGains:
        """``derive``'s pole placement at the fastest w_att that keeps the margins with ``delay`` periods of
        latency: ``phase_margin_deg`` (45) on the attitude loop and on z, ``outer_phase_margin_deg`` on the x/y
        position loop.

        The outer target is lower because the triple-pole PID has only 28-29 deg there at any bandwidth, with
        no delay at all (its integral costs the phase; the delay hardly matters at the outer crossover). The
        margins are those of ``linear_hover``'s sampled loops: the x/y cascade broken at the attitude command
        (position loop closed) and at the acceleration command (attitude loop closed), and z alone; yaw has
        half the attitude pole: the yaw moment is the rotors' drag torque, which a rotor lag delays further
        and whose authority is small, and at w_att/2 the yaw loop keeps 45 deg with 2 periods and a 30 ms
        rotor lag (at w_att, 25 deg; flown with the benchmark's combined effects it diverged on 3 of 8
        flights). Result at T = 10 ms: w_att = 6.1 rad/s (w_att T = 0.061), w_pos = 1.2 rad/s, yaw 3.0
        rad/s; tests/test_robust_design.py checks the margins.
        """
        w_att = _delay_bandwidth(float(control_period), int(delay), float(phase_margin_deg),
                                 float(outer_phase_margin_deg), float(separation), float(params.gravity))
        return cls.derive(params, control_period, attitude_pole_times_period=w_att * control_period,
                          separation=separation, yaw_pole_ratio=0.5)


@functools.lru_cache(maxsize=32)  # ~0.4 s of bisection over loop margins; flights build controllers
def _delay_bandwidth(control_period: float, delay: int, phase_margin_deg: float, outer_phase_margin_deg: float,
                     separation: float, gravity: float) -> float:
    """``PIDGains.for_delay``'s w_att in rad/s. Its loops are unit-gain plants (``derive`` divides the attitude
    gains by the inertia), so the bandwidth depends on neither mass nor inertia: one bisection serves every
    vehicle a benchmark assumes (its mismatch cells draw a vehicle per flight)."""
    def loops(w_att: float) -> list:
        inner = discrete_pid_pole_placement(1.0, w_att, control_period)
        outer = discrete_pid_pole_placement(1.0, w_att / separation, control_period)
        gains = CascadeAxisGains(outer_kp=outer[0], outer_kd=outer[2], outer_ki=outer[1], inner_kp=inner[0],
                                 inner_kd=inner[2], inner_ki=inner[1])

        def cascade(where: str):
            return cascade_axis_loop(gains, period=control_period, delay=delay, gravity=gravity,
                                     broken_at=where)

        z = double_integrator_loop(outer[0], outer[2], outer[1], period=control_period, delay=delay)
        return [(cascade("inner"), phase_margin_deg), (cascade("outer"), outer_phase_margin_deg),
                (z, phase_margin_deg)]

    return fastest_for_margin(loops, control_period, low=0.5, high=0.6 / control_period)


class CascadedPID:
    """Position PID -> (U1, phi_d, theta_d) -> attitude PID -> (U2, U3, U4); see the module docstring.

    Args:
      params: the vehicle (mass, inertia, rotor limits) the gains are derived for.
      control_period: the period T in s at which ``step`` is called (the integrators use it).
      gains: default ``PIDGains.for_delay(params, control_period)`` (45 deg of phase margin at 2 periods of
        delay); ``PIDGains.derive(params, control_period)`` is the faster design for an instant loop.
    """

    name = "pid"

    def __init__(self, params: QuadrotorParams | None = None, *, control_period: float = 0.01,
                 gains: PIDGains | None = None) -> None:
        if not (math.isfinite(control_period) and control_period > 0.0):
            raise ValueError(f"control_period must be a positive number of seconds, got {control_period!r}")
        self.params = params if params is not None else QuadrotorParams()
        self.control_period = float(control_period)
        self.gains = gains if gains is not None else PIDGains.for_delay(self.params, self.control_period)
        self._thrust_total_max = 4.0 * self.params.thrust_max
        # Inverted Eq. 7 as plain-float rows: the saturation test runs every step.
        inverse = np.linalg.inv(mixing_matrix(self.params))
        self._inv_rows = tuple(tuple(float(v) for v in row) for row in inverse)
        self._square_max = self.params.rotor_speed_max ** 2
        self._yaw = YawReactionCompensator(self.params, self.control_period)
        self.reset()

    def reset(self) -> None:
        """Clears the six integrators and the yaw-reaction compensator."""
        self._integral = [0.0] * 6  # x, y, z (m s), phi, theta, psi (rad s)
        self._yaw.reset()

    def step(self, t: float, state: State, reference: ReferenceLike) -> Command:
        """U1..U4 for the period starting at ``t`` from the position and attitude PIDs."""
        g, m, period = self.params.gravity, self.params.mass, self.control_period
        gains, integral = self.gains, self._integral
        (rx, ry, rz), (rvx, rvy, rvz) = reference.position, reference.velocity

        # Outer loops: commanded acceleration, inertial frame.
        ex, ey, ez = rx - state.x, ry - state.y, rz - state.z
        ax = gains.x.kp * ex + gains.x.ki * integral[0] + gains.x.kd * (rvx - state.vx)
        ay = gains.y.kp * ey + gains.y.ki * integral[1] + gains.y.kd * (rvy - state.vy)
        az = gains.z.kp * ez + gains.z.ki * integral[2] + gains.z.kd * (rvz - state.vz)
        # The vertical thrust must stay positive (a rotor cannot push down) and within 4 T_max.
        vertical = g + az
        vertical_max = self._thrust_total_max / m
        vertical_min = 0.05 * g
        z_limited = vertical > vertical_max or vertical < vertical_min
        vertical = min(max(vertical, vertical_min), vertical_max)
        # Horizontal acceleration bounded by the tilt limit at this vertical acceleration.
        horizontal_max = vertical * math.tan(gains.max_tilt)
        horizontal = math.hypot(ax, ay)
        xy_limited = horizontal > horizontal_max
        if xy_limited:
            ax, ay = ax * horizontal_max / horizontal, ay * horizontal_max / horizontal

        # Eq. 3 inverted at the current yaw: the thrust vector m (a + g e3) in the heading frame.
        cpsi, spsi = math.cos(state.psi), math.sin(state.psi)
        forward = cpsi * ax + spsi * ay  # along the heading
        left = -spsi * ax + cpsi * ay
        theta_d = math.atan2(forward, vertical)
        phi_d = math.atan2(-left * math.cos(theta_d), vertical)
        psi_d = reference.yaw
        tilt = math.cos(state.phi) * math.cos(state.theta)
        u1 = m * vertical / max(tilt, math.cos(gains.max_tilt))
        u1 = min(max(u1, 0.0), self._thrust_total_max)

        # Inner loops: Euler-angle errors, Euler rates of Eq. 6 as the measured derivative.
        sphi, cphi = math.sin(state.phi), math.cos(state.phi)
        ctheta, ttheta = math.cos(state.theta), math.tan(state.theta)
        phi_rate = state.p + sphi * ttheta * state.q + cphi * ttheta * state.r
        theta_rate = cphi * state.q - sphi * state.r
        psi_rate = (sphi * state.q + cphi * state.r) / ctheta
        ephi, etheta = phi_d - state.phi, theta_d - state.theta
        epsi = math.remainder(psi_d - state.psi, 2.0 * math.pi)
        u2 = gains.phi.kp * ephi + gains.phi.ki * integral[3] - gains.phi.kd * phi_rate
        u3 = gains.theta.kp * etheta + gains.theta.ki * integral[4] - gains.theta.kd * theta_rate
        yaw_moment = gains.psi.kp * epsi + gains.psi.ki * integral[5] + gains.psi.kd * (reference.yaw_rate - psi_rate)
        u4 = self._yaw.u4(yaw_moment)

        # Conditional integration (anti-windup): integrate only the loops whose output is not limited.
        if not xy_limited:
            integral[0] += period * ex
            integral[1] += period * ey
        if not z_limited:
            integral[2] += period * ez
        if not self._saturates(u1, u2, u3, u4):
            integral[3] += period * ephi
            integral[4] += period * etheta
            integral[5] += period * epsi
        return Command(controls=(u1, u2, u3, u4), attitude_reference=(phi_d, theta_d, psi_d))

    def _saturates(self, u1: float, u2: float, u3: float, u4: float) -> bool:
        """Whether inverted Eq. 7 needs a squared rotor speed outside [0, Omega_max^2]."""
        top = self._square_max
        for c1, c2, c3, c4 in self._inv_rows:
            square = c1 * u1 + c2 * u2 + c3 * u3 + c4 * u4
            if square < 0.0 or square > top:
                return True
        return False
