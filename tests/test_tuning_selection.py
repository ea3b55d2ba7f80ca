"""The tuning report's selection and statistics without flying (``sims.experiments.tuning.report_facts``,
``report_rows``): the pooled selection chooses on the training flights alone, the paired comparisons and
summaries the page states, the trials' facts, and the stored rows.

tests/test_tuning_report.py renders whole reports; these are fast enough for the module's mutation run.
"""

from __future__ import annotations

import datetime as dt
import json
import math
from pathlib import Path

import optuna
import pytest
from optuna.trial import TrialState

from acnfc.critics import Critic
from sims.experiments.tuning import report_facts, report_rows
from sims.experiments.tuning.report_facts import paired, pool_choice, summary, trial_facts
from sims.experiments.tuning.report_rows import POOLED, ROWS_TABLE, read_stored, repeat_name, write_stored
from sims.experiments.tuning.study import StudyDefinition, write_definition

optuna.logging.set_verbosity(optuna.logging.WARNING)

#: three studies' best points flown as both critics: on training b is the fuzzy critic's best, c the PD's
POOL = [{"critic": "fuzzy", "study": "a", "training": 0.30, "diverged": 0},
        {"critic": "pd", "study": "a", "training": 0.20, "diverged": 0},
        {"critic": "fuzzy", "study": "b", "training": 0.10, "diverged": 0},
        {"critic": "pd", "study": "b", "training": 0.40, "diverged": 1},
        {"critic": "fuzzy", "study": "c", "training": 0.25, "diverged": 0},
        {"critic": "pd", "study": "c", "training": 0.15, "diverged": 0}]


def rows_of(controller: str, rmse: dict[str, float], diverged: tuple[str, ...] = ()) -> list[dict]:
    return [{"controller": controller, "flight": flight, "cell": flight.split("/")[1], "rmse_3d": value,
             "diverged": flight in diverged} for flight, value in rmse.items()]


# ------------------------------------------------------------------------------------------ the pooled selection
def test_the_pooled_selection_takes_each_critics_best_on_training():
    assert pool_choice(POOL, Critic.FUZZY)["study"] == "b"
    assert pool_choice(POOL, Critic.PD)["study"] == "c"
    assert pool_choice(POOL, Critic.PD)["training"] == 0.15
    # a candidate's validation flights are never what it is chosen by: a pool whose validation says otherwise
    # chooses the same
    with_validation = [dict(c, validation=1.0 - c["training"]) for c in POOL]
    assert pool_choice(with_validation, Critic.FUZZY)["study"] == "b"


def test_the_pool_facts_say_who_trains_better_and_how_the_chosen_pair_validates():
    flights = {"circle/nominal/seed0": 0.2, "circle/wind/seed1": 0.4, "eight/nominal/seed2": 0.3}
    rows = (rows_of(POOLED[Critic.FUZZY], {k: v / 2 for k, v in flights.items()})
            + rows_of(POOLED[Critic.PD], flights))
    pool = report_facts._pool(rows, POOL)
    assert [c.study for c in pool.candidates] == ["a", "b", "c"]
    assert [(c.fuzzy_chosen, c.pd_chosen) for c in pool.candidates] == [(False, False), (True, False), (False, True)]
    assert pool.candidates[1].fuzzy_training == 0.10 and pool.candidates[1].pd_training == 0.40
    assert pool.candidates[1].ratio == 0.25
    assert pool.fuzzy_trains_better == 1  # b only
    assert pool.chosen == {Critic.FUZZY: "b", Critic.PD: "c"}
    assert pool.validation.n == 3 and pool.validation.geo_ratio == pytest.approx(0.5)


