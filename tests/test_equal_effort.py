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


def test_the_window_ratio_is_the_late_rmse_over_the_early_one():
    for flights in (json.loads(effort.WINDOWS_PATH.read_text()).values() if effort.WINDOWS_PATH.exists() else ()):
        for f in flights:
            if math.isfinite(f["ratio"]):
                assert math.isclose(f["ratio"], f["late_m"] / f["early_m"], rel_tol=1e-12)
