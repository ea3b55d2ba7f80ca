"""The campaign's summary: per-group and paired fuzzy-vs-PD statistics of its rows, and their tables."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sims.config.markdown import table
from sims.experiments.runs import AXES, Campaign
from sims.experiments.scenarios import FUZZY, PD
from sims.experiments.statistics import Interval, bootstrap_interval, fixed, mean_interval, paired_t, wilson
from sims.flight.result import Outcome


def _sd(value: float, mean: float) -> str:
    if math.isnan(value):
        return "-"
    return "0" if value <= 1e-9 * abs(mean) else f"{value:.2g}"


def _lone(n: int, what: str) -> str:
    """What stands for the interval of a single sample: a t interval needs two."""
    return f"n/a ({n} {what})"


def _mean(mean: Interval, completed: int) -> str:
    """A group's mean RMSE with its interval, or with why it has none."""
    return mean.text(unbounded=_lone(completed, "run"))


def _p(value: float) -> str:
    if math.isnan(value):  # fewer than two pairs: no test
        return "-"
    return "< 1e-16" if value < 1e-16 else f"{value:.2g}"


@dataclass(frozen=True)
class GroupStats:
    """One (scenario, flyer): counts, divergence rate and per-axis RMSE over its completed runs."""

    scenario: str
    flyer: str
    runs: int
    completed: int
    diverged: int
    errors: int
    divergence_rate: Interval  # fraction of runs that flew (not errors), Wilson 95 % interval
    rmse_mean: dict[str, Interval]  # axis -> mean RMSE in m with its t 95 % interval (completed runs)
    rmse_std: dict[str, float]  # axis -> sample standard deviation in m


@dataclass(frozen=True)
class ComparisonStats:
    """Fuzzy minus PD critic RMSE on one axis of one scenario, paired on seeds where both completed."""

    scenario: str
    axis: str
    pairs: int
    difference: Interval  # mean of (fuzzy - PD) in m, t 95 % interval; negative: fuzzy better
    change_percent: Interval  # 100 mean(fuzzy - PD) / mean(PD), paired bootstrap 95 % interval
    fuzzy_better: int  # pairs where the fuzzy RMSE is lower
    p_value: float  # two-sided paired t-test
    fuzzy_only_diverged: int  # seeds where one critic diverged and the other completed
    pd_only_diverged: int


@dataclass(frozen=True)
class Summary:
    """The campaign's summary: per-group statistics and the fuzzy-vs-PD comparisons."""

    groups: list[GroupStats]
    comparisons: list[ComparisonStats]
    recorded: int
    expected: int


def summarise(rows: list[dict], campaign: Campaign, *, resamples: int = 10000) -> Summary:
    """Statistics of a campaign's rows (``CampaignStore.sorted_rows``); deterministic for given rows."""
    by_group: dict[tuple[str, str], list[dict]] = {}
    for row in rows:
        by_group.setdefault((row["scenario"], row["flyer"]), []).append(row)
    groups = []
    for scenario in campaign.scenarios:
        for flyer in campaign.flyers:
            members = by_group.get((scenario.name, flyer), [])
            completed = [r for r in members if r["status"] == Outcome.COMPLETED.value]
            diverged = sum(r["status"] == Outcome.DIVERGED.value for r in members)
            errors = sum(r["status"] == "error" for r in members)
            means, stds = {}, {}
            for axis in AXES:
                values = np.array([r[f"rmse_{axis}_m"] for r in completed])
                means[axis] = mean_interval(values)
                stds[axis] = float(np.std(values, ddof=1)) if len(values) >= 2 else math.nan
            groups.append(GroupStats(scenario.name, flyer, len(members), len(completed), diverged, errors,
                                     wilson(diverged, len(members) - errors), means, stds))

    comparisons = []
    if FUZZY in campaign.flyers and PD in campaign.flyers:
        for s, scenario in enumerate(campaign.scenarios):
            fuzzy = {r["index"]: r for r in by_group.get((scenario.name, FUZZY), [])}
            pd = {r["index"]: r for r in by_group.get((scenario.name, PD), [])}
            both = sorted(set(fuzzy) & set(pd))
            done = [i for i in both if fuzzy[i]["status"] == pd[i]["status"] == Outcome.COMPLETED.value]
            fuzzy_only = sum(fuzzy[i]["status"] == "diverged" and pd[i]["status"] == "completed" for i in both)
            pd_only = sum(pd[i]["status"] == "diverged" and fuzzy[i]["status"] == "completed" for i in both)
            for axis in AXES:
                f = np.array([fuzzy[i][f"rmse_{axis}_m"] for i in done])
                p = np.array([pd[i][f"rmse_{axis}_m"] for i in done])
                difference, p_value = paired_t(f, p)
                if len(done) >= 2:
                    # A fresh Generator from the scenario's seed on every axis: the three axes are resampled
                    # on the same seeds.
                    rng = np.random.default_rng(np.random.SeedSequence([campaign.seed, s, 7]))
                    change = bootstrap_interval((f, p), _change_percent, rng=rng, resamples=resamples)
                else:
                    change = Interval(math.nan, math.nan, math.nan)
                comparisons.append(ComparisonStats(scenario.name, axis, len(done), difference, change,
                                                   int(np.sum(f < p)), p_value, fuzzy_only, pd_only))
    return Summary(groups, comparisons, recorded=len(rows), expected=len(campaign.specs()))


def _change_percent(fuzzy: np.ndarray, pd: np.ndarray, axis: int = -1) -> np.ndarray:
    """100 (mean fuzzy - mean PD) / mean PD along ``axis``: the relative change the summary bootstraps."""
    pd_mean = pd.mean(axis=axis)
    return 100.0 * (fuzzy.mean(axis=axis) - pd_mean) / pd_mean


