"""docs/reproduction-fit.md from fit studies: the best readings, their Table 10, what drives the fit, a noise guard.

Everything on the page is read from the studies' ``trials.parquet`` and ``definition.json`` or flown by this
module (the one-at-a-time changes from the best reading, its re-flights on 30 disturbance seeds and on other
spirals), in this process; nothing is typed in but the paper's own values (``sims.flight.metrics``).
"""

from __future__ import annotations

import json
import math
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np
import optuna
from optuna.trial import TrialState

from acnfc.critics import Critic
from sims.config.markdown import table
from sims.experiments.fit.objective import (CELL_NAMES, CHANGE_TOLERANCE_POINTS, DIVERGED, OBJECTIVE, RATIO_TOLERANCE, Fit,
                                            fit_of, fly_reading, paper_changes)
from sims.experiments.fit.space import CASES, DIMENSIONS, EXCLUDED, dimensions_of, reading
from sims.experiments.tuning.study import TRIALS_TABLE, load_trials
from sims.flight.metrics import PAPER_RMSE_M
from sims.output.policy import CommandOutputs
from sims.trajectory import Spiral

__all__ = ["DEFAULT_FOLDERS", "FIGURE", "OTHER_SPIRALS", "PAGE_OUTPUTS", "pareto_front", "write_page"]

#: The figure beside the page (docs/images/).
FIGURE = "reproduction-fit.png"
_DOCS = Path(__file__).resolve().parents[3] / "docs"
#: Where the committed page and its figure live: there the declared names are this command's own.
DEFAULT_FOLDERS = (_DOCS, _DOCS / "images")
#: What ``write_page`` writes: the page, and its figure in ``images/`` beside it (``sims.output.policy``).
PAGE_OUTPUTS = CommandOutputs("python -m sims.reproduce fit-report", "fit page", fixed=("reproduction-fit.md", FIGURE),
                              flag="--out")

#: Tables 8-9: how much the y RMSE rises under the disturbance, fuzzy and PD (0.1358 / 0.0948, 0.1540 / 0.1573).
_PAPER_RISE = (PAPER_RMSE_M[("fuzzy", True)][1] / PAPER_RMSE_M[("fuzzy", False)][1],
               PAPER_RMSE_M[("pd", True)][1] / PAPER_RMSE_M[("pd", False)][1])

#: Spirals other than Eq. 20's for the guard: another radius, another rate, another climb.
OTHER_SPIRALS: tuple[tuple[str, Spiral], ...] = (
    ("R 5 m", Spiral(radius=5.0)),
    ("w 0.3 rad/s", Spiral(angular_rate=0.3)),
    ("c 2 m/s", Spiral(climb_rate=2.0)),
)


@dataclass(frozen=True)
class Study:
    """One fit study as the page reads it: its definition and its completed trials."""

    folder: Path
    definition: dict
    trials: list[optuna.trial.FrozenTrial]
    timing: dict

    @property
    def name(self) -> str:
        return str(self.definition["name"])

    @property
    def space(self) -> str:
        return str(self.definition["space"])

    @property
    def completed(self) -> list[optuna.trial.FrozenTrial]:
        """Trials whose four flights all completed."""
        return [t for t in self.trials if t.value is not None and t.value < DIVERGED]

    @property
    def best(self) -> optuna.trial.FrozenTrial:
        return min(self.trials, key=lambda t: t.value)


def _load(folder: Path) -> Study:
    definition = json.loads((folder / "definition.json").read_text(encoding="utf-8"))
    study = load_trials(folder / TRIALS_TABLE)
    trials = [t for t in study.get_trials(deepcopy=False) if t.state is TrialState.COMPLETE and t.value is not None]
    timing_path = folder / "timing.json"
    timing = json.loads(timing_path.read_text(encoding="utf-8")) if timing_path.exists() else {}
    return Study(folder, definition, trials, timing)


def pareto_front(points: Sequence[tuple[float, float]]) -> list[int]:
    """Indices of the points (distance, value) no other point beats in both (lower is better), by distance."""
    order = sorted(range(len(points)), key=lambda i: (points[i][0], points[i][1]))
    front, best = [], math.inf
    for i in order:
        if points[i][1] < best:
            front.append(i)
            best = points[i][1]
    return front


