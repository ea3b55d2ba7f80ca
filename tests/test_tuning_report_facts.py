"""The tuning report's page assembly in this process, on small studies in a temporary folder: the facts of a whole
report (``report_facts.report_facts``: results, comparisons, goals, repeats, the pooled selection, the earlier
pairs, what the tuned critics changed, the CPU time), the flying of the validation rows and pooled candidates with
the flights replaced by a stand-in (which controller each row flies, the ablation and swap files, the pooled
critic files), and ``main`` from the folders to the page, the stored rows and the output manifest.

Every expected number is computed here from the rows the test built (paired intervals with
``scipy.stats.ttest_1samp``, not the module's formula); the committed pages are checked byte for byte by
tests/test_tuning_report.py. Fast enough for the report's mutation run (no flight, no figure drawn).
"""

from __future__ import annotations

import json
import math
import shutil
import types
from dataclasses import asdict
from pathlib import Path

import numpy as np
import optuna
import pytest
from optuna.trial import TrialState
from scipy import stats

from acnfc.baselines import BASELINES, Baseline
from acnfc.critic_file import read_critic_file
from acnfc.critics import Critic
from acnfc.tables import FUZZY_CRITIC_TABLES, LEARNING_RATES, PD_CRITIC_GAINS, Axis
from acnfc.tuning import critic_slopes
from sims.config.options import flatten
from sims.config.tree import ACNFCController, BaselineController
from sims.experiments.benchmark import controller_notes
from sims.experiments.tuning import report, report_facts, report_markdown
from sims.experiments.tuning.objective import FlightScore
from sims.experiments.tuning.report_rows import (ABLATIONS, CONTROLLERS, POOLED, ROWS_TABLE, SWAPS, read_stored,
                                                 repeat_name, write_stored)
from sims.experiments.tuning.study import StudyDefinition, export_trials, preset, preset_name, read_validation

optuna.logging.set_verbosity(optuna.logging.WARNING)

STUDIES = Path(__file__).resolve().parents[1] / "studies"
FLIGHTS = ("helix/c1/seed1", "helix/c1/seed2", "helix/c2/seed3", "waypoints/c2/seed4", "waypoints/c1/seed5",
           "waypoints/c2/seed6")
BASE = (0.10, 0.12, 0.20, 0.16, 0.11, 0.18)
JITTER = (1.00, 1.04, 0.97, 1.02, 0.95, 1.03)
TUNED_F, PAPER_F, TUNED_PD, PAPER_PD = CONTROLLERS[:4]
#: row name: its RMSE as a multiple of BASE (per-flight jitter on top, shifted per controller so ratios vary)
FACTORS = {PAPER_F: 1.0, TUNED_F: 0.6, PAPER_PD: 1.1, TUNED_PD: 0.8,
           **{name: 0.7 if name == "geometric" else 1.2 + 0.1 * i for i, name in enumerate(BASELINES)},
           ABLATIONS[0]: 1.3, ABLATIONS[1]: 0.65, ABLATIONS[2]: 0.7, ABLATIONS[3]: 1.0, SWAPS[0]: 0.75,
           SWAPS[1]: 0.9, POOLED[Critic.FUZZY]: 0.55, POOLED[Critic.PD]: 0.85,
           "ACNFC fuzzy, tuned (fuzzy-gains-seed10)": 0.62, "ACNFC fuzzy, tuned (fuzzy-flight)": 0.95,
           "ACNFC PD, tuned (pd-gains-seed20)": 0.82}
LOST = ("waypoints/c2/seed6", 12.5)  # the tuned PD critic diverges there


def _rows(factors: dict[str, float] = FACTORS) -> list[dict]:
    rows = []
    for k, (name, factor) in enumerate(factors.items()):
        for i, flight in enumerate(FLIGHTS):
            lost = name == TUNED_PD and flight == LOST[0]
            value = math.nan if lost else BASE[i] * factor * JITTER[(i + k) % 6]
            trajectory, cell, seed = flight.split("/")
            rows.append({"controller": name, "flight": flight, "trajectory": trajectory, "cell": cell,
                         "seed": int(seed.removeprefix("seed")), "label": flight, "cost": 99.0 if lost else value,
                         "rmse_3d": value, "diverged": lost, "diverged_at": LOST[1] if lost else None, "wall_s": 0.5})
    return rows


def _values(rows: list[dict], name: str) -> dict[str, float]:
    return {r["flight"]: r["rmse_3d"] for r in rows if r["controller"] == name and not r["diverged"]}


def _expected(rows: list[dict], a: str, b: str) -> dict:
    """The paired comparison of a and b, computed with scipy's one-sample t test on the common flights."""
    va, vb = _values(rows, a), _values(rows, b)
    both = [f for f in va if f in vb]
    diff = [va[f] - vb[f] for f in both]
    logs = [math.log(va[f] / vb[f]) for f in both]
    d_ci = stats.ttest_1samp(diff, 0.0).confidence_interval(0.95)
    r_ci = stats.ttest_1samp(logs, 0.0).confidence_interval(0.95)
    return {"n": len(both), "mean_diff_m": float(np.mean(diff)), "diff_ci_m": (d_ci.low, d_ci.high),
            "geo_ratio": math.exp(np.mean(logs)), "ratio_ci": (math.exp(r_ci.low), math.exp(r_ci.high)),
            "wins": sum(d < 0 for d in diff)}


def _check(paired: report_facts.Paired, rows: list[dict], a: str, b: str) -> None:
    want = _expected(rows, a, b)
    assert paired.n == want["n"] and paired.wins == want["wins"]
    assert paired.mean_diff_m == pytest.approx(want["mean_diff_m"], rel=1e-12)
    assert paired.diff_ci_m == pytest.approx(want["diff_ci_m"], rel=1e-9)
    assert paired.geo_ratio == pytest.approx(want["geo_ratio"], rel=1e-12)
    assert paired.ratio_ci == pytest.approx(want["ratio_ci"], rel=1e-9)


def _trials_study(best: float) -> optuna.Study:
    """Three trials (the paper's first): objectives 2 x best, best, and a pruned one, with their times."""
    study = optuna.create_study(study_name="t")
    x = optuna.distributions.FloatDistribution(0.0, 1.0)
    for value, state, attrs in ((2 * best, TrialState.COMPLETE, {"paper": True, "wall_s": 4.0, "flight_wall_s": 3.0}),
                                (best, TrialState.COMPLETE, {"wall_s": 2.0, "flight_wall_s": 1.0, "diverged": 1}),
                                (None, TrialState.PRUNED, {"wall_s": 1.0})):
        study.add_trial(optuna.trial.create_trial(state=state, value=value, params={"x": 0.5}, distributions={"x": x},
                                                  user_attrs=attrs, intermediate_values={0: 1.0}))
    return study