# ------------------------------------------------------------------------------------------ statistics
def test_a_paired_comparison_over_the_flights_both_complete():
    a = rows_of("A", {"x/c1/0": 3.0, "x/c1/1": 5.0, "x/c2/2": 9.0, "x/c2/3": 1.0}, diverged=("x/c2/2",))
    b = rows_of("B", {"x/c1/0": 2.0, "x/c1/1": 2.0, "x/c2/2": 1.0, "x/c2/3": 1.0, "x/c2/4": 1.0})
    p = paired(a + b, "A", "B")  # pairs 0, 1 and 3: flight 2 diverged for A, flight 4 only B flew
    assert p.n == 3 and p.comparable
    assert p.mean_diff_m == pytest.approx((1.0 + 3.0 + 0.0) / 3)
    t = 4.302652729911275  # Student's t, 97.5 %, 2 degrees of freedom
    half = t * math.sqrt(((1 - 4 / 3) ** 2 + (3 - 4 / 3) ** 2 + (4 / 3) ** 2) / 2) / math.sqrt(3)
    assert p.diff_ci_m == pytest.approx((4 / 3 - half, 4 / 3 + half))
    assert p.geo_ratio == pytest.approx((1.5 * 2.5 * 1.0) ** (1 / 3))
    logs = [math.log(1.5), math.log(2.5), 0.0]
    mean = sum(logs) / 3
    half_r = t * math.sqrt(sum((v - mean) ** 2 for v in logs) / 2) / math.sqrt(3)
    assert p.ratio_ci == pytest.approx((math.exp(mean - half_r), math.exp(mean + half_r)))
    assert p.wins == 0 and paired(a + b, "B", "A").wins == 2  # B is better on two of the three
    assert paired(a + b, "B", "A").geo_ratio == pytest.approx(1 / p.geo_ratio)


def test_fewer_than_two_pairs_state_no_interval():
    one = paired(rows_of("A", {"x/c/0": 1.0}) + rows_of("B", {"x/c/0": 2.0}), "A", "B")
    assert one.n == 1 and not one.comparable and math.isnan(one.mean_diff_m) and one.wins == 0
    assert all(math.isnan(v) for v in (*one.diff_ci_m, one.geo_ratio, *one.ratio_ci))
    assert paired([], "A", "B").n == 0


def test_a_summary_counts_divergences_and_averages_the_completed_flights_per_cell():
    rows = rows_of("A", {"x/c1/0": 1.0, "x/c1/1": 3.0, "x/c2/2": 100.0, "x/c3/3": 2.0}, diverged=("x/c2/2",))
    rows += rows_of("B", {"x/c1/0": 50.0})
    s = summary(rows, "A")
    assert (s.flights, s.diverged, s.mean_m) == (4, 1, 2.0)
    assert list(s.cells_m) == ["c1", "c2", "c3"] and s.cells_m["c1"] == 2.0 and s.cells_m["c3"] == 2.0
    assert math.isnan(s.cells_m["c2"])  # none completed there
    none = summary(rows_of("C", {"x/c1/0": 1.0}, diverged=("x/c1/0",)), "C")
    assert none.diverged == 1 and math.isnan(none.mean_m)


def _trial(state, value, wall=None, flight=None, **attrs):
    user = dict(attrs)
    if wall is not None:
        user["wall_s"] = wall
    if flight is not None:
        user["flight_wall_s"] = flight
    return optuna.trial.create_trial(
        state=state, value=value, params={"x": 0.5}, user_attrs=user,
        distributions={"x": optuna.distributions.FloatDistribution(0, 1)},
        intermediate_values={0: 1.0} if state is TrialState.PRUNED else None) if state is not TrialState.FAIL else \
        optuna.trial.create_trial(state=state, user_attrs=user)


def test_trial_facts_count_states_times_and_the_paper_trial():
    study = optuna.create_study()
    for trial in (_trial(TrialState.COMPLETE, 2.0, wall=10.0, flight=8.0, paper=True, diverged=1),
                  _trial(TrialState.COMPLETE, 1.0, wall=6.0, flight=5.0, diverged=0),
                  _trial(TrialState.PRUNED, None, wall=2.0),
                  _trial(TrialState.FAIL, None)):
        study.add_trial(trial)
    starts = [dt.datetime(2026, 1, 1, 0, 0, s) for s in (0, 10, 50, 55)]
    facts = trial_facts(_with_times(study, starts))
    assert facts.states["COMPLETE"] == 2 and facts.states["PRUNED"] == 1 and facts.states["FAIL"] == 1
    assert facts.states["RUNNING"] == 0
    assert (facts.paper_value, facts.best_value, facts.best_trial) == (2.0, 1.0, 1)
    assert facts.complete_with_divergence == 1
    assert facts.mean_wall_s == pytest.approx(6.0)  # every timed trial
    assert facts.mean_flight_s == pytest.approx(6.5) and facts.mean_overhead_s == pytest.approx(1.5)
    assert facts.longest_gap_s == 40.0 and not facts.paused
    assert facts.span_s == pytest.approx(56.0)  # the first start to the last end (each ends 1 s after it starts)
    late = trial_facts(_with_times(study, [dt.datetime(2026, 1, 1, 0, m) for m in (0, 1, 4, 5)]))
    assert late.longest_gap_s == 180.0 and late.paused  # 3 min between two starts: the workers had stopped


