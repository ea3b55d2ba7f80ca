"""The tuning report's facts: every number and judgement docs/tuning.md states, as frozen dataclasses.

Computed from the stored validation rows (``report_rows``), the studies' folders (definition, trials, timing,
critic file), the pooled candidates and the earlier pairs' own validation rows. ``report_markdown`` formats a
``ReportFacts`` and computes nothing; ``report_figures`` draws from the same studies (and names the files the
facts link).

Comparisons are paired over the flights both controllers complete (each pair: the same trajectory, cell and
seed), with 95 % Student t intervals of the mean difference and of the mean log ratio (a ratio's interval is
the exponential of the latter's: the geometric mean of the per-flight ratios).
"""

from __future__ import annotations

import enum
import json
import math
import os
import types
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Sequence

import numpy as np
import optuna
from scipy import stats

from acnfc.baselines import BASELINES
from acnfc.critic_file import read_critic_file
from acnfc.critics import Critic
from acnfc.tables import FUZZY_CRITIC_TABLES, LEARNING_RATES, PD_CRITIC_GAINS, Axis
from acnfc.tuning import HORIZON_BREAKPOINTS, LEGACY_BREAKPOINTS, critic_slopes
from sims.experiments.benchmark import controller_notes
from sims.experiments.leaderboard import acnfc_feedforward
from sims.experiments.tuning.report_figures import FIGURE_AXES, HISTORY, IMPORTANCE, critic_figures
from sims.experiments.tuning.report_rows import POOLED, SWAPS, repeat_name
from sims.experiments.tuning.study import (TRIALS_TABLE, StudyDefinition, load_trials, open_study, preset, preset_name,
                                           read_validation)

__all__ = ["Paired", "ReportFacts", "StudyFacts", "Summary", "TrialFacts", "Verdict", "earlier_rows", "paired",
           "ped_anova_importances", "pool_choice", "read_definition", "report_facts", "study_facts", "study_trials",
           "summary", "trial_facts"]

_NAN_PAIR = (math.nan, math.nan)


# ------------------------------------------------------------------------------------------- statistics
@dataclass(frozen=True)
class Paired:
    """Controller a against controller b over the validation flights both complete.

    Fewer than two pairs leave everything but ``n`` at nan (``wins`` at 0): no interval to state.
    """

    n: int  # pairs: flights both completed
    mean_diff_m: float = math.nan  # mean of a - b, 3-D RMSE (m)
    diff_ci_m: tuple[float, float] = _NAN_PAIR  # its 95 % t interval (m)
    geo_ratio: float = math.nan  # geometric mean of the per-flight ratios a / b
    ratio_ci: tuple[float, float] = _NAN_PAIR  # its 95 % interval (t interval of the mean log ratio)
    wins: int = 0  # flights a is better on

    @property
    def comparable(self) -> bool:
        """Two pairs or more: the intervals exist."""
        return self.n >= 2


def _by(rows: list[dict], controller: str) -> dict[str, dict]:
    return {r["flight"]: r for r in rows if r["controller"] == controller}


def paired(rows: list[dict], a: str, b: str) -> Paired:
    """Paired comparison of controller a against b over the flights both complete: differences and ratios."""
    ra, rb = _by(rows, a), _by(rows, b)
    both = [k for k in ra if k in rb and not ra[k]["diverged"] and not rb[k]["diverged"]]
    diff = np.array([ra[k]["rmse_3d"] - rb[k]["rmse_3d"] for k in both])
    ratio = np.array([ra[k]["rmse_3d"] / rb[k]["rmse_3d"] for k in both])
    n = len(both)
    if n < 2:
        return Paired(n)
    t = stats.t.ppf(0.975, n - 1)
    half_d = t * diff.std(ddof=1) / math.sqrt(n)
    log_ratio = np.log(ratio)
    half_r = t * log_ratio.std(ddof=1) / math.sqrt(n)
    return Paired(n=n, mean_diff_m=float(diff.mean()),
                  diff_ci_m=(float(diff.mean() - half_d), float(diff.mean() + half_d)),
                  geo_ratio=float(np.exp(log_ratio.mean())),
                  ratio_ci=(float(np.exp(log_ratio.mean() - half_r)), float(np.exp(log_ratio.mean() + half_r))),
                  wins=int(np.sum(diff < 0)))


