"""The tuning report: validation of the tuned critics against the hand-tuned ones and every baseline, figures.

    python -m sims.experiments.tuning.report --fuzzy studies/fuzzy-flight --pd studies/pd-flight --out docs/tuning.md

flies the validation set of the studies' split (never flown inside the objective) with the paper's and
the tuned fuzzy and PD critics and every baseline, stores one row per flight in
``<images>/validation.parquet`` (zstd Parquet; a former ``validation.json`` there is still read), and writes
the Markdown report from those rows (with ``--reuse`` the stored rows are read back instead of flown again:
the same table either way). Its figures are drawn from the studies alone (their trials: ``study.db``, or the
``trials.parquet`` that ``sims.tune`` exports; the tuned fuzzy critic's tables) into ``--figures`` (default:
the ``--images`` folder): a report on the same studies as another one, validated on other flights, points
``--figures`` at that report's folder and links its figures instead of storing copies.
"""

from __future__ import annotations

import argparse
import json
import math
import multiprocessing
import os
import tempfile
import time
from dataclasses import asdict, replace
from datetime import datetime, timezone
from pathlib import Path
from typing import Any, Sequence

import numpy as np
import optuna
from scipy import stats

from acnfc.baselines import Baseline
from acnfc.critic_file import read_critic_file, write_critic_file
from acnfc.critics import Critic, FuzzyCritic
from acnfc.figures import _draw_partition, axis_label, plot_range
from acnfc.tables import FUZZY_CRITIC_TABLES, LEARNING_RATES, PD_CRITIC_GAINS, Axis
from acnfc.tuning import CriticParameters, build, critic_slopes
from sims.config.tree import BaselineController
from sims.config.options import flatten
from sims.experiments.benchmark import controller_notes
from sims.experiments.tuning.flights import SPLITS, TrainingFlight
from sims.experiments.tuning.objective import controller_for, fly_candidate, fly_set, mean_cost
from sims.experiments.tuning.study import (TRIALS_TABLE, VALIDATION_TABLE, StudyDefinition, code_version,
                                           load_trials, open_study, preset, preset_name, read_rows,
                                           read_validation, score_columns, write_rows)

__all__ = ["main"]

_UNITS = {Axis.X: ("m", "m/s"), Axis.Z: ("m", "m/s"), Axis.PHI: ("rad", "rad/s")}


CONTROLLERS = ("ACNFC fuzzy, tuned", "ACNFC fuzzy, paper (hand)", "ACNFC PD, tuned", "ACNFC PD, paper (hand)",
               *(b.value for b in Baseline))
#: Where a tuned file also sets the flight preset's dead-zone and leakage: each half of it alone, to show which
#: of the two the gain comes from (the tuned tables with the preset's values; the paper's tables with the tuned).
ABLATIONS = ("ACNFC fuzzy, tuned tables only", "ACNFC fuzzy, tuned dead-zone/leakage only",
             "ACNFC PD, tuned gains only", "ACNFC PD, tuned dead-zone/leakage only",
             "ACNFC PD at the tuned fuzzy point", "ACNFC fuzzy at the tuned PD point")
#: The last two exist where both studies searched the same rows (``--space gains`` against the PD space): each
#: tuned point built as the other critic, which separates the critic's own effect from what the search found.
SWAPS = ABLATIONS[-2:]


def _ablation_files(fuzzy_file: Path, pd_file: Path, scratch: Path) -> dict[str, Path]:
    """The critic files of ``ABLATIONS`` (written into ``scratch``), for the tuned files that set options."""
    out = {}
    for title, what, path in (("fuzzy", "tables", fuzzy_file), ("PD", "gains", pd_file)):
        tuned = read_critic_file(path)
        if not tuned.learning_options:
            continue
        out[f"ACNFC {title}, tuned {what} only"] = write_critic_file(
            replace(tuned, learning_options={}), scratch / f"{title}-tables.toml")
        out[f"ACNFC {title}, tuned dead-zone/leakage only"] = write_critic_file(
            CriticParameters(tuned.critic, learning_options=tuned.learning_options, provenance=tuned.provenance),
            scratch / f"{title}-options.toml")
    fuzzy, pd = read_critic_file(fuzzy_file), read_critic_file(pd_file)
    if fuzzy.point and set(fuzzy.point) == set(pd.point):  # the same space's rows: swap the critics
        for name, critic, other in ((SWAPS[0], Critic.PD, fuzzy), (SWAPS[1], Critic.FUZZY, pd)):
            swapped = build(critic, other.point, {**other.provenance, "built_as": critic.value})
            out[name] = write_critic_file(swapped, scratch / f"swap-{critic.value}.toml")
    return out


def repeat_name(critic: Critic, folder: Path) -> str:
    """The row name of a repeated study's tuned critic (``--repeat-fuzzy``, ``--repeat-pd``)."""
    return f"ACNFC {'fuzzy' if critic is Critic.FUZZY else 'PD'}, tuned ({folder.name})"


def _controller(name: str, fuzzy_file: Path, pd_file: Path, files: dict[str, Path] | None = None) -> Any:
    cascade = preset()
    if name.startswith("ACNFC"):
        critic = Critic.FUZZY if name.startswith("ACNFC fuzzy") else Critic.PD
        tuned = fuzzy_file if critic is Critic.FUZZY else pd_file
        if files is not None and name in files:  # an ablation's file, or a repeated study's
            return controller_for(critic, cascade, str(files[name]))
        return controller_for(critic, cascade, str(tuned) if name.endswith("tuned") else "")
    return BaselineController(Baseline(name))


def _fly_one(job: tuple[str, Any, TrainingFlight]) -> dict:
    name, controller, flight = job
    score = fly_set([flight], controller, n_for_penalty=1)[0]
    trajectory, cell, seed = flight.label.split("/")
    return {"controller": name, "flight": flight.label, "trajectory": trajectory, "cell": cell,
            "seed": int(seed.removeprefix("seed")), **asdict(score)}


def fly_validation(definition: StudyDefinition, fuzzy_file: Path, pd_file: Path, jobs: int,
                   names: Sequence[str] = CONTROLLERS + ABLATIONS, also: dict[str, Path] | None = None) -> list[dict]:
    """One row per (controller, validation flight), for the controllers ``names`` (an ablation only where its
    tuned file sets the dead-zone and leakage) and the critic files ``also`` (row name: file)."""
    flights = definition.split.validation.flights()
    with tempfile.TemporaryDirectory(prefix="ablation-") as scratch:
        files = {**_ablation_files(fuzzy_file, pd_file, Path(scratch)), **(also or {})}
        names = [*names, *(also or {})]
        work = [(name, _controller(name, fuzzy_file, pd_file, files), flight)
                for name in names if name not in ABLATIONS or name in files for flight in flights]
        if jobs <= 1:
            return [_fly_one(job) for job in work]
        with multiprocessing.get_context("spawn").Pool(jobs) as pool:
            return pool.map(_fly_one, work, chunksize=4)


# ------------------------------------------------------------------------------------------- statistics
def _by(rows: list[dict], controller: str) -> dict[str, dict]:
    return {r["flight"]: r for r in rows if r["controller"] == controller}


def _paired(rows: list[dict], a: str, b: str) -> dict:
    """Paired comparison of controller a against b over the flights both complete: differences and ratios."""
    ra, rb = _by(rows, a), _by(rows, b)
    both = [k for k in ra if k in rb and not ra[k]["diverged"] and not rb[k]["diverged"]]
    diff = np.array([ra[k]["rmse_3d"] - rb[k]["rmse_3d"] for k in both])
    ratio = np.array([ra[k]["rmse_3d"] / rb[k]["rmse_3d"] for k in both])
    n = len(both)
    if n < 2:
        return {"n": n}
    t = stats.t.ppf(0.975, n - 1)
    half_d = t * diff.std(ddof=1) / math.sqrt(n)
    log_ratio = np.log(ratio)
    half_r = t * log_ratio.std(ddof=1) / math.sqrt(n)
    return {"n": n, "mean_diff_m": float(diff.mean()), "diff_ci_m": (float(diff.mean() - half_d),
                                                                     float(diff.mean() + half_d)),
            "geo_ratio": float(np.exp(log_ratio.mean())),
            "ratio_ci": (float(np.exp(log_ratio.mean() - half_r)), float(np.exp(log_ratio.mean() + half_r))),
            "wins": int(np.sum(diff < 0)),
            "mean_ratio": float(ra_mean(ra, both) / ra_mean(rb, both))}