def _with_times(study, starts):
    """A copy of ``study`` whose trials start at ``starts`` and end 1 s later."""
    copy = optuna.create_study()
    for trial, start in zip(study.trials, starts):
        copy.add_trial(optuna.trial.FrozenTrial(
            number=trial.number, state=trial.state, value=trial.value, datetime_start=start,
            datetime_complete=start + dt.timedelta(seconds=1), params=trial.params,
            distributions=trial.distributions, user_attrs=trial.user_attrs, system_attrs={},
            intermediate_values=trial.intermediate_values, trial_id=trial.number))
    return copy


def test_a_study_without_a_paper_trial_or_times_says_so():
    study = optuna.create_study()
    study.add_trial(_trial(TrialState.COMPLETE, 1.0))
    facts = trial_facts(study)
    assert math.isnan(facts.paper_value) and math.isnan(facts.mean_wall_s) and math.isnan(facts.mean_flight_s)
    assert facts.longest_gap_s == 0.0
    assert not trial_facts(_with_times(study, [dt.datetime(2026, 1, 1)])).paused


# ------------------------------------------------------------------------------------------ folders and rows
def test_a_folder_without_a_readable_definition_or_trials_is_named(tmp_path):
    with pytest.raises(ValueError, match=rf"^{tmp_path}: no readable study definition \(FileNotFoundError"):
        report_facts.read_definition(tmp_path)
    (tmp_path / "definition.json").write_text("{}")
    with pytest.raises(ValueError, match=rf"^{tmp_path}: no readable study definition \(KeyError"):
        report_facts.read_definition(tmp_path)
    (tmp_path / "definition.json").write_text(json.dumps({**StudyDefinition("s").to_json(), "trials": 0}))
    with pytest.raises(ValueError, match=rf"^{tmp_path}: trials must be a whole number"):
        report_facts.read_definition(tmp_path)
    write_definition(StudyDefinition("s", controller="pid"), tmp_path)
    definition = report_facts.read_definition(tmp_path)
    assert definition == StudyDefinition("s", controller="pid")
    with pytest.raises(ValueError, match=rf"^{tmp_path}: no trials to report \(neither study.db nor trials.parquet; "
                                         r"sims.tune writes both\)$"):
        report_facts.study_trials(tmp_path, definition)


def test_a_repeated_studys_row_names_its_folder():
    assert repeat_name(Critic.FUZZY, Path("studies/fuzzy-2")) == "ACNFC fuzzy, tuned (fuzzy-2)"
    assert repeat_name(Critic.PD, Path("x/pd-3")) == "ACNFC PD, tuned (pd-3)"


def test_stored_rows_round_trip_and_replace_the_former_json(tmp_path):
    assert read_stored(tmp_path) is None
    (tmp_path / "validation.json").write_text(json.dumps({"rows": [], "preset": "old"}))
    assert read_stored(tmp_path) == {"rows": [], "preset": "old"}
    row = {"controller": "pid", "flight": "circle/nominal/seed0", "trajectory": "circle", "cell": "nominal",
           "seed": 0, "label": "circle/nominal/seed0", "cost": 0.5, "rmse_3d": 0.5, "diverged": False,
           "diverged_at": None, "wall_s": 1.0}
    path = write_stored(tmp_path, {"rows": [row], "preset": "flight", "wall_s": 3.0})
    assert path == tmp_path / ROWS_TABLE and not (tmp_path / "validation.json").exists()
    assert read_stored(tmp_path) == {"preset": "flight", "wall_s": 3.0, "rows": [row]}
    assert report_rows.read_stored(tmp_path)["rows"][0]["seed"] == 0