def _folder(tmp: Path, source: str, best: float = 0.1, name: str | None = None) -> Path:
    """A copy of the committed study ``source`` (definition, critic file, timing, validation rows) with a small
    trials table of its own."""
    folder = tmp / (name or source)
    folder.mkdir(parents=True)
    for item in (STUDIES / source).iterdir():
        if item.name != "trials.parquet":
            shutil.copy(item, folder)
    export_trials(_trials_study(best), folder / "trials.parquet")
    return folder


@pytest.fixture
def pair(tmp_path):
    """The gains pair (both critics searched the same rows; both files set the dead-zone and leakage)."""
    return _folder(tmp_path, "fuzzy-gains", 0.1), _folder(tmp_path, "pd-gains-seed10", 0.2)


def _facts(tmp: Path, fuzzy: Path, pd: Path, rows: list[dict], **kwargs) -> report_facts.ReportFacts:
    out = tmp / "docs" / "tuning.md"
    out.parent.mkdir(exist_ok=True)
    return report_facts.report_facts(out=out, images=tmp / "rows", figures=tmp / "figs",
                                     fuzzy=report_facts.study_facts(fuzzy), pd=report_facts.study_facts(pd), rows=rows,
                                     validation_s=kwargs.pop("validation_s", 12.5),
                                     importances=kwargs.pop("importances", {}), **kwargs)


# ------------------------------------------------------------------------------------------ the facts
def test_the_results_comparisons_and_goals_are_the_rows_own(pair, tmp_path):
    rows = _rows()
    (tmp_path / "docs").mkdir()
    (tmp_path / "docs" / "tuning-pooled.md").write_text("the confirmatory page")
    importances = {"fuzzy critic": {f"p{i}": 1.0 / (i + 1) for i in range(8)}, "PD critic": {"q": 1.0}}
    facts = _facts(tmp_path, *pair, rows, importances=importances)
    paper = np.mean(list(_values(rows, PAPER_F).values()))
    assert [r.name for r in facts.results] == list(FACTORS)
    for result in facts.results:
        values = list(_values(rows, result.name).values())
        assert result.summary.flights == 6 and result.summary.diverged == (result.name == TUNED_PD)
        assert result.summary.mean_m == pytest.approx(np.mean(values), rel=1e-12)
        assert result.vs_paper == pytest.approx(np.mean(values) / paper - 1, rel=1e-12)
        c2 = [v for r in rows if r["controller"] == result.name and r["cell"] == "c2" and not r["diverged"]
              for v in [r["rmse_3d"]]]
        assert result.summary.cells_m["c2"] == pytest.approx(np.mean(c2), rel=1e-12)
    assert facts.cells == ("c1", "c2") and facts.validation_flights == len(rows) and facts.validation_s == 12.5
    names = [name for name, _ in facts.comparisons]
    assert names == ["tuned fuzzy vs paper fuzzy", "tuned fuzzy vs tuned PD", "tuned PD vs paper PD",
                     "paper fuzzy vs paper PD", "tuned fuzzy vs geometric",
                     *(f"{a} vs {b}" for a, b in ((ABLATIONS[0], PAPER_F), (ABLATIONS[1], PAPER_F),
                                                  (ABLATIONS[2], PAPER_PD), (ABLATIONS[3], PAPER_PD))),
                     f"{TUNED_F} vs {SWAPS[0]}", f"{SWAPS[1]} vs {TUNED_PD}"]
    pairs = [(TUNED_F, PAPER_F), (TUNED_F, TUNED_PD), (TUNED_PD, PAPER_PD), (PAPER_F, PAPER_PD), (TUNED_F, "geometric"),
             (ABLATIONS[0], PAPER_F), (ABLATIONS[1], PAPER_F), (ABLATIONS[2], PAPER_PD), (ABLATIONS[3], PAPER_PD),
             (TUNED_F, SWAPS[0]), (SWAPS[1], TUNED_PD)]
    for (_, p), (a, b) in zip(facts.comparisons, pairs):
        _check(p, rows, a, b)
    assert facts.comparisons[1][1].n == 5  # the tuned PD critic's lost flight is not a pair
    goals = facts.goals
    tuned_mean = np.mean(list(_values(rows, TUNED_F).values()))
    assert goals.change == pytest.approx(tuned_mean / paper - 1, rel=1e-12) and goals.change < -0.3
    assert goals.change_met
    _check(goals.vs_hand, rows, TUNED_F, PAPER_F)
    _check(goals.vs_pd, rows, TUNED_F, TUNED_PD)
    assert goals.vs_pd.ratio_ci[1] < 1 and goals.verdict is report_facts.Verdict.FUZZY_BETTER
    assert goals.tuned.mean_m == pytest.approx(tuned_mean) and goals.tuned.diverged == 0
    assert goals.same_rows and goals.same_dimensions  # the gains space: 15 rows both
    _check(goals.pooled, rows, POOLED[Critic.FUZZY], POOLED[Critic.PD])
    assert goals.pooled_met
    assert goals.confirmation == "tuning-pooled.md"  # the confirmatory page beside this one
    _check(goals.vs_geo, rows, TUNED_F, "geometric")
    _check(goals.pd_vs_geo, rows, TUNED_PD, "geometric")
    geo = np.mean(list(_values(rows, "geometric").values()))
    pd_mean = np.mean(list(_values(rows, TUNED_PD).values()))
    assert goals.means_to_geo == pytest.approx((tuned_mean / geo, pd_mean / geo), rel=1e-12)
    assert goals.geo_met == (True, False)  # fuzzy 0.6 / 0.7 of geometric, PD 0.8 / 0.7
    assert [name for name, _ in goals.ablations] == names[5:9]
    assert goals.fuzzy_gain_is_switches  # the fuzzy tables alone worse than the paper's, the PD gains alone better
    assert [name for name, _ in goals.swaps] == names[9:]
    _check(goals.swap_vs_pd_tuned, rows, SWAPS[0], TUNED_PD)
    assert goals.losses == (report_facts.Loss(TUNED_PD, (LOST,)),)
    # the six most important fuzzy parameters, in the order given
    assert facts.top_importances == tuple((f"p{i}", 1.0 / (i + 1)) for i in range(6))
    assert facts.validation is None and facts.definition == facts.fuzzy.definition