@dataclass(frozen=True)
class Summary:
    """One controller's validation flights: how many, how many diverged, the mean 3-D RMSE of the others (m),
    overall and per cell (nan where none completed)."""

    flights: int
    diverged: int
    mean_m: float
    cells_m: dict[str, float]


def summary(rows: list[dict], controller: str) -> Summary:
    """``controller``'s ``Summary`` over its rows."""
    mine = [r for r in rows if r["controller"] == controller]
    done = [r["rmse_3d"] for r in mine if not r["diverged"]]
    cells = sorted({r["cell"] for r in mine})
    return Summary(flights=len(mine), diverged=sum(r["diverged"] for r in mine),
                   mean_m=float(np.mean(done)) if done else math.nan,
                   cells_m={c: float(np.mean([r["rmse_3d"] for r in mine if r["cell"] == c and not r["diverged"]] or
                                             [math.nan])) for c in cells})


# ------------------------------------------------------------------------------------------- studies
def _recorded_feedforward(folder: Path) -> str:
    """The feed-forward of the preset the study in ``folder`` flew, from its recorded fields (a later change of
    the preset does not rewrite what an earlier study flew); the current preset's if none is recorded."""
    try:
        fields = json.loads((folder / "definition.json").read_text(encoding="utf-8"))["preset"]["fields"]
    except (OSError, ValueError, KeyError, TypeError):
        return controller_notes(f"acnfc-fuzzy-{preset_name()}")[0]
    return acnfc_feedforward(types.SimpleNamespace(**{k: v for k, v in fields.items() if "." not in k}))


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


@dataclass(frozen=True)
class TrialFacts:
    """What a study's trials say: how many ended in which state, the paper's and the best objective, the times.

    Objectives are the mean 3-D RMSE over the training flights (m, divergence penalised); times in seconds,
    nan where no trial recorded them.
    """

    states: dict[str, int]  # TrialState name: trials
    paper_value: float | None  # the paper's trial (trial 0): its objective; nan if none is marked, None if unfinished
    best_value: float
    best_trial: int
    complete_with_divergence: int  # complete trials with a diverged flight
    mean_wall_s: float  # per trial, every timed trial
    mean_flight_s: float  # of which flying, complete trials
    mean_overhead_s: float  # the rest (storage, sampler, building), complete trials
    span_s: float  # first start to last end
    longest_gap_s: float  # the longest pause between two trials' starts

    @property
    def paused(self) -> bool:
        """Over 2 min between two trials' starts: longer than any trial, the study's workers had stopped."""
        return self.longest_gap_s > 120


def trial_facts(study: optuna.Study) -> TrialFacts:
    """The ``TrialFacts`` of ``study``'s trials (their ``wall_s``, ``flight_wall_s``, ``diverged`` and ``paper``
    user attributes, as ``sims.tune`` records them)."""
    trials = study.get_trials(deepcopy=False)
    states = {s.name: sum(t.state is s for t in trials) for s in optuna.trial.TrialState}
    walls = [t.user_attrs["wall_s"] for t in trials if "wall_s" in t.user_attrs]
    complete = [t for t in trials if t.state is optuna.trial.TrialState.COMPLETE and "flight_wall_s" in t.user_attrs]
    fly = [t.user_attrs["flight_wall_s"] for t in complete]
    overhead = [t.user_attrs["wall_s"] - t.user_attrs["flight_wall_s"] for t in complete]
    starts = [t.datetime_start for t in trials if t.datetime_start]
    ends = [t.datetime_complete for t in trials if t.datetime_complete]
    ordered = sorted(starts)
    gaps = [(b - a).total_seconds() for a, b in zip(ordered, ordered[1:])]
    paper = [t.value for t in trials if t.user_attrs.get("paper")]
    return TrialFacts(
        states=states, paper_value=paper[0] if paper else math.nan, best_value=study.best_value,
        best_trial=study.best_trial.number,
        complete_with_divergence=sum(1 for t in complete if t.user_attrs.get("diverged")),
        mean_wall_s=float(np.mean(walls)) if walls else math.nan,
        mean_flight_s=float(np.mean(fly)) if fly else math.nan,
        mean_overhead_s=float(np.mean(overhead)) if overhead else math.nan,
        span_s=(max(ends) - min(starts)).total_seconds() if starts and ends else math.nan,
        longest_gap_s=max(gaps) if gaps else 0.0)


