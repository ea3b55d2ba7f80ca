"""What a trajectory is: the ``Reference`` it gives at one instant and the ``Trajectory`` protocol.

A trajectory is any callable ``reference(t) -> Reference`` (inertial frame, z up, SI units). The built-ins also
have a vectorised ``positions(times)``; ``positions_of`` gives the same for a user's callable that has only
``__call__``. The small helpers at the bottom keep the built-ins' parameter declarations and their one-line
validation messages uniform (``param`` puts the unit and help text where the configuration flattener reads them).
"""

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np

__all__ = ["Reference", "Trajectory", "positions_of"]


@dataclass(frozen=True)
class Reference:
    """The desired motion at one instant (inertial frame, z up, SI units)."""

    position: tuple[float, float, float]  # m
    velocity: tuple[float, float, float]  # m/s
    acceleration: tuple[float, float, float]  # m/s^2
    yaw: float = 0.0  # rad
    yaw_rate: float = 0.0  # rad/s
    jerk: tuple[float, float, float] = (0.0, 0.0, 0.0)  # m/s^3; last so Reference(p, v, a, yaw, yaw_rate) still works


@runtime_checkable
class Trajectory(Protocol):
    """A reference trajectory: the exact reference at time t and the positions at many times at once."""

    def __call__(self, t: float) -> Reference:
        """The reference at time t (s)."""
        ...

    def positions(self, times: np.ndarray) -> np.ndarray:
        """(n, 3) reference positions (m) at the (n,) times (s)."""
        ...


def positions_of(trajectory: Callable[[float], Any], times: np.ndarray) -> np.ndarray:
    """(n, 3) positions (m) of any trajectory at the (n,) times (s): its ``positions`` if it has one, else per call."""
    t = np.asarray(times, dtype=float).reshape(-1)
    vectorised = getattr(trajectory, "positions", None)
    if callable(vectorised):
        return np.asarray(vectorised(t), dtype=float).reshape(len(t), 3)
    if len(t) == 0:
        return np.zeros((0, 3))
    return np.array([trajectory(float(ti)).position for ti in t], dtype=float).reshape(len(t), 3)


# --- Parameter declarations and validation shared by the built-ins -------------------------------------------------

def param(default: Any, unit: str, help: str) -> Any:  # noqa: A002 - the flattener's key is "help"
    """A dataclass field with its default, unit ("" if dimensionless) and one-line help in ``metadata``."""
    return dataclasses.field(default=default, metadata={"unit": unit, "help": help})


def _unit(unit: str) -> str:
    return f" ({unit})" if unit else ""


def require_finite(kind: str, name: str, value: float, unit: str) -> None:
    """Refuse NaN, infinities and non-numbers with a one-line message naming the parameter and its unit."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)) \
            or not math.isfinite(value):
        raise ValueError(f"{kind} {name}{_unit(unit)} must be a finite number, got {value!r}")


def require_at_least(kind: str, name: str, value: float, unit: str, bound: float) -> None:
    """Refuse a non-finite value or one below ``bound``."""
    require_finite(kind, name, value, unit)
    if value < bound:
        raise ValueError(f"{kind} {name}{_unit(unit)} must be >= {bound:g}, got {value!r}")


def require_positive(kind: str, name: str, value: float, unit: str) -> None:
    """Refuse a non-finite, zero or negative value."""
    require_finite(kind, name, value, unit)
    if value <= 0.0:
        raise ValueError(f"{kind} {name}{_unit(unit)} must be > 0, got {value!r}")


def as_vector3(kind: str, name: str, value: Any, unit: str) -> tuple[float, float, float]:
    """``value`` as a tuple of three finite floats (lists and numpy arrays accepted), or a one-line ValueError."""
    try:
        items = tuple(value)
    except TypeError:
        items = ()
    if len(items) != 3:
        raise ValueError(f"{kind} {name}{_unit(unit)} must be 3 numbers (x, y, z), got {value!r}")
    vector = []
    for item in items:
        if isinstance(item, bool) or not isinstance(item, (int, float, np.integer, np.floating)) \
                or not math.isfinite(item):
            raise ValueError(f"{kind} {name}{_unit(unit)} must be 3 finite numbers (x, y, z), got {value!r}")
        vector.append(float(item))
    return vector[0], vector[1], vector[2]