def test_the_verdicts_and_goals_turn_with_the_numbers(pair, tmp_path):
    # PD better, no ablations or swaps flown, the change short of -30 %, the pooled pair worse: each judgement flips
    factors = {PAPER_F: 1.0, TUNED_F: 0.8, PAPER_PD: 1.1, TUNED_PD: 0.5, "geometric": 0.4,
               POOLED[Critic.FUZZY]: 1.0, POOLED[Critic.PD]: 0.9}
    rows = _rows(factors)
    facts = _facts(tmp_path, *pair, rows)
    goals = facts.goals
    assert goals.verdict is report_facts.Verdict.PD_BETTER and goals.vs_pd.ratio_ci[0] > 1
    assert not goals.change_met and goals.change == pytest.approx(
        np.mean(list(_values(rows, TUNED_F).values())) / np.mean(list(_values(rows, PAPER_F).values())) - 1)
    assert not goals.pooled_met and goals.geo_met == (False, False)
    assert goals.ablations == () and goals.swaps == () and not goals.fuzzy_gain_is_switches
    assert goals.confirmation is None  # no confirmatory page beside it
    assert goals.swap_vs_pd_tuned.n == 0 and goals.losses == (report_facts.Loss(TUNED_PD, (LOST,)),)
    # the same controllers everywhere: no difference
    same = _rows({PAPER_F: 1.0, TUNED_F: 1.0, PAPER_PD: 1.0, TUNED_PD: 1.0, "geometric": 1.0})
    even = _facts(tmp_path, *pair, [r for r in same if r["controller"] != TUNED_PD or not r["diverged"]])
    assert even.goals.verdict is report_facts.Verdict.NO_DIFFERENCE
    assert even.goals.change == pytest.approx(np.mean([JITTER[(i + 1) % 6] * BASE[i] for i in range(6)])
                                              / np.mean([JITTER[i] * BASE[i] for i in range(6)]) - 1)


def test_an_ablation_alone_of_the_four_does_not_make_the_switches_verdict(pair, tmp_path):
    factors = {**{k: FACTORS[k] for k in (PAPER_F, TUNED_F, PAPER_PD, TUNED_PD, "geometric")}, ABLATIONS[0]: 1.3,
               ABLATIONS[1]: 0.65, ABLATIONS[2]: 0.7}
    goals = _facts(tmp_path, *pair, _rows(factors)).goals
    assert [name.split(" vs ")[0] for name, _ in goals.ablations] == list(ABLATIONS[:3])
    assert not goals.fuzzy_gain_is_switches  # three of the four halves
    # the fuzzy tables alone better than the paper's: not the switches' gain either
    four = {**factors, ABLATIONS[0]: 0.9, ABLATIONS[3]: 1.0}
    assert not _facts(tmp_path, *pair, _rows(four)).goals.fuzzy_gain_is_switches
    # the PD gains alone not better
    worse = {**factors, ABLATIONS[2]: 1.5, ABLATIONS[3]: 1.0}
    assert not _facts(tmp_path, *pair, _rows(worse)).goals.fuzzy_gain_is_switches


def test_a_confirmatory_report_links_no_confirmation_and_describes_its_own_split(pair, tmp_path):
    (tmp_path / "docs").mkdir()
    (tmp_path / "docs" / "tuning-pooled.md").write_text("x")
    facts = _facts(tmp_path, *pair, _rows(), validation="smooth-starts-701")
    assert facts.validation == "smooth-starts-701" and facts.goals.confirmation is None
    assert facts.definition.split_name == "smooth-starts-701" and facts.fuzzy.definition.split_name == "smooth-starts-501"
    # the confirmatory page itself links none either
    out = tmp_path / "docs" / "tuning-pooled.md"
    again = report_facts.report_facts(out=out, images=tmp_path, figures=tmp_path, fuzzy=report_facts.study_facts(pair[0]),
                                      pd=report_facts.study_facts(pair[1]), rows=_rows(), validation_s=None,
                                      importances={})
    assert again.goals.confirmation is None and again.validation_s is None


def test_the_study_facts_links_switches_slopes_and_cpu(pair, tmp_path):
    fuzzy, pd = pair
    facts = _facts(tmp_path, fuzzy, pd, _rows())
    assert facts.fuzzy.folder == fuzzy and facts.pd.folder == pd
    assert facts.fuzzy.trials.best_value == 0.1 and facts.pd.trials.best_value == 0.2
    assert facts.fuzzy.trials.paper_value == 0.2 and facts.fuzzy.trials.best_trial == 1
    assert facts.fuzzy.timing == json.loads((fuzzy / "timing.json").read_text())
    # the figures' links from docs/ to figs/
    assert facts.history_link == "../figs/history.png" and facts.importance_link == "../figs/importance.png"
    assert facts.critic_links == tuple((axis, f"../figs/mfs_{axis}.png", f"../figs/surface_{axis}.png")
                                       for axis in ("x", "z", "phi"))
    assert (facts.out, facts.images, facts.figures) == (tmp_path / "docs" / "tuning.md", tmp_path / "rows",
                                                        tmp_path / "figs")
    tuned_f, tuned_pd = read_critic_file(fuzzy / "critic.toml"), read_critic_file(pd / "critic.toml")
    flight = preset()
    assert facts.preset_name == preset_name() == "flight"
    assert facts.preset_switches == report_facts.Switches("preset", flight.critic_dead_zone, flight.leakage)
    assert facts.fuzzy_sets_switches and tuned_f.learning_options
    assert facts.switches == tuple(
        report_facts.Switches(title, p.learning_options.get("critic_dead_zone", flight.critic_dead_zone),
                              p.learning_options.get("leakage", flight.leakage))
        for title, p in (("fuzzy", tuned_f), ("PD", tuned_pd)))
    assert facts.switches[0].dead_zone == tuned_f.learning_options["critic_dead_zone"]
    assert facts.breakpoint_form == "seconds"  # the gains space searched the x/y breakpoints in seconds
    assert facts.objective == facts.definition.to_json()["objective"]
    axes = (Axis.X, Axis.Y, Axis.Z, Axis.PHI, Axis.THETA)
    assert [s.axis for s in facts.slopes] == [a.value for a in axes]
    for row, axis in zip(facts.slopes, axes):
        assert row.paper_slopes == critic_slopes(FUZZY_CRITIC_TABLES[axis])
        assert row.tuned_slopes == critic_slopes(tuned_f.critic_tables[axis])
        assert row.paper_rates == tuple(LEARNING_RATES[axis].rates)
        assert row.tuned_rates == tuple(tuned_f.learning_rates[axis].rates)
        assert row.tuned_breakpoints_s == tuple(tuned_f.learning_rates[axis].breakpoints_s)
        assert row.tuned_gains == (tuned_pd.pd_gains[axis].k1, tuned_pd.pd_gains[axis].k2)
        assert row.paper_gains == (PD_CRITIC_GAINS[axis].k1, PD_CRITIC_GAINS[axis].k2)
    timing = facts.fuzzy.timing["timing"]
    assert facts.cpu[0] == report_facts.CpuTime(timing["optimize_cpu_s"], "of the optimisation (process and workers)",
                                                timing["jobs"])
    assert facts.cpu[1].cpu_s == json.loads((pd / "timing.json").read_text())["timing"]["optimize_cpu_s"]
    assert facts.baseline_notes == tuple((name, *controller_notes(name)) for name in BASELINES)
    assert facts.acnfc_notes[1] == controller_notes(f"acnfc-fuzzy-{preset_name()}")[1]
    assert facts.repeats is None and facts.pool is None and facts.earlier == () and facts.pool_studies == ()
    assert facts.repeat_flags == () and facts.earlier_flags == ()
    # the flight pair: other rows and dimensions than the PD's, a tuned file without switches
    older = _facts(tmp_path, _folder(tmp_path, "fuzzy-flight"), _folder(tmp_path, "pd-flight"), _rows())
    assert not older.goals.same_rows and not older.goals.same_dimensions
    assert not older.fuzzy_sets_switches and older.switches == ()
    # the first equal-effort study searched the breakpoints as fractions of the horizon, the re-tuned one in the
    # half-span space (t2 <= T / 2)
    equal = _facts(tmp_path, _folder(tmp_path, "fuzzy-equal-before-observers"), pair[1], _rows())
    assert equal.breakpoint_form == "horizon" and equal.fuzzy_sets_switches and len(equal.switches) == 2
    half = _facts(tmp_path, _folder(tmp_path, "fuzzy-equal", name="fuzzy-half"), pair[1], _rows())
    assert half.breakpoint_form == "half-span" and half.fuzzy_sets_switches and len(half.switches) == 2