def ra_mean(rows: dict[str, dict], keys: list[str]) -> float:
    return float(np.mean([rows[k]["rmse_3d"] for k in keys]))


def _summary(rows: list[dict], controller: str) -> dict:
    mine = [r for r in rows if r["controller"] == controller]
    done = [r["rmse_3d"] for r in mine if not r["diverged"]]
    cells = sorted({r["cell"] for r in mine})
    return {"flights": len(mine), "diverged": sum(r["diverged"] for r in mine),
            "mean": float(np.mean(done)) if done else math.nan,
            "cells": {c: float(np.mean([r["rmse_3d"] for r in mine if r["cell"] == c and not r["diverged"]] or
                                       [math.nan])) for c in cells}}


# ---------------------------------------------------------------------------------------------- figures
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
    from matplotlib.figure import Figure

    fig = Figure(figsize=(11, 4.2), layout="constrained")
    for ax, (title, study) in zip(fig.subplots(1, len(studies)), studies.items()):
        _history(ax, study, title)
    fig.suptitle("Optimisation history: mean 3-D RMSE over the training flights (divergence penalised)")
    fig.savefig(path, dpi=100)


def importances(study: optuna.Study) -> dict[str, float]:
    """PED-ANOVA importances (no scikit-learn needed) over the complete trials."""
    try:
        return optuna.importance.get_param_importances(
            study, evaluator=optuna.importance.PedAnovaImportanceEvaluator())
    except (RuntimeError, ValueError):
        return {}


def draw_importances(studies: dict[str, optuna.Study], path: Path, top: int = 15) -> dict[str, dict]:
    from matplotlib.figure import Figure

    fig = Figure(figsize=(11, 4.8), layout="constrained")
    found = {}
    for ax, (title, study) in zip(fig.subplots(1, len(studies)), studies.items()):
        values = importances(study)
        found[title] = values
        names = list(values)[:top][::-1]
        ax.barh(names, [values[n] for n in names])
        ax.set_title(f"{title}: PED-ANOVA importance (top {min(top, len(values))})", fontsize=9)
        ax.tick_params(axis="y", labelsize=7)
        ax.grid(True, axis="x", alpha=0.3)
    fig.savefig(path, dpi=100)
    return found


def draw_mfs(axis: Axis, tuned: Any, path: Path) -> None:
    from matplotlib.figure import Figure

    e_unit, de_unit = _UNITS[axis]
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
    from matplotlib.figure import Figure

    paper = FUZZY_CRITIC_TABLES[axis]
    lo_e = max(abs(v) for t in (paper, tuned) for v in plot_range(t.inputs.error))
    lo_d = max(abs(v) for t in (paper, tuned) for v in plot_range(t.inputs.error_rate))
    e, de = np.meshgrid(np.linspace(-lo_e, lo_e, points), np.linspace(-lo_d, lo_d, points))
    e_unit, de_unit = _UNITS[axis]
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


# ---------------------------------------------------------------------------------------------- report
def _ratio_text(p: dict) -> str:
    """"ratio [low, high]" of a ``_paired`` comparison ("nan [nan, nan]" for one of fewer than 2 pairs)."""
    low, high = p.get("ratio_ci", (math.nan, math.nan))
    return f"{p.get('geo_ratio', math.nan):.3f} [{low:.3f}, {high:.3f}]"


def _f(value: float, digits: int = 4) -> str:
    return "—" if value is None or (isinstance(value, float) and math.isnan(value)) else f"{value:.{digits}f}"


def read_definition(folder: Path) -> StudyDefinition:
    """The study definition in ``folder`` (its split checked against the code's: ``StudyDefinition.from_json``).

    Raises:
        ValueError: in one line, naming the folder: unreadable, not a definition, or a changed split.
    """
    try:
        return StudyDefinition.from_json(json.loads((folder / "definition.json").read_text(encoding="utf-8")))
    except ValueError as error:
        raise ValueError(f"{folder}: {error}") from None
    except (OSError, KeyError, TypeError) as error:
        raise ValueError(f"{folder}: no readable study definition ({error!r})") from None


def study_trials(folder: Path, definition: StudyDefinition) -> optuna.Study:
    """The trials of the study in ``folder``: its storage ``study.db`` where kept, else its ``trials.parquet``.

    Raises:
        ValueError: in one line, naming the folder, if it holds neither.
    """
    if (folder / "study.db").is_file():
        return open_study(definition, f"sqlite:///{folder / 'study.db'}")
    if (folder / TRIALS_TABLE).is_file():
        return load_trials(folder / TRIALS_TABLE)
    raise ValueError(f"{folder}: no trials to report (neither study.db nor {TRIALS_TABLE}; sims.tune writes both)")


def _study_facts(folder: Path) -> tuple[StudyDefinition, optuna.Study, dict]:
    definition = read_definition(folder)
    study = study_trials(folder, definition)
    timing = json.loads((folder / "timing.json").read_text()) if (folder / "timing.json").exists() else {}
    return definition, study, timing


def _cpu_line(timing: dict) -> str:
    """The CPU seconds a study's timing.json records, and what they mean for 2 free cores."""
    jobs = timing.get("jobs", 1)
    if "optimize_cpu_s" in timing:
        cpu, what = timing["optimize_cpu_s"], "of the optimisation (process and workers)"
    elif "command_cpu_s" in timing:
        cpu, what = timing["command_cpu_s"], f"({timing.get('command_cpu_note', 'the whole command')})"
    else:
        return "CPU time not recorded."
    return (f"{cpu:.0f} CPU s {what}, {jobs} worker(s): {cpu / 60:.1f} min on one free core, "
            f"{cpu / 120:.1f} min with 2 workers on 2 free cores (the goal: 200 trials under 30 min).")


def _trial_facts(study: optuna.Study) -> dict:
    trials = study.get_trials(deepcopy=False)
    states = {s.name: sum(t.state is s for t in trials) for s in optuna.trial.TrialState}
    walls = [t.user_attrs["wall_s"] for t in trials if "wall_s" in t.user_attrs]
    complete = [t for t in trials if t.state is optuna.trial.TrialState.COMPLETE and "flight_wall_s" in t.user_attrs]
    fly = [t.user_attrs["flight_wall_s"] for t in complete]
    overhead = [t.user_attrs["wall_s"] - t.user_attrs["flight_wall_s"] for t in complete]
    starts = [t.datetime_start for t in trials if t.datetime_start]
    ends = [t.datetime_complete for t in trials if t.datetime_complete]
    diverging = sum(1 for t in complete if t.user_attrs.get("diverged"))
    ordered = sorted(starts)
    gaps = [(b - a).total_seconds() for a, b in zip(ordered, ordered[1:])]
    return {"states": states, "mean_wall_s": float(np.mean(walls)) if walls else math.nan,
            "mean_flight_s": float(np.mean(fly)) if fly else math.nan,
            "mean_overhead_s": float(np.mean(overhead)) if overhead else math.nan,
            "span_s": (max(ends) - min(starts)).total_seconds() if starts and ends else math.nan,
            "complete_with_divergence": diverging, "trial_wall_sum_s": float(np.sum(walls)),
            "longest_gap_s": max(gaps) if gaps else 0.0}


def earlier_rows(fuzzy_folder: Path, pd_folder: Path) -> list[dict]:
    """The validation flights an earlier pair of studies flew at its end (each folder's validation rows: its
    tuned and its paper critic), as rows of ``fly_validation``'s controllers."""
    rows = []
    for critic, folder in (("fuzzy", fuzzy_folder), ("PD", pd_folder)):
        data = read_validation(folder)
        for which, name in (("tuned", "tuned"), ("paper", "paper (hand)")):
            rows += [{"controller": f"ACNFC {critic}, {name}", "flight": r["label"], "cell": r["label"].split("/")[1],
                      "rmse_3d": r["rmse_3d"], "diverged": r["diverged"]} for r in data[which]]
    return rows


