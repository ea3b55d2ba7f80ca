"""The documentation's figures, each by name with the file it writes: ``acnfc figures`` draws them.

Two kinds. The paper's own (``acnfc.figures``): the membership functions of Figs. 5-13 (Tables 2, 4 and 5) and
each fuzzy critic's control surface r(e, e_dot) (Tables 4-6). And the guides' pictures, drawn from flights and
the trajectory library: ``trajectories`` (docs/trajectories.md), ``fly-figure-eight`` (docs/usage.md) and
``rendered-frame-spiral`` (docs/watching.md).

Matplotlib (the ``plots`` extra) is imported only when a figure is drawn, so that listing the figures needs
none; the rendered frame needs offscreen OpenGL instead (``sims.output.render``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable

from acnfc import figures as paper_figures
from acnfc.tables import Axis

if TYPE_CHECKING:
    from sims.config.tree import FlightConfig

__all__ = ["DOC_FIGURES", "DocFigure", "draw_fly_figure_eight", "draw_rendered_frame", "draw_trajectories",
           "figures", "rendered_frame_flight", "rendering_problem", "shown_duration"]

#: The rendered frame's size, px (it is a camera image: --dpi does not apply to it).
FRAME_WIDTH, FRAME_HEIGHT = 640, 360


@dataclass(frozen=True)
class DocFigure:
    """One figure of the documentation: its name, the file it writes, what it shows, and how to draw it.

    ``draw(path, dpi)`` writes the PNG to ``path`` (any name ending in ``.png``: the command draws into a
    temporary file beside the target and renames it).
    """

    name: str
    filename: str
    description: str
    draw: Callable[[Path, int], None]
    needs_matplotlib: bool = True
    needs_rendering: bool = False  # offscreen OpenGL (MUJOCO_GL=egl headless, docs/watching.md)


def shown_duration(trajectory: Any) -> float:
    """How long (s) the trajectories figure draws: one turn or period, three for the helix, the whole route."""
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


def draw_trajectories(path: Path, dpi: int = 110) -> None:
    """docs/images/trajectories.png: the six built-in trajectories at their defaults, top views (3-D if they climb)."""
    import numpy as np
    from matplotlib.collections import LineCollection
    from matplotlib.figure import Figure
    from mpl_toolkits.mplot3d.art3d import Line3DCollection

    from sims.trajectory import TRAJECTORIES, Waypoints, positions_of

    # A bare Figure, not pyplot's: no backend is chosen and nothing is left open (same bytes as pyplot's Agg).
    figure = Figure(figsize=(12, 7.6))
    for index, (kind, cls) in enumerate(TRAJECTORIES.items(), start=1):
        trajectory = cls()
        duration = shown_duration(trajectory)
        times = np.linspace(0.0, duration, 800)
        points = positions_of(trajectory, times)
        start = trajectory(0.0)
        climbs = np.ptp(points[:, 2]) > 0.0
        if climbs:
            axes = figure.add_subplot(2, 3, index, projection="3d")
            lines = Line3DCollection(np.stack([points[:-1], points[1:]], axis=1), cmap="viridis", linewidths=2.0)
            axes.add_collection3d(lines)
            axes.plot(*[[value] for value in start.position], "o", color="tab:red", markersize=7, label="t = 0")
            axes.set_xlim(points[:, 0].min(), points[:, 0].max())
            axes.set_ylim(points[:, 1].min(), points[:, 1].max())
            axes.set_zlim(points[:, 2].min(), points[:, 2].max())
            axes.set_box_aspect(np.ptp(points, axis=0))
            axes.set_zlabel("z (m)")
            height = f"z from {points[0, 2]:.3g} to {points[-1, 2]:.3g} m"
        else:
            axes = figure.add_subplot(2, 3, index)
            lines = LineCollection(np.stack([points[:-1, :2], points[1:, :2]], axis=1), cmap="viridis",
                                   linewidths=2.0)
            axes.add_collection(lines)
            axes.plot(*start.position[:2], "o", color="tab:red", markersize=7, label="t = 0", zorder=3)
            if math.hypot(*start.velocity[:2]) > 0.0:
                tip = (start.position[0] + 0.5 * start.velocity[0], start.position[1] + 0.5 * start.velocity[1])
                axes.annotate("", xy=tip, xytext=start.position[:2],
                              arrowprops={"arrowstyle": "->", "color": "tab:red", "lw": 1.5})
            if isinstance(trajectory, Waypoints):
                corners = np.array(trajectory.points)
                axes.plot(corners[:, 0], corners[:, 1], "s", color="black", markersize=5, fillstyle="none",
                          label="waypoints", zorder=3)
            pad = 0.15 * max(np.ptp(points[:, 0]), np.ptp(points[:, 1]), 1.0)
            axes.set_xlim(points[:, 0].min() - pad, points[:, 0].max() + pad)
            axes.set_ylim(points[:, 1].min() - pad, points[:, 1].max() + pad)
            axes.set_aspect("equal", adjustable="box")
            axes.grid(True, alpha=0.3)
            height = f"z = {points[0, 2]:.3g} m"
        lines.set_array(times[:-1])
        axes.set_title(f"{kind}: {cls.__name__}()\n{duration:.1f} s, {height}", fontsize=10)
        axes.set_xlabel("x (m)")
        axes.set_ylabel("y (m)")
        axes.legend(fontsize=8, loc="upper right")
        figure.colorbar(lines, ax=axes, label="t (s)", shrink=0.7, pad=0.2 if climbs else 0.05)
    figure.suptitle("Built-in trajectories at their default parameters (red: start; arrow: start velocity x 0.5 s)")
    figure.tight_layout()
    figure.savefig(path, dpi=dpi, format="png")


def draw_fly_figure_eight(path: Path, dpi: int = 110, *, duration: float = 20.0) -> None:
    """docs/images/fly-figure-eight.png: what ``acnfc fly --trajectory figure-eight`` flies, for ``duration`` s.

    Top view, and x and y against time, of the default figure-eight from rest with its 2 s smooth start, flown
    by the ACNFC with fuzzy critics (the command's default) and by the geometric baseline, beside the
    reference; the legend gives each flight's 3-D RMSE (Eq. 19's per-axis RMSE, combined).
    """
    import numpy as np
    from matplotlib.figure import Figure

    from acnfc.baselines import Baseline
    from sims.config.tree import BaselineController, FlightConfig
    from sims.flight.metrics import rmse
    from sims.flight.run import reference_of, run_flight
    from sims.trajectory import FigureEight, positions_of

    base = FlightConfig(trajectory=FigureEight(), duration=duration)
    flights = {"ACNFC, fuzzy critics": run_flight(base),
               "geometric": run_flight(base.replace(controller=BaselineController(Baseline.GEOMETRIC)))}
    times = np.linspace(0.0, base.duration, 2001)
    reference = positions_of(reference_of(base), times)
    fig = Figure(figsize=(11, 4.2))
    top, series = fig.subplots(1, 2, gridspec_kw={"width_ratios": [1.1, 1.6]})
    top.plot(reference[:, 0], reference[:, 1], color="0.6", lw=3, label="reference")
    colours = {"ACNFC, fuzzy critics": "tab:blue", "geometric": "tab:orange"}
    for name, result in flights.items():
        e = rmse(result)
        label = f"{name} (3-D RMSE {np.sqrt(np.sum(e**2)):.3f} m)"
        top.plot(result.position[:, 0], result.position[:, 1], color=colours[name], lw=1.2, label=label)
        series.plot(result.time, result.position[:, 0], color=colours[name], lw=1.2)
        series.plot(result.time, result.position[:, 1], color=colours[name], lw=1.2, ls="--")
    series.plot(times, reference[:, 0], color="0.6", lw=3, zorder=0)
    series.plot(times, reference[:, 1], color="0.6", lw=3, ls="--", zorder=0)
    top.set(xlabel="x (m)", ylabel="y (m)", title="figure-eight, top view", aspect="equal")
    top.legend(loc="upper center", bbox_to_anchor=(0.5, -0.18), fontsize=8)
    series.set(xlabel="t (s)", ylabel="m", title="x (solid) and y (dashed) against time; reference in grey")
    smooth = base.smooth_start_s
    series.axvspan(0.0, smooth, color="0.93", zorder=-1)
    series.text(smooth / 2.0, series.get_ylim()[1] * 0.9, "smooth\nstart", ha="center", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=dpi, format="png")


def rendered_frame_flight(duration: float = 4.0) -> FlightConfig:
    """The flight the rendered frame shows: the paper's spiral with the fuzzy critic, ``duration`` s.

    Eq. 20's spiral (R = 10 m, w = 0.5 rad/s, c = 1 m/s) from rest, the ACNFC with fuzzy critics (Tables 4-6)
    in the reproduction cascade, no disturbance (Table 8's case), seed 0.
    """
    from acnfc.cascade import CascadeOptions
    from acnfc.critics import Critic
    from sims.config.tree import ACNFCController, FlightConfig, Start
    from sims.trajectory import Spiral

    return FlightConfig(trajectory=Spiral(radius=10.0, angular_rate=0.5, climb_rate=1.0),
                        controller=ACNFCController(critic=Critic.FUZZY, cascade=CascadeOptions()),
                        disturbance=None, start=Start.REST, duration=duration, seed=0)


def draw_rendered_frame(path: Path, dpi: int = 110, *, duration: float = 4.0, frame_time: float = 3.0) -> None:
    """docs/images/rendered-frame-spiral.png: the ``track`` camera at ``frame_time`` s of the fuzzy-critic spiral.

    A ``duration`` s flight of ``rendered_frame_flight``, rendered offscreen at 640 x 360 px (``dpi`` is not
    used: a camera frame has its size in pixels).

    Raises:
      RenderUnavailable: no OpenGL context can be created here (the message says what to install).
    """
    from PIL import Image

    from sims.flight.run import run_flight
    from sims.output.render import FlightRenderer, frame_rows

    result = run_flight(rendered_frame_flight(duration))
    # The frame of a 10 fps video nearest frame_time, without rendering the whole video (software OpenGL takes
    # about 0.2 s a frame). The frame before it is rendered first: MuJoCo's output depends slightly on the
    # previous frame (observed: a fresh renderer differs by up to 2 of 255 in a few dozen pixels), and the docs'
    # image is the video's frame, byte for byte.
    rows = frame_rows(result, fps=10)
    index = int(abs(result.time[rows] - frame_time).argmin())
    with FlightRenderer(width=FRAME_WIDTH, height=FRAME_HEIGHT) as renderer:
        for row in rows[max(index - 1, 0):index + 1]:
            frame = renderer.render_state(result.state[row])
    Image.fromarray(frame).save(path, format="PNG", optimize=True)


def rendering_problem() -> str | None:
    """Why the rendered frame cannot be drawn on this machine (None if it can): an OpenGL context is tried."""
    from sims.output.render import FlightRenderer, RenderUnavailable

    try:
        FlightRenderer(width=FRAME_WIDTH, height=FRAME_HEIGHT).close()
    except RenderUnavailable as error:
        return str(error)
    return None


def _paper_drawer(build: Callable[[], Any]) -> Callable[[Path, int], None]:
    def draw(path: Path, dpi: int = 110) -> None:
        build().savefig(path, dpi=dpi, format="png")

    return draw


def _paper_descriptions() -> dict[str, str]:
    described = {}
    for stem, number, axes in paper_figures.NETWORK_FIGURES:
        names = ", ".join(paper_figures.axis_label(a) for a in axes)
        controllers = "controllers" if len(axes) > 1 else "controller"
        described[stem] = f"Fig. {number}: TSK network membership functions of the {names} {controllers} (Table 2)"
    for stem, number, axis in paper_figures.CRITIC_FIGURES:
        described[stem] = (f"Fig. {number}: fuzzy critic membership functions of the "
                           f"{paper_figures.axis_label(axis)} controller (Tables 4-5)")
    for axis in Axis:
        described[f"critic_surface_{axis.value}"] = (f"fuzzy critic surface r(e, \u0117) of the "
                                                     f"{paper_figures.axis_label(axis)} controller (Tables 4-6)")
    return described


def figures() -> dict[str, DocFigure]:
    """Every figure by name: the paper's (Figs. 5-13, then the critic surfaces), then the guides'."""
    described = _paper_descriptions()
    found = {stem: DocFigure(stem, f"{stem}.png", described[stem], _paper_drawer(build))
             for stem, build in paper_figures.figure_builders().items()}
    for figure in (
        DocFigure("trajectories", "trajectories.png",
                  "the six built-in trajectories at their defaults (docs/trajectories.md)", draw_trajectories),
        DocFigure("fly-figure-eight", "fly-figure-eight.png",
                  "the default figure-eight flown by the ACNFC and the geometric baseline, two 20 s flights "
                  "(docs/usage.md)", draw_fly_figure_eight),
        DocFigure("rendered-frame-spiral", "rendered-frame-spiral.png",
                  "the tracking camera at t = 3 s of the fuzzy-critic spiral, 640 x 360 px (docs/watching.md)",
                  draw_rendered_frame, needs_matplotlib=False, needs_rendering=True),
    ):
        found[figure.name] = figure
    return found


#: Every figure by name (``figures()``, built once).
DOC_FIGURES: dict[str, DocFigure] = figures()
