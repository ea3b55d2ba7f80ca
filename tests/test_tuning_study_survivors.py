"""What the tuning study's mutation run left standing in tests/test_tuning_study.py and test_tuning_workers.py
(a file of its own, so that a rerun re-tests only the functions these reach): the objective flying the trial's
own point and recording a lost flight's RMSE as missing and its time as a duration, the progress's best taken
from complete trials only (Optuna gives a pruned trial its last reported value), a study the workers finished
exactly to its budget beside a dead one, the definition file's layout, and the trials table's refusal."""

from __future__ import annotations

import json
import math
import time

import optuna
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from optuna.trial import TrialState

from acnfc.baselines.designs import shipped_point
from sims.experiments.tuning import study as study_module
from sims.experiments.tuning.objective import FlightScore, mean_cost
from sims.experiments.tuning.study import (Progress, StudyDefinition, export_trials, load_trials, optimize,
                                           progress_of, storage_of, write_definition)

pytestmark = [pytest.mark.filterwarnings("ignore::optuna.exceptions.ExperimentalWarning"),
              pytest.mark.filterwarnings("ignore:Heartbeat of storage is supposed to be used with Study.optimize")]


def _quiet_study(**kwargs) -> optuna.Study:
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    return optuna.create_study(**kwargs)


def test_a_design_objective_flies_the_trials_point_and_records_a_lost_flight_as_missing(monkeypatch):
    definition = StudyDefinition("s", controller="pid", quick=True)
    point = {**shipped_point("pid"), "separation": 4.0}  # not the start point: the trial's own must be flown
    flown = []

    def fly_design(law, design, flights, *, after_each=None):
        flown.append((law, dict(design), [f.label for f in flights]))
        scores = [FlightScore(f.label, 0.5 + i, (math.nan if i == 1 else 0.01 * (i + 1)), i == 1,
                              (0.3 if i == 1 else None), 0.25) for i, f in enumerate(flights)]
        for i in range(len(scores)):
            after_each(i, scores[:i + 1])
        return scores

    monkeypatch.setattr(study_module, "fly_design", fly_design)
    study = _quiet_study()
    study.enqueue_trial(point)
    began = time.perf_counter()
    study.optimize(study_module.objective_of(definition), n_trials=1)
    elapsed = time.perf_counter() - began
    trial = study.trials[0]
    labels = [f.label for f in definition.split.training.flights()]
    assert len(labels) >= 2 and flown == [("pid", point, labels)]
    rmse = [None if i == 1 else 0.01 * (i + 1) for i in range(len(labels))]
    assert trial.user_attrs["rmse_3d_m"] == rmse  # a diverged flight's NaN stored as missing
    assert trial.user_attrs["diverged"] == 1 and trial.user_attrs["flight_wall_s"] == 0.25 * len(labels)
    assert 0.0 <= trial.user_attrs["wall_s"] <= elapsed  # a duration, not a clock reading
    assert trial.value == mean_cost([FlightScore(lab, 0.5 + i, 0.0, False, None, 0.0)
                                     for i, lab in enumerate(labels)])


def test_the_progress_best_is_the_best_complete_trial_not_a_pruned_trials_last_report():
    study = _quiet_study()
    trial = study.ask()
    trial.report(1.0, 0)
    study.tell(trial, state=TrialState.PRUNED)  # Optuna gives it the value 1.0, its last report
    study.tell(study.ask(), 5.0)
    assert [t.value for t in study.trials] == [1.0, 5.0]
    assert progress_of(study) == Progress(finished=2, best=5.0, pruned=1, failed=0)


def test_a_study_finished_exactly_to_its_budget_beside_a_dead_worker_is_returned(tmp_path, monkeypatch):
    definition = StudyDefinition(name="workers", heartbeat_s=1.0, quick=True, trials=3)
    url = f"sqlite:///{tmp_path / 'study.db'}"

    def run_workers(opener, definition, jobs, total, *, on_poll=None, poll_s=1.0):
        return (-9,)

    monkeypatch.setattr(study_module, "run_workers", run_workers)
    study = study_module.open_study(definition, storage_of(url, definition), create=True)
    study.optimize(lambda trial: float(study_module.suggest(trial, definition.space)[definition.space[0].name]),
                   n_trials=3)
    seen: list[Progress] = []
    assert len(optimize(definition, url, jobs=2, total=3, on_progress=seen.append).get_trials()) == 3
    assert seen[-1].finished == 3 and seen[-1].lost_workers == (-9,)