def _earlier_section(pairs: Sequence[tuple[Path, Path]]) -> list[str]:
    L = ["## Earlier studies", "",
         "Each pair below ran to its budget and was validated once; each later design (split, space) was fixed "
         "after the earlier validation had been seen, before its own studies ran, and validates on seeds no "
         "earlier study flew, except where two pairs share a split: the later of those (the `gains` space after the "
         "`slopes` one) was designed from the earlier one's training objectives, before either's validation was "
         "read. Their numbers are computed by this report from the folders' own validation.parquet "
         "(each study's tuned and paper critic; the baselines were not flown there).", "",
         "| studies | split | space | training flights | validation flights (seeds) | tuned fuzzy vs paper fuzzy "
         "| diverged | tuned fuzzy / tuned PD, paired [95 % CI] | fuzzy better |", "|---|---|---|---|---|---|---|---|---|"]
    for fuzzy_folder, pd_folder in pairs:
        definition = read_definition(fuzzy_folder)
        rows = earlier_rows(fuzzy_folder, pd_folder)
        hand, tuned = _summary(rows, "ACNFC fuzzy, paper (hand)"), _summary(rows, "ACNFC fuzzy, tuned")
        vs_pd = _paired(rows, "ACNFC fuzzy, tuned", "ACNFC PD, tuned")
        split = definition.split
        start = ("smooth start " + f"{split.training.smooth_start:g} s" if split.training.smooth_start
                 else "the spiral's 5.1 m/s catch-up")
        seeds = split.validation.seeds
        L.append(f"| `{fuzzy_folder}`, `{pd_folder}` | `{definition.split_name}` | "
                 + f"{definition.space_name}, "
                 + ("critic + dead-zone, leakage" if definition.learning_options else "critic only")
                 + f" | {len(split.training)} (seeds {list(split.training.seeds)}, {start}) | {len(split.validation)} "
                 f"({seeds[0]}-{seeds[-1]}) | {_f(tuned['mean'])} m / {_f(hand['mean'])} m = "
                 f"{tuned['mean'] / hand['mean'] - 1:+.1%} | {tuned['diverged']}/{tuned['flights']} | "
                 f"{_ratio_text(vs_pd)} | "
                 f"{vs_pd.get('wins', 0)}/{vs_pd.get('n', 0)} |")
    return L + [""]


def _repeats_section(rows: list[dict], fuzzy_folder: Path, pd_folder: Path,
                     repeats: Sequence[tuple[Critic, Path]]) -> list[str]:
    """Every fuzzy run against every PD run on the validation flights: is the verdict the critic's or the search's?"""
    runs = {Critic.FUZZY: [("ACNFC fuzzy, tuned", fuzzy_folder)], Critic.PD: [("ACNFC PD, tuned", pd_folder)]}
    for critic, folder in repeats:
        runs[critic].append((repeat_name(critic, folder), folder))
    facts = {folder: _study_facts(folder) for critic in runs for _, folder in runs[critic]}

    def same_search(a: StudyDefinition, b: StudyDefinition) -> bool:
        """The same critic, space rows, preset and training flights (sampler, seed, budget, validation may differ)."""
        def keep(d: StudyDefinition) -> dict:  # the space by its rows: for PD every --space is the same rows
            return {k: v for k, v in d.to_json().items()
                    if k not in ("name", "seed", "sampler", "trials", "space_name", "split_name", "split")}

        return keep(a) == keep(b) and a.split.training == b.split.training

    def label(folder: Path) -> str:
        definition, study, _ = facts[folder]
        return (f"`{folder.name}` ({definition.sampler.value} seed {definition.seed}, {definition.trials} trials, "
                f"training {_f(study.best_value)})")

    differ = [f.name for critic in runs for _, f in runs[critic][1:]
              if not same_search(facts[f][0], facts[runs[critic][0][1]][0])]
    L = ["## Search repeats: the critic or the search's luck?", "",
         "Every run below searched the same space rows with the same preset and training flights as the committed "
         "study of its critic; they differ in the sampler, its seed and the budget (and the TPE runs were validated "
         "on other seeds, so these flights are held out for every one of them). Each tuned critic is flown on this "
         "page's validation flights. A cell is tuned fuzzy / tuned PD, paired over the flights both complete "
         "(geometric mean of per-flight ratios, 95 % CI), and on how many flights the fuzzy one is better. The "
         "training objective is each study's best (mean 3-D RMSE, m, over the training flights)."
         + (f" Runs whose search differs in more than that: {', '.join(differ)}." if differ else ""), "",
         "| fuzzy run | " + " | ".join(f"PD {label(f)}" for _, f in runs[Critic.PD]) + " |",
         "|---|" + "---|" * len(runs[Critic.PD])]
    uppers = []
    for fname, ffolder in runs[Critic.FUZZY]:
        cells = []
        for pname, _ in runs[Critic.PD]:
            p = _paired(rows, fname, pname)
            if p.get("n", 0) < 2:
                cells.append("—")
                continue
            uppers.append(p["ratio_ci"][1])
            cells.append(f"{_ratio_text(p)}, {p['wins']}/{p['n']}")
        L.append(f"| {label(ffolder)} | " + " | ".join(cells) + " |")
    below = sum(u < 1 for u in uppers)
    L += ["", f"{below} of {len(uppers)} fuzzy-PD pairings have the whole CI below 1 (the fuzzy run better)"
          + (": the verdict does not depend on which search run is taken." if uppers and below == len(uppers)
             else "; the verdict depends on which search runs are compared."), ""]
    return L


