"""The small tables a study and a report keep: the trials (trials.parquet) and the validation rows (Parquet)."""

from __future__ import annotations

import datetime as dt
import json
import math
from pathlib import Path

import optuna
import pyarrow.parquet as pq
import pytest
from optuna.distributions import CategoricalDistribution, FloatDistribution, IntDistribution
from optuna.trial import TrialState, create_trial

from sims.experiments.store import write_parquet
from sims.experiments.tuning import report_facts, report_rows
from sims.experiments.tuning.objective import FlightScore
from sims.experiments.tuning.study import (export_trials, load_trials, read_rows, read_validation, write_rows,
                               write_validation)

STUDIES = Path(__file__).resolve().parents[1] / "studies"
KEYS = ("number", "state", "value", "params", "distributions", "user_attrs", "intermediate_values", "datetime_start",
        "datetime_complete")


def _as_lists(study: optuna.Study) -> list[list]:
    return [[getattr(t, k) for k in KEYS] for t in study.get_trials(deepcopy=False)]


def _study() -> optuna.Study:
    """Trials of every state the reports count, with every kind of parameter and user attribute."""
    study = optuna.create_study(study_name="tables", direction="minimize")
    d = {"gain": FloatDistribution(0.25, 4.0, log=True), "rate": FloatDistribution(0.0, 1.0),
         "steps": IntDistribution(1, 9), "rule": CategoricalDistribution(["PS", "PB"])}
    start = dt.datetime(2026, 1, 2, 3, 4, 5, 678901)
    for i, (state, value, attrs, steps) in enumerate([
            (TrialState.COMPLETE, 0.5, {"paper": True, "rmse_3d_m": [0.1, None], "wall_s": 1.25}, {0: 0.7, 1: 0.5}),
            (TrialState.PRUNED, None, {"flights": ["a/b/seed0"], "wall_s": 0.5}, {0: 3.0}),
            (TrialState.COMPLETE, 0.25, {"diverged": 0, "flight_wall_s": 2.0, "wall_s": 2.5}, {0: 0.3, 1: 0.25}),
            (TrialState.FAIL, None, {}, {})]):
        params = {"gain": 0.5 + i, "rate": i / 7, "steps": i + 1, "rule": ["PS", "PB"][i % 2]}
        begun = start + dt.timedelta(seconds=10 * i, microseconds=i)
        study.add_trial(create_trial(state=state, value=value, params=params, distributions=d, user_attrs=attrs,
                                     intermediate_values=steps))
        trial = study.get_trials(deepcopy=False)[-1]
        trial.datetime_start, trial.datetime_complete = begun, begun + dt.timedelta(seconds=3)
    return study


def test_trials_table_reads_back_as_the_study(tmp_path):
    study = _study()
    path = export_trials(study, tmp_path / "trials.parquet")
    again = load_trials(path)
    assert again.study_name == "tables" and again.direction is study.direction
    assert _as_lists(again) == _as_lists(study)
    assert [type(t.params["steps"]) for t in again.get_trials()] == [int] * 4  # ints stay ints
    assert again.best_trial.number == 2 and again.best_value == 0.25
    assert pq.ParquetFile(path).metadata.row_group(0).column(0).compression == "ZSTD"
    # A table without the export's metadata is refused in one line.
    write_parquet(pq.read_table(path).replace_schema_metadata(None), tmp_path / "bare.parquet")
    with pytest.raises(ValueError, match="not a trials table"):
        load_trials(tmp_path / "bare.parquet")


def test_a_committed_trials_table_gives_the_report_what_its_database_gave():
    # studies/fuzzy-flight kept its storage until its trials were exported; the report's figures and tables
    # from the table were compared byte for byte with the ones from the database then. Here: what they read.
    study = load_trials(STUDIES / "fuzzy-flight" / "trials.parquet")
    facts = report_facts.trial_facts(study)
    assert facts.states["COMPLETE"] == 137 and facts.states["PRUNED"] == 63
    assert facts.paper_value == study.trials[0].value and facts.best_trial == study.best_trial.number
    assert [t.number for t in study.get_trials() if t.user_attrs.get("paper")] == [0]
    pruned = [t for t in study.get_trials() if t.state is TrialState.PRUNED]
    assert pruned and all(t.intermediate_values for t in pruned)
    assert set(report_facts.ped_anova_importances(study)) == set(study.best_trial.params)


def test_study_validation_rows_round_trip_and_the_former_json_is_still_read(tmp_path):
    scores = {"tuned": [FlightScore("helix/a/seed1", 0.01, 0.01, False, None, 0.5),
                        FlightScore("helix/b/seed1", 30.0, math.nan, True, 4.25, 0.1)],
              "paper": [FlightScore("helix/a/seed1", 0.02, 0.02, False, None, 0.4),
                        FlightScore("helix/b/seed1", 0.03, 0.03, False, None, 0.6)]}
    rows = {which: [vars(s) for s in values] for which, values in scores.items()}
    (tmp_path / "validation.json").write_text(json.dumps(rows, indent=1))
    assert json.dumps(read_validation(tmp_path)) == json.dumps(rows)  # the former form, as a user may have it
    write_validation(tmp_path, scores)
    assert not (tmp_path / "validation.json").exists()  # superseded: one copy of the rows
    again = read_validation(tmp_path)
    assert json.dumps(again) == json.dumps(rows)  # NaN and None as written, in order
    assert math.isnan(again["tuned"][1]["rmse_3d"]) and again["tuned"][0]["diverged_at"] is None


def test_report_rows_round_trip_with_what_was_stored_beside_them(tmp_path):
    rows = [{"controller": "geometric", "flight": "helix/a/seed7", "trajectory": "helix", "cell": "a", "seed": 7,
             "label": "helix/a/seed7", "cost": 0.5, "rmse_3d": math.nan, "diverged": True, "diverged_at": 1.5,
             "wall_s": 0.25}]
    data = {"preset": "flight", "preset_fields": {"leakage": 0.2}, "wall_s": 12.5, "rows": rows,
            "pool": [{"critic": "pd", "study": "s", "training": 0.014, "diverged": 0}]}
    assert report_rows.read_stored(tmp_path) is None
    (tmp_path / "validation.json").write_text(json.dumps(data, indent=1))
    assert json.dumps(report_rows.read_stored(tmp_path)) == json.dumps(data)  # the former form
    report_rows.write_stored(tmp_path, data)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["validation.parquet"]
    again = report_rows.read_stored(tmp_path)
    assert json.dumps({k: again[k] for k in data}) == json.dumps(data) and set(again) == set(data)
    # A row with a key the table has no column for is refused, not silently dropped.
    with pytest.raises(ValueError, match="a row has the keys"):
        write_rows(tmp_path / "x.parquet", [{**rows[0], "extra": 1}], report_rows._ROW_COLUMNS)
    assert read_rows(tmp_path / "validation.parquet")[1]["wall_s"] == 12.5
