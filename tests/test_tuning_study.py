"""The tuning study's bookkeeping without flying (``sims.experiments.tuning.study``): what a definition refuses, the
storage and samplers it opens, the slots workers take, the best trial's provenance (chosen on the training
objective alone), and the study's tables.

tests/test_tune.py flies quick studies end to end; these are fast enough for the module's mutation run.
"""

from __future__ import annotations

import json
import os
import sqlite3
import time

import optuna
import pyarrow.parquet as pq
import pytest
from optuna.trial import TrialState

from acnfc.baselines.designs import SPACES as DESIGN_SPACES, DesignFile, shipped_point
from acnfc.critics import Critic
from acnfc.tuning import CriticParameters, paper_point, space_of
from sims.experiments.tuning import study as study_module
from sims.experiments.tuning.flights import QUICK_SPLIT
from sims.experiments.tuning.objective import FlightScore
from sims.experiments.tuning.study import (Sampler, SplitMismatch, StudyDefinition, best_parameters, export_trials,
                                           fail_orphans, load_trials, next_slot, open_study, progress_of,
                                           read_rows, read_validation, result_file_name, shown_storage, storage_of,
                                           suggest, write_rows, write_validation)

optuna.logging.set_verbosity(optuna.logging.WARNING)


def refused(build, error=ValueError) -> str:
    with pytest.raises(error) as caught:
        build()
    return str(caught.value)


# ------------------------------------------------------------------------------------------ the definition
@pytest.mark.parametrize("kwargs, message", [
    (dict(name="s", controller="rl"), "cannot tune controller 'rl'; choose from acnfc-fuzzy, acnfc-pd, pid, "),
    (dict(name=""), "study name must be a non-empty word without slashes or spaces, got ''"),
    (dict(name="a b"), "study name must be a non-empty word without slashes or spaces, got 'a b'"),
    (dict(name="a/b"), "study name must be a non-empty word"),
    (dict(name="a\\b"), "study name must be a non-empty word"),
    (dict(name="s", sampler="tpe"), "StudyDefinition.critic must be a Critic and sampler a Sampler"),
    (dict(name="s", trials=0), "trials must be a whole number >= 1, got 0"),
    (dict(name="s", trials=True), "trials must be a whole number >= 1, got True"),
    (dict(name="s", trials=2.0), "trials must be a whole number >= 1, got 2.0"),
    (dict(name="s", heartbeat_s=0.0), "heartbeat_s must be > 0 s, got 0.0"),
    (dict(name="s", heartbeat_s=float("inf")), "heartbeat_s must be > 0 s, got inf"),
    (dict(name="s", controller="pid", space_name="slopes"),
     "the pid controller has one design space: --space and --critic-only are the ACNFC's critics' choices"),
    (dict(name="s", controller="pid", learning_options=False), "the pid controller has one design space"),
    (dict(name="s", split_name="quick"), "unknown split 'quick'; splits: "),
])
def test_a_definition_refuses_with_the_whole_message(kwargs, message):
    text = refused(lambda: StudyDefinition(**kwargs))
    assert text.startswith(message), text
    if "unknown split" in message:
        assert "quick" not in text.removeprefix(message).split(" (and --quick)")[0].split(", ")
        assert text.endswith(" (and --quick)")


def test_the_controller_names_the_critic_and_a_law_has_its_design_space():
    pd = StudyDefinition("s", controller="acnfc-pd")
    assert pd.critic is Critic.PD and pd.law is None and pd.controller == "acnfc-pd"
    assert StudyDefinition("s", critic=Critic.PD).controller == "acnfc-pd"
    assert StudyDefinition("s").controller == "acnfc-fuzzy" and StudyDefinition("s").law is None
    law = StudyDefinition("s", controller="pid")
    assert law.law == "pid" and law.space == DESIGN_SPACES["pid"] and law.start_point() == shipped_point("pid")
    assert result_file_name(law) == "controller.toml" and result_file_name(pd) == "critic.toml"
    fuzzy = StudyDefinition("s", space_name="slopes")
    assert fuzzy.space == space_of(Critic.FUZZY, True, "slopes")
    assert fuzzy.start_point() == paper_point(Critic.FUZZY, True, "slopes")
    data = law.to_json()
    assert data["preset"] == {"name": "design", "fields": {}} and data["controller"] == "pid"
    assert StudyDefinition.from_json(data) == law
    assert StudyDefinition("s").to_json()["preset"]["name"] == "flight"