def write_report(out: Path, images: Path, fuzzy_folder: Path, pd_folder: Path, rows: list[dict],
                 validation_s: float | None, earlier: Sequence[tuple[Path, Path]] = (),
                 repeats: Sequence[tuple[Critic, Path]] = (), pool: Sequence[dict] = (),
                 validation: str | None = None, figures: Path | None = None) -> None:
    """Draw the figures into ``figures`` (default ``images``) and write the report ``out`` linking them."""
    figures = images if figures is None else figures
    fdef, fstudy, ftiming = _study_facts(fuzzy_folder)
    if validation is not None:  # --validation: the studies' training flights, validated on another split's seeds
        fdef = replace(fdef, split_name=validation)
    pdef, pstudy, ptiming = _study_facts(pd_folder)
    fuzzy = read_critic_file(fuzzy_folder / "critic.toml")
    pd = read_critic_file(pd_folder / "critic.toml")

    def rel(path: Path) -> str:
        """A figure's link, relative to the report's folder."""
        return Path(os.path.relpath(path, out.parent)).as_posix()

    draw_history({"fuzzy critic": fstudy, "PD critic": pstudy}, figures / "history.png")
    found = draw_importances({"fuzzy critic": fstudy, "PD critic": pstudy}, figures / "importance.png")
    for axis in _UNITS:
        draw_mfs(axis, fuzzy.critic_tables[axis], figures / f"mfs_{axis.value}.png")
        draw_surfaces(axis, fuzzy.critic_tables[axis], figures / f"surface_{axis.value}.png")

    names = list(dict.fromkeys(r["controller"] for r in rows))
    summaries = {n: _summary(rows, n) for n in names}
    cells = sorted({r["cell"] for r in rows})
    hand = summaries["ACNFC fuzzy, paper (hand)"]["mean"]
    vs_hand = _paired(rows, "ACNFC fuzzy, tuned", "ACNFC fuzzy, paper (hand)")
    vs_pd = _paired(rows, "ACNFC fuzzy, tuned", "ACNFC PD, tuned")
    pd_hand = _paired(rows, "ACNFC PD, tuned", "ACNFC PD, paper (hand)")
    hand_fuzzy_pd = _paired(rows, "ACNFC fuzzy, paper (hand)", "ACNFC PD, paper (hand)")
    vs_geo = _paired(rows, "ACNFC fuzzy, tuned", "geometric")
    tuned = summaries["ACNFC fuzzy, tuned"]
    change = tuned["mean"] / hand - 1.0
    ff, pf = _trial_facts(fstudy), _trial_facts(pstudy)

    L: list[str] = []
    L += ["# Systematic design of the fuzzy critic (issue 11)", "",
          "The paper's fuzzy critics (Tables 4-7) are expert heuristics. `python -m sims.tune` searches them with "
          "Optuna; this page reports the committed study, generated by"
          + (f" (a confirmatory run: the studies' tuned critics flown on the validation flights of split "
             f"`{validation}`, seeds no study or analysis had flown when it was decided)" if validation else ""),
          "", "```bash",
          *(f"nice -n 5 python -m sims.tune --critic {d.critic.value} --space {d.space_name} --split {d.split_name} "
            + ("" if d.learning_options else "--critic-only ")
            + (f"--sampler {d.sampler.value} " if d.sampler.value != "tpe" else "")
            + (f"--seed {d.seed} " if d.seed else "")
            + f"--trials {d.trials} --study {d.name} --jobs {t.get('timing', {}).get('jobs', 1)}   # {folder}/"
            for d, t, folder in ((fdef, ftiming, fuzzy_folder), (pdef, ptiming, pd_folder),
                                 *(_study_facts(f)[::2] + (f,) for _, f in repeats))),
          (f"cp {images}/pooled-fuzzy.toml critics/fuzzy-tuned.toml; cp {images}/pooled-pd.toml critics/pd-tuned.toml"
           if pool else
           f"cp {fuzzy_folder}/critic.toml critics/fuzzy-tuned.toml; cp {pd_folder}/critic.toml critics/pd-tuned.toml"),
          f"python -m sims.experiments.tuning.report --fuzzy {fuzzy_folder} --pd {pd_folder} --out {out}"
          + (f" --images {images}" if images != out.parent / "tuning" else "")
          + (f" --figures {figures}" if figures != images else "")
          + "".join(f" --repeat-{c.value} {f}" for c, f in repeats)
          + (" --pool " + " ".join(str(fuzzy_folder.parent / name) for name in dict.fromkeys(c["study"] for c in pool))
             if pool else "")
          + (f" --validation {validation}" if validation else "")
          + "".join(f" --earlier {a} {b}" for a, b in earlier),
          "```", "",
          ("The committed critic files are the pooled selection's (below: each critic's best on the training "
           "flights among every study's best point): " if pool else "The tuned critic file is ")
          + f"[`critics/fuzzy-tuned.toml`](../critics/fuzzy-tuned.toml) (the PD one "
          f"[`critics/pd-tuned.toml`](../critics/pd-tuned.toml)); fly it with `--critic-params`, e.g. "
          f"`python -m sims.fly --trajectory helix --variant flight --critic-params critics/fuzzy-tuned.toml`"
          + (" (the file sets the flight preset's dead-zone and leakage: another preset refuses it)."
             if fuzzy.learning_options else "."), ""]
    L += ["## What is searched", "",
          "`acnfc/tuning.py` parameterises the critics so that every candidate is valid by construction:",
          "",
          "- **inputs (Table 4)**: per input a symmetric N / Z / P partition: centre c (x 1/4 ... 4 of the "
          "paper's), Gaussian width w/c in [0.5, 2] (w >= c/2 keeps max membership >= e^-2 = 0.135 everywhere: "
          "some rule always fires), sigmoid slope s c in [1, 12] (the paper: 3 everywhere, w/c = 1);",
          "- **output (Table 5)**: NB/NS/Z/PS/PB symmetric and ordered, the outer centre fixed at the paper's "
          "0.45 (the output scale and the learning rate multiply each other: one of the two is redundant), "
          "PS centre / PB centre in [0.2, 0.9], widths / PB centre in [0.1, 0.6], PB slope x centre in [3, 20];",
          "- **rules (Table 6)**: kept symmetric and odd (r(-e, -ė) = -r(e, ė)), which forces Z on the "
          "anti-diagonal, and monotone; free: r(P, Z) in {PS, PB} and r(P, P) in {r(P, Z), PB};",
          "- **learning rates (Table 7)**: multipliers in [1/10, 10] of each rate, and for x/y the two "
          "breakpoints (t1 in [0.5, 15] s, t2 - t1 in [0.5, 15] s: ordered by construction);",
          "- **PD critic (Table 3)**: k1, k2 multipliers in [1/4, 4] and the same learning-rate dimensions.",
          *([f"- **the committed fuzzy study searched the `scaling` space** (`--space scaling`, "
             f"`acnfc.tuning.FUZZY_SCALING_SPACE`): per input only the centre multiplier (x 1/4 ... 4), which "
             f"scales the input's whole partition (the widths and slopes above are relative to it, so dr/de near "
             f"zero goes as 1 / multiplier: the fuzzy counterpart of the PD critic's k1 and k2), and the same "
             f"learning-rate dimensions; Tables 4-6's shapes and rules stay the paper's. 13 dimensions, as the PD "
             f"critic's. The full space (shapes, output sets and rules too) is the `full` row of the earlier "
             f"studies below."] if fdef.space_name == "scaling" else []),
          *([f"- **the committed fuzzy study searched the `{fdef.space_name}` space** (`--space {fdef.space_name}`, "
             f"`acnfc.tuning.FUZZY_{'SLOPE' if fdef.space_name == 'slopes' else 'GAIN'}_SPACE`): the fuzzy critic's "
             f"slopes at zero error, dr/de and dr/dė at (0, 0), as multipliers of Table 3's PD gains k1 and k2 over "
             f"the PD space's own range (x 1/4 ... 4; each input's centre is set so that the slope is the point's: "
             f"r(e; c) = r(e / c; 1))"
             + (", and per group where r saturates, Table 5's outer centre x 1/4 ... 4 with the slopes kept"
                if fdef.space_name == "slopes" else "")
             + "; Tables 4-6's shapes and rules stay the paper's"
             + ("" if fdef.space_name == "slopes" else " (Table 5's outer centre too)")
             + "; the same learning-rate dimensions. Both critics thus search the same near-zero-error behaviour"
             + (f", the fuzzy one with its saturation on top ({len(fdef.space)} dimensions against "
                f"{len(pdef.space)})." if fdef.space_name == "slopes" else
                ": the two spaces have the same rows (names, ranges, paper values), and the searches differ only "
                "in the critic they build.")
             + " The earlier spaces were multipliers of each critic's own paper values, and the paper's fuzzy "
             "attitude critic is 18 times flatter at zero than its PD one (dr/de 0.028 against k1 = 0.5): no fuzzy "
             "candidate could reach the attitude slopes the PD studies found best."]
            if fdef.space_name in ("slopes", "gains") else []),
          *(["- **the flight preset's learning switches** (both critics, `acnfc.tuning.LEARNING_SPACE`): the "
             "dead-zone on r in [0, 4] noise-floor standard deviations (the preset: 2) and the leakage toward the "
             "seed in [0, 1] /s (the preset: 0.2). The dead-zone is the last stage of the critic signal r, the "
             "leakage what pulls Eq. 18's consequents back; the critic file carries both (`[cascade]`), and "
             "flying it sets them on the flight preset."] if fdef.learning_options else []),
          "",
          f"x and y share parameters, and phi and theta (symmetric vehicle); psi keeps the paper's (every "
          f"trajectory holds yaw: nothing to tune it on). {len(fdef.space)} dimensions for the fuzzy critic, "
          f"{len(pdef.space)} for PD. "
          + ("Each parameter is a multiplier or a dimensionless shape of each axis's own paper value, so trial 0 "
             "of both studies is the paper's critic exactly (enqueued)" if fdef.space_name not in ("slopes", "gains") else
             "Trial 0 of each study (enqueued) is all multipliers 1: for PD the paper's critic exactly, for the fuzzy "
             "critic Tables 4-6's shapes with Table 3's slopes (the paper's fuzzy critic itself is outside this "
             "space: it is flown as the hand row of the tables below)")
          + (", in the flight preset with its own dead-zone and leakage." if fdef.learning_options else "."), ""]
    L += ["## How", "",
          (f"- Sampler: CMA-ES (`--sampler cmaes`, seeded), both studies started at the same point x0 (every "
           f"multiplier 1, the preset's dead-zone and leakage) with Optuna's default step; median pruner on the "
           f"running mean after each training flight (from trial {fdef.pruner_startup_trials})."
           if fdef.sampler.value == "cmaes" else
           f"- Sampler: multivariate TPE (seeded; CMA-ES started at the paper's critic is `--sampler cmaes`), "
           f"median pruner on the running mean after each training flight (from trial "
           f"{fdef.pruner_startup_trials})."),
          f"- Preset: **`{preset_name()}`** (`CascadeOptions.flight()`, `--variant flight`), the same for every "
          f"ACNFC row below; every field is in `studies/*/definition.json`.",
          f"- Objective: {fdef.to_json()['objective']}. One divergence among n flights adds >= 10 m to the mean, "
          f"more than any completed candidate's mean (< 10 m): no diverging candidate can win.",
          f"- Training ({len(fdef.split.training)} flights of {fdef.split.training.duration:g} s): trajectories "
          f"{', '.join(n for n, _ in fdef.split.training.trajectories)} x cells "
          f"{', '.join(c.name for c in fdef.split.training.cells)} x seeds {list(fdef.split.training.seeds)} "
          f"(split `{fdef.split_name}`" + (f", every flight smoothly started over {fdef.split.training.smooth_start:g} s"
                                           if fdef.split.training.smooth_start else "") + ").",
          f"- Validation ({len(fdef.split.validation)} flights of {fdef.split.validation.duration:g} s), flown only "
          f"for the best trial of each study: trajectories "
          f"{', '.join(n for n, _ in fdef.split.validation.trajectories)} x cells "
          f"{', '.join(c.name for c in fdef.split.validation.cells)} x seeds {list(fdef.split.validation.seeds)}. "
          f"No trajectory, cell or seed is shared with training (`Split` refuses it).",
          "- Both sets hold actuator lag, control delay and sensor noise, at different magnitudes and in different "
          "combinations (the flight preset with the hand critics survives every benchmark cell). The first study, "
          "on the reproduction preset, trained without actuator lag, and its tuned critic diverged on 2 of 24 "
          "validation flights with a 15 ms rotor lag.", ""]
    L += ["## Results on the validation set", "",
          "| controller | mean 3-D RMSE (m) | vs paper fuzzy | diverged | " + " | ".join(cells) + " |",
          "|---|---|---|---|" + "---|" * len(cells)]
    for n in names:
        s = summaries[n]
        L.append(f"| {n} | {_f(s['mean'])} | {s['mean'] / hand - 1:+.1%} | {s['diverged']}/{s['flights']} | "
                 + " | ".join(_f(s["cells"][c]) for c in cells) + " |")
    feedforward, preset_tuning = controller_notes(f"acnfc-fuzzy-{preset_name()}")
    L += ["", "What each controller had (every row flies the same plant, reference, cells and seeds; "
          "`sims.experiments.benchmark.CONTROLLER_NOTES`):", "",
          "| controller | reference feed-forward | tuning |", "|---|---|---|",
          f"| every ACNFC row | {feedforward} | {preset_tuning}; \"tuned\" and \"pooled\" rows: their critic file "
          f"(Tables 3-7, dead-zone, leakage) searched on the training flights above only; \"paper (hand)\" rows: "
          f"Tables 3-7 as printed |",
          *(f"| {b.value} | {' | '.join(controller_notes(b.value))} |" for b in Baseline)]
    L += ["", "Means over the completed flights (a baseline's diverged flights are counted in the diverged column, "
          "not in its mean). Paired comparisons over the flights both complete (each pair: the same trajectory, "
          "cell and seed), 95 % t intervals; ratios are geometric means of per-flight ratios:", "",
          "| comparison | pairs | mean difference (m) [95 % CI] | ratio [95 % CI] | first better |", "|---|---|---|---|---|"]
    ablation = [(f"{a} vs {b}", _paired(rows, a, b)) for a, b in (
        ("ACNFC fuzzy, tuned tables only", "ACNFC fuzzy, paper (hand)"),
        ("ACNFC fuzzy, tuned dead-zone/leakage only", "ACNFC fuzzy, paper (hand)"),
        ("ACNFC PD, tuned gains only", "ACNFC PD, paper (hand)"),
        ("ACNFC PD, tuned dead-zone/leakage only", "ACNFC PD, paper (hand)")) if a in names]
    swaps = [(f"{a} vs {b}", _paired(rows, a, b)) for a, b in (
        ("ACNFC fuzzy, tuned", SWAPS[0]), (SWAPS[1], "ACNFC PD, tuned")) if a in names and b in names]
    for label, p in (("tuned fuzzy vs paper fuzzy", vs_hand), ("tuned fuzzy vs tuned PD", vs_pd),
                     ("tuned PD vs paper PD", pd_hand), ("paper fuzzy vs paper PD", hand_fuzzy_pd),
                     ("tuned fuzzy vs geometric", vs_geo), *ablation, *swaps):
        if p.get("n", 0) >= 2:
            L.append(f"| {label} | {p['n']} | {p['mean_diff_m']:+.4f} [{p['diff_ci_m'][0]:+.4f}, "
                     f"{p['diff_ci_m'][1]:+.4f}] | {_ratio_text(p)} | {p['wins']}/{p['n']} |")
    pd_tuned = summaries["ACNFC PD, tuned"]
    pd_geo = _paired(rows, "ACNFC PD, tuned", "geometric")
    ci = vs_pd.get("ratio_ci", (math.nan, math.nan))
    same_rows = fdef.space_name == "gains"
    searches = (" Both studies searched the same rows from the same start with the same sampler and seed, so only the "
                "critic differs, and the searches still went different ways: how much of the gap is the critic and how "
                "much the search is in the same-point rows below, the search repeats and the pooled selection."
                if same_rows else "")
    if ci[1] < 1:
        verdict = "The tuned fuzzy critic beats the tuned PD critic (CI below 1): met." + searches
    elif ci[0] > 1:
        if same_rows:
            verdict = "The tuned **PD** critic is significantly better (CI above 1): not met." + searches
        elif len(fdef.space) == len(pdef.space):
            verdict = ("The tuned **PD** critic is significantly better (CI above 1): not met. The two searches had "
                       f"the same {len(fdef.space)} dimensions (a scaling factor per input, the rates, the dead-zone "
                       f"and leakage) and the same {fdef.trials} trials, so the size of the search does not explain "
                       "it; one candidate explanation, not tested here, is that the fuzzy r is bounded by Table 5's "
                       "outer sets while the PD critic's grows with the error.")
        else:
            verdict = ("The tuned **PD** critic is significantly better (CI above 1): not met. Whether that is the "
                       f"search (the same {fdef.trials} trials for {len(fdef.space)} fuzzy dimensions against "
                       f"{len(pdef.space)} PD ones) or the fuzzy critic itself (a bounded, saturating r) this study "
                       "does not settle; a longer fuzzy study or CMA-ES would tell.")
    else:
        verdict = "No significant difference (CI contains 1): not met." + searches
    L += ["", "### The goals, honestly", "",
          f"- **Tuned vs hand-tuned fuzzy, same preset: {change:+.1%}** mean 3-D RMSE (aim: -30 %): "
          + ("met" if change <= -0.30 else "not met")
          + f"; paired ratio {vs_hand.get('geo_ratio', math.nan):.3f} over the {vs_hand.get('n', 0)} flights both "
          f"complete. **Divergences: {tuned['diverged']} of {tuned['flights']}** validation flights (aim: 0): "
          + ("met." if tuned["diverged"] == 0 else "**not met**."),
          f"- **Tuned fuzzy vs tuned PD** (same budget, split, preset), paired over trajectories x cells x seeds: "
          f"ratio {_ratio_text(vs_pd)}, fuzzy better on "
          f"{vs_pd.get('wins', 0)}/{vs_pd.get('n', 0)} flights. " + verdict + _pooled_sentence(rows, out, validation),
          f"- **Ratio to the geometric controller** (per-flight geometric mean over the flights both complete): tuned "
          f"fuzzy {vs_geo.get('geo_ratio', math.nan):.2f} [{vs_geo.get('ratio_ci', (math.nan,) * 2)[0]:.2f}, "
          f"{vs_geo.get('ratio_ci', (math.nan,) * 2)[1]:.2f}]; tuned PD {pd_geo.get('geo_ratio', math.nan):.2f} "
          f"[{pd_geo.get('ratio_ci', (math.nan,) * 2)[0]:.2f}, {pd_geo.get('ratio_ci', (math.nan,) * 2)[1]:.2f}] "
          f"(ratio of means {tuned['mean'] / summaries['geometric']['mean']:.2f} and "
          f"{pd_tuned['mean'] / summaries['geometric']['mean']:.2f}). The aim beyond, below 1: "
          + ("met by the tuned fuzzy critic." if vs_geo.get("ratio_ci", (2, 2))[1] < 1 else
             "not met by the tuned fuzzy critic" + (", met by the tuned PD critic: the cascade can learn to track "
                                                    "this well, the fuzzy critic as searched did not."
                                                    if pd_geo.get("ratio_ci", (2, 2))[1] < 1 else ".")), ""]
    parts = dict(zip(("ft", "fo", "pt", "po"), (p for _, p in ablation))) if len(ablation) == 4 else {}
    if parts:
        _r = _ratio_text
        L += [f"- **Where the gain comes from** (each half of a tuned file alone, paired against the same critic's "
              f"paper values): fuzzy, the tuned tables and rates with the preset's dead-zone and leakage "
              f"{_r(parts['ft'])}, the paper's tables with the tuned dead-zone and leakage {_r(parts['fo'])}; PD, the "
              f"tuned gains and rates alone {_r(parts['pt'])}, the tuned dead-zone and leakage alone "
              f"{_r(parts['po'])}. "
              + ("The fuzzy study's gain is its dead-zone and leakage: its tables alone are worse than the paper's, "
                 "so the 200-trial search did not find fuzzy tables that generalise to the validation flights, "
                 "where it found PD gains that do. "
                 if parts["ft"]["ratio_ci"][0] > 1 and parts["pt"]["ratio_ci"][1] < 1 else ""), ""]
    if len(swaps) == 2:
        (_, at_fuzzy), (_, at_pd) = swaps

        def _c(p: dict) -> str:
            return f"{_ratio_text(p)}, fuzzy better on {p['wins']}/{p['n']}"

        L += [f"- **The critic itself, at the same point** (both studies searched the same rows, so each tuned point "
              f"can be built as the other critic): fuzzy / PD at the tuned fuzzy point {_c(at_fuzzy)}; at the tuned "
              f"PD point {_c(at_pd)}. Against the tuned pair's {vs_pd.get('geo_ratio', math.nan):.3f}, the rest of "
              f"the gap is the point the fuzzy study found: the same point flown with the PD critic is "
              f"{_paired(rows, SWAPS[0], 'ACNFC PD, tuned').get('geo_ratio', math.nan):.3f} x the tuned PD critic.",
              ""]
    for n in ("ACNFC fuzzy, tuned", "ACNFC PD, tuned"):
        lost = [r for r in rows if r["controller"] == n and r["diverged"]]
        if lost:
            L += [f"- {n} diverged on " + ", ".join(f"`{r['flight']}` at {r['diverged_at']:.1f} s" for r in lost)
                  + ". Its candidate was chosen on the training flights alone (the validation set never selects)."]
    L += [""]
    if repeats:
        L += _repeats_section(rows, fuzzy_folder, pd_folder, repeats)
    if pool:
        L += _pooled_section(rows, list(pool))
    L += ["## Training objective", "",
          "| study | trial 0 (all multipliers 1) | best | best trial | finished | pruned | complete trials with a divergence |",
          "|---|---|---|---|---|---|---|"]
    for title, study, facts in (("fuzzy", fstudy, ff), ("PD", pstudy, pf)):
        paper = [t.value for t in study.get_trials(deepcopy=False) if t.user_attrs.get("paper")]
        L.append(f"| {title} | {_f(paper[0] if paper else math.nan)} | {_f(study.best_value)} | "
                 f"{study.best_trial.number} | {facts['states']['COMPLETE'] + facts['states']['PRUNED']} | "
                 f"{facts['states']['PRUNED']} | {facts['complete_with_divergence']} |")
    L += ["", f"![optimisation history]({rel(figures / 'history.png')})", "",
          f"![parameter importances]({rel(figures / 'importance.png')})", "",
          "Importances are PED-ANOVA (Optuna's, no scikit-learn): which parameters separate the best 10 % of "
          "trials from the rest.", ""]
    top = list(found.get("fuzzy critic", {}).items())[:6]
    if top:
        L += ["Most important fuzzy parameters: " + ", ".join(f"`{k}` ({v:.2f})" for k, v in top) + ".", ""]
    L += ["## What the tuned critic changed", "",
          "Slopes of r at (0, 0) (central differences; docs/reproduction.md: near zero error the critic acts as a "
          "linear critic, and these slopes times the learning rate set how fast the networks learn):", "",
          "| axis | paper dr/de, dr/dė | tuned dr/de, dr/dė | paper eta | tuned eta (breakpoints s) | tuned PD k1, k2 (paper) |",
          "|---|---|---|---|---|---|"]
    for axis in (Axis.X, Axis.Y, Axis.Z, Axis.PHI, Axis.THETA):
        ps, ts = critic_slopes(FUZZY_CRITIC_TABLES[axis]), critic_slopes(fuzzy.critic_tables[axis])
        sched = fuzzy.learning_rates[axis]
        g, pg = pd.pd_gains[axis], PD_CRITIC_GAINS[axis]
        L.append(f"| {axis.value} | {ps[0]:.3g}, {ps[1]:.3g} | {ts[0]:.3g}, {ts[1]:.3g} | "
                 f"{', '.join(f'{r:.3g}' for r in LEARNING_RATES[axis].rates)} | "
                 f"{', '.join(f'{r:.3g}' for r in sched.rates)}"
                 + (f" ({', '.join(f'{b:.3g}' for b in sched.breakpoints_s)})" if sched.breakpoints_s else "")
                 + f" | {g.k1:.3g}, {g.k2:.3g} ({pg.k1:g}, {pg.k2:g}) |")
    L += [""]
    flight = preset()
    options = [(title, p.learning_options) for title, p in (("fuzzy", fuzzy), ("PD", pd)) if p.learning_options]
    if options:
        L += ["The flight preset's learning switches, tuned with each critic (the preset's hand values: dead-zone "
              f"{flight.critic_dead_zone:g} noise-floor standard deviations of r, leakage {flight.leakage:g} /s): "
              + "; ".join(f"{title} critic dead-zone {o.get('critic_dead_zone', flight.critic_dead_zone):.3g}, "
                          f"leakage {o.get('leakage', flight.leakage):.3g} /s" for title, o in options) + ".", ""]
    for axis in _UNITS:
        L += [f"![membership functions, {axis.value}]({rel(figures / f'mfs_{axis.value}.png')})", "",
              f"![critic surface, {axis.value}]({rel(figures / f'surface_{axis.value}.png')})", ""]
    L += ["## Where the time goes", "",
          "| study | workers | trials timed | mean trial wall (s) | of which flying (s, complete trials) | "
          "storage + sampler + building (s) | first to last trial (min) |", "|---|---|---|---|---|---|---|"]
    for title, facts, timing in (("fuzzy", ff, ftiming), ("PD", pf, ptiming)):
        L.append(f"| {title} | {timing.get('timing', {}).get('jobs', '?')} | "
                 f"{sum(facts['states'].values())} | {_f(facts['mean_wall_s'], 2)} | {_f(facts['mean_flight_s'], 2)} | "
                 f"{_f(facts['mean_overhead_s'], 2)} | {_f(facts['span_s'] / 60, 1)} |")
    L += ["",
          *[f"The {title} study stood still for {facts['longest_gap_s'] / 60:.1f} min between two trials (its "
            f"workers had stopped; it was continued with `--resume`), included in the span above."
            for title, facts in (("fuzzy", ff), ("PD", pf)) if facts["longest_gap_s"] > 120], "",
          "A trial is a candidate flown over the training flights; the flights are nearly all of it (each 20 s "
          "flight is ~2,000 control periods of MuJoCo RK4 plus six Mamdani centroids; the packaged model is "
          "compiled once per process, models.loader). Storage is ~45 SQLite writes per trial (one per parameter "
          "and per intermediate value): 0.9 s per trial with SQLite's defaults, 0.2 s in WAL mode with "
          "synchronous=NORMAL (what `sims.tune` sets). Pruned and diverging candidates are cheaper (their "
          "flights stop early). The wall times above depend on what else the machine ran; the CPU time does "
          "not, and divided by the workers it is the wall time on that many free cores:",
          *[f"- {title}: {_cpu_line(timing.get('timing', {}))}" for title, timing in (("fuzzy", ftiming),
                                                                                     ("PD", ptiming))],
          (f"Validation ({len(rows)} flights): {validation_s:.0f} s." if validation_s else ""), ""]
    L += ["## Reproduce, resume, distribute", "",
          "- `--resume` continues a study after Ctrl-C (the running trial is marked failed) or SIGKILL (its "
          "heartbeat stops; after 3 heartbeats it is failed and its parameters re-queued once; a trial killed "
          "before its first heartbeat is failed too); finished trials are committed when they end and never lost "
          "(tests/test_tune.py kills a run with SIGKILL and resumes it).",
          "- `--storage postgresql://...` (any Optuna RDB URL): every machine runs `python -m sims.tune --study "
          "NAME --storage URL --resume`; the definition (split, budget, preset) travels in the study's user "
          "attributes.",
          "- `--quick`: 4 trials of 2 s flights, seconds; what the tests run.", ""]
    if earlier:
        L += _earlier_section(earlier)
    out.write_text("\n".join(L) + "\n", encoding="utf-8")