def ped_anova_importances(study: optuna.Study) -> dict[str, float]:
    """PED-ANOVA importances (no scikit-learn needed) over the complete trials, largest first; {} if none."""
    try:
        return optuna.importance.get_param_importances(
            study, evaluator=optuna.importance.PedAnovaImportanceEvaluator())
    except (RuntimeError, ValueError):
        return {}


@dataclass(frozen=True)
class StudyFacts:
    """One study folder: its definition, its ``timing.json`` ({} if none) and its trials' facts."""

    folder: Path
    definition: StudyDefinition
    timing: dict
    trials: TrialFacts


def study_facts(folder: Path, study: optuna.Study | None = None) -> StudyFacts:
    """The ``StudyFacts`` of the study in ``folder`` (its trials: ``study``, or read by ``study_trials``).

    Raises:
        ValueError: naming the folder, for an unreadable definition or no trials.
    """
    definition = read_definition(folder)
    study = study_trials(folder, definition) if study is None else study
    timing = json.loads((folder / "timing.json").read_text()) if (folder / "timing.json").exists() else {}
    return StudyFacts(folder, definition, timing, trial_facts(study))


# ------------------------------------------------------------------------------------------- sections
@dataclass(frozen=True)
class ResultRow:
    """A controller's line of the validation table: its summary and its mean against the paper fuzzy critic's."""

    name: str
    summary: Summary
    vs_paper: float  # mean / paper fuzzy mean - 1


class Verdict(enum.Enum):
    """Where the 95 % CI of tuned fuzzy / tuned PD lies: below 1, above 1, or across it."""

    FUZZY_BETTER = "fuzzy better"
    PD_BETTER = "PD better"
    NO_DIFFERENCE = "no difference"


@dataclass(frozen=True)
class Loss:
    """A tuned critic's diverged validation flights: (flight label, divergence time s) each."""

    controller: str
    flights: tuple[tuple[str, float], ...]


@dataclass(frozen=True)
class Goals:
    """The goals the page states, each with the numbers it is judged on."""

    change: float  # tuned fuzzy mean / paper fuzzy mean - 1 (aim: -30 %)
    change_met: bool
    vs_hand: Paired  # tuned fuzzy vs paper fuzzy
    tuned: Summary  # the tuned fuzzy critic's (aim: no divergence)
    vs_pd: Paired  # tuned fuzzy vs tuned PD
    verdict: Verdict
    same_rows: bool  # both studies searched the same rows (the fuzzy ``gains`` space)
    same_dimensions: bool  # both spaces have as many dimensions
    pooled: Paired  # pooled fuzzy vs pooled PD (n = 0 without a pooled selection)
    pooled_met: bool  # its whole CI below 1
    confirmation: str | None  # the confirmatory page's file name, linked where it exists beside the report
    vs_geo: Paired  # tuned fuzzy vs the geometric controller
    pd_vs_geo: Paired  # tuned PD vs the geometric controller
    means_to_geo: tuple[float, float]  # tuned fuzzy, tuned PD mean / geometric mean
    geo_met: tuple[bool, bool]  # tuned fuzzy, tuned PD: the whole CI of the ratio to geometric below 1
    ablations: tuple[tuple[str, Paired], ...]  # "a vs b": each half of a tuned file against the paper's
    fuzzy_gain_is_switches: bool  # fuzzy tables alone worse than the paper's, PD gains alone better
    swaps: tuple[tuple[str, Paired], ...]  # the critic itself at the tuned fuzzy, then the tuned PD point
    swap_vs_pd_tuned: Paired  # the tuned fuzzy point built as PD vs the tuned PD critic
    losses: tuple[Loss, ...]


@dataclass(frozen=True)
class Repeats:
    """Every fuzzy run against every PD run: ``cells[i][j]`` is fuzzy run i / PD run j (None: under 2 pairs)."""

    fuzzy: tuple[StudyFacts, ...]
    pd: tuple[StudyFacts, ...]
    cells: tuple[tuple[Paired | None, ...], ...]
    differ: tuple[str, ...]  # runs whose search differs in more than sampler, seed and budget
    below: int  # pairings whose whole CI is below 1
    pairings: int  # pairings with an interval

    @property
    def unanimous(self) -> bool:
        """Every pairing has the fuzzy run better (its whole CI below 1): the verdict is not the search's luck."""
        return bool(self.pairings) and self.below == self.pairings


