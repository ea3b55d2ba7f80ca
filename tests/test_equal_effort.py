"""docs/tuning-equal-effort.md is what its command renders from the committed studies and re-flown windows."""

from __future__ import annotations

import json
import math

from sims.experiments.tuning import effort


def test_the_page_is_current():
    windows = json.loads(effort.WINDOWS_PATH.read_text()) if effort.WINDOWS_PATH.exists() else None
    studies = [(controller, effort.ROOT / "studies" / name) for controller, name in effort.STUDIES]
    assert effort.DOC_PATH.read_text() == effort.markdown(studies, windows), \
        "docs/tuning-equal-effort.md is stale: run python -m sims.experiments.tuning.effort"


def test_every_equal_effort_study_had_the_same_budget_sampler_and_flights():
    definitions = [json.loads((effort.ROOT / "studies" / name / "definition.json").read_text())
                   for _, name in effort.STUDIES if (effort.ROOT / "studies" / name / "definition.json").exists()]
    assert len(definitions) >= 2
    for d in definitions:
        assert (d["sampler"], d["trials"], d["split_name"]) == ("cmaes", 300, "equal-effort")
        assert d["split"]["sha256"] == definitions[0]["split"]["sha256"]
        assert d["split"]["validation"]["duration_s"] >= 3 * d["split"]["training"]["duration_s"]


def _window_lists():
    if not effort.WINDOWS_PATH.exists():
        return []
    windows = json.loads(effort.WINDOWS_PATH.read_text())
    fixed = windows.pop(effort.FIXED_GAIN_KEY, {})
    return [*windows.values(), *fixed.values()]


def test_the_window_ratio_is_the_late_rmse_over_the_early_one():
    for flights in _window_lists():
        for f in flights:
            if math.isfinite(f["ratio"]):
                assert math.isclose(f["ratio"], f["late_m"] / f["early_m"], rel_tol=1e-12)


def test_the_fixed_gain_designs_fly_the_critics_validation_flights():
    if not effort.WINDOWS_PATH.exists():
        return
    windows = json.loads(effort.WINDOWS_PATH.read_text())
    fixed = windows.pop(effort.FIXED_GAIN_KEY)
    assert tuple(fixed) == effort.FIXED_GAIN
    labels = [[f["label"] for f in flights] for flights in [*windows.values(), *fixed.values()]]
    assert all(lab == labels[0] for lab in labels) and len(labels[0]) == 64


def _flight(label, ratio):
    return {"label": label, "early_m": 0.001, "late_m": 0.001 * ratio, "ratio": ratio}


def test_a_ratio_over_the_goal_is_called_the_flights_only_when_every_fixed_gain_design_shares_it():
    def page(mpc_ratio):
        windows = {"fuzzy": [_flight("a", 2.0), _flight("b", 1.0)],
                   effort.FIXED_GAIN_KEY: {"mpc": [_flight("a", mpc_ratio), _flight("b", 1.0)],
                                           "indi": [_flight("a", 1.9), _flight("b", 1.1)]}}
        return effort.markdown([], windows)

    shared, alone = page(1.8), page(1.2)
    assert "| a | 2.00 | 1.80 | 1.90 |" in shared and "| b |" not in shared
    assert "On 1 of these 1 flights every fixed-gain design's ratio exceeds 1.5 too: on them the late window" in shared
    assert "On 0 of these 1 flights every fixed-gain design's ratio exceeds 1.5 too." in alone
    assert "harder for every controller" not in alone
