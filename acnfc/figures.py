"""Draw the paper's membership functions (Figs. 5-13) and each fuzzy critic's surface r(e, e_dot).

Each drawing returns a matplotlib ``Figure``, so that a reader can compare it with the paper by eye;
``figure_builders`` names them by file stem. ``acnfc figures`` (``sims.cli.figures``) writes them, with the
documentation's other figures, into docs/images. Needs matplotlib (the `plots` extra), imported only when
a figure is drawn.
"""

from __future__ import annotations

import functools
from typing import TYPE_CHECKING, Callable, Sequence

import numpy as np

from acnfc.critics import FuzzyCritic
from acnfc.membership import FuzzyPartition, MFKind
from acnfc.tables import FUZZY_CRITIC_TABLES, NETWORK_INPUTS, Axis

if TYPE_CHECKING:
    from matplotlib.figure import Figure

#: What to say, in one line, when matplotlib is missing.
MISSING_MATPLOTLIB = (
    "the figures need matplotlib: pip install 'acnfc-quadrotor[plots]' (or pip install matplotlib)"
)

_GREEK = {"phi": "\u03d5", "theta": "\u03b8", "psi": "\u03c8"}
_UNITS = {
    Axis.X: ("m", "m/s"),
    Axis.Y: ("m", "m/s"),
    Axis.Z: ("m", "m/s"),
    Axis.PHI: ("rad", "rad/s"),
    Axis.THETA: ("rad", "rad/s"),
    Axis.PSI: ("rad", "rad/s"),
}

# (file stem, paper figure, axes sharing the network, caption) for Figs. 5-7 (Table 2).
NETWORK_FIGURES: tuple[tuple[str, int, tuple[Axis, ...]], ...] = (
    ("fig05_network_mfs_x_y_z", 5, (Axis.X, Axis.Y, Axis.Z)),
    ("fig06_network_mfs_phi_theta", 6, (Axis.PHI, Axis.THETA)),
    ("fig07_network_mfs_psi", 7, (Axis.PSI,)),
)
# Figs. 8-13: the critic of each axis (Tables 4-5), in the paper's order.
CRITIC_FIGURES: tuple[tuple[str, int, Axis], ...] = tuple(
    (f"fig{8 + i:02d}_critic_mfs_{axis.value}", 8 + i, axis) for i, axis in enumerate(Axis)
)


def axis_label(axis: Axis) -> str:
    """'x' or the Greek letter of the angle."""
    return _GREEK.get(axis.value, axis.value)


def plot_range(partition: FuzzyPartition) -> tuple[float, float]:
    """A symmetric range showing every set: centres plus 4/|sigma| (sigmoid) or 3 sigma (Gaussian)."""
    reach = max(
        abs(mf.center) + (4.0 / abs(mf.sigma) if mf.kind is MFKind.SIGMOID else 3.0 * mf.sigma)
        for mf in partition.sets
    )
    return -reach, reach


def _draw_partition(ax: "object", partition: FuzzyPartition, xlabel: str) -> None:
    lo, hi = plot_range(partition)
    x = np.linspace(lo, hi, 801)
    for mf, mu in zip(partition.sets, partition.memberships(x)):
        kind = "S" if mf.kind is MFKind.SIGMOID else "G"
        ax.plot(x, mu, label=f"{mf.title}: {kind}(c={mf.center:.4g}, \u03c3={mf.sigma:.4g})")  # type: ignore[attr-defined]
    ax.set_xlim(lo, hi)  # type: ignore[attr-defined]
    ax.set_ylim(-0.02, 1.05)  # type: ignore[attr-defined]
    ax.set_xlabel(xlabel)  # type: ignore[attr-defined]
    ax.set_ylabel("membership")  # type: ignore[attr-defined]
    ax.grid(True, alpha=0.3)  # type: ignore[attr-defined]
    ax.legend(  # type: ignore[attr-defined]
        fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.22), ncol=2, frameon=False
    )