def test_the_cpu_time_is_the_optimisations_else_the_commands_else_none():
    assert report_facts._cpu({"optimize_cpu_s": 5.0, "command_cpu_s": 9.0, "jobs": 3}) == report_facts.CpuTime(
        5.0, "of the optimisation (process and workers)", 3)
    assert report_facts._cpu({"command_cpu_s": 9.0, "command_cpu_note": "by hand"}) == report_facts.CpuTime(
        9.0, "(by hand)", 1)
    assert report_facts._cpu({"command_cpu_s": 9.0, "jobs": 2}) == report_facts.CpuTime(9.0, "(the whole command)", 2)
    assert report_facts._cpu({}) == report_facts.CpuTime(None, "", 1)


def test_the_acnfc_feed_forward_is_the_one_the_study_recorded(tmp_path):
    def folder(name: str, fields: dict | None) -> Path:
        path = tmp_path / name
        path.mkdir()
        if fields is not None:
            (path / "definition.json").write_text(json.dumps({"preset": {"name": "flight", "fields": fields}}))
        return path

    # the preset a study recorded, not the current one: a study without the feed-forward says so
    assert report_facts._recorded_feedforward(folder("none", {"reference_feedforward": False})) == \
        "none: the paper's loops have none"
    assert report_facts._recorded_feedforward(folder("acc", {"reference_feedforward": True, "jerk_feedforward": False,
                                                             "critic.kind": "fuzzy"})) == \
        "reference acceleration (CascadeOptions.reference_feedforward)"
    current = controller_notes(f"acnfc-fuzzy-{preset_name()}")[0]
    assert report_facts._recorded_feedforward(folder("missing", None)) == current  # no definition
    (folder("broken", None) / "definition.json").write_text("{")
    assert report_facts._recorded_feedforward(tmp_path / "broken") == current
    assert report_facts._recorded_feedforward(folder("nofields", {})) == "none: the paper's loops have none"
    (folder("nopreset", None) / "definition.json").write_text(json.dumps({"preset": None}))
    assert report_facts._recorded_feedforward(tmp_path / "nopreset") == current
    (folder("nokey", None) / "definition.json").write_text(json.dumps({"name": "x"}))
    assert report_facts._recorded_feedforward(tmp_path / "nokey") == current


# ------------------------------------------------------------------------------------------ repeats, pool, earlier
def test_every_fuzzy_run_against_every_pd_run(pair, tmp_path):
    rows = _rows()
    seed10, flight = _folder(tmp_path, "fuzzy-gains-seed10", 0.11), _folder(tmp_path, "fuzzy-flight", 0.3)
    seed20 = _folder(tmp_path, "pd-gains-seed20", 0.21)
    repeats = [(Critic.FUZZY, report_facts.study_facts(seed10)), (Critic.PD, report_facts.study_facts(seed20)),
               (Critic.FUZZY, report_facts.study_facts(flight))]
    facts = _facts(tmp_path, *pair, rows, repeats=repeats)
    r = facts.repeats
    assert [f.folder for f in r.fuzzy] == [pair[0], seed10, flight] and [f.folder for f in r.pd] == [pair[1], seed20]
    assert facts.repeat_flags == tuple(repeats)
    fuzzy_names = [TUNED_F, repeat_name(Critic.FUZZY, seed10), repeat_name(Critic.FUZZY, flight)]
    pd_names = [TUNED_PD, repeat_name(Critic.PD, seed20)]
    uppers = []
    for line, fname in zip(r.cells, fuzzy_names):
        assert len(line) == 2
        for cell, pname in zip(line, pd_names):
            _check(cell, rows, fname, pname)
            uppers.append(cell.ratio_ci[1])
    assert r.pairings == 6 and r.below == sum(u < 1 for u in uppers) and 0 < r.below < 6
    assert not r.unanimous
    # the flight study searched other flights: its search differs in more than sampler, seed and budget
    assert r.differ == ("fuzzy-flight",)
    # a fuzzy run with one pair only against a PD run: no interval, not counted
    thin = [x for x in rows if x["controller"] != repeat_name(Critic.FUZZY, seed10) or x["flight"] == FLIGHTS[0]]
    t = _facts(tmp_path, *pair, thin, repeats=repeats[:2]).repeats
    assert t.cells[1] == (None, None) and t.pairings == 2 and t.differ == ()
    assert t.below == 2 and t.unanimous  # 0.6 and... both tuned-fuzzy pairings below 1
    _check(t.cells[0][1], thin, TUNED_F, repeat_name(Critic.PD, seed20))


def test_unanimous_needs_a_pairing():
    assert not report_facts.Repeats((), (), (), (), 0, 0).unanimous
    assert report_facts.Repeats((), (), (), (), 2, 2).unanimous
    assert not report_facts.Repeats((), (), (), (), 1, 2).unanimous


def test_the_same_search_is_the_critic_rows_preset_and_training_flights(pair):
    fuzzy, pd = (report_facts.read_definition(f) for f in pair)
    seed10 = report_facts.read_definition(STUDIES / "fuzzy-gains-seed10")
    assert report_facts._same_search(fuzzy, seed10)  # another seed
    from dataclasses import replace
    assert report_facts._same_search(fuzzy, replace(fuzzy, name="other", trials=7, seed=3))
    assert report_facts._same_search(fuzzy, replace(fuzzy, split_name="smooth-starts-701"))  # same training flights
    assert not report_facts._same_search(fuzzy, replace(fuzzy, split_name="spiral-catch-up"))
    assert not report_facts._same_search(fuzzy, pd)  # another critic
    assert not report_facts._same_search(fuzzy, replace(fuzzy, learning_options=not fuzzy.learning_options))