def test_a_first_definition_reads_with_its_defaults():
    data = StudyDefinition("s", split_name="spiral-catch-up", learning_options=False).to_json()
    for key in ("split_name", "learning_options", "space_name", "controller"):
        del data[key]
    assert StudyDefinition.from_json(data) == StudyDefinition("s", split_name="spiral-catch-up",
                                                             learning_options=False)


def test_every_field_reads_back_and_a_first_pd_definition_is_pd():
    definition = StudyDefinition("s", critic=Critic.PD, sampler=Sampler.CMAES, trials=9, seed=4, quick=True,
                                 heartbeat_s=2.5, pruner_startup_trials=4, split_name="smooth-starts-501")
    assert StudyDefinition.from_json(json.loads(json.dumps(definition.to_json()))) == definition
    first = definition.to_json()
    del first["controller"]  # written before baselines were tuned: the critic says which ACNFC
    assert StudyDefinition.from_json(first).controller == "acnfc-pd"


def test_a_changed_split_is_told_with_both_digests_cut_to_twelve(monkeypatch):
    from dataclasses import replace

    from sims.experiments.tuning.flights import SPLITS

    definition = StudyDefinition("s", split_name="smooth-starts-501")
    data = definition.to_json()
    recorded = data["split"]["sha256"]
    original = SPLITS["smooth-starts-501"]
    monkeypatch.setitem(SPLITS, "smooth-starts-501", replace(original, validation=replace(
        original.validation, seeds=tuple(range(502, 518)))))
    code = SPLITS["smooth-starts-501"].digest()
    assert f"(sha256 {recorded[:12]} recorded, {code[:12]} built by this code)" in refused(
        lambda: StudyDefinition.from_json(data), SplitMismatch)
    first = {**data, "split": original.describe()}
    assert f"(sha256 {original.digest()[:12]} listed, {code[:12]} built)" in refused(
        lambda: StudyDefinition.from_json(first), SplitMismatch)


def test_a_split_recorded_in_the_first_form_is_checked_flight_by_flight():
    definition = StudyDefinition("s", quick=True)
    described = QUICK_SPLIT.describe()
    definition.check_split(described)  # the flights as this code builds them
    for broken in ({"training": described["training"]}, {"training": described["training"], "validation": {}}):
        # not the first form: a digest is then needed
        assert "records no digest of split 'quick'" in refused(lambda: definition.check_split(broken), SplitMismatch)


def test_a_study_whose_space_changed_is_refused_naming_the_rows():
    definition = StudyDefinition("s", controller="pid")
    rows = definition.to_json()["space"]
    definition.check_space(rows)
    definition.check_space(None)  # the first definitions recorded no space
    renamed = [{**rows[0], "name": "old_gain"}, *rows[1:]]
    assert refused(lambda: definition.check_space(renamed)) == (
        f"study 's' searched old_gain where this code searches {rows[0]['name']}: continuing it would mix two "
        f"spaces; define a new study (--study NEW)")
    two = [{**rows[0], "name": "old_b"}, {**rows[1], "name": "old_a"}, *rows[2:]]
    assert refused(lambda: definition.check_space(two)).startswith(
        f"study 's' searched old_a, old_b where this code searches {', '.join(sorted(r['name'] for r in rows[:2]))}:")
    assert refused(lambda: definition.check_space(list(reversed(rows)))).startswith(
        "study 's' searched other rows where this code searches other rows:")
    assert "searched other rows where this code searches " + rows[-1]["name"] in refused(
        lambda: definition.check_space(rows[:-1] + ["not a row"]))


# ------------------------------------------------------------------------------------------ storage, samplers
def test_a_storage_is_shown_without_its_password():
    assert shown_storage("postgresql://me:secret@host/db") == "postgresql://me:***@host/db"
    assert shown_storage("postgresql://me@host/db") == "postgresql://me@host/db"
    assert shown_storage("sqlite:///study.db") == "sqlite:///study.db"
    assert shown_storage("not a url") == "not a url"


