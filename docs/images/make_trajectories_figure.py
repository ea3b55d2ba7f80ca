"""Draw the six built-in trajectories at their defaults: docs/images/trajectories.png (3-D if they climb).

    PYTHONPATH=. python docs/images/make_trajectories_figure.py [--out docs/images/trajectories.png] [--dpi 110]
"""

import argparse
import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # headless: no display on the build machines
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.collections import LineCollection  # noqa: E402
from mpl_toolkits.mplot3d.art3d import Line3DCollection  # noqa: E402
import numpy as np  # noqa: E402

from sims.trajectory import TRAJECTORIES, Waypoints, positions_of  # noqa: E402


def shown_duration(trajectory) -> float:
    """How long (s) to draw: one turn or period, three for the helix, the whole waypoint route."""
    kind = trajectory.kind
    if kind in ("spiral", "circle"):
        return 2.0 * math.pi / abs(trajectory.angular_rate)
    if kind == "helix":
        return 3 * 2.0 * math.pi / abs(trajectory.angular_rate)
    if kind == "figure-eight":
        return trajectory.period
    if kind == "waypoints":
        return trajectory.duration
    return 1.0


def draw(out: Path, dpi: int) -> Path:
    """Write the figure to ``out`` and return the path: top views, in 3-D for the two that climb."""
    figure = plt.figure(figsize=(12, 7.6))
    for index, (kind, cls) in enumerate(TRAJECTORIES.items(), start=1):
        trajectory = cls()
        duration = shown_duration(trajectory)
        times = np.linspace(0.0, duration, 800)
        path = positions_of(trajectory, times)
        start = trajectory(0.0)
        climbs = np.ptp(path[:, 2]) > 0.0
        if climbs:
            axes = figure.add_subplot(2, 3, index, projection="3d")
            lines = Line3DCollection(np.stack([path[:-1], path[1:]], axis=1), cmap="viridis", linewidths=2.0)
            axes.add_collection3d(lines)
            axes.plot(*[[value] for value in start.position], "o", color="tab:red", markersize=7, label="t = 0")
            axes.set_xlim(path[:, 0].min(), path[:, 0].max())
            axes.set_ylim(path[:, 1].min(), path[:, 1].max())
            axes.set_zlim(path[:, 2].min(), path[:, 2].max())
            axes.set_box_aspect(np.ptp(path, axis=0))
            axes.set_zlabel("z (m)")
            height = f"z from {path[0, 2]:.3g} to {path[-1, 2]:.3g} m"
        else:
            axes = figure.add_subplot(2, 3, index)
            lines = LineCollection(np.stack([path[:-1, :2], path[1:, :2]], axis=1), cmap="viridis", linewidths=2.0)
            axes.add_collection(lines)
            axes.plot(*start.position[:2], "o", color="tab:red", markersize=7, label="t = 0", zorder=3)
            if math.hypot(*start.velocity[:2]) > 0.0:
                tip = (start.position[0] + 0.5 * start.velocity[0], start.position[1] + 0.5 * start.velocity[1])
                axes.annotate("", xy=tip, xytext=start.position[:2],
                              arrowprops={"arrowstyle": "->", "color": "tab:red", "lw": 1.5})
            if isinstance(trajectory, Waypoints):
                points = np.array(trajectory.points)
                axes.plot(points[:, 0], points[:, 1], "s", color="black", markersize=5, fillstyle="none",
                          label="waypoints", zorder=3)
            pad = 0.15 * max(np.ptp(path[:, 0]), np.ptp(path[:, 1]), 1.0)
            axes.set_xlim(path[:, 0].min() - pad, path[:, 0].max() + pad)
            axes.set_ylim(path[:, 1].min() - pad, path[:, 1].max() + pad)
            axes.set_aspect("equal", adjustable="box")
            axes.grid(True, alpha=0.3)
            height = f"z = {path[0, 2]:.3g} m"
        lines.set_array(times[:-1])
        axes.set_title(f"{kind}: {cls.__name__}()\n{duration:.1f} s, {height}", fontsize=10)
        axes.set_xlabel("x (m)")
        axes.set_ylabel("y (m)")
        axes.legend(fontsize=8, loc="upper right")
        figure.colorbar(lines, ax=axes, label="t (s)", shrink=0.7, pad=0.2 if climbs else 0.05)
    figure.suptitle("Built-in trajectories at their default parameters (red: start; arrow: start velocity x 0.5 s)")
    figure.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(out, dpi=dpi)
    plt.close(figure)
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path(__file__).with_name("trajectories.png"))
    parser.add_argument("--dpi", type=int, default=110)
    args = parser.parse_args(argv)
    print(draw(args.out, args.dpi))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