def test_the_pool_and_its_studies(pair, tmp_path):
    rows = _rows()
    pool = [{"critic": c, "study": s, "training": t, "diverged": 0} for s, c, t in (
        ("fuzzy-gains", "fuzzy", 0.3), ("fuzzy-gains", "pd", 0.4), ("pd-gains-seed10", "fuzzy", 0.2),
        ("pd-gains-seed10", "pd", 0.1))]
    facts = _facts(tmp_path, *pair, rows, pool=pool)
    assert facts.pool_studies == ("fuzzy-gains", "pd-gains-seed10")
    assert facts.pool.chosen == {Critic.FUZZY: "pd-gains-seed10", Critic.PD: "pd-gains-seed10"}
    assert facts.pool.fuzzy_trains_better == 1
    _check(facts.pool.validation, rows, POOLED[Critic.FUZZY], POOLED[Critic.PD])


def test_an_earlier_pair_is_summarised_from_its_own_validation_rows(pair, tmp_path):
    flight_f, flight_pd = _folder(tmp_path, "fuzzy-flight"), _folder(tmp_path, "pd-flight")
    facts = _facts(tmp_path, *pair, _rows(), earlier=[(flight_f, flight_pd), (pair[0], pair[1])])
    assert facts.earlier_flags == ((flight_f, flight_pd), (pair[0], pair[1]))
    first = facts.earlier[0]
    assert (first.fuzzy_folder, first.pd_folder) == (flight_f, flight_pd)
    assert first.definition == report_facts.read_definition(flight_f)
    fuzzy, pd = read_validation(flight_f), read_validation(flight_pd)

    def mean(rows):
        return np.mean([r["rmse_3d"] for r in rows if not r["diverged"]])

    assert first.tuned.flights == len(fuzzy["tuned"]) and first.hand.flights == len(fuzzy["paper"])
    assert first.tuned.mean_m == pytest.approx(mean(fuzzy["tuned"]), rel=1e-12)
    assert first.hand.mean_m == pytest.approx(mean(fuzzy["paper"]), rel=1e-12)
    assert first.change == pytest.approx(mean(fuzzy["tuned"]) / mean(fuzzy["paper"]) - 1, rel=1e-12)
    assert first.tuned.cells_m.keys() == {r["label"].split("/")[1] for r in fuzzy["tuned"]}
    as_rows = [{"controller": name, "flight": r["label"], "rmse_3d": r["rmse_3d"], "diverged": r["diverged"]}
               for name, data in ((TUNED_F, fuzzy["tuned"]), (TUNED_PD, pd["tuned"])) for r in data]
    _check(first.vs_pd, as_rows, TUNED_F, TUNED_PD)
    assert facts.earlier[1].definition == facts.fuzzy.definition
    # earlier_rows: both critics' tuned and paper rows, named as the report's
    rows = report_facts.earlier_rows(flight_f, flight_pd)
    assert list(dict.fromkeys(r["controller"] for r in rows)) == [TUNED_F, PAPER_F, TUNED_PD, PAPER_PD]
    paper_pd = [r for r in rows if r["controller"] == PAPER_PD]
    assert [(r["flight"], r["rmse_3d"], r["diverged"]) for r in paper_pd] == [
        (r["label"], r["rmse_3d"], r["diverged"]) for r in pd["paper"]]
    assert all(r["cell"] == r["flight"].split("/")[1] for r in rows) and set(rows[0]) == {
        "controller", "flight", "cell", "rmse_3d", "diverged"}


# ------------------------------------------------------------------------------------------ flying (stand-in)
class _Flights:
    """A stand-in for the flights: each (controller, flight) scores a number of its own; the calls are kept."""

    def __init__(self):
        self.flown: list[tuple[object, str]] = []

    def fly_set(self, flights, controller, *, n_for_penalty=None):
        assert n_for_penalty == 1 and len(flights) == 1
        self.flown.append((controller, flights[0].label))
        value = 0.01 * (len(self.flown) % 7 + 1)
        return [FlightScore(flights[0].label, value, value, False, None, 0.25)]

    def fly_candidate(self, params, critic, cascade, flights):
        assert cascade == preset()
        self.flown.append((params, critic))
        study = next(name for name in ("fuzzy-gains", "pd-gains-seed10")
                     if dict(read_critic_file(STUDIES / name / "critic.toml").point) == dict(params.point))
        cost = {(Critic.FUZZY, "fuzzy-gains"): 0.3, (Critic.PD, "fuzzy-gains"): 0.4,
                (Critic.FUZZY, "pd-gains-seed10"): 0.2, (Critic.PD, "pd-gains-seed10"): 0.1}[critic, study]
        return [FlightScore(f.label, cost + 0.01 * i, cost, i == 1, 1.0 if i == 1 else None, 0.1)
                for i, f in enumerate(flights)]


@pytest.fixture
def flights(monkeypatch):
    stand_in = _Flights()
    monkeypatch.setattr(report, "fly_set", stand_in.fly_set)
    monkeypatch.setattr(report, "fly_candidate", stand_in.fly_candidate)
    return stand_in


QUICK = StudyDefinition("q", quick=True)


def test_the_validation_rows_fly_each_controller_on_each_validation_flight(pair, flights, tmp_path):
    fuzzy_file, pd_file = (f / "critic.toml" for f in pair)
    repeat = _folder(tmp_path, "fuzzy-gains-seed10") / "critic.toml"
    labels = [f.label for f in QUICK.split.validation.flights()]
    rows = report.fly_validation(QUICK, fuzzy_file, pd_file, 1, also={"ACNFC fuzzy, tuned (r)": repeat})
    names = [*CONTROLLERS, *ABLATIONS, "ACNFC fuzzy, tuned (r)"]  # both files set options; the same rows: swaps
    assert [(r["controller"], r["flight"]) for r in rows] == [(n, label) for n in names for label in labels]
    assert [label for _, label in flights.flown] == [label for _ in names for label in labels]
    for row, (_, label) in zip(rows, flights.flown):
        trajectory, cell, seed = label.split("/")
        assert (row["trajectory"], row["cell"], row["seed"]) == (trajectory, cell, int(seed.removeprefix("seed")))
        assert row["label"] == label and row["wall_s"] == 0.25 and row["diverged"] is False
    assert rows[0]["rmse_3d"] == rows[0]["cost"] == 0.01 * 2  # the first flight's score, as the stand-in gave it
    by_name = {n: flights.flown[i * len(labels)][0] for i, n in enumerate(names)}
    cascade = preset()
    assert by_name[TUNED_F] == ACNFCController(critic=Critic.FUZZY, cascade=cascade, critic_params=str(fuzzy_file))
    assert by_name[PAPER_F] == ACNFCController(critic=Critic.FUZZY, cascade=cascade, critic_params="")
    assert by_name[TUNED_PD] == ACNFCController(critic=Critic.PD, cascade=cascade, critic_params=str(pd_file))
    assert by_name[PAPER_PD] == ACNFCController(critic=Critic.PD, cascade=cascade, critic_params="")
    for name in BASELINES:
        assert by_name[name] == BaselineController(Baseline(name))
    assert by_name["ACNFC fuzzy, tuned (r)"] == ACNFCController(critic=Critic.FUZZY, cascade=cascade,
                                                                critic_params=str(repeat))
    tuned_f, tuned_pd = read_critic_file(fuzzy_file), read_critic_file(pd_file)
    for name, critic in zip(ABLATIONS, (Critic.FUZZY, Critic.FUZZY, Critic.PD, Critic.PD, Critic.PD, Critic.FUZZY)):
        assert by_name[name].critic is critic and by_name[name].cascade == cascade
        assert by_name[name].critic_params not in ("", str(fuzzy_file), str(pd_file))
    # the files were written in a scratch folder, gone after the flights
    assert not any(Path(by_name[n].critic_params).exists() for n in ABLATIONS)