def test_a_sqlite_storage_is_made_with_its_folder_in_wal_mode_with_heartbeats(tmp_path):
    path = tmp_path / "new" / "study.db"
    storage = storage_of(f"sqlite:///{path}", StudyDefinition("s", heartbeat_s=0.2))
    assert path.parent.is_dir()
    assert (storage.heartbeat_interval, storage.grace_period) == (1, 2)  # at least 1 s and 2 s
    long = storage_of(f"sqlite:///{path}", StudyDefinition("s", heartbeat_s=7.4))
    assert (long.heartbeat_interval, long.grace_period) == (7, 22)
    # A stale trial's copy is written by requeue_stale under the re-queue lock, not by Optuna's retry callback
    # (which wrote it after the fail, in a second write: the slot looked free in between)
    assert isinstance(long, study_module._StudyStorage) and long.failed_trial_callback is None
    with long.engine.connect() as connection:
        assert connection.exec_driver_sql("PRAGMA synchronous").scalar() == 1  # NORMAL
        assert connection.exec_driver_sql("PRAGMA journal_mode").scalar() == "wal"
    with sqlite3.connect(path) as plain:
        assert plain.execute("PRAGMA journal_mode").fetchone()[0] == "wal"  # stored in the file


def _draws(sampler, n: int = 3) -> list[float]:
    study = optuna.create_study(sampler=sampler)
    study.optimize(lambda t: t.suggest_float("x", 0.0, 1.0), n_trials=n)
    return [t.params["x"] for t in study.trials]


def test_each_worker_and_each_session_draws_other_candidates():
    definition = StudyDefinition("s", seed=5)
    same = _draws(study_module._sampler(definition, 1, 2))
    assert same == _draws(study_module._sampler(definition, 1, 2))  # reproducible
    for other in (study_module._sampler(definition, 0, 2), study_module._sampler(definition, 1, 0),
                  study_module._sampler(StudyDefinition("s", seed=6), 1, 2),
                  study_module._sampler(definition, 1, 2, joined=True)):
        assert _draws(other) != same
    tpe = study_module._sampler(definition, 0)
    assert isinstance(tpe, optuna.samplers.TPESampler)
    assert tpe._multivariate and tpe._constant_liar and tpe._n_startup_trials == 20
    cmaes = study_module._sampler(StudyDefinition("c", sampler=Sampler.CMAES), 0)
    assert isinstance(cmaes, optuna.samplers.CmaEsSampler) and cmaes._x0 == StudyDefinition("c").start_point()
    assert cmaes._consider_pruned_trials


def test_a_study_is_created_with_its_definition_and_opened_with_a_median_pruner(tmp_path):
    definition = StudyDefinition("s", controller="pid", pruner_startup_trials=3)
    url = f"sqlite:///{tmp_path / 'study.db'}"
    created = open_study(definition, url, create=True)
    assert created.user_attrs["definition"] == definition.to_json()
    assert created.direction is optuna.study.StudyDirection.MINIMIZE
    created.set_user_attr("definition", {"kept": True})
    assert open_study(definition, url, create=True).user_attrs["definition"] == {"kept": True}  # not replaced
    opened = open_study(definition, url)
    assert opened.study_name == "s" and isinstance(opened.pruner, optuna.pruners.MedianPruner)
    assert opened.pruner._n_startup_trials == 3 and opened.pruner._n_warmup_steps == 1
    with pytest.raises(KeyError):
        open_study(StudyDefinition("other", controller="pid"), url)  # not created: not made silently


def _study(tmp_path, definition, values, states=None):
    url = f"sqlite:///{tmp_path / 'study.db'}"
    study = open_study(definition, storage_of(url, definition), create=True)
    distributions = {p.name: optuna.distributions.FloatDistribution(p.low, p.high, log=p.log) for p in definition.space}
    point = definition.start_point()
    for i, value in enumerate(values):
        state = (states or [TrialState.COMPLETE] * len(values))[i]
        study.add_trial(optuna.trial.create_trial(
            params={k: v for k, v in point.items()} if state is not TrialState.FAIL else {},
            distributions=distributions if state is not TrialState.FAIL else {},
            value=value if state is TrialState.COMPLETE else None, state=state,
            intermediate_values={0: 9.0} if state is TrialState.PRUNED else None))
    return study, url


def test_finished_trials_are_the_complete_and_pruned_ones(tmp_path):
    definition = StudyDefinition("s", controller="pid")
    study, _ = _study(tmp_path, definition, [3.0, None, None, 1.0],
                      [TrialState.COMPLETE, TrialState.PRUNED, TrialState.FAIL, TrialState.COMPLETE])
    assert [t.number for t in study_module.finished_trials(study)] == [0, 1, 3]