def _changed(point: dict, at_least: float = 0.0) -> str:
    """What a point changes from today's reading, as ``name=value`` items: every choice changed, and the floats
    moved by more than ``at_least`` of their range (0: any move)."""
    items = []
    for d in DIMENSIONS:
        if d.name not in point or d.distance(point[d.name]) <= (0.0 if d.categorical else at_least):
            continue
        value = point[d.name]
        items.append(f"{d.name}={value:.3g}" if isinstance(value, float) and not d.categorical else
                     f"{d.name}={value}")
    return ", ".join(items) or "(today's reading)"


def _value(dimension, value) -> str:
    """A dimension's value for a table: floats to 4 significant digits, choices as they are."""
    return f"{value:.4g}" if isinstance(value, float) and not dimension.categorical else str(value)


def _fmt_change(values: Sequence[float | None]) -> list[str]:
    return ["–" if v is None or not math.isfinite(v) else f"{v:+.1f}" for v in values]


def _rmse_row(attrs: dict) -> list[float]:
    return [v for c, d in CASES for v in attrs["rmse_m"][f"{c.value} {'disturbed' if d else 'nominal'}"]]


def _fit_of_attrs(attrs: dict) -> Fit:
    rmse = {(c, d): attrs["rmse_m"][f"{c.value} {'disturbed' if d else 'nominal'}"] for c, d in CASES}
    return fit_of(rmse)


def _table10(columns: list[tuple[str, dict]]) -> list[str]:
    """Table 10 for the paper and each (label, trial attributes): both critics' RMSEs and the change row."""
    header = ["", "critic", "nominal x", "nominal y", "nominal z", "disturbed x", "disturbed y", "disturbed z"]
    rows = []
    for critic in (Critic.PD, Critic.FUZZY):
        paper = PAPER_RMSE_M[(critic.value, False)] + PAPER_RMSE_M[(critic.value, True)]
        rows.append(["paper", critic.value, *(f"{v:.4f}" for v in paper)])
        for label, attrs in columns:
            ours = attrs["rmse_m"][f"{critic.value} nominal"] + attrs["rmse_m"][f"{critic.value} disturbed"]
            rows.append([label, critic.value, *(f"{v:.4f} (×{v / p:.2f})" for v, p in zip(ours, paper))])
    rows.append(["paper", "change (%)", *_fmt_change(paper_changes())])
    for label, attrs in columns:
        rows.append([label, "change (%)", *_fmt_change(attrs["changes"])])
    return table(header, rows)


def _summary(fit: Fit) -> str:
    return (f"worst cell {fit.worst:.2f} (≤ 1 is the goal), worst RMSE ×{fit.worst_ratio:.2f}, worst change "
            f"{fit.worst_change_error:.1f} points off")


def _binding(fit: Fit, n: int = 3) -> str:
    """The ``n`` worst cells of ``fit`` with their normalised values."""
    order = sorted(range(len(fit.normalised)), key=lambda i: -fit.normalised[i])[:n]
    return ", ".join(f"{CELL_NAMES[i]} {fit.normalised[i]:.2f}" for i in order)


def _importances(study: Study) -> dict[str, float] | None:
    """PED-ANOVA importances of the dimensions over the completed trials (None if too few).

    Optuna's ``PedAnovaImportanceEvaluator`` (no scikit-learn needed, where fANOVA's random forest needs it): how
    much each dimension's distribution in the best 10 % of readings differs from its distribution over all
    of them, i.e. which choices the good readings share.
    """
    trials = study.completed
    if len(trials) < 30:
        return None
    verbosity = optuna.logging.get_verbosity()
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    try:
        in_memory = optuna.create_study(direction="minimize")
        in_memory.add_trials(trials)
    finally:
        optuna.logging.set_verbosity(verbosity)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # PED-ANOVA is "experimental"
        evaluator = optuna.importance.PedAnovaImportanceEvaluator()
        return optuna.importance.get_param_importances(in_memory, evaluator=evaluator)