@dataclass(frozen=True)
class PoolCandidate:
    """One study's best point flown as both critics on the training flights (objective, m)."""

    study: str
    fuzzy_training: float
    pd_training: float
    fuzzy_chosen: bool
    pd_chosen: bool

    @property
    def ratio(self) -> float:
        """Fuzzy / PD training objective at this point."""
        return self.fuzzy_training / self.pd_training


@dataclass(frozen=True)
class Pool:
    """The pooled selection: the candidates, how often fuzzy trains better, the chosen pair on validation."""

    candidates: tuple[PoolCandidate, ...]
    fuzzy_trains_better: int
    chosen: dict[Critic, str]  # critic: the study whose point it took
    validation: Paired  # pooled fuzzy vs pooled PD


@dataclass(frozen=True)
class SlopeRow:
    """An axis's line of "what the tuned critic changed": slopes at (0, 0), learning rates, PD gains."""

    axis: str
    paper_slopes: tuple[float, float]  # dr/de, dr/dė of the paper's fuzzy critic
    tuned_slopes: tuple[float, float]
    paper_rates: tuple[float, ...]  # Table 7
    tuned_rates: tuple[float, ...]
    tuned_breakpoints_s: tuple[float, ...]
    tuned_gains: tuple[float, float]  # PD k1, k2
    paper_gains: tuple[float, float]  # Table 3


@dataclass(frozen=True)
class Switches:
    """The dead-zone (noise-floor standard deviations of r) and leakage (/s) a tuned critic file sets."""

    critic: str
    dead_zone: float
    leakage: float


@dataclass(frozen=True)
class CpuTime:
    """The CPU seconds a study's timing.json records, what they cover, and over how many workers (None: none)."""

    cpu_s: float | None
    what: str
    jobs: int


@dataclass(frozen=True)
class Earlier:
    """An earlier pair of studies, from the validation flights each flew at its end (its tuned and paper critic)."""

    fuzzy_folder: Path
    pd_folder: Path
    definition: StudyDefinition  # the fuzzy study's
    tuned: Summary
    hand: Summary
    change: float  # tuned fuzzy mean / paper fuzzy mean - 1
    vs_pd: Paired  # tuned fuzzy vs tuned PD


@dataclass(frozen=True)
class ReportFacts:
    """Everything docs/tuning.md states, for ``report_markdown.render``.

    ``definition`` is the fuzzy study's as the page describes it: validated on ``validation``'s split where
    given (the same training flights); ``fuzzy`` and ``pd`` are the studies as read.
    """

    out: Path
    images: Path
    figures: Path
    validation: str | None
    fuzzy: StudyFacts
    pd: StudyFacts
    definition: StudyDefinition
    repeat_flags: tuple[tuple[Critic, StudyFacts], ...]  # --repeat-CRITIC, in the order given
    pool_studies: tuple[str, ...]  # --pool folders' names (beside the fuzzy study's folder)
    earlier_flags: tuple[tuple[Path, Path], ...]
    fuzzy_sets_switches: bool  # the tuned fuzzy file sets the preset's dead-zone and leakage
    #: how the study searched the x/y breakpoints: "seconds" (``LEGACY_BREAKPOINTS``), "horizon" (fractions of
    #: the whole horizon, ``HORIZON_BREAKPOINTS``) or "half-span" (t2 <= T / 2, ``HALF_SPAN_BREAKPOINTS``)
    breakpoint_form: str
    preset_name: str
    preset_switches: Switches  # the preset's hand values
    objective: str
    history_link: str  # the figures' links, relative to the report
    importance_link: str
    critic_links: tuple[tuple[str, str, str], ...]  # (axis, membership functions, surface) per axis drawn
    cells: tuple[str, ...]
    results: tuple[ResultRow, ...]
    acnfc_notes: tuple[str, str]  # (reference feed-forward, tuning) of every ACNFC row
    baseline_notes: tuple[tuple[str, str, str], ...]  # (baseline, reference feed-forward, tuning)
    comparisons: tuple[tuple[str, Paired], ...]
    goals: Goals
    repeats: Repeats | None
    pool: Pool | None
    top_importances: tuple[tuple[str, float], ...]  # the fuzzy study's six most important parameters
    slopes: tuple[SlopeRow, ...]
    switches: tuple[Switches, ...]  # the tuned files that set them
    cpu: tuple[CpuTime, CpuTime]  # fuzzy, PD
    validation_flights: int
    validation_s: float | None
    earlier: tuple[Earlier, ...]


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