def test_the_ablation_and_swap_files_hold_each_half_of_a_tuned_file(pair, tmp_path):
    fuzzy_file, pd_file = (f / "critic.toml" for f in pair)
    files = report._ablation_files(fuzzy_file, pd_file, tmp_path)
    assert list(files) == list(ABLATIONS)
    tuned_f, tuned_pd = read_critic_file(fuzzy_file), read_critic_file(pd_file)
    tables = read_critic_file(files[ABLATIONS[0]])
    assert tables.learning_options == {} and tables.critic is Critic.FUZZY
    assert tables.critic_tables == tuned_f.critic_tables and tables.learning_rates == tuned_f.learning_rates
    options = read_critic_file(files[ABLATIONS[1]])
    assert options.learning_options == tuned_f.learning_options and options.critic is Critic.FUZZY
    # no tables of its own: the paper's (acnfc.tuning.CriticParameters), with the tuned file's provenance
    assert not options.critic_tables and not options.learning_rates and options.provenance == tuned_f.provenance
    gains = read_critic_file(files[ABLATIONS[2]])
    assert gains.learning_options == {} and gains.pd_gains == tuned_pd.pd_gains and gains.critic is Critic.PD
    pd_options = read_critic_file(files[ABLATIONS[3]])
    assert pd_options.learning_options == tuned_pd.learning_options and not pd_options.pd_gains
    assert [p.name for p in files.values()][:4] == ["fuzzy-tables.toml", "fuzzy-options.toml", "PD-tables.toml",
                                                    "PD-options.toml"]
    as_pd, as_fuzzy = read_critic_file(files[SWAPS[0]]), read_critic_file(files[SWAPS[1]])
    assert as_pd.critic is Critic.PD and dict(as_pd.point) == dict(tuned_f.point)
    assert as_pd.provenance == {**tuned_f.provenance, "built_as": "pd"}
    assert as_fuzzy.critic is Critic.FUZZY and dict(as_fuzzy.point) == dict(tuned_pd.point)
    assert as_fuzzy.provenance["built_as"] == "fuzzy" and as_fuzzy.provenance["study"] == tuned_pd.provenance["study"]
    assert files[SWAPS[0]].name == "swap-pd.toml" and files[SWAPS[1]].name == "swap-fuzzy.toml"
    # files that set no options have no ablations; points of other rows no swaps
    flight_f, flight_pd = (STUDIES / name / "critic.toml" for name in ("fuzzy-flight", "pd-flight"))
    assert report._ablation_files(flight_f, flight_pd, tmp_path / "none") == {}
    only_pd = report._ablation_files(flight_f, pd_file, tmp_path)
    assert list(only_pd) == list(ABLATIONS[2:4])


def test_the_pool_candidates_are_each_point_flown_as_both_critics(pair, flights, tmp_path):
    pool = report.pool_candidates(QUICK, list(pair), 1)
    n = len(QUICK.split.training.flights())
    cost = {("fuzzy-gains", Critic.FUZZY): 0.3, ("fuzzy-gains", Critic.PD): 0.4, ("pd-gains-seed10", Critic.FUZZY): 0.2,
            ("pd-gains-seed10", Critic.PD): 0.1}
    order = [(folder, critic) for folder in pair for critic in Critic]
    assert n >= 2 and pool == [{"critic": c.value, "study": f.name, "training": pytest.approx(
        cost[f.name, c] + 0.01 * (n - 1) / 2), "diverged": 1} for f, c in order]  # the mean cost, one diverged
    for (params, critic), (folder, want) in zip(flights.flown, order):
        assert dict(params.point) == dict(read_critic_file(folder / "critic.toml").point)
        assert params.critic is critic is want
    # each critic's best on training, as a critic file with where its point came from
    files = report._pooled_files(pool, list(pair), tmp_path)
    assert list(files) == [POOLED[critic] for critic in Critic]
    assert [p.name for p in files.values()] == [f"pooled-{critic.value}.toml" for critic in Critic]
    fuzzy = read_critic_file(files[POOLED[Critic.FUZZY]])
    source = read_critic_file(pair[1] / "critic.toml")
    assert fuzzy.critic is Critic.FUZZY and dict(fuzzy.point) == dict(source.point)
    assert fuzzy.provenance["point_from_study"] == "pd-gains-seed10"
    assert fuzzy.provenance["candidates"] == ["fuzzy-gains", "pd-gains-seed10"]
    assert fuzzy.provenance["training_objective"] == next(
        c["training"] for c in pool if c["critic"] == "fuzzy" and c["study"] == "pd-gains-seed10")
    assert fuzzy.provenance["selection"].startswith("pooled: the best on the training flights")
    assert fuzzy.provenance["study"] == source.provenance["study"] and "code_version" in fuzzy.provenance
    assert fuzzy.provenance["date"].endswith("+00:00")
    assert read_critic_file(files[POOLED[Critic.PD]]).critic is Critic.PD


# ------------------------------------------------------------------------------------------ main
class _Figures:
    """The figures replaced by records of what each drawing was given (drawing costs seconds)."""

    def __init__(self, monkeypatch):
        self.drawn: list[str] = []
        self.given: dict[str, tuple] = {}
        for name in ("draw_history", "draw_importances", "draw_mfs", "draw_surfaces"):
            monkeypatch.setattr(report, name, self._drawer(name))

    def _drawer(self, name):
        def draw(*args):
            path = args[-1]
            self.drawn.append(path.name)
            self.given[path.name] = args[:-1]
            path.write_bytes(b"png")
        return draw