def _one_at_a_time(point: dict, space: str) -> list[tuple[str, str, Fit]]:
    """From ``point``, each dimension moved alone to each other value (categoricals) or to its range's ends and
    today's value (floats), flown: (dimension, value, fit)."""
    out = []
    for d in dimensions_of(space):
        here = point[d.name]
        if d.categorical:
            others = [v for v in d.values if v != here]
        else:
            others = [v for v in (d.low, d.default, d.high) if not math.isclose(v, here, rel_tol=1e-9)]
        for value in others:
            fit, _ = fly_reading(reading({**point, d.name: value}))
            out.append((d.name, f"{value:.3g}" if isinstance(value, float) and not d.categorical else str(value), fit))
    return out


def _stats(values: Sequence[float], exp: bool = False) -> str:
    """mean ± std (max) of ``values`` (of exp(values) if ``exp``: log-ratios shown as factors)."""
    arr = np.array([math.exp(v) if exp else v for v in values if math.isfinite(v)])
    if arr.size == 0:
        return "–"
    return f"{arr.mean():.2f} ± {arr.std(ddof=1) if arr.size > 1 else 0.0:.2f} (max {arr.max():.2f})"


def _figure(studies: list[Study], out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (left, right) = plt.subplots(1, 2, figsize=(10, 4))
    colours = ("tab:blue", "tab:orange", "tab:green")
    for study, colour in zip(studies, colours):
        done = study.completed
        dist = [t.user_attrs["distance"] for t in done]
        value = [t.value for t in done]
        left.scatter(dist, value, s=6, alpha=0.35, color=colour, label=f"{study.name} ({len(done)} readings)")
        front = pareto_front(list(zip(dist, value)))
        left.step([dist[i] for i in front], [value[i] for i in front], where="post", color=colour, lw=1.5)
        x = [t.user_attrs["changes"][0] for t in done]
        y = [t.user_attrs["changes"][1] for t in done]
        right.scatter(x, y, s=6, alpha=0.35, color=colour, label=study.name)
    left.axhline(1.0, color="k", ls=":", lw=1)
    left.set_yscale("log")
    left.set_xlabel("distance from today's reading (choices changed)")
    left.set_ylabel("worst normalised cell (1 = goal)")
    left.set_title("fit against distance; lines: Pareto fronts")
    left.legend(fontsize=7)
    paper = paper_changes()
    today = fit_of_default_changes(studies)
    right.add_patch(plt.Rectangle((paper[0] - 10, paper[1] - 10), 20, 20, fill=False, ls=":", color="k"))
    right.plot([paper[0]], [paper[1]], "k*", ms=12, label="paper (±10 points)")
    if today is not None:
        right.plot([today[0]], [today[1]], "rs", ms=7, label="today's reading")
    right.set_xlabel("nominal x change, fuzzy vs PD (%)")
    right.set_ylabel("nominal y change (%)")
    right.set_xlim(-100, 60)
    right.set_ylim(-100, 60)
    right.set_title("Table 10's nominal x and y changes of every reading")
    right.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out, dpi=72)
    plt.close(fig)


def fit_of_default_changes(studies: list[Study]) -> list[float] | None:
    """Today's change row, from the enqueued first trial of a study."""
    for study in studies:
        for t in study.trials:
            if t.user_attrs.get("default"):
                return t.user_attrs["changes"]
    return None