def test_the_definition_file_is_its_json_indented_by_one_with_a_final_newline(tmp_path):
    definition = StudyDefinition("s", controller="pid", quick=True)
    path = write_definition(definition, tmp_path / "a" / "b")
    assert path == tmp_path / "a" / "b" / "definition.json"
    assert path.read_bytes() == (json.dumps(definition.to_json(), indent=1) + "\n").encode("utf-8")


def test_a_trials_table_numbered_otherwise_is_refused_naming_the_first_three_numbers(tmp_path):
    study = _quiet_study(study_name="x")
    for value in (1.0, 2.0, 3.0, 4.0):
        study.add_trial(optuna.trial.create_trial(value=value))
    path = export_trials(study, tmp_path / "t.parquet")
    table = pq.read_table(path)
    renumbered = table.set_column(table.schema.get_field_index("number"), "number",
                                  pa.array([3, 4, 5, 6], type=table.schema.field("number").type))
    pq.write_table(renumbered.replace_schema_metadata(table.schema.metadata), tmp_path / "r.parquet")
    with pytest.raises(ValueError) as error:
        load_trials(tmp_path / "r.parquet")
    assert str(error.value) == f"{tmp_path / 'r.parquet'}: trial numbers [0, 1, 2]... are not 0, 1, ... in order"


# ------------------------------------------------------------------ the second run's survivors
def test_a_definition_takes_one_trial_a_capital_in_its_name_and_a_critic_by_name():
    assert StudyDefinition("X-study", trials=1).trials == 1  # "X" is no separator; 1 is a budget
    definition = StudyDefinition("s", critic="pd")  # a definition read from JSON names its critic
    assert definition.controller == "acnfc-pd" and definition.critic is study_module.Critic.PD


def test_an_unknown_space_or_split_is_refused_with_the_whole_message():
    from sims.experiments.tuning.flights import SPLITS

    with pytest.raises(ValueError) as error:
        StudyDefinition("s", space_name="nope")
    assert str(error.value) == "unknown search space 'nope'; spaces: full, scaling, slopes, gains"
    with pytest.raises(ValueError) as error:
        StudyDefinition("s", split_name="nope")
    assert str(error.value) == (f"unknown split 'nope'; splits: {', '.join(n for n in SPLITS if n != 'quick')} "
                                "(and --quick)")


def _trial(number, state, **system_attrs):
    trial = optuna.trial.create_trial(state=state, params={"a": 0.5},
                                      distributions={"a": optuna.distributions.FloatDistribution(0.0, 1.0)},
                                      system_attrs=system_attrs, **({"value": 1.0} if state is TrialState.COMPLETE
                                                                     else {}))
    trial.number = number
    return trial


def test_a_copy_that_names_only_its_failed_trial_counts_as_its_copy():
    # A copy written by Optuna's RetryFailedTrialCallback before retry_history existed names only failed_trial.
    stale = _trial(0, TrialState.FAIL, **{study_module.STALE_ATTR: True})
    assert [t.number for t in study_module.awaiting_copy([stale])] == [0]
    assert study_module.awaiting_copy([stale, _trial(1, TrialState.WAITING, failed_trial=0)]) == []
    assert study_module.awaiting_copy([stale, _trial(1, TrialState.WAITING, failed_trial=0, retry_history=[0])]) == []


def test_a_stale_trials_copy_keeps_its_parameters_and_user_attributes(tmp_path):
    definition = StudyDefinition(name="copies", heartbeat_s=1.0, quick=True, trials=3)
    storage = storage_of(f"sqlite:///{tmp_path / 'study.db'}", definition)
    study = study_module.open_study(definition, storage, create=True)
    failed = _trial(0, TrialState.FAIL, **{study_module.STALE_ATTR: True})
    failed.user_attrs = {"worker": "host:12", "flights": ["a"]}
    study.add_trial(failed)
    trials = study_module.requeue_stale(study, storage)
    (copy,) = [t for t in trials if t.state is TrialState.WAITING]
    assert copy.params == {"a": 0.5} and copy.user_attrs == {"worker": "host:12", "flights": ["a"]}
    assert copy.system_attrs["failed_trial"] == 0 and copy.system_attrs["retry_history"] == [0]
    assert study_module.STALE_ATTR not in copy.system_attrs


def test_a_log_dimension_is_drawn_on_a_log_scale():
    from acnfc.tuning import Parameter

    study = _quiet_study()
    trial = study.ask()
    study_module.suggest(trial, (Parameter("a", 0.1, 10.0, 1.0, log=True), Parameter("b", 0.0, 1.0, 0.5)))
    assert trial.distributions["a"].log and not trial.distributions["b"].log
