"""Reference trajectories: callables ``reference(t)`` giving position, velocity, acceleration, jerk and yaw.

One concept per module: ``base`` (``Reference``, the ``Trajectory`` protocol, ``positions_of``), ``shapes``
(Eq. 20's ``Spiral``, ``Hover``, ``Circle``, ``Helix``, ``FigureEight``), ``waypoints`` (minimum-snap
``Waypoints``, numerics in ``minsnap``), ``smooth`` (``SmoothStart``) and ``loader`` (a user's
``"module:attribute"``). ``TRAJECTORIES`` maps each built-in's ``kind`` (its CLI / scenario name) to its class.
See docs/trajectories.md.
"""

from sims.trajectory.base import Reference, Trajectory, positions_of
from sims.trajectory.loader import load_trajectory_object
from sims.trajectory.shapes import Circle, FigureEight, Helix, Hover, Spiral
from sims.trajectory.smooth import SmoothStart, smooth_start
from sims.trajectory.waypoints import Waypoints

__all__ = [
    "TRAJECTORIES", "Circle", "FigureEight", "Helix", "Hover", "Reference", "SmoothStart", "Spiral", "Trajectory",
    "Waypoints", "load_trajectory_object", "positions_of", "smooth_start",
]

TRAJECTORIES: dict[str, type] = {cls.kind: cls for cls in (Spiral, Hover, Circle, Helix, FigureEight, Waypoints)}