def _earlier(fuzzy_folder: Path, pd_folder: Path) -> Earlier:
    """The ``Earlier`` facts of a pair, from its folders' definition and validation rows."""
    rows = earlier_rows(fuzzy_folder, pd_folder)
    hand, tuned = summary(rows, "ACNFC fuzzy, paper (hand)"), summary(rows, "ACNFC fuzzy, tuned")
    return Earlier(fuzzy_folder, pd_folder, read_definition(fuzzy_folder), tuned, hand,
                   tuned.mean_m / hand.mean_m - 1, paired(rows, "ACNFC fuzzy, tuned", "ACNFC PD, tuned"))


def _same_search(a: StudyDefinition, b: StudyDefinition) -> bool:
    """The same critic, space rows, preset and training flights (sampler, seed, budget, validation may differ)."""
    def keep(d: StudyDefinition) -> dict:  # the space by its rows: for PD every --space is the same rows
        return {k: v for k, v in d.to_json().items()
                if k not in ("name", "seed", "sampler", "trials", "space_name", "split_name", "split")}

    return keep(a) == keep(b) and a.split.training == b.split.training


def _repeats(rows: list[dict], fuzzy: StudyFacts, pd: StudyFacts,
             repeats: Sequence[tuple[Critic, StudyFacts]]) -> Repeats:
    """Every fuzzy run against every PD run on the validation flights: is the verdict the critic's or the search's?"""
    runs = {Critic.FUZZY: [("ACNFC fuzzy, tuned", fuzzy)], Critic.PD: [("ACNFC PD, tuned", pd)]}
    for critic, facts in repeats:
        runs[critic].append((repeat_name(critic, facts.folder), facts))
    differ = tuple(f.folder.name for critic in runs for _, f in runs[critic][1:]
                   if not _same_search(f.definition, runs[critic][0][1].definition))
    cells = tuple(tuple((p if p.comparable else None) for p in (paired(rows, fname, pname)
                                                                 for pname, _ in runs[Critic.PD]))
                  for fname, _ in runs[Critic.FUZZY])
    uppers = [p.ratio_ci[1] for line in cells for p in line if p is not None]
    return Repeats(fuzzy=tuple(f for _, f in runs[Critic.FUZZY]), pd=tuple(f for _, f in runs[Critic.PD]),
                   cells=cells, differ=differ, below=sum(u < 1 for u in uppers), pairings=len(uppers))


def pool_choice(pool: Sequence[dict], critic: Critic) -> dict:
    """The candidate ``critic`` takes in the pooled selection: its best on the training flights."""
    return min((c for c in pool if c["critic"] == critic.value), key=lambda c: c["training"])


def _pool(rows: list[dict], pool: Sequence[dict]) -> Pool:
    """The ``Pool`` facts: each candidate's training objectives as both critics, the choice, its validation."""
    studies = list(dict.fromkeys(c["study"] for c in pool))
    cost = {(c["study"], c["critic"]): c["training"] for c in pool}
    chosen = {critic: pool_choice(pool, critic)["study"] for critic in Critic}
    return Pool(
        candidates=tuple(PoolCandidate(s, cost[(s, "fuzzy")], cost[(s, "pd")], chosen[Critic.FUZZY] == s,
                                       chosen[Critic.PD] == s) for s in studies),
        fuzzy_trains_better=sum(cost[(s, "fuzzy")] < cost[(s, "pd")] for s in studies), chosen=chosen,
        validation=paired(rows, POOLED[Critic.FUZZY], POOLED[Critic.PD]))


