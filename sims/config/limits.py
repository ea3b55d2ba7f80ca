"""``DivergenceLimits``: when a flight counts as diverged and stops (the loop, the environments and the
configuration tree read it)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Sequence

from models.state import State

__all__ = ["DivergenceLimits"]


@dataclass(frozen=True)
class DivergenceLimits:
    """When a flight counts as diverged (and stops): any bound crossed, or a non-finite state.

    A roll or pitch beyond 80 degrees means the attitude loop has lost the vehicle (the Eq. 6 kinematics
    are singular at 90); a position error beyond 10 m is the spiral's whole radius. ``check`` is the one
    divergence test: the flight loop and the dm_env and Gymnasium environments all call it.
    """

    max_tilt: float = field(default=math.radians(80.0), metadata={
        "unit": "rad", "help": "largest |phi| or |theta| before the flight counts as diverged"})
    max_position_error: float = field(default=10.0, metadata={
        "unit": "m", "help": "largest distance from the reference before the flight counts as diverged"})

    def __post_init__(self) -> None:
        if not (isinstance(self.max_tilt, (int, float)) and 0.0 < self.max_tilt <= math.pi / 2):
            raise ValueError(f"max_tilt must be in (0, pi/2] rad, got {self.max_tilt!r}")
        if not (isinstance(self.max_position_error, (int, float)) and math.isfinite(self.max_position_error)
                and self.max_position_error > 0.0):
            raise ValueError(f"max_position_error must be a positive finite number of m, got "
                             f"{self.max_position_error!r}")

    def check(self, state: State, target: Sequence[float]) -> str | None:
        """None while ``state`` is within the limits around the reference position ``target`` (m), else why not."""
        isfinite = math.isfinite  # written out: the flight loop calls this every control period
        if not (isfinite(state.x) and isfinite(state.y) and isfinite(state.z) and isfinite(state.vx)
                and isfinite(state.vy) and isfinite(state.vz) and isfinite(state.phi) and isfinite(state.theta)
                and isfinite(state.psi) and isfinite(state.p) and isfinite(state.q) and isfinite(state.r)):
            return "non-finite state"
        limit = self.max_tilt
        if abs(state.phi) > limit or abs(state.theta) > limit:
            return (f"tilt beyond {math.degrees(limit):.0f} deg (phi {state.phi:.2f}, theta {state.theta:.2f} rad)")
        error = math.dist((state.x, state.y, state.z), target)
        if error > self.max_position_error:
            return f"position error {error:.1f} m beyond {self.max_position_error:g} m"
        return None
