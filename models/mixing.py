"""Eq. 7: the map between squared rotor speeds and the control inputs U1..U4, and its inverse."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from models.params import QuadrotorParams

__all__ = ["ROTOR_SPIN_SIGNS", "MixResult", "Mixer", "mixing_matrix"]

#: sign(Omega_i) of Eq. 7 (tau_zi = -sign(Omega_i) d Omega_i^2): rotors 1 and 4 spin about +z, 2 and 3 about -z.
ROTOR_SPIN_SIGNS: tuple[int, int, int, int] = (1, -1, -1, 1)


def mixing_matrix(params: QuadrotorParams) -> np.ndarray:
    """The (4, 4) matrix M of Eq. 7 with (U1, U2, U3, U4) = M @ (Omega_1^2, ..., Omega_4^2).

    For a vehicle with its own rotor layout (``params.rotor_positions``), the same physics: a thrust T_i
    along body z at (x_i, y_i, z_i) gives the torque (y_i T_i, -x_i T_i, 0), and the rotor's drag torque is
    -s_i d Omega_i^2 about z (s_i its spin sign).
    """
    b, d, l = params.thrust_coefficient, params.drag_torque_coefficient, params.arm_moment
    if params.rotor_positions is not None:
        positions, signs = params.rotor_positions, params.rotor_spin_signs
        return np.array([
            [b, b, b, b],
            [b * y for _, y, _ in positions],
            [-b * x for x, _, _ in positions],
            [-d * s for s in signs],
        ])
    return np.array([
        [b, b, b, b],
        [-b * l, -b * l, b * l, b * l],
        [b * l, -b * l, b * l, -b * l],
        [-d, d, d, -d],
    ])


@dataclass(frozen=True)
class MixResult:
    """Rotor speeds for a requested (U1..U4), after clipping to [0, Omega_max].

    Attributes:
      rotor_speeds: (4,) rotor speeds in rad/s, Omega_1..Omega_4, each in [0, Omega_max].
      saturated: (4,) booleans, True where the request was outside [0, Omega_max] and was clipped.
    """

    rotor_speeds: np.ndarray
    saturated: np.ndarray

    @property
    def n_saturated(self) -> int:
        """How many of the four rotors were clipped."""
        return int(np.count_nonzero(self.saturated))


class Mixer:
    """Eq. 7 and its inverse for one set of parameters.

    The inverse solves Eq. 7 for the squared speeds, clips them to [0, Omega_max^2] (a negative square
    cannot be flown; above Omega_max the motor cannot go) and reports which rotors were clipped. It never
    clips silently: every call returns the saturation flags.
    """

    def __init__(self, params: QuadrotorParams | None = None) -> None:
        self.params = params if params is not None else QuadrotorParams()
        self.matrix = mixing_matrix(self.params)
        self.inverse_matrix = np.linalg.inv(self.matrix)
        self._speed_max = self.params.rotor_speed_max
        # Plain-float copies for the per-step path: a 4x4 product in Python floats is several times
        # cheaper than a numpy call on arrays this small.
        self._inv_rows = tuple(tuple(float(v) for v in row) for row in self.inverse_matrix)

    def controls(self, rotor_speeds: np.ndarray) -> np.ndarray:
        """(U1, U2, U3, U4) in N, N m, N m, N m from (4,) rotor speeds in rad/s (Eq. 7)."""
        speeds = np.asarray(rotor_speeds, dtype=float)
        return self.matrix @ (speeds * speeds)

    def rotor_speeds(self, controls: np.ndarray) -> MixResult:
        """Rotor speeds that realise (U1..U4), clipped to [0, Omega_max], with the clipped rotors flagged.

        Raises:
          ValueError: if any of U1..U4 is not finite.
        """
        speeds, flags = self._solve(controls)
        return MixResult(rotor_speeds=np.array(speeds), saturated=np.array(flags))

    def clipped_rotor_speeds(self, controls: Sequence[float] | np.ndarray) -> tuple[tuple[float, ...], int]:
        """The per-step form of ``rotor_speeds``: plain floats and how many rotors were clipped.

        Raises:
          ValueError: if any of U1..U4 is not finite.
        """
        # ``_solve`` written out for four rotors: the flight loop and several controllers call this every
        # control period. The same operations in the same order.
        u1, u2, u3, u4 = _finite_controls(controls)
        w_max = self._speed_max
        (a1, a2, a3, a4), (b1, b2, b3, b4), (c1, c2, c3, c4), (d1, d2, d3, d4) = self._inv_rows
        w1, k1 = _clip(a1 * u1 + a2 * u2 + a3 * u3 + a4 * u4, w_max)
        w2, k2 = _clip(b1 * u1 + b2 * u2 + b3 * u3 + b4 * u4, w_max)
        w3, k3 = _clip(c1 * u1 + c2 * u2 + c3 * u3 + c4 * u4, w_max)
        w4, k4 = _clip(d1 * u1 + d2 * u2 + d3 * u3 + d4 * u4, w_max)
        return (w1, w2, w3, w4), k1 + k2 + k3 + k4

    def _solve(self, controls: Sequence[float] | np.ndarray) -> tuple[tuple[float, ...], list[bool]]:
        u1, u2, u3, u4 = _finite_controls(controls)
        w_max = self._speed_max
        rotors = [_clip(c1 * u1 + c2 * u2 + c3 * u3 + c4 * u4, w_max) for c1, c2, c3, c4 in self._inv_rows]
        return tuple(speed for speed, _ in rotors), [clipped == 1 for _, clipped in rotors]


def _finite_controls(controls: Sequence[float] | np.ndarray) -> tuple[float, float, float, float]:
    u1, u2, u3, u4 = controls
    u1, u2, u3, u4 = float(u1), float(u2), float(u3), float(u4)
    if not (math.isfinite(u1) and math.isfinite(u2) and math.isfinite(u3) and math.isfinite(u4)):
        raise ValueError(f"control inputs U1..U4 must be finite, got {[u1, u2, u3, u4]}")
    return u1, u2, u3, u4


def _clip(square: float, w_max: float) -> tuple[float, int]:
    """(Omega, 1 if clipped else 0) for one rotor's Omega^2 from inverted Eq. 7, clipped to [0, w_max]."""
    if square < 0.0:
        return 0.0, 1
    speed = math.sqrt(square)
    return (w_max, 1) if speed > w_max else (speed, 0)