def test_progress_counts_finished_pruned_failed_and_the_best(tmp_path):
    definition = StudyDefinition("s", controller="pid")
    study, _ = _study(tmp_path, definition, [3.0, 2.0, None, None],
                      [TrialState.COMPLETE, TrialState.COMPLETE, TrialState.PRUNED, TrialState.FAIL])
    progress = progress_of(study)
    assert (progress.finished, progress.best, progress.pruned, progress.failed) == (3, 2.0, 1, 1)
    empty = progress_of(optuna.create_study())
    assert (empty.finished, empty.best) == (0, None)


def test_the_best_design_is_the_best_training_objective_with_its_provenance(tmp_path):
    definition = StudyDefinition("s", controller="pid", trials=7, quick=True)
    study, url = _study(tmp_path, definition, [3.0, 1.5, 2.0, None],
                        [TrialState.COMPLETE, TrialState.COMPLETE, TrialState.COMPLETE, TrialState.PRUNED])
    best = best_parameters(study, definition, url)
    assert isinstance(best, DesignFile) and best.law == "pid" and dict(best.point) == definition.start_point()
    p = best.provenance
    assert (p["study"], p["trial"], p["objective_value"], p["sampler"], p["budget_trials"]) == ("s", 1, 1.5, "tpe", 7)
    # the split's name and the quick flag: a quick study's horizon is the quick split's (sims...tuning.horizon)
    assert (p["finished_trials"], p["pruned_trials"], p["preset"], p["quick"], p["split"]) == (
        4, 1, "design", True, "smooth-starts-fresh")
    assert p["training"] == [f.label for f in QUICK_SPLIT.training.flights()]
    assert p["validation"] == [f.label for f in QUICK_SPLIT.validation.flights()]
    assert p["training_horizon_s"] == QUICK_SPLIT.training_horizon_s and p["storage"] == url
    assert p["controller"] == "pid" and p["flight_seconds_per_trial"] == (
        len(QUICK_SPLIT.training) * QUICK_SPLIT.training.duration)
    assert p["objective"] == study_module.OBJECTIVE and p["date"].endswith("+00:00") and "." not in p["date"]


def test_the_best_design_is_exported_as_a_design_file_and_the_definition_beside_it(tmp_path):
    from acnfc.baselines.designs import read_design_file

    definition = StudyDefinition("s", controller="pid", quick=True)
    study, url = _study(tmp_path, definition, [2.0, 1.0])
    path = tmp_path / study_module.result_file_name(definition)
    exported = study_module.export_best(study, definition, url, path)
    read = read_design_file(path, "pid")
    assert dict(read.point) == dict(exported.point) == definition.start_point()
    assert read.provenance["trial"] == 1
    written = study_module.write_definition(definition, tmp_path / "new" / "study")  # parents made
    assert written == tmp_path / "new" / "study" / "definition.json"
    assert StudyDefinition.from_json(json.loads(written.read_text(encoding="utf-8"))) == definition


def test_the_best_critic_carries_the_flight_preset_and_the_horizon(tmp_path):
    definition = StudyDefinition("s", critic=Critic.PD, quick=True)
    study, url = _study(tmp_path, definition, [2.0, 1.0])
    best = best_parameters(study, definition, url)
    assert isinstance(best, CriticParameters) and best.critic is Critic.PD
    assert best.provenance["preset"] == "flight" and best.provenance["trial"] == 1
    assert "controller" not in best.provenance


def test_suggest_draws_integers_and_floats_in_their_ranges():
    definition = StudyDefinition("s", controller="mpc")
    study = optuna.create_study(sampler=optuna.samplers.RandomSampler(seed=0))
    points = []

    def objective(trial):
        points.append(suggest(trial, definition.space))
        return 0.0

    study.optimize(objective, n_trials=5)
    assert any(p.integer for p in definition.space) and len(points) == 5
    for point in points:
        assert list(point) == [p.name for p in definition.space]
        for p in definition.space:
            assert p.low <= point[p.name] <= p.high
            assert isinstance(point[p.name], int) == p.integer


# ------------------------------------------------------------------------------------------ workers' slots
def test_a_worker_gets_a_slot_while_the_budget_is_not_held(tmp_path):
    definition = StudyDefinition("s", controller="pid")
    study, url = _study(tmp_path, definition, [1.0, 2.0])
    storage = study._storage._backend  # the RDBStorage under Optuna's cache
    assert next_slot(study, storage, 3, definition) and not next_slot(study, storage, 2, definition)
    assert not next_slot(study, storage, 1, definition)


