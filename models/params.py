"""Table 1 of the paper: the quadrotor's physical parameters, in SI units."""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["QuadrotorParams", "rpm_to_rad_s"]


def rpm_to_rad_s(speed_rpm: float) -> float:
    """Converts revolutions per minute to radians per second."""
    return speed_rpm * 2.0 * math.pi / 60.0


@dataclass(frozen=True)
class QuadrotorParams:
    """The quadrotor model parameters of Table 1 (plus gravity), SI units throughout.

    ``models/quadrotor.xml`` carries the same mass, inertia, arm and rotor coefficients; a test asserts that
    the compiled model agrees with these values.
    """

    thrust_coefficient: float = 2.9e-8  # b, N s^2 / rad^2 (T_i = b Omega_i^2)
    drag_torque_coefficient: float = 8.8e-10  # d, N m s^2 / rad^2 (tau_zi = -sign(Omega_i) d Omega_i^2)
    mass: float = 0.040  # m, kg (Table 1 prints 40 gr)
    inertia_x: float = 2.093e-5  # Ix, kg m^2
    inertia_y: float = 2.093e-5  # Iy, kg m^2
    inertia_z: float = 4.122e-5  # Iz, kg m^2
    arm_moment: float = 0.02 * math.sqrt(2.0)  # l, m (Table 1 prints 2 sqrt(2) cm)
    rotor_inertia: float = 5.036e-8  # Jp, kg m^2 (polar moment of inertia of a propeller)
    rotor_speed_max_rpm: float = 31000.0  # Omega_max, rpm
    air_density: float = 1.2  # rho, kg / m^3
    drag_coefficient: float = 0.5  # Cd, dimensionless
    area_x: float = 25e-4  # Ax, m^2 (projected area normal to the inertial x axis)
    area_y: float = 25e-4  # Ay, m^2
    area_z: float = 70e-4  # Az, m^2
    gravity: float = 9.81  # g, m / s^2
    # The rotor layout: None places the rotors as Eq. 7 does, at (+-l, +-l, 0) with l = arm_moment (rotors 1..4 at
    # (-l, -l), (l, -l), (-l, l), (l, l)); otherwise 4 body-frame positions (x, y, z) in m (models.vehicle).
    rotor_positions: tuple[tuple[float, float, float], ...] | None = None
    rotor_spin_signs: tuple[int, int, int, int] = (1, -1, -1, 1)  # sign(Omega_i) of Eq. 5, +1 about body +z
    motor_time_constant: float = 0.0  # tau, s, first-order rotor speed lag (0: the paper's instant rotors)

    def __post_init__(self) -> None:
        for name in ("thrust_coefficient", "drag_torque_coefficient", "mass", "inertia_x", "inertia_y",
                     "inertia_z", "arm_moment", "rotor_speed_max_rpm", "gravity"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"QuadrotorParams.{name} must be a positive finite number, got {value!r}")
        for name in ("rotor_inertia", "air_density", "drag_coefficient", "area_x", "area_y", "area_z",
                     "motor_time_constant"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"QuadrotorParams.{name} must be a non-negative finite number, got {value!r}")
        signs = self.rotor_spin_signs
        if len(signs) != 4 or any(isinstance(s, bool) or s not in (1, -1) for s in signs):
            raise ValueError(f"QuadrotorParams.rotor_spin_signs must be 4 signs, each 1 or -1, got {signs!r}")
        if self.rotor_positions is not None:
            positions = self.rotor_positions
            if len(positions) != 4 or any(len(p) != 3 or not all(math.isfinite(v) for v in p) for p in positions):
                raise ValueError(f"QuadrotorParams.rotor_positions must be 4 finite (x, y, z) positions in m, "
                                 f"got {positions!r}")

    @property
    def rotor_xyz(self) -> tuple[tuple[float, float, float], ...]:
        """The (4, 3) body-frame rotor positions in m, Eq. 7's order."""
        if self.rotor_positions is not None:
            return self.rotor_positions
        l = self.arm_moment
        return ((-l, -l, 0.0), (l, -l, 0.0), (-l, l, 0.0), (l, l, 0.0))

    @property
    def rotor_speed_max(self) -> float:
        """Omega_max in rad/s."""
        return rpm_to_rad_s(self.rotor_speed_max_rpm)

    @property
    def thrust_max(self) -> float:
        """Largest thrust of one rotor, b Omega_max^2, in newtons."""
        return self.thrust_coefficient * self.rotor_speed_max**2

    @property
    def inertia(self) -> tuple[float, float, float]:
        """Diagonal of the inertia tensor (Ix, Iy, Iz) in kg m^2."""
        return (self.inertia_x, self.inertia_y, self.inertia_z)

    @property
    def drag_gains(self) -> tuple[float, float, float]:
        """The factors k_i = rho Cd A_i / 2 of Eq. 4 (F_di = -k_i V_i |V_i|), in kg / m."""
        half_rho_cd = 0.5 * self.air_density * self.drag_coefficient
        return (half_rho_cd * self.area_x, half_rho_cd * self.area_y, half_rho_cd * self.area_z)

    @property
    def hover_thrust(self) -> float:
        """Total thrust U1 = m g that holds the vehicle still, in newtons."""
        return self.mass * self.gravity

    @property
    def hover_rotor_speed(self) -> float:
        """Speed of each rotor at hover, sqrt(m g / (4 b)), in rad/s."""
        return math.sqrt(self.hover_thrust / (4.0 * self.thrust_coefficient))
