"""Closed-form trajectories: Eq. 20's spiral, hover, circle, helix and a 1:2 Lissajous figure-eight.

Each is a frozen dataclass whose ``__call__`` gives the exact analytic position, velocity, acceleration and jerk
(yaw held at the ``yaw`` parameter, so yaw rate 0) and whose ``positions`` is the vectorised position. ``kind``
is the name used by the CLI and scenario files.
"""

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from sims.trajectory.base import Reference, as_vector3, param, require_at_least, require_finite, require_positive

__all__ = ["Circle", "FigureEight", "Helix", "Hover", "Spiral"]

_TWO_PI = 2.0 * math.pi


def _require_finite_fields(trajectory: object, units: dict[str, str]) -> None:
    for name, unit in units.items():
        require_finite(type(trajectory).kind, name, getattr(trajectory, name), unit)  # type: ignore[attr-defined]


@dataclass(frozen=True)
class Spiral:
    """Eq. 20's climbing spiral: x = R (cos(w t) - 1), y = R sin(w t), z = c t.

    The paper's case is R = 10 m, w = 0.5 rad/s, c = 1 m/s, yaw held at 0. It starts at the origin with
    velocity (0, R w, c): a vehicle at rest there begins 5.1 m/s behind the reference.
    """

    kind: ClassVar[str] = "spiral"

    radius: float = param(10.0, "m", "spiral radius R (Eq. 20)")  # R, m
    angular_rate: float = param(0.5, "rad/s", "angular rate w about the spiral's axis (Eq. 20)")  # w, rad/s
    climb_rate: float = param(1.0, "m/s", "climb rate c (Eq. 20)")  # c, m/s
    yaw: float = param(0.0, "rad", "yaw held throughout")  # rad

    def __post_init__(self) -> None:
        _require_finite_fields(self, {"radius": "m", "angular_rate": "rad/s", "climb_rate": "m/s", "yaw": "rad"})
        require_at_least(self.kind, "radius", self.radius, "m", 0.0)

    def __call__(self, t: float) -> Reference:
        r, w, c = self.radius, self.angular_rate, self.climb_rate
        cw, sw = math.cos(w * t), math.sin(w * t)
        return Reference(
            position=(r * (cw - 1.0), r * sw, c * t),
            velocity=(-r * w * sw, r * w * cw, c),
            acceleration=(-r * w * w * cw, -r * w * w * sw, 0.0),
            yaw=self.yaw,
            jerk=(r * w * w * w * sw, -r * w * w * w * cw, 0.0),
        )

    def positions(self, times: np.ndarray) -> np.ndarray:
        """(n, 3) reference positions at the (n,) times, vectorised."""
        t = np.asarray(times, dtype=float)
        r, w = self.radius, self.angular_rate
        return np.stack([r * (np.cos(w * t) - 1.0), r * np.sin(w * t), self.climb_rate * t], axis=1)


@dataclass(frozen=True)
class Hover:
    """Hold a setpoint: p = position, v = a = j = 0, yaw held.

    A step response comes from starting the vehicle somewhere else (the flight's start option).
    """

    kind: ClassVar[str] = "hover"

    position: tuple[float, float, float] = param((0.0, 0.0, 1.0), "m", "setpoint position (x, y, z)")  # m
    yaw: float = param(0.0, "rad", "yaw setpoint")  # rad

    def __post_init__(self) -> None:
        object.__setattr__(self, "position", as_vector3(self.kind, "position", self.position, "m"))
        require_finite(self.kind, "yaw", self.yaw, "rad")

    def __call__(self, t: float) -> Reference:
        return Reference(position=self.position, velocity=(0.0, 0.0, 0.0), acceleration=(0.0, 0.0, 0.0), yaw=self.yaw)

    def positions(self, times: np.ndarray) -> np.ndarray:
        """(n, 3) reference positions at the (n,) times: the setpoint repeated."""
        t = np.asarray(times, dtype=float).reshape(-1)
        return np.tile(np.asarray(self.position, dtype=float), (len(t), 1))


@dataclass(frozen=True)
class Circle:
    """A horizontal circle about the z axis: x = R cos(w t), y = R sin(w t), z = h.

    It starts at (R, 0, h) with velocity (0, R w, 0) (counter-clockwise seen from above for w > 0); the defaults
    (R = 2 m, one turn in 5 s) ask for 2.5 m/s and 3.2 m/s^2 of centripetal acceleration.
    """

    kind: ClassVar[str] = "circle"

    radius: float = param(2.0, "m", "circle radius R")  # R, m
    angular_rate: float = param(_TWO_PI * 0.2, "rad/s", "angular rate w (negative turns clockwise)")  # w, rad/s
    height: float = param(1.0, "m", "height z of the circle's plane")  # h, m
    yaw: float = param(0.0, "rad", "yaw held throughout")  # rad

    def __post_init__(self) -> None:
        _require_finite_fields(self, {"radius": "m", "angular_rate": "rad/s", "height": "m", "yaw": "rad"})
        require_at_least(self.kind, "radius", self.radius, "m", 0.0)

    def __call__(self, t: float) -> Reference:
        r, w = self.radius, self.angular_rate
        cw, sw = math.cos(w * t), math.sin(w * t)
        return Reference(
            position=(r * cw, r * sw, self.height),
            velocity=(-r * w * sw, r * w * cw, 0.0),
            acceleration=(-r * w * w * cw, -r * w * w * sw, 0.0),
            yaw=self.yaw,
            jerk=(r * w * w * w * sw, -r * w * w * w * cw, 0.0),
        )

    def positions(self, times: np.ndarray) -> np.ndarray:
        """(n, 3) reference positions at the (n,) times, vectorised."""
        t = np.asarray(times, dtype=float).reshape(-1)
        r, w = self.radius, self.angular_rate
        return np.stack([r * np.cos(w * t), r * np.sin(w * t), np.full_like(t, self.height)], axis=1)