POOLED = {Critic.FUZZY: "ACNFC fuzzy, pooled", Critic.PD: "ACNFC PD, pooled"}

#: The stored validation rows of a report, in its ``--images`` folder.
ROWS_TABLE = "validation.parquet"
_ROW_COLUMNS = [("controller", "string"), ("flight", "string"), ("trajectory", "string"), ("cell", "string"),
                ("seed", "int64"), *score_columns()]


def read_stored(images: Path) -> dict | None:
    """The stored rows of a report and what was stored with them (``preset``, ``preset_fields``, ``wall_s``,
    ``pool``) as one dict, from ``ROWS_TABLE`` or a former ``validation.json`` in ``images``; None if neither."""
    if (images / ROWS_TABLE).is_file():
        rows, meta = read_rows(images / ROWS_TABLE)
        return {**(meta or {}), "rows": rows}
    if (images / "validation.json").is_file():
        return json.loads((images / "validation.json").read_text(encoding="utf-8"))
    return None


def write_stored(images: Path, data: dict) -> Path:
    """Store ``data["rows"]`` as ``ROWS_TABLE`` in ``images``, the rest of ``data`` as its metadata.

    A ``validation.json`` there (the former form of the same rows) is superseded and removed.
    """
    path = write_rows(images / ROWS_TABLE, data["rows"], _ROW_COLUMNS, {k: v for k, v in data.items() if k != "rows"})
    (images / "validation.json").unlink(missing_ok=True)
    return path