def test_main_flies_stores_and_reports_with_the_pool_and_repeats(pair, flights, tmp_path, monkeypatch, capsys):
    from dataclasses import replace

    figures = _Figures(monkeypatch)
    # the quick split's validation flights (the stand-in flies them; the studies' own are 128)
    monkeypatch.setattr(report, "read_definition", lambda folder: replace(report_facts.read_definition(folder),
                                                                          quick=True))
    repeat = _folder(tmp_path, "pd-gains-seed20")
    out, images = tmp_path / "docs" / "report.md", tmp_path / "rows"
    report.main(["--fuzzy", str(pair[0]), "--pd", str(pair[1]), "--out", str(out), "--images", str(images),
                 "--jobs", "0", "--repeat-pd", str(repeat), "--pool", str(pair[0]), str(pair[1])])
    assert capsys.readouterr().out == f"{out}\n"
    stored = read_stored(images)
    assert stored["preset"] == "flight" and stored["preset_fields"] == flatten(preset())
    assert stored["wall_s"] > 0 and len(stored["pool"]) == 4
    names = list(dict.fromkeys(r["controller"] for r in stored["rows"]))
    assert names == [*CONTROLLERS, *ABLATIONS, repeat_name(Critic.PD, repeat), *(POOLED[c] for c in Critic)]
    assert len(stored["rows"]) == len(names) * len(QUICK.split.validation.flights())
    assert sorted(p.name for p in images.iterdir()) == sorted(
        [ROWS_TABLE, "pooled-fuzzy.toml", "pooled-pd.toml", ".acnfc-outputs.json", *figures.drawn])
    assert figures.drawn == ["history.png", "importance.png", "mfs_x.png", "surface_x.png", "mfs_z.png",
                             "surface_z.png", "mfs_phi.png", "surface_phi.png"]
    (studies,) = figures.given["history.png"]
    assert list(studies) == ["fuzzy critic", "PD critic"]
    assert [study.best_value for study in studies.values()] == [0.1, 0.2]  # each folder's trials table
    (found,) = figures.given["importance.png"]
    assert list(found) == ["fuzzy critic", "PD critic"]
    assert found["fuzzy critic"] == report_facts.ped_anova_importances(studies["fuzzy critic"])
    tuned = read_critic_file(pair[0] / "critic.toml")
    for axis in (Axis.X, Axis.Z, Axis.PHI):
        assert figures.given[f"mfs_{axis.value}.png"] == (axis, tuned.critic_tables[axis])
        assert figures.given[f"surface_{axis.value}.png"] == (axis, tuned.critic_tables[axis])
    text = out.read_text()
    # the page is the facts of what was stored, rendered
    facts = report_facts.report_facts(
        out=out, images=images, figures=images, fuzzy=report_facts.study_facts(pair[0]),
        pd=report_facts.study_facts(pair[1]), rows=stored["rows"], validation_s=stored["wall_s"], importances=found,
        repeats=[(Critic.PD, report_facts.study_facts(repeat))], pool=stored["pool"])
    assert text == report_markdown.render(facts)
    recorded = json.loads((images / ".acnfc-outputs.json").read_text())["commands"]
    assert sorted(next(iter(recorded.values()))) == sorted([ROWS_TABLE, "pooled-fuzzy.toml", "pooled-pd.toml",
                                                            *figures.drawn])
    assert list(json.loads((out.parent / ".acnfc-outputs.json").read_text())["commands"].values()) == [[out.name]]
    # --only: the named rows flown again, the others and the pool kept, in the report's order
    flights.flown.clear()
    report.main(["--fuzzy", str(pair[0]), "--pd", str(pair[1]), "--out", str(out), "--images", str(images),
                 "--jobs", "1", "--only", "pid", TUNED_F, "--no-report"])
    again = read_stored(images)
    assert [r["controller"] for r in again["rows"]] == [r["controller"] for r in stored["rows"]]
    assert {c.critic_params if hasattr(c, "critic_params") else c.baseline for c, _ in flights.flown} == {
        str(pair[0] / "critic.toml"), Baseline("pid")}
    changed = [(a["controller"], a["flight"]) for a, b in zip(again["rows"], stored["rows"]) if a != b]
    assert {name for name, _ in changed} <= {"pid", TUNED_F} and changed
    assert again["pool"] == stored["pool"] and again["wall_s"] > stored["wall_s"]
    assert out.read_text() == text  # --no-report: the page is not written again
    # --reuse: the page from the stored rows, nothing flown, the figures in a folder of their own (made)
    flights.flown.clear()
    figures.drawn.clear()
    elsewhere = tmp_path / "new" / "page.md"
    report.main(["--fuzzy", str(pair[0]), "--pd", str(pair[1]), "--out", str(elsewhere), "--images", str(images),
                 "--reuse", "--repeat-pd", str(repeat), "--figures", str(tmp_path / "figs")])
    assert flights.flown == [] and sorted(p.name for p in (tmp_path / "figs").iterdir()) == sorted(
        [*figures.drawn, ".acnfc-outputs.json"])
    facts = report_facts.report_facts(
        out=elsewhere, images=images, figures=tmp_path / "figs", fuzzy=report_facts.study_facts(pair[0]),
        pd=report_facts.study_facts(pair[1]), rows=again["rows"], validation_s=again["wall_s"], importances=found,
        repeats=[(Critic.PD, report_facts.study_facts(repeat))], pool=again["pool"])
    assert elsewhere.read_text() == report_markdown.render(facts)
    # the rows' folder by default: tuning/ beside the page
    default = tmp_path / "d" / "p.md"
    (tmp_path / "d" / "tuning").mkdir(parents=True)
    write_stored(tmp_path / "d" / "tuning", again)
    report.main(["--fuzzy", str(pair[0]), "--pd", str(pair[1]), "--out", str(default), "--reuse"])
    assert "history.png" in {p.name for p in (tmp_path / "d" / "tuning").iterdir()} and default.exists()


def _refused(argv, capsys) -> str:
    with pytest.raises(SystemExit) as exit_info:
        report.main(argv)
    assert exit_info.value.code == 2
    return capsys.readouterr().err.strip().splitlines()[-1]


def _no_flying(monkeypatch) -> None:
    """Flying replaced by a failure: a refusal the code skips then fails the test at once, instead of flying the
    real validation set in a process pool (minutes)."""
    def flying(*args, **kwargs):
        raise AssertionError("flew before refusing")

    for name in ("fly_validation", "pool_candidates"):
        monkeypatch.setattr(report, name, flying)


