"""The analytic quadrotor model of Section 2.1: Eqs. 1-6 as a pure state-derivative function.

The state is the paper's 12 variables in this order (``STATE_NAMES``):
``x, y, z`` (inertial position, m), ``vx, vy, vz`` (inertial velocity, m/s), ``phi, theta, psi``
(ZYX Euler angles, rad), ``p, q, r`` (body angular rates, rad/s).

This module knows nothing of MuJoCo; the tests integrate it with scipy and compare it with the MuJoCo plant.
"""

from __future__ import annotations

import math

import numpy as np

from models.mixing import ROTOR_SPIN_SIGNS, mixing_matrix
from models.params import QuadrotorParams

__all__ = [
    "STATE_NAMES",
    "air_drag",
    "euler_rates",
    "rotation_matrix",
    "signed_rotor_speed_sum",
    "state_derivative",
]

STATE_NAMES: tuple[str, ...] = ("x", "y", "z", "vx", "vy", "vz", "phi", "theta", "psi", "p", "q", "r")


def rotation_entries(phi: float, theta: float, psi: float) -> tuple[float, ...]:
    """Eq. 1's R_b^i = Rz(psi) Ry(theta) Rx(phi) row by row: (r11, r12, r13, r21, ..., r33); column k is the body
    axis b_k in the inertial frame. Plain floats and ``math``, so that the compiled kernels compile this same
    function (``acnfc.kernels.baselines``) and the RL policy's observation reads it without numpy."""
    cf, sf = math.cos(phi), math.sin(phi)
    ct, st = math.cos(theta), math.sin(theta)
    cp, sp = math.cos(psi), math.sin(psi)
    return (ct * cp, sf * st * cp - cf * sp, cf * st * cp + sf * sp,
            ct * sp, sf * st * sp + cf * cp, cf * st * sp - sf * cp,
            -st, sf * ct, cf * ct)


def rotation_matrix(phi: float, theta: float, psi: float) -> np.ndarray:
    """Eq. 1: the (3, 3) rotation R_b^i = Rz(psi) Ry(theta) Rx(phi) taking body vectors to inertial ones."""
    return np.array(rotation_entries(phi, theta, psi)).reshape(3, 3)


def euler_rates(phi: float, theta: float, body_rates: np.ndarray) -> np.ndarray:
    """Eq. 6: (phi_dot, theta_dot, psi_dot) from the body rates (p, q, r); singular at theta = +-pi/2."""
    p, q, r = body_rates
    cf, sf = math.cos(phi), math.sin(phi)
    ct, tt = math.cos(theta), math.tan(theta)
    return np.array([
        p + sf * tt * q + cf * tt * r,
        cf * q - sf * r,
        (sf * q + cf * r) / ct,
    ])


def air_drag(velocity: np.ndarray, params: QuadrotorParams) -> np.ndarray:
    """Eq. 4: the (3,) inertial air-drag force -rho Cd A_i V_i |V_i| / 2, in newtons."""
    v = np.asarray(velocity, dtype=float)
    return -np.asarray(params.drag_gains) * v * np.abs(v)


def signed_rotor_speed_sum(rotor_speeds: np.ndarray, params: QuadrotorParams | None = None) -> float:
    """Omega of Eq. 5: the algebraic sum of the rotor speeds, positive about the body +z axis (rad/s).

    The spin signs are ``params.rotor_spin_signs`` (default: Eq. 7's, ``ROTOR_SPIN_SIGNS``).
    """
    signs = ROTOR_SPIN_SIGNS if params is None else params.rotor_spin_signs
    return float(np.dot(signs, rotor_speeds))


def state_derivative(
    state: np.ndarray,
    rotor_speeds: np.ndarray,
    params: QuadrotorParams,
    *,
    rotor_speed_sum_rate: float = 0.0,
    external_force: np.ndarray | None = None,
    external_torque: np.ndarray | None = None,
    drag: bool = True,
    gyroscopic: bool = True,
) -> np.ndarray:
    """The (12,) time derivative of the paper's state (Eqs. 3-6).

    Args:
      state: (12,) state in ``STATE_NAMES`` order.
      rotor_speeds: (4,) rotor speeds Omega_1..Omega_4 in rad/s (magnitudes; spin directions are fixed by
        Eq. 7, see ``ROTOR_SPIN_SIGNS``). The control inputs U1..U4 follow from Eq. 7.
      params: the vehicle (Table 1).
      rotor_speed_sum_rate: d(Omega)/dt of the signed rotor sum, rad/s^2, for the Jp Omega_dot yaw term.
      external_force: (3,) inertial force in N added to f of Eq. 3 (wind, pushes); drag is added on top.
      external_torque: (3,) body-frame torque m_b of Eq. 5 in N m (the paper's disturbance m_x is its x).
      drag: include Eq. 4 air drag in f.
      gyroscopic: include the rotor gyroscopic terms Jp Omega q, Jp Omega p and Jp Omega_dot of Eq. 5.

    Eq. 5 as printed has two typos, corrected here: its third line is labelled p_dot but is r_dot (it has
    Iz and the p q coupling of the yaw axis), and m_b is written [tau_x tau_y tau_z] where the external
    torques [m_x m_y m_z] are meant (tau_b is the rotor torque vector). The Euler equations below are
    the physics: I w_dot = -w x (I w) + tau_b + m_gyro + m_b with diagonal I.
    """
    x = np.asarray(state, dtype=float)
    phi, theta, psi = x[6], x[7], x[8]
    p, q, r = x[9], x[10], x[11]
    speeds = np.asarray(rotor_speeds, dtype=float)
    u1, u2, u3, u4 = mixing_matrix(params) @ (speeds * speeds)

    # Eq. 3: thrust along the body z axis, rotated by Eq. 1's third column, plus gravity and f.
    force = np.zeros(3) if external_force is None else np.array(external_force, dtype=float)
    if drag:
        force = force + air_drag(x[3:6], params)
    thrust_axis = rotation_matrix(phi, theta, psi)[:, 2]
    acceleration = u1 / params.mass * thrust_axis + force / params.mass
    acceleration[2] -= params.gravity

    # Eq. 5 (corrected, see the docstring).
    ix, iy, iz = params.inertia
    torque = np.array([u2, u3, u4])
    if external_torque is not None:
        torque = torque + np.asarray(external_torque, dtype=float)
    if gyroscopic:
        omega = signed_rotor_speed_sum(speeds, params)
        jp = params.rotor_inertia
        torque = torque + np.array([-jp * omega * q, jp * omega * p, -jp * rotor_speed_sum_rate])
    angular_acceleration = np.array([
        (iy - iz) / ix * q * r + torque[0] / ix,
        (iz - ix) / iy * p * r + torque[1] / iy,
        (ix - iy) / iz * p * q + torque[2] / iz,
    ])

    derivative = np.empty(12)
    derivative[0:3] = x[3:6]
    derivative[3:6] = acceleration
    derivative[6:9] = euler_rates(phi, theta, x[9:12])  # Eq. 6
    derivative[9:12] = angular_acceleration
    return derivative