def _pool_job(job: tuple[Critic, str, dict, list[TrainingFlight]]) -> dict:
    critic, study, point, flights = job
    scores = fly_candidate(build(critic, point), critic, preset(), flights)
    return {"critic": critic.value, "study": study, "training": mean_cost(scores),
            "diverged": sum(s.diverged for s in scores)}


def pool_point(folder: Path) -> dict:
    """The best point of the study in ``folder``, checked to build as both critics.

    Raises:
        ValueError: naming the folder, if it has no critic file or its point is not of the rows both critics share.
    """
    try:
        point = dict(read_critic_file(folder / "critic.toml").point)
        build(Critic.FUZZY, point), build(Critic.PD, point)
    except (OSError, ValueError) as error:
        raise ValueError(f"--pool {folder}: not a study whose best point builds as both critics ({error})") from None
    return point


def pool_candidates(definition: StudyDefinition, folders: Sequence[Path], jobs: int) -> list[dict]:
    """Each folder's best point flown as both critics on the training flights (``--pool``).

    Raises:
        ValueError: for a study whose point is not of the rows both critics share (``--space gains`` / PD).
    """
    flights = definition.split.training.flights()
    work = []
    for folder in folders:
        point = pool_point(folder)
        work += [(critic, folder.name, point, flights) for critic in Critic]
    if jobs <= 1:
        return [_pool_job(job) for job in work]
    with multiprocessing.get_context("spawn").Pool(jobs) as pool:
        return pool.map(_pool_job, work, chunksize=1)