def draw_network_mfs(figure_number: int, axes: Sequence[Axis]) -> "Figure":
    """Figs. 5-7: the e and e_dot membership functions of a TSK network (Table 2)."""
    from matplotlib.figure import Figure

    inputs = NETWORK_INPUTS[axes[0]]
    e_unit, e_dot_unit = _UNITS[axes[0]]
    names = ", ".join(axis_label(a) for a in axes)
    fig = Figure(figsize=(10, 4.2), layout="constrained")
    left, right = fig.subplots(1, 2)
    _draw_partition(left, inputs.error, f"e ({e_unit})")
    _draw_partition(right, inputs.error_rate, f"\u0117 ({e_dot_unit})")
    fig.suptitle(f"Fig. {figure_number}: TSK network membership functions, {names} controllers (Table 2)")
    return fig


def draw_critic_mfs(figure_number: int, axis: Axis) -> "Figure":
    """Figs. 8-13: the input (Table 4) and output (Table 5) membership functions of a fuzzy critic."""
    from matplotlib.figure import Figure

    table = FUZZY_CRITIC_TABLES[axis]
    e_unit, e_dot_unit = _UNITS[axis]
    fig = Figure(figsize=(13, 4.4), layout="constrained")
    first, second, third = fig.subplots(1, 3)
    _draw_partition(first, table.inputs.error, f"e ({e_unit})")
    _draw_partition(second, table.inputs.error_rate, f"\u0117 ({e_dot_unit})")
    _draw_partition(third, table.output, "r")
    fig.suptitle(
        f"Fig. {figure_number}: fuzzy critic of the {axis_label(axis)} controller (Tables 4 and 5)"
    )
    return fig


def draw_critic_surface(axis: Axis, *, points: int = 41) -> "Figure":
    """The control surface r(e, e_dot) of a fuzzy critic with the default Mamdani options."""
    from matplotlib.figure import Figure

    critic = FuzzyCritic(FUZZY_CRITIC_TABLES[axis])
    e = np.linspace(*plot_range(critic.table.inputs.error), points)
    e_dot = np.linspace(*plot_range(critic.table.inputs.error_rate), points)
    grid_e, grid_e_dot = np.meshgrid(e, e_dot)
    r = np.array([[critic(a, b) for a, b in zip(row_e, row_d)] for row_e, row_d in zip(grid_e, grid_e_dot)])
    e_unit, e_dot_unit = _UNITS[axis]
    fig = Figure(figsize=(6.4, 5.0), layout="constrained")
    ax = fig.add_subplot(projection="3d")
    ax.plot_surface(grid_e, grid_e_dot, r, cmap="viridis", linewidth=0, antialiased=True)
    ax.set_xlabel(f"e ({e_unit})")
    ax.set_ylabel(f"\u0117 ({e_dot_unit})")
    ax.set_zlabel("r")
    ax.set_zlim(-critic.universe.half_width, critic.universe.half_width)
    ax.set_title(
        f"Fuzzy critic surface, {axis_label(axis)} controller\n"
        f"(Tables 4-6; min AND, min implication, max aggregation, centroid on "
        f"\u00b1{critic.universe.half_width:.3g})",
        fontsize=9,
    )
    return fig


def figure_builders() -> dict[str, Callable[[], "Figure"]]:
    """Every figure this module draws, by file stem, in the paper's order; built on demand."""
    builders: dict[str, Callable[[], "Figure"]] = {}
    for stem, number, axes in NETWORK_FIGURES:
        builders[stem] = functools.partial(draw_network_mfs, number, axes)
    for stem, number, axis in CRITIC_FIGURES:
        builders[stem] = functools.partial(draw_critic_mfs, number, axis)
    for axis in Axis:
        builders[f"critic_surface_{axis.value}"] = functools.partial(draw_critic_surface, axis)
    return builders
