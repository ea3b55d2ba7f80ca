"""The tuning report's figures: the optimisation history, the parameter importances, and the tuned fuzzy
critic's membership functions and surfaces beside the paper's (Tables 4-6).

Each function draws one PNG from data it is given (the studies' trials, importances already computed, a critic's
tables) and returns nothing: the report links the files, its facts come from ``report_facts``.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import optuna

from acnfc.critics import FuzzyCritic
from acnfc.figures import _draw_partition, axis_label, plot_range
from acnfc.tables import FUZZY_CRITIC_TABLES, Axis

__all__ = ["FIGURE_AXES", "HISTORY", "IMPORTANCE", "critic_figures", "draw_history", "draw_importances", "draw_mfs",
           "draw_surfaces"]

#: The axes whose tuned critic is drawn, with the units of e and ė (x stands for y, phi for theta: shared tables).
FIGURE_AXES = {Axis.X: ("m", "m/s"), Axis.Z: ("m", "m/s"), Axis.PHI: ("rad", "rad/s")}
#: The file names of the optimisation history and of the importances.
HISTORY, IMPORTANCE = "history.png", "importance.png"


def critic_figures(axis: Axis) -> tuple[str, str]:
    """The file names of ``axis``'s membership-function and critic-surface figures."""
    return f"mfs_{axis.value}.png", f"surface_{axis.value}.png"


def _history(ax: Any, study: optuna.Study, title: str) -> None:
    trials = study.get_trials(deepcopy=False)
    complete = [t for t in trials if t.state is optuna.trial.TrialState.COMPLETE]
    pruned = [t for t in trials if t.state is optuna.trial.TrialState.PRUNED and t.intermediate_values]
    ax.scatter([t.number for t in complete], [t.value for t in complete], s=10, label="complete")
    ax.scatter([t.number for t in pruned], [t.intermediate_values[max(t.intermediate_values)] for t in pruned],
               s=10, marker="x", color="grey", label="pruned (running mean when pruned)")
    best, line = math.inf, []
    for t in sorted(complete, key=lambda t: t.number):
        best = min(best, t.value)
        line.append((t.number, best))
    if line:
        ax.step(*zip(*line), where="post", color="C3", label="best so far")
    paper = [t.value for t in complete if t.user_attrs.get("paper")]
    if paper:
        ax.axhline(paper[0], color="k", ls="--", lw=1, label=f"paper's critic ({paper[0]:.3f} m)")
    ax.set_yscale("log")
    ax.set_xlabel("trial")
    ax.set_ylabel("objective (m)")
    ax.set_title(title)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7)


def draw_history(studies: dict[str, optuna.Study], path: Path) -> None:
    """Each study's objective per trial (pruned ones at their last running mean), the best so far, the paper's."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(11, 4.2), layout="constrained")
    for ax, (title, study) in zip(fig.subplots(1, len(studies)), studies.items()):
        _history(ax, study, title)
    fig.suptitle("Optimisation history: mean 3-D RMSE over the training flights (divergence penalised)")
    fig.savefig(path, dpi=100)


def draw_importances(importances: dict[str, dict[str, float]], path: Path, top: int = 15) -> None:
    """The ``top`` importances of each study (title: parameter name: importance, largest first) as bars."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(11, 4.8), layout="constrained")
    for ax, (title, values) in zip(fig.subplots(1, len(importances)), importances.items()):
        names = list(values)[:top][::-1]
        ax.barh(names, [values[n] for n in names])
        ax.set_title(f"{title}: PED-ANOVA importance (top {min(top, len(values))})", fontsize=9)
        ax.tick_params(axis="y", labelsize=7)
        ax.grid(True, axis="x", alpha=0.3)
    fig.savefig(path, dpi=100)


def draw_mfs(axis: Axis, tuned: Any, path: Path) -> None:
    """The membership functions of e, ė and r (Tables 4, 5) of ``axis``'s fuzzy critic: paper's above, tuned below."""
    from matplotlib.figure import Figure

    e_unit, de_unit = FIGURE_AXES[axis]
    fig = Figure(figsize=(13, 8.2), layout="constrained")
    rows = fig.subplots(2, 3)
    for row, (what, table) in zip(rows, (("paper (Tables 4, 5)", FUZZY_CRITIC_TABLES[axis]), ("tuned", tuned))):
        _draw_partition(row[0], table.inputs.error, f"e ({e_unit})")
        _draw_partition(row[1], table.inputs.error_rate, f"\u0117 ({de_unit})")
        _draw_partition(row[2], table.output, "r")
        row[0].set_title(what, loc="left", fontsize=9)
    fig.suptitle(f"Fuzzy critic of the {axis_label(axis)} controller: membership functions, paper (top) and tuned")
    fig.savefig(path, dpi=90)


def draw_surfaces(axis: Axis, tuned: Any, path: Path, points: int = 41) -> None:
    """The critic surface r(e, ė) of ``axis``'s paper and tuned fuzzy critic on one grid (``points`` x ``points``)."""
    from matplotlib.figure import Figure

    paper = FUZZY_CRITIC_TABLES[axis]
    lo_e = max(abs(v) for t in (paper, tuned) for v in plot_range(t.inputs.error))
    lo_d = max(abs(v) for t in (paper, tuned) for v in plot_range(t.inputs.error_rate))
    e, de = np.meshgrid(np.linspace(-lo_e, lo_e, points), np.linspace(-lo_d, lo_d, points))
    e_unit, de_unit = FIGURE_AXES[axis]
    fig = Figure(figsize=(12, 5.0), layout="constrained")
    for k, (what, table) in enumerate((("paper (Tables 4-6)", paper), ("tuned", tuned))):
        critic = FuzzyCritic(table)
        ax = fig.add_subplot(1, 2, k + 1, projection="3d")
        ax.plot_surface(e, de, critic.evaluate(e, de), cmap="viridis", linewidth=0, antialiased=True)
        ax.set_xlabel(f"e ({e_unit})")
        ax.set_ylabel(f"\u0117 ({de_unit})")
        ax.set_zlabel("r")
        ax.set_zlim(-0.75, 0.75)
        ax.set_title(f"{what}", fontsize=9)
    fig.suptitle(f"Critic surface r(e, \u0117), {axis_label(axis)} controller (same axes for both)")
    fig.savefig(path, dpi=90)