def _pool_choice(pool: Sequence[dict], critic: Critic) -> dict:
    """The candidate ``critic`` takes in the pooled selection: its best on the training flights."""
    return min((c for c in pool if c["critic"] == critic.value), key=lambda c: c["training"])


def _pooled_files(pool: list[dict], folders: Sequence[Path], scratch: Path) -> dict[str, Path]:
    """Each critic's best candidate on training, written as a critic file, by its row name."""
    files = {folder.name: read_critic_file(folder / "critic.toml") for folder in folders}
    version = code_version()  # before the first file is written (writing it would make the tree "dirty")
    out = {}
    for critic in Critic:
        best = _pool_choice(pool, critic)
        source = files[best["study"]]
        params = build(critic, dict(source.point), {
            **source.provenance,  # the study, trial, budget, split and flights the point comes from
            "selection": "pooled: the best on the training flights of every candidate below, flown as this critic",
            "point_from_study": best["study"], "candidates": [f.name for f in folders],
            "training_objective": best["training"], "code_version": version,
            "date": datetime.now(timezone.utc).isoformat(timespec="seconds")})
        out[POOLED[critic]] = write_critic_file(params, scratch / f"pooled-{critic.value}.toml")
    return out


def _pooled_sentence(rows: list[dict], out: Path, validation: str | None) -> str:
    """The goals' line on the pooled selection, and where its confirmatory run is (tuning-pooled.md beside)."""
    p = _paired(rows, POOLED[Critic.FUZZY], POOLED[Critic.PD])
    if p.get("n", 0) < 2:
        return ""
    text = (f" **Equally tuned from the same candidates** (the pooled selection below: every study's best point, "
            f"each critic taking its best on training): fuzzy / PD {_ratio_text(p)}, fuzzy better on "
            f"{p['wins']}/{p['n']}: "
            + ("met" if p["ratio_ci"][1] < 1 else "not met") + ".")
    confirmation = out.parent / "tuning-pooled.md"
    if validation is None and confirmation.exists() and confirmation != out:
        text += (f" Its confirmatory run on seeds nothing had flown, decided before it was flown: "
                 f"[tuning-pooled.md]({confirmation.name}).")
    return text