def _goals(rows: list[dict], summaries: dict[str, Summary], out: Path, validation: str | None,
           same_rows: bool, same_dimensions: bool) -> Goals:
    """The ``Goals`` facts: the aims the page judges, from the rows and the controllers' summaries."""
    names = list(summaries)
    tuned, pd_tuned, geometric = (summaries[n] for n in ("ACNFC fuzzy, tuned", "ACNFC PD, tuned", "geometric"))
    change = tuned.mean_m / summaries["ACNFC fuzzy, paper (hand)"].mean_m - 1.0
    vs_pd = paired(rows, "ACNFC fuzzy, tuned", "ACNFC PD, tuned")
    low, high = vs_pd.ratio_ci
    verdict = Verdict.FUZZY_BETTER if high < 1 else Verdict.PD_BETTER if low > 1 else Verdict.NO_DIFFERENCE
    vs_geo, pd_vs_geo = (paired(rows, n, "geometric") for n in ("ACNFC fuzzy, tuned", "ACNFC PD, tuned"))
    ablations = tuple((f"{a} vs {b}", paired(rows, a, b)) for a, b in (
        ("ACNFC fuzzy, tuned tables only", "ACNFC fuzzy, paper (hand)"),
        ("ACNFC fuzzy, tuned dead-zone/leakage only", "ACNFC fuzzy, paper (hand)"),
        ("ACNFC PD, tuned gains only", "ACNFC PD, paper (hand)"),
        ("ACNFC PD, tuned dead-zone/leakage only", "ACNFC PD, paper (hand)")) if a in names)
    swaps = tuple((f"{a} vs {b}", paired(rows, a, b)) for a, b in (
        ("ACNFC fuzzy, tuned", SWAPS[0]), (SWAPS[1], "ACNFC PD, tuned")) if a in names and b in names)
    confirmation = out.parent / "tuning-pooled.md"  # the confirmatory run's page, beside the primary one
    pooled = paired(rows, POOLED[Critic.FUZZY], POOLED[Critic.PD])
    losses = []
    for n in ("ACNFC fuzzy, tuned", "ACNFC PD, tuned"):
        lost = tuple((r["flight"], r["diverged_at"]) for r in rows if r["controller"] == n and r["diverged"])
        if lost:
            losses.append(Loss(n, lost))
    return Goals(
        change=change, change_met=change <= -0.30,
        vs_hand=paired(rows, "ACNFC fuzzy, tuned", "ACNFC fuzzy, paper (hand)"),
        tuned=tuned, vs_pd=vs_pd, verdict=verdict, same_rows=same_rows, same_dimensions=same_dimensions,
        pooled=pooled, pooled_met=pooled.ratio_ci[1] < 1,
        confirmation=(confirmation.name if validation is None and confirmation.exists() and confirmation != out
                      else None),
        vs_geo=vs_geo, pd_vs_geo=pd_vs_geo, means_to_geo=(tuned.mean_m / geometric.mean_m,
                                                          pd_tuned.mean_m / geometric.mean_m),
        geo_met=(vs_geo.ratio_ci[1] < 1, pd_vs_geo.ratio_ci[1] < 1), ablations=ablations,
        # the fuzzy tables alone worse than the paper's where the PD gains alone are better: the fuzzy gain is
        # its dead-zone and leakage (ablations: fuzzy tables, fuzzy switches, PD gains, PD switches)
        fuzzy_gain_is_switches=(len(ablations) == 4 and ablations[0][1].ratio_ci[0] > 1
                                and ablations[2][1].ratio_ci[1] < 1),
        swaps=swaps, swap_vs_pd_tuned=paired(rows, SWAPS[0], "ACNFC PD, tuned"), losses=tuple(losses))


def _cpu(timing: dict) -> CpuTime:
    """The ``CpuTime`` of a timing.json's ``timing`` block: the optimisation's, else the whole command's."""
    jobs = timing.get("jobs", 1)
    if "optimize_cpu_s" in timing:
        return CpuTime(timing["optimize_cpu_s"], "of the optimisation (process and workers)", jobs)
    if "command_cpu_s" in timing:
        return CpuTime(timing["command_cpu_s"], f"({timing.get('command_cpu_note', 'the whole command')})", jobs)
    return CpuTime(None, "", jobs)