def write_page(folders: Sequence[Path], out: Path, *, seeds: int = 30, guard: bool = True,
               quiet: bool = False) -> None:
    """Write the page ``out`` and its figure (``docs/images/FIGURE`` beside a page in docs/) from ``folders``."""
    studies = [_load(Path(f)) for f in folders]

    def say(text: str) -> None:
        if not quiet:
            print(f"fit-report: {text}", flush=True)

    today_attrs = next((t.user_attrs for s in studies for t in s.trials if t.user_attrs.get("default")), None)
    if today_attrs is None:
        today_attrs = fly_reading(reading({}))[1]
    lines = [
        "# Can any reading of the paper give its Tables 8-10?",
        "",
        "Generated by `python -m sims.reproduce fit-report` from the studies "
        + ", ".join(f"`{s.folder}`" for s in studies)
        + " (made by `python -m sims.reproduce fit`); every number is read from their trials or flown by that "
          "command. The reproduction's own report is [reproduction/report.md](reproduction/report.md); the "
          "choices and their reasons are in [reproduction.md](reproduction.md).",
        "",
        "## The question",
        "",
        "The reproduction (`CascadeOptions()`, the reading chosen by hand) flies every case within ×1.63 of Tables "
        "8-9 but gives the fuzzy critic a −30 % x advantage where the paper has −71 %. Is the gap a reading not "
        "tried, or a result the text cannot give? Each trial below is one reading: one value for every choice "
        "the paper leaves open, the same for all four cases (PD and fuzzy critics, nominal and disturbed), flown "
        "on Eq. 20's spiral for 40 s from rest, seed 0.",
        "",
        "## The space",
        "",
        "Each dimension is an existing option (`acnfc/options.py`, `acnfc/critics.py`, `sims/config/tree.py`, "
        "or Table 7 through a critic file). The `text` space holds what the text leaves open; the `stretch` "
        "space adds two factors with only a weak textual reason, to show what it would take.",
        "",
        *table(["dimension", "option", "interprets", "plausible values", "why these", "today's", "space"],
               ([f"`{d.name}`", f"`{d.option}`", d.interprets, d.shown(), d.why, f"{d.default}", d.space]
                for d in DIMENSIONS)),
        "",
        "Left out, with the reason:",
        "",
        *[f"- `{name}`: {why}" for name, why in EXCLUDED],
        "",
        "## The objective",
        "",
        f"{OBJECTIVE}. The distance from today's reading counts the choices changed (a float by the fraction "
        "of its range moved, on a log scale where the range is searched so). Goal: every Table 8-9 RMSE within "
        f"×{RATIO_TOLERANCE:g} and every Table 10 change within {CHANGE_TOLERANCE_POINTS:g} points, i.e. the "
        "worst cell ≤ 1.",
        "",
        "## The searches",
        "",
        *table(["study", "space", "sampler", "readings", "of which all four cases complete", "wall time",
                "s per reading (flights)"],
               ([f"`{s.name}`", s.space, s.definition["sampler"], str(len(s.trials)), str(len(s.completed)),
                 _wall(s.timing), _per_reading(s.timing)] for s in studies)),
        "",
    ]
    # ----- the best readings, per space (over every study of that space)
    spaces = [space for space in ("text", "stretch") if any(s.space == space for s in studies)]
    best = {space: min((t for s in studies if s.space == space for t in s.trials), key=lambda t: t.value)
            for space in spaces}
    today_fit = _fit_of_attrs(today_attrs)
    columns = [("today", today_attrs)] + [(f"best {space}", best[space].user_attrs) for space in spaces]
    lines += ["## The best readings", ""]
    for space in spaces:
        b = best[space]
        fit = _fit_of_attrs(b.user_attrs) if b.value < DIVERGED else None
        lines.append(f"- **best of the {space} space** (trial {b.number} of `{_study_of(studies, b).name}`): "
                     + (_summary(fit) + f"; goal met: **{'yes' if fit.goal_met else 'no'}**; the worst cells: "
                        + _binding(fit) if fit else "diverged")
                     + f". It changes: {_changed(b.params)}.")
    lines += [f"- **today's reading**: {_summary(today_fit)}; the worst cells: {_binding(today_fit)}.", "",
              "Table 10, side by side (RMSE in m, × the paper's):", "", *_table10(columns), "",
              "The readings in full (`sims.experiments.fit.space.reading(point)` builds the four flights of a point; "
              "a dimension a space does not hold is at today's value):", "",
              *table(["dimension", "today", *(f"best {space}" for space in spaces)],
                     ([f"`{d.name}`", _value(d, d.default),
                       *(_value(d, best[space].params.get(d.name, d.default)) for space in spaces)]
                      for d in DIMENSIONS)), ""]
    # ----- Pareto front
    lines += ["## Fit against distance from today's reading", "",
              "The readings no other reading of the same space beats in both (the Pareto front); \"what it "
              "changes\" lists the choices changed and the floats moved by at least a tenth of their range:", ""]
    for space in spaces:
        done = [t for s in studies if s.space == space for t in s.completed]
        points = [(t.user_attrs["distance"], t.value) for t in done]
        rows = []
        for i in pareto_front(points):
            t = done[i]
            fit = _fit_of_attrs(t.user_attrs)
            rows.append([f"{_study_of(studies, t).name} #{t.number}", f"{t.user_attrs['distance']:.2f}",
                         f"{t.value:.2f}", f"×{fit.worst_ratio:.2f}", *(_fmt_change(fit.changes)),
                         _changed(t.params, 0.1)])
        lines += [f"**{space} space** ({len(done)} readings that complete):", "",
                  *table(["reading", "distance", "worst cell", "worst RMSE", "nom. x (%)", "nom. y (%)", "nom. z (%)",
                          "dist. x (%)", "dist. y (%)", "dist. z (%)", "what it changes"], rows), ""]
    lines += [f"![fit against distance, and every reading's x and y changes](images/{FIGURE})", ""]
    # ----- reachability of the changes
    lines += ["## Is the paper's fuzzy advantage reachable?", ""]
    paper = paper_changes()
    for space in spaces:
        done = [t for s in studies if s.space == space for t in s.completed]
        if not done:
            continue
        ch = np.array([t.user_attrs["changes"] for t in done])
        near_x = [t for t in done if abs(t.user_attrs["changes"][0] - paper[0]) <= CHANGE_TOLERANCE_POINTS]
        near_xy = [t for t in near_x if abs(t.user_attrs["changes"][1] - paper[1]) <= CHANGE_TOLERANCE_POINTS]
        changes_ok = [t for t in done if max(abs(v) for v in t.user_attrs["change_errors"]) <= CHANGE_TOLERANCE_POINTS]
        within = [t for t in done if max(abs(v) for v in t.user_attrs["log_ratios"]) <= math.log(RATIO_TOLERANCE)]
        sentence = (f"- **{space} space** ({len(done)} readings that complete): nominal x change from "
                    f"{ch[:, 0].min():+.1f} % to {ch[:, 0].max():+.1f} %, y from {ch[:, 1].min():+.1f} % to "
                    f"{ch[:, 1].max():+.1f} %, z from {ch[:, 2].min():+.1f} % to {ch[:, 2].max():+.1f} %; disturbed y "
                    f"from {ch[:, 4].min():+.1f} % to {ch[:, 4].max():+.1f} %. {len(near_x)} readings put nominal x "
                    f"within 10 points of −70.6 %, {len(near_xy)} of them y within 10 of −39.8 % too; "
                    f"{len(changes_ok)} have all six changes within 10 points; {len(within)} have every RMSE "
                    f"within ×{RATIO_TOLERANCE:g}.")
        rise = np.array([t.user_attrs["rmse_m"]["fuzzy disturbed"][1] / t.user_attrs["rmse_m"]["fuzzy nominal"][1]
                         for t in done])
        rise_pd = np.array([t.user_attrs["rmse_m"]["pd disturbed"][1] / t.user_attrs["rmse_m"]["pd nominal"][1]
                            for t in done])
        sentence += (f" The disturbance's effect on y: the paper's fuzzy y RMSE rises ×{_PAPER_RISE[0]:.2f} under it "
                     f"(PD ×{_PAPER_RISE[1]:.2f}), which moves its y change by 28 points; over these readings the "
                     f"fuzzy y rises ×{rise.min():.2f} to ×{rise.max():.2f} (PD ×{rise_pd.min():.2f} to "
                     f"×{rise_pd.max():.2f}), and the y change moves by at most "
                     f"{np.abs(ch[:, 4] - ch[:, 1]).max():.1f} points.")
        if near_xy:
            b = min(near_xy, key=lambda t: t.value)
            sentence += (f" The best with nominal x and y both within 10 points ({_study_of(studies, b).name} "
                         f"#{b.number}): {_summary(_fit_of_attrs(b.user_attrs))}; changes "
                         f"{', '.join(_fmt_change(b.user_attrs['changes']))}; it changes {_changed(b.params, 0.1)}.")
        lines.append(sentence)
    lines.append("")
    # ----- importances and one-at-a-time
    lines += ["## Which choices drive the fit", ""]
    for s in studies:
        imp = _importances(s)
        if imp is None:
            continue
        top = list(imp.items())[:8]
        lines += [f"**`{s.name}`** ({s.definition['sampler']} sampler), importance of each choice for being among "
                  f"the best 10 % of its {len(s.completed)} completing readings (optuna's "
                  f"`PedAnovaImportanceEvaluator`; fANOVA's needs scikit-learn, not installed here; they sum to 1):",
                  "", *table(["dimension", "importance"], ([f"`{k}`", f"{v:.3f}"] for k, v in top)), ""]
    if guard:
        for space in spaces:
            b = best[space]
            if b.value >= DIVERGED:
                continue
            say(f"one at a time from the best reading of the {space} space")
            base = _fit_of_attrs(b.user_attrs)
            rows = []
            for name, value, fit in _one_at_a_time(b.params, space):
                rows.append((fit.value - base.value,
                             [f"`{name}`", value, f"{fit.value:.2f}", f"{fit.value - base.value:+.2f}",
                              *(_fmt_change(fit.changes[:2]) if fit.diverged == 0 else ["diverged", "–"])]))
            rows.sort(key=lambda r: -r[0])
            hurt = [r[1] for r in rows if r[0] > 0][:12]
            helps = [r[1] for r in rows if r[0] < 0]
            lines += [f"**One at a time from the best {space} reading** (worst cell {base.value:.2f}): each "
                      f"dimension moved alone to each other value (floats: to the ends of the range and to today's); "
                      f"the {len(hurt)} moves that hurt most" + (f", then the {len(helps)} that help{'s' if len(helps) == 1 else ''}" if helps else
                                                                   " (none helps: a local optimum of the one-at-a-time "
                                                                   "moves)") + ":", "",
                      *table(["dimension", "value", "worst cell", "change", "nominal x (%)", "nominal y (%)"],
                             hurt + helps), ""]
    # ----- guard
    lines += ["## Guard against fitting noise", ""]
    held: dict[str, dict[str, float]] = {}  # reading -> the guard's means, for the decision
    if guard:
        readings = [("today", {})] + [(f"best {space}", best[space].params) for space in spaces
                                      if best[space].value < DIVERGED]
        say(f"{seeds} disturbance seeds")
        rows = []
        for name, point in readings:
            fits = [fly_reading(reading(point), seed=seed)[0] for seed in range(seeds)]
            done = [f for f in fits if f.diverged == 0]
            held.setdefault(name, {})["seeds_worst"] = float(np.mean([f.worst for f in done])) if done else math.inf
            rows.append([name, f"{len(fits) - len(done)}", _stats([f.worst for f in done]),
                         _stats([f.worst_ratio for f in done]), _stats([f.changes[3] for f in done]),
                         _stats([f.changes[4] for f in done]), _stats([f.log_ratios[10] for f in done], exp=True)])
        lines += [f"Each reading flown with disturbance seeds 0-{seeds - 1} (the search used seed 0; the nominal "
                  "cases have no randomness, so only the disturbed ones move): mean ± standard deviation (max) over "
                  "the seeds.", "",
                  *table(["reading", "seeds diverged", "worst cell", "worst RMSE ×", "disturbed x change (%)",
                          "disturbed y change (%)", "fuzzy disturbed y ×"], rows), ""]
        say("other spirals")
        rows = []
        for label, spiral in OTHER_SPIRALS:
            for name, point in readings:
                fit, _ = fly_reading(reading(point), trajectory=spiral)
                errors = held.setdefault(name, {}).setdefault("spiral_errors", [])  # type: ignore[arg-type]
                errors.append(fit.worst_change_error if fit.diverged == 0 else math.inf)  # type: ignore[union-attr]
                rows.append([label, name, *(_fmt_change(fit.changes) if fit.diverged == 0 else ["diverged"] * 6),
                             f"{fit.worst_change_error:.1f}" if fit.diverged == 0 else "–"])
        lines += ["On spirals of another radius, rate and climb (Eq. 20 with one of R, w, c changed). The paper "
                  "has no numbers there, so only its change row can be compared: does the reading keep the "
                  "paper's fuzzy advantage off the spiral it was fitted on?", "",
                  *table(["spiral", "reading", "nominal x", "nominal y", "nominal z", "disturbed x", "disturbed y",
                          "disturbed z", "worst change error (points)"], rows), ""]
    else:
        lines += ["Not flown (`--no-guard`).", ""]
    lines += _decision(best, today_fit, held)
    figure_folder = out.parent / "images"
    figure_folder.mkdir(exist_ok=True)
    _figure(studies, figure_folder / FIGURE)
    out.write_text("\n".join(lines) + "\n", encoding="utf-8")