def test_a_trial_that_never_beat_is_failed_after_the_grace_and_its_slot_freed(tmp_path):
    definition = StudyDefinition("s", controller="pid", heartbeat_s=0.05)
    study, url = _study(tmp_path, definition, [1.0])
    storage = study._storage._backend  # the RDBStorage under Optuna's cache
    study_id = storage.get_study_id_from_name("s")
    orphan = storage.create_new_trial(study_id)  # RUNNING, no heartbeat: its worker died at once
    assert fail_orphans(study, storage, 3600.0) == []
    began = time.monotonic()
    assert next_slot(study, storage, 2, definition, poll_s=0.05)  # held until failed by the grace (3 beats)
    waited = time.monotonic() - began
    assert storage.get_trial(orphan).state is TrialState.FAIL
    assert 3 * definition.heartbeat_s <= waited < 30
    # a trial that never beat is an orphan, not a stale trial: failed, its slot freed, not flown again
    assert not study_module.awaiting_copy(study.get_trials(deepcopy=False))
    assert not [t for t in study.get_trials(deepcopy=False) if t.state is TrialState.WAITING]
    assert fail_orphans(study, storage, 0.0) == []  # failed once


def test_fail_orphans_fails_only_silent_running_trials_past_the_grace(tmp_path):
    definition = StudyDefinition("s", controller="pid")
    study, url = _study(tmp_path, definition, [1.0])
    storage = study._storage._backend  # the RDBStorage under Optuna's cache
    study_id = storage.get_study_id_from_name("s")
    orphan = storage.create_new_trial(study_id)
    live = storage.create_new_trial(study_id)
    storage.record_heartbeat(live)
    time.sleep(0.01)
    assert fail_orphans(study, storage, 0.0) == [storage.get_trial(orphan).number]
    assert storage.get_trial(live).state is TrialState.RUNNING
    assert study.trials[0].state is TrialState.COMPLETE


# ------------------------------------------------------------------------------------------ tables
def test_rows_with_other_keys_are_refused_naming_the_table(tmp_path):
    columns = [("a", "string"), ("b", "float64")]
    assert refused(lambda: write_rows(tmp_path / "t.parquet", [{"a": "x", "c": 1.0}], columns)) == (
        "t.parquet: a row has the keys ['a', 'c'], the table the columns ['a', 'b']")
    write_rows(tmp_path / "t.parquet", [{"b": 1.0, "a": "x"}], columns, meta={"k": [1]})  # any order
    assert read_rows(tmp_path / "t.parquet") == ([{"a": "x", "b": 1.0}], {"k": [1]})
    pq.write_table(pq.read_table(tmp_path / "t.parquet").replace_schema_metadata(None), tmp_path / "bare.parquet")
    assert read_rows(tmp_path / "bare.parquet") == ([{"a": "x", "b": 1.0}], None)


def test_validation_rows_replace_the_former_json(tmp_path):
    score = FlightScore("circle/nominal/seed0", 0.5, 0.5, False, None, 1.0)
    (tmp_path / "validation.json").write_text(json.dumps({"tuned": [], "paper": []}))
    assert read_validation(tmp_path) == {"tuned": [], "paper": []}
    write_validation(tmp_path, {"tuned": [score], "paper": [score, score]})
    assert not (tmp_path / "validation.json").exists()
    read = read_validation(tmp_path)
    assert len(read["tuned"]) == 1 and len(read["paper"]) == 2 and read["tuned"][0]["label"] == score.label
    assert "candidate" not in read["tuned"][0]
    (tmp_path / "validation.json").write_text(json.dumps({"tuned": [], "paper": []}))  # a stale copy beside it
    assert len(read_validation(tmp_path)["paper"]) == 2  # the table wins


def test_a_trials_table_refuses_what_it_cannot_say(tmp_path):
    study = optuna.create_study(study_name="x")
    study.add_trial(optuna.trial.create_trial(params={"a": 0.5}, value=1.0,
                                              distributions={"a": optuna.distributions.FloatDistribution(0, 1)}))
    study.add_trial(optuna.trial.create_trial(params={"a": 0.5}, value=1.0,
                                              distributions={"a": optuna.distributions.FloatDistribution(0, 2)}))
    assert refused(lambda: export_trials(study, tmp_path / "t.parquet")) == (
        "study 'x': parameter 'a' has different distributions in different trials")
    write_rows(tmp_path / "rows.parquet", [], [("a", "string")])
    pq.write_table(pq.read_table(tmp_path / "rows.parquet").replace_schema_metadata(None), tmp_path / "r.parquet")
    assert refused(lambda: load_trials(tmp_path / "r.parquet")).startswith(
        f"{tmp_path / 'r.parquet'}: not a trials table (no 'sims' metadata")