def _pooled_section(rows: list[dict], pool: list[dict]) -> list[str]:
    studies = list(dict.fromkeys(c["study"] for c in pool))
    cost = {(c["study"], c["critic"]): c for c in pool}
    chosen = {critic: _pool_choice(pool, critic)["study"] for critic in Critic}
    L = ["## Pooled selection: both critics choose from the same candidates", "",
         "A secondary analysis, decided after the primary pair's training objectives had been seen (not its "
         "validation): the best point of every study below (all searched the same rows) is flown as both "
         "critics on the training flights, each critic takes its best on training, and the two are flown on the "
         "validation flights. Both critics thus get the same candidates, so no search's luck favours either; "
         "the selection is still on training alone.", "",
         "| candidate (study's best point) | fuzzy critic, training (m) | PD critic, training (m) | fuzzy / PD |",
         "|---|---|---|---|"]
    for study in studies:
        f, p = cost[(study, "fuzzy")], cost[(study, "pd")]
        mark = lambda critic: " **chosen**" if chosen[critic] == study else ""  # noqa: E731
        L.append(f"| `{study}` | {_f(f['training'])}{mark(Critic.FUZZY)} | {_f(p['training'])}{mark(Critic.PD)} | "
                 f"{f['training'] / p['training']:.3f} |")
    better = sum(cost[(s, "fuzzy")]["training"] < cost[(s, "pd")]["training"] for s in studies)
    paired = _paired(rows, POOLED[Critic.FUZZY], POOLED[Critic.PD])
    L += ["", f"At {better} of {len(studies)} candidate points the fuzzy critic trains better than the PD critic "
          f"at the same point."]
    if paired.get("n", 0) >= 2:
        L += [f"On the validation flights, pooled fuzzy (`{chosen[Critic.FUZZY]}`'s point) / pooled PD "
              f"(`{chosen[Critic.PD]}`'s point): ratio {_ratio_text(paired)}, fuzzy better on "
              f"{paired['wins']}/{paired['n']} flights, mean "
              f"difference {paired['mean_diff_m']:+.4f} m [{paired['diff_ci_m'][0]:+.4f}, "
              f"{paired['diff_ci_m'][1]:+.4f}]."]
    return L + [""]


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="python -m sims.experiments.tuning.report", description=__doc__.split("\n\n")[0])
    parser.add_argument("--fuzzy", type=Path, required=True, help="the fuzzy study's folder")
    parser.add_argument("--pd", type=Path, required=True, help="the PD study's folder")
    parser.add_argument("--out", type=Path, default=Path("docs/tuning.md"))
    parser.add_argument("--images", type=Path, default=None,
                        help="folder of the validation rows (validation.parquet) and pooled critic files, and of the "
                             "figures unless --figures (default: docs/tuning/ beside --out)")
    parser.add_argument("--figures", type=Path, default=None,
                        help="folder the figures are drawn into and linked from (default: --images); a report on the "
                             "same studies as another one passes that one's folder, so each figure is stored once")
    parser.add_argument("--jobs", type=int, default=2, help="processes flying the validation set")
    parser.add_argument("--reuse", action="store_true", help="read the stored validation rows, do not fly")
    parser.add_argument("--only", nargs="+", choices=CONTROLLERS + ABLATIONS, default=None, metavar="NAME",
                        help="fly only these controllers and replace their rows in the stored ones (the others are "
                             f"kept); names: {', '.join(CONTROLLERS + ABLATIONS)}")
    parser.add_argument("--no-report", action="store_true", help="only fly and store the rows")
    parser.add_argument("--earlier", type=Path, nargs=2, action="append", default=[], metavar=("FUZZY", "PD"),
                        help="an earlier pair of study folders, summarised from their own validation.parquet (or a "
                             "former validation.json; repeat for several, oldest first)")
    for critic in Critic:
        parser.add_argument(f"--repeat-{critic.value}", type=Path, action="append", default=[], metavar="FOLDER",
                            help=f"another {critic.value} study of the same space rows, budget and training flights "
                                 f"(another sampler or seed), its critic flown on this validation set too: every "
                                 f"fuzzy run against every PD run (the critic, or the search's luck?); repeatable")
    parser.add_argument("--validation", choices=[n for n in SPLITS if n != "quick"], default=None, metavar="SPLIT",
                        help="fly the validation flights of this split (same training flights as the studies') "
                             "instead of the fuzzy study's own: a confirmatory test on seeds nothing has flown")
    parser.add_argument("--pool", type=Path, nargs="+", default=[], metavar="FOLDER",
                        help="studies of the rows both critics share: each one's best point flown as both critics on "
                             "the training flights, each critic's best on training flown on the validation flights")
    args = parser.parse_args(argv)
    studies = [("--fuzzy", args.fuzzy), ("--pd", args.pd), *(("--earlier", f) for pair in args.earlier for f in pair),
               *((f"--repeat-{c.value}", f) for c in Critic for f in getattr(args, f"repeat_{c.value}"))]
    for flag, folder in studies:  # refused in one line before anything is flown or written
        missing = [name for name in ("definition.json", "critic.toml") if not (folder / name).is_file()]
        if missing:
            parser.error(f"{flag} {folder}: not a study folder (no {' or '.join(missing)}; sims.tune writes them)")
    try:
        for folder in args.pool:
            pool_point(folder)
    except ValueError as error:
        parser.error(str(error))
    images = args.images or args.out.parent / "tuning"
    if args.reuse and read_stored(images) is None:
        parser.error(f"--reuse: no stored validation rows ({ROWS_TABLE} in {images}); run without --reuse once")
    definitions = {}
    for flag, folder in studies:
        try:
            definitions[folder] = read_definition(folder)
        except ValueError as error:
            parser.error(f"{flag} {error}")
    for flag, folder in studies if not args.no_report else ():
        if flag == "--earlier":  # summarised from the validation flights it flew at its end
            if not any((folder / name).is_file() for name in (VALIDATION_TABLE, "validation.json")):
                parser.error(f"{flag} {folder}: no validation rows ({VALIDATION_TABLE}; sims.tune writes it)")
        elif not any((folder / name).is_file() for name in ("study.db", TRIALS_TABLE)):  # figures, training tables
            parser.error(f"{flag} {folder}: no trials to report (neither study.db nor {TRIALS_TABLE}; sims.tune "
                         f"writes both)")
    definition = definitions[args.fuzzy]
    if args.validation is not None and not args.reuse:
        if SPLITS[args.validation].training != definition.split.training:
            parser.error(f"--validation {args.validation}: its training flights are not the studies'")
        definition = replace(definition, split_name=args.validation)
    repeats = [(Critic.FUZZY, f) for f in args.repeat_fuzzy] + [(Critic.PD, f) for f in args.repeat_pd]
    also = {repeat_name(critic, folder): folder / "critic.toml" for critic, folder in repeats}
    images.mkdir(parents=True, exist_ok=True)
    validation_s, pool = None, []
    if args.reuse:
        data = read_stored(images)
        rows, validation_s, pool = data["rows"], data.get("wall_s"), data.get("pool", [])
    else:
        began = time.perf_counter()
        names = args.only or CONTROLLERS + ABLATIONS
        if args.pool and not args.only:
            pool = pool_candidates(definition, args.pool, args.jobs)
            # the pooled critics are kept beside the figures (images/pooled-fuzzy.toml, pooled-pd.toml)
            also = {**also, **_pooled_files(pool, args.pool, images)}
        rows = fly_validation(definition, args.fuzzy / "critic.toml", args.pd / "critic.toml", args.jobs, names,
                              {} if args.only else also)
        validation_s = time.perf_counter() - began
        before = read_stored(images) if args.only else None
        if before is not None:
            kept = [r for r in before["rows"] if r["controller"] not in names]
            order = [*CONTROLLERS, *ABLATIONS, *dict.fromkeys(r["controller"] for r in before["rows"])]
            rows = sorted(kept + rows, key=lambda r: order.index(r["controller"]))
            validation_s += before.get("wall_s") or 0.0
            pool = before.get("pool", [])  # the pooled rows are kept, and the candidates they were chosen from
        write_stored(images, {"preset": preset_name(), "preset_fields": flatten(preset()), "wall_s": validation_s,
                              "rows": rows, "pool": pool})
    if not args.no_report:
        for folder in (args.out.parent, args.figures):
            if folder is not None:
                folder.mkdir(parents=True, exist_ok=True)
        write_report(args.out, images, args.fuzzy, args.pd, rows, validation_s, [tuple(p) for p in args.earlier],
                     repeats, pool, args.validation, args.figures)
    print(args.out)


if __name__ == "__main__":
    main()