def _study_of(studies: list[Study], trial: optuna.trial.FrozenTrial) -> Study:
    return next(s for s in studies if any(t is trial for t in s.trials))


def _wall(timing: dict) -> str:
    runs = timing.get("timing", {}).get("runs_wall_s")
    return f"{sum(runs) / 60:.1f} min" if runs else "–"


def _per_reading(timing: dict) -> str:
    t = timing.get("timing", {})
    runs, n = t.get("runs_wall_s"), timing.get("finished_trials")
    mean = t.get("reading_wall_s_mean")
    if not runs or not n:
        return "–"
    return f"{sum(runs) / n:.2f} ({mean:.2f})" if mean else f"{sum(runs) / n:.2f}"


def _decision(best: dict, today: Fit, held: dict) -> list[str]:
    """The section on whether the default changes: the rule, the numbers, and the judgement."""
    lines = ["## Does the default change?", ""]
    if "text" not in best:
        return lines + ["No text-space study: no reading to weigh against today's.", ""]
    b = best["text"]
    fit = _fit_of_attrs(b.user_attrs)
    lines += [f"The rule: a reading replaces today's only if it is closer to the paper and at least as well "
              f"justified by the text. The best text-space reading is closer (worst cell {fit.worst:.2f} against "
              f"today's {today.worst:.2f}) but it changes {_changed(b.params, 0.1)}."]
    guard = held.get("best text")
    if guard and "today" in held:
        seeds = f"over the disturbance seeds its worst cell averages {guard['seeds_worst']:.2f} (today's " \
                f"{held['today']['seeds_worst']:.2f})"
        spirals = ", ".join(f"{a:.0f}" if math.isfinite(a) else "diverged" for a in guard["spiral_errors"])
        spirals_today = ", ".join(f"{a:.0f}" if math.isfinite(a) else "diverged" for a in held["today"]["spiral_errors"])
        flies = sum(math.isfinite(a) for a in guard["spiral_errors"])
        flies_today = sum(math.isfinite(a) for a in held["today"]["spiral_errors"])
        lines[-1] += (f" The guard: {seeds}; on the other spirals its worst change error is {spirals} points "
                      f"(today's {spirals_today}): it flies {flies} of the {len(OTHER_SPIRALS)} other spirals, "
                      f"today's reading {flies_today}.")
    met = [t for t in best.values() if t.value < DIVERGED and _fit_of_attrs(t.user_attrs).goal_met]
    lines += ["", ("Some reading meets the goal (see the best readings above)." if met else
                   "No reading of either space meets the goal."), "", DECISION, ""]
    return lines


#: The judgement the numbers above leave to a reader: the one paragraph of the page not computed.
DECISION = (
    "**Today's reading stays the default.** The closest reading is not better justified: it moves the seed "
    "poles of every loop and several of the other choices (the Mamdani operators, the output range, the tilt "
    "limit, the noise), and no sentence of the paper states any of them. Their values are chosen by the fit to the very "
    "tables the reproduction is meant to test, so adopting them would turn its agreement with Tables 8-10 into "
    "a fitted result. Today's values each have a reason of their own: pole placement on the linearised hover "
    "model with the attitude loop an order of magnitude faster, the universe that covers every output set, a "
    "noise at 10 % of the roll authority (docs/reproduction.md). The best readings stay one call away "
    "(`reading(point)` with the table above), and this page is regenerated from the studies.")