@dataclass(frozen=True)
class Helix:
    """A circle that climbs: x = R cos(w t), y = R sin(w t), z = h + c t.

    It starts at (R, 0, h) with velocity (0, R w, c). Unlike Eq. 20's ``Spiral`` (which passes through the
    origin) it is centred on the z axis.
    """

    kind: ClassVar[str] = "helix"

    radius: float = param(2.0, "m", "helix radius R")  # R, m
    angular_rate: float = param(_TWO_PI * 0.2, "rad/s", "angular rate w (negative turns clockwise)")  # w, rad/s
    climb_rate: float = param(0.2, "m/s", "climb rate c (negative descends)")  # c, m/s
    height: float = param(1.0, "m", "starting height h")  # h, m
    yaw: float = param(0.0, "rad", "yaw held throughout")  # rad

    def __post_init__(self) -> None:
        _require_finite_fields(self, {"radius": "m", "angular_rate": "rad/s", "climb_rate": "m/s", "height": "m",
                                      "yaw": "rad"})
        require_at_least(self.kind, "radius", self.radius, "m", 0.0)

    def __call__(self, t: float) -> Reference:
        r, w, c = self.radius, self.angular_rate, self.climb_rate
        cw, sw = math.cos(w * t), math.sin(w * t)
        return Reference(
            position=(r * cw, r * sw, self.height + c * t),
            velocity=(-r * w * sw, r * w * cw, c),
            acceleration=(-r * w * w * cw, -r * w * w * sw, 0.0),
            yaw=self.yaw,
            jerk=(r * w * w * w * sw, -r * w * w * w * cw, 0.0),
        )

    def positions(self, times: np.ndarray) -> np.ndarray:
        """(n, 3) reference positions at the (n,) times, vectorised."""
        t = np.asarray(times, dtype=float).reshape(-1)
        r, w = self.radius, self.angular_rate
        return np.stack([r * np.cos(w * t), r * np.sin(w * t), self.height + self.climb_rate * t], axis=1)


@dataclass(frozen=True)
class FigureEight:
    """A 1:2 Lissajous figure-eight: x = A_x sin(w t), y = A_y sin(2 w t), z = h, with w = 2 pi / period.

    It starts at the crossing point (0, 0, h) with velocity (A_x w, 2 A_y w, 0); the lobes lie at x = +-A_x.
    The defaults (2 m, 1 m, 8 s) peak at about 2.2 m/s and 2.6 m/s^2.
    """

    kind: ClassVar[str] = "figure-eight"

    amplitude_x: float = param(2.0, "m", "half-width A_x along x (the lobes' extent)")  # A_x, m
    amplitude_y: float = param(1.0, "m", "half-width A_y along y")  # A_y, m
    period: float = param(8.0, "s", "time for one full figure-eight")  # s
    height: float = param(1.0, "m", "height z of the figure's plane")  # h, m
    yaw: float = param(0.0, "rad", "yaw held throughout")  # rad

    def __post_init__(self) -> None:
        _require_finite_fields(self, {"amplitude_x": "m", "amplitude_y": "m", "period": "s", "height": "m",
                                      "yaw": "rad"})
        require_at_least(self.kind, "amplitude_x", self.amplitude_x, "m", 0.0)
        require_at_least(self.kind, "amplitude_y", self.amplitude_y, "m", 0.0)
        require_positive(self.kind, "period", self.period, "s")

    def __call__(self, t: float) -> Reference:
        ax, ay, w = self.amplitude_x, self.amplitude_y, _TWO_PI / self.period
        c1, s1 = math.cos(w * t), math.sin(w * t)
        c2, s2 = math.cos(2.0 * w * t), math.sin(2.0 * w * t)
        return Reference(
            position=(ax * s1, ay * s2, self.height),
            velocity=(ax * w * c1, 2.0 * ay * w * c2, 0.0),
            acceleration=(-ax * w * w * s1, -4.0 * ay * w * w * s2, 0.0),
            yaw=self.yaw,
            jerk=(-ax * w * w * w * c1, -8.0 * ay * w * w * w * c2, 0.0),
        )

    def positions(self, times: np.ndarray) -> np.ndarray:
        """(n, 3) reference positions at the (n,) times, vectorised."""
        t = np.asarray(times, dtype=float).reshape(-1)
        w = _TWO_PI / self.period
        return np.stack([self.amplitude_x * np.sin(w * t), self.amplitude_y * np.sin(2.0 * w * t),
                         np.full_like(t, self.height)], axis=1)