def report_facts(*, out: Path, images: Path, figures: Path, fuzzy: StudyFacts, pd: StudyFacts, rows: list[dict],
                 validation_s: float | None, importances: dict[str, dict[str, float]],
                 earlier: Sequence[tuple[Path, Path]] = (), repeats: Sequence[tuple[Critic, StudyFacts]] = (),
                 pool: Sequence[dict] = (), validation: str | None = None) -> ReportFacts:
    """The facts of the report ``out`` on the studies ``fuzzy`` and ``pd`` and the validation ``rows``.

    Reads the two studies' critic files and the ``earlier`` pairs' validation rows; ``importances`` are the two
    studies' (``ped_anova_importances``), by "fuzzy critic" and "PD critic"; ``figures`` is the folder the
    figures are in.
    """
    fuzzy_file, pd_file = (read_critic_file(s.folder / "critic.toml") for s in (fuzzy, pd))
    definition = fuzzy.definition
    if validation is not None:  # --validation: the studies' training flights, validated on another split's seeds
        definition = replace(definition, split_name=validation)
    flight = preset()
    names = list(dict.fromkeys(r["controller"] for r in rows))
    summaries = {n: summary(rows, n) for n in names}
    hand = summaries["ACNFC fuzzy, paper (hand)"].mean_m
    goals = _goals(rows, summaries, out, validation, same_rows=definition.space_name == "gains",
                   same_dimensions=len(definition.space) == len(pd.definition.space))

    def link(name: str) -> str:
        """A figure's link, relative to the report's folder."""
        return Path(os.path.relpath(figures / name, out.parent)).as_posix()

    switches = tuple(Switches(title, p.learning_options.get("critic_dead_zone", flight.critic_dead_zone),
                              p.learning_options.get("leakage", flight.leakage))
                     for title, p in (("fuzzy", fuzzy_file), ("PD", pd_file)) if p.learning_options)
    return ReportFacts(
        out=out, images=images, figures=figures, validation=validation, fuzzy=fuzzy, pd=pd, definition=definition,
        repeat_flags=tuple(repeats), pool_studies=tuple(dict.fromkeys(c["study"] for c in pool)),
        earlier_flags=tuple(earlier), fuzzy_sets_switches=bool(fuzzy_file.learning_options),
        breakpoint_form=next((form for form, rows in (("seconds", LEGACY_BREAKPOINTS), ("horizon", HORIZON_BREAKPOINTS))
                              if any(p.name in fuzzy_file.point for p in rows)), "half-span"),
        preset_name=preset_name(), preset_switches=Switches("preset", flight.critic_dead_zone, flight.leakage),
        objective=definition.to_json()["objective"],
        history_link=link(HISTORY), importance_link=link(IMPORTANCE),
        critic_links=tuple((axis.value, *(link(name) for name in critic_figures(axis))) for axis in FIGURE_AXES),
        cells=tuple(sorted({r["cell"] for r in rows})),
        results=tuple(ResultRow(n, s, s.mean_m / hand - 1) for n, s in summaries.items()),
        acnfc_notes=(_recorded_feedforward(fuzzy.folder), controller_notes(f"acnfc-fuzzy-{preset_name()}")[1]),
        baseline_notes=tuple((name, *controller_notes(name)) for name in BASELINES),  # one per law, as flown
        comparisons=(("tuned fuzzy vs paper fuzzy", goals.vs_hand), ("tuned fuzzy vs tuned PD", goals.vs_pd),
                     ("tuned PD vs paper PD", paired(rows, "ACNFC PD, tuned", "ACNFC PD, paper (hand)")),
                     ("paper fuzzy vs paper PD", paired(rows, "ACNFC fuzzy, paper (hand)", "ACNFC PD, paper (hand)")),
                     ("tuned fuzzy vs geometric", goals.vs_geo), *goals.ablations, *goals.swaps),
        goals=goals, repeats=_repeats(rows, fuzzy, pd, repeats) if repeats else None,
        pool=_pool(rows, pool) if pool else None,
        top_importances=tuple(list(importances.get("fuzzy critic", {}).items())[:6]),
        slopes=tuple(SlopeRow(axis.value, critic_slopes(FUZZY_CRITIC_TABLES[axis]),
                              critic_slopes(fuzzy_file.critic_tables[axis]), tuple(LEARNING_RATES[axis].rates),
                              tuple(fuzzy_file.learning_rates[axis].rates),
                              tuple(fuzzy_file.learning_rates[axis].breakpoints_s),
                              (pd_file.pd_gains[axis].k1, pd_file.pd_gains[axis].k2),
                              (PD_CRITIC_GAINS[axis].k1, PD_CRITIC_GAINS[axis].k2))
                     for axis in (Axis.X, Axis.Y, Axis.Z, Axis.PHI, Axis.THETA)),
        switches=switches, cpu=(_cpu(fuzzy.timing.get("timing", {})), _cpu(pd.timing.get("timing", {}))),
        validation_flights=len(rows), validation_s=validation_s,
        earlier=tuple(_earlier(f, p) for f, p in earlier))