def test_main_refuses_in_one_line_before_writing(pair, tmp_path, capsys, monkeypatch):
    _Figures(monkeypatch)
    _no_flying(monkeypatch)
    out = tmp_path / "o" / "r.md"
    base = ["--fuzzy", str(pair[0]), "--pd", str(pair[1]), "--out", str(out)]
    (tmp_path / "empty").mkdir()
    assert _refused([*base, "--repeat-fuzzy", str(tmp_path / "empty")], capsys).endswith(
        f"--repeat-fuzzy {tmp_path / 'empty'}: not a study folder (no definition.json or critic.toml; sims.tune "
        f"writes them)")
    (tmp_path / "half").mkdir()
    (tmp_path / "half" / "critic.toml").write_text("")
    assert _refused([*base, "--earlier", str(pair[0]), str(tmp_path / "half")], capsys).endswith(
        f"--earlier {tmp_path / 'half'}: not a study folder (no definition.json; sims.tune writes them)")
    no_rows = _folder(tmp_path, "fuzzy-gains", name="no-rows")
    (no_rows / "validation.parquet").unlink()
    assert _refused([*base, "--earlier", str(no_rows), str(pair[1])], capsys).endswith(
        f"--earlier {no_rows}: no validation rows (validation.parquet; sims.tune writes it)")
    # without --report an earlier pair needs no rows, but its definition still must read
    no_trials = _folder(tmp_path, "pd-gains-seed10", name="no-trials")
    (no_trials / "trials.parquet").unlink()
    assert _refused([*base[:2], "--pd", str(no_trials), *base[4:]], capsys).endswith(
        f"--pd {no_trials}: no trials to report (neither study.db nor trials.parquet; sims.tune writes both)")
    bad = _folder(tmp_path, "fuzzy-gains", name="bad")
    (bad / "definition.json").write_text("{}")
    assert _refused([*base, "--repeat-pd", str(bad)], capsys).endswith(
        f"--repeat-pd {bad}: no readable study definition (KeyError('name'))")
    # rows in the former validation.json, trials in a study.db: accepted (refused here by the next check)
    (no_rows / "validation.json").write_text("{}")
    db = _folder(tmp_path, "pd-gains-seed10", name="db")
    (db / "trials.parquet").rename(db / "study.db")
    assert _refused([*base[:2], "--pd", str(db), *base[4:], "--earlier", str(no_rows), str(pair[1]),
                     "--validation", "spiral-catch-up"], capsys).endswith("its training flights are not the studies'")
    assert _refused([*base, "--reuse"], capsys).endswith(
        f"--reuse: no stored validation rows (validation.parquet in {out.parent / 'tuning'}); run without --reuse once")
    assert _refused([*base, "--validation", "spiral-catch-up"], capsys).endswith(
        "--validation spiral-catch-up: its training flights are not the studies'")
    assert _refused([*base, "--pool", str(STUDIES / "fuzzy-slopes")], capsys).startswith(
        "python -m sims.experiments.tuning.report: error: --pool")
    assert _refused([*base, "--reuse", "--images", str(tmp_path / "i")], capsys).endswith(
        f"--reuse: no stored validation rows (validation.parquet in {tmp_path / 'i'}); run without --reuse once")
    assert not out.parent.exists() and not (tmp_path / "i").exists()
    # a file of the report's names that it did not write is refused (the output policy), before anything else
    out.parent.mkdir()
    out.write_text("mine")
    assert "--out" in _refused(base, capsys) and out.read_text() == "mine"
    images = tmp_path / "o" / "tuning"
    images.mkdir()
    (images / "history.png").write_text("mine")
    assert "--images" in _refused([*base[:-1], str(tmp_path / "o" / "new.md"), "--reuse"], capsys)
    figures = tmp_path / "figs"
    figures.mkdir()
    (figures / "importance.png").write_text("mine")
    err = _refused([*base[:-1], str(tmp_path / "o" / "n2.md"), "--images", str(tmp_path / "rows2"), "--figures",
                    str(figures), "--reuse"], capsys)
    assert "--figures" in err and (figures / "importance.png").read_text() == "mine"
    pooled = tmp_path / "rows3"
    pooled.mkdir()
    (pooled / "pooled-pd.toml").write_text("mine")
    assert "--images" in _refused([*base[:-1], str(tmp_path / "o" / "n3.md"), "--images", str(pooled), "--pool",
                                   str(pair[0]), "--no-report"], capsys)


def test_the_output_policy_checks_only_what_this_run_writes(tmp_path):
    parser = report.build_parser()
    images = tmp_path / "i"

    def written(*argv):
        args = parser.parse_args(["--fuzzy", "f", "--pd", "p", "--out", str(tmp_path / "r.md"), *argv])
        report._check_outputs(parser, args, images)
        return args.written

    figures = ["history.png", "importance.png", *(f"{k}_{a}.png" for a in ("x", "z", "phi") for k in ("mfs", "surface"))]
    assert written() == [(tmp_path, ["r.md"]), (images, [ROWS_TABLE]), (images, figures)]
    assert written("--reuse") == [(tmp_path, ["r.md"]), (images, []), (images, figures)]
    assert written("--no-report") == [(images, [ROWS_TABLE])]
    pooled = [f"pooled-{critic.value}.toml" for critic in Critic]
    assert sorted(pooled) == ["pooled-fuzzy.toml", "pooled-pd.toml"]
    assert written("--no-report", "--pool", "a") == [(images, [ROWS_TABLE, *pooled])]
    assert written("--no-report", "--pool", "a", "--only", "pid") == [(images, [ROWS_TABLE])]
    assert written("--no-report", "--pool", "a", "--reuse") == [(images, [])]
    assert written("--figures", str(tmp_path / "g"))[2] == (tmp_path / "g", figures)


def test_the_parser_reads_each_option(tmp_path):
    args = report.build_parser().parse_args(["--fuzzy", "f", "--pd", "p"])
    assert (args.fuzzy, args.pd, args.out, args.images, args.figures, args.jobs) == (
        Path("f"), Path("p"), Path("docs/tuning.md"), None, None, 2)
    assert (args.reuse, args.only, args.no_report, args.earlier, args.repeat_fuzzy, args.repeat_pd, args.validation,
            args.pool, args.overwrite) == (False, None, False, [], [], [], None, [], False)
    args = report.build_parser().parse_args([
        "--fuzzy", "f", "--pd", "p", "--out", "o.md", "--images", "i", "--figures", "g", "--jobs", "3", "--reuse",
        "--only", "pid", "mpc", "--no-report", "--earlier", "a", "b", "--earlier", "c", "d", "--repeat-fuzzy", "r1",
        "--repeat-fuzzy", "r2", "--repeat-pd", "r3", "--validation", "smooth-starts-701", "--pool", "x", "y",
        "--overwrite"])
    assert (args.out, args.images, args.figures, args.jobs, args.reuse, args.only, args.no_report) == (
        Path("o.md"), Path("i"), Path("g"), 3, True, ["pid", "mpc"], True)
    assert args.earlier == [[Path("a"), Path("b")], [Path("c"), Path("d")]]
    assert (args.repeat_fuzzy, args.repeat_pd, args.validation, args.pool, args.overwrite) == (
        [Path("r1"), Path("r2")], [Path("r3")], "smooth-starts-701", [Path("x"), Path("y")], True)
    parser = report.build_parser()
    assert parser.prog == "python -m sims.experiments.tuning.report"
    assert parser.description == report.__doc__.split("\n\n")[0]
    for bad in (["--only", "nobody"], ["--validation", "quick"], ["--jobs", "x"], []):
        with pytest.raises(SystemExit):
            report.build_parser().parse_args(["--fuzzy", "f", "--pd", "p", *bad] if bad else ["--fuzzy", "f"])