def test_a_trials_table_keeps_states_values_steps_and_attributes(tmp_path):
    definition = StudyDefinition("s", controller="pid")
    study, _ = _study(tmp_path, definition, [3.0, None, None], [TrialState.COMPLETE, TrialState.PRUNED,
                                                                TrialState.FAIL])
    study.set_user_attr("ignored", 1)
    path = export_trials(study, tmp_path / "trials.parquet")
    back = load_trials(path)
    assert back.study_name == "s" and back.direction is optuna.study.StudyDirection.MINIMIZE
    for a, b in zip(study.trials, back.trials, strict=True):
        assert (a.number, a.state, a.value, a.params, a.intermediate_values, a.user_attrs) == (
            b.number, b.state, b.value, b.params, b.intermediate_values, b.user_attrs)
    assert back.trials[2].params == {} and back.best_trial.number == 0
    highest = optuna.create_study(study_name="up", direction="maximize")
    highest.add_trial(optuna.trial.create_trial(value=1.0))
    highest.add_trial(optuna.trial.create_trial(value=2.0))
    read = load_trials(export_trials(highest, tmp_path / "up.parquet"))
    assert read.direction is optuna.study.StudyDirection.MAXIMIZE and read.best_trial.number == 1


# ------------------------------------------------------------------------------------------ validation
def test_a_tuned_design_is_validated_against_the_shipped_one_on_the_validation_flights():
    from sims.experiments.tuning.objective import fly_design

    definition = StudyDefinition("s", controller="pid", quick=True)
    point = {**shipped_point("pid"), "separation": 4.0}
    scores = study_module.validate(definition, DesignFile("pid", point, {}))
    flights = QUICK_SPLIT.validation.flights()
    assert list(scores) == ["tuned", "paper"]
    assert [s.label for s in scores["tuned"]] == [s.label for s in scores["paper"]] == [f.label for f in flights]
    assert not {f.label for f in QUICK_SPLIT.training.flights()} & {s.label for s in scores["tuned"]}
    assert [s.cost for s in scores["tuned"]] == [s.cost for s in fly_design("pid", point, flights)]
    assert [s.cost for s in scores["paper"]] == [s.cost for s in fly_design("pid", None, flights)]
    assert [s.cost for s in scores["tuned"]] != [s.cost for s in scores["paper"]]


# ------------------------------------------------------------------------------------------ the objective
class _PruneAll(optuna.pruners.BasePruner):
    def prune(self, study, trial) -> bool:
        return True


def test_the_objective_flies_the_training_flights_and_records_what_a_report_reads():
    from sims.experiments.tuning.objective import fly_design, mean_cost

    definition = StudyDefinition("s", controller="pid", quick=True)
    study = optuna.create_study()
    study.enqueue_trial(definition.start_point())
    study.optimize(study_module.objective_of(definition), n_trials=1)
    trial = study.trials[0]
    flights = QUICK_SPLIT.training.flights()
    expected = fly_design("pid", definition.start_point(), flights)
    assert trial.value == mean_cost(expected)
    assert trial.user_attrs["rmse_3d_m"] == [s.rmse_3d for s in expected]
    assert trial.user_attrs["diverged"] == 0 and trial.user_attrs["worker"].endswith(f":{os.getpid()}")
    assert 0 < trial.user_attrs["flight_wall_s"] <= trial.user_attrs["wall_s"]
    assert sorted(trial.intermediate_values) == list(range(len(flights)))


def test_a_pruned_trial_records_the_flights_it_flew():
    definition = StudyDefinition("s", controller="pid", quick=True)
    study = optuna.create_study(pruner=_PruneAll())
    study.enqueue_trial(definition.start_point())
    study.optimize(study_module.objective_of(definition), n_trials=1)
    trial = study.trials[0]
    assert trial.state is TrialState.PRUNED
    assert trial.user_attrs["flights"] == [QUICK_SPLIT.training.flights()[0].label]
    assert 0 < trial.user_attrs["wall_s"] < 60