def summary_markdown(summary: Summary, campaign: Campaign, *, wall_s: float | None, figures: list[str]) -> str:
    """The campaign's summary as Markdown (``summary.md``)."""
    lines = ["# Campaign summary", ""]
    lines.append(f"{summary.recorded} of {summary.expected} runs recorded: {campaign.runs} seeds x "
                 f"{len(campaign.scenarios)} scenario(s) x {len(campaign.flyers)} controller(s), campaign seed "
                 f"{campaign.seed}." + (f" This invocation: {wall_s:.1f} s wall time." if wall_s is not None else ""))
    lines.append("")
    answer = _answer(summary)
    if answer:
        lines += ["## Fuzzy against PD critics", "", *answer, ""]
    scenarios = [[scenario.name, ", ".join(f"{k} = {v}" for k, v in scenario.settings().items()) or "none"]
                 for scenario in campaign.scenarios]
    lines += ["## Scenarios", "", *table(["scenario", "settings (besides the paper's disturbed spiral)"], scenarios)]
    groups = [[g.scenario, g.flyer, g.runs, g.completed, g.diverged, g.errors, g.divergence_rate.text(2),
               *(cell for a in AXES for cell in (_mean(g.rmse_mean[a], g.completed), _sd(g.rmse_std[a], g.rmse_mean[a].value)))]
              for g in summary.groups]
    lines += ["", "## RMSE per scenario and controller", "",
              "Mean RMSE in m over completed runs with its 95 % t interval, sample standard deviation; divergence "
              "rate with its 95 % Wilson interval.", "",
              *table(["scenario", "controller", "runs", "completed", "diverged", "errors", "divergence rate",
                      *(name for a in AXES for name in (f"RMSE {a} mean [95 % CI]", f"sd {a}"))], groups)]
    if summary.comparisons:
        comparisons = [[c.scenario, c.axis, c.pairs, c.difference.text(4, unbounded=_lone(c.pairs, "pair")), c.change_percent.text(1),
                        f"{c.fuzzy_better} of {c.pairs}", _p(c.p_value), c.fuzzy_only_diverged, c.pd_only_diverged]
                       for c in summary.comparisons]
        lines += ["", "## Paired comparison: fuzzy minus PD critic, same seeds", "",
                  "Over the seeds where both critics completed. Difference in m with its 95 % t interval (negative: "
                  "the fuzzy critic tracks better); change relative to the PD mean with a paired bootstrap 95 % "
                  "interval; p from the two-sided paired t-test.", "",
                  *table(["scenario", "axis", "pairs", "fuzzy - PD (m) [95 % CI]", "change % [95 % CI]",
                          "fuzzy better in", "p", "only fuzzy diverged", "only PD diverged"], comparisons)]
    if figures:
        lines += ["", "## Figures", ""] + [f"![{name}](figures/{name})" for name in figures]
    return "\n".join(lines) + "\n"


def _answer(summary: Summary) -> list[str]:
    out = []
    for c in summary.comparisons:
        if c.axis == "x" and (c.fuzzy_only_diverged or c.pd_only_diverged or c.pairs < 2):
            fuzzy = next(g for g in summary.groups if g.scenario == c.scenario and g.flyer == FUZZY)
            pd = next(g for g in summary.groups if g.scenario == c.scenario and g.flyer == PD)
            out.append(f"- {c.scenario}, divergence: fuzzy {fuzzy.diverged} of {fuzzy.runs - fuzzy.errors}, PD "
                       f"{pd.diverged} of {pd.runs - pd.errors}; of the same seeds, only fuzzy diverged on "
                       f"{c.fuzzy_only_diverged}, only PD on {c.pd_only_diverged}"
                       + ("; too few seeds where both completed to compare RMSE." if c.pairs < 2 else
                          f"; RMSE compared on the {c.pairs} seeds where both completed."))
        if c.axis == "z" or c.pairs < 2:
            continue
        d = c.difference
        if d.high < 0.0:
            verdict = "the fuzzy critic is better"
        elif d.low > 0.0:
            verdict = "the PD critic is better"
        else:
            verdict = "no significant difference"
        change, decimals = c.change_percent, min(2, c.change_percent.decimals(1))
        out.append(f"- {c.scenario}, {c.axis}: {verdict}: fuzzy - PD = {fixed(d.value, d.decimals(), True)} m "
                   f"(95 % CI {d.bounds(separator=' to ', sign=True)}), {fixed(change.value, decimals, True)} % "
                   f"(95 % CI {fixed(change.low, decimals, True)} to {fixed(change.high, decimals, True)} %), "
                   f"fuzzy lower on {c.fuzzy_better} of {c.pairs} paired seeds.")
    return out


def summary_text(summary: Summary) -> str:
    """The printed table: one line per (scenario, controller), then the fuzzy-vs-PD answer."""
    width = max([len(g.scenario) for g in summary.groups] + [8])
    lines = [f"{'scenario':{width}s}  {'controller':12s} {'done':>9s} {'diverged':>8s} {'err':>4s}  "
             + "  ".join(f"{'RMSE ' + a + ' mean [95% CI] (m)':34s}" for a in AXES)]
    for g in summary.groups:
        lines.append(f"{g.scenario:{width}s}  {g.flyer:12s} {g.completed:4d}/{g.runs:<4d} {g.diverged:8d} "
                     f"{g.errors:4d}  " + "  ".join(f"{_mean(g.rmse_mean[a], g.completed):34s}" for a in AXES))
    answer = _answer(summary)
    if answer:
        lines += ["", "fuzzy against PD critics (paired on the same seeds):", *answer]
    return "\n".join(lines)
