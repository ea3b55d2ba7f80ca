"""``python -m sims.reproduce``: Table 10 and the report, written only where allowed."""

import pytest

from sims.cli import reproduce
from sims.experiments.reproduce import sensitivity_rows


def test_report_with_table_10_and_figures(tmp_path, capsys):
    out = tmp_path / "repro"
    assert reproduce.main(["--out", str(out), "--no-sensitivity", "--no-controllers", "--jobs", "1"]) == 0
    report = (out / "report.md").read_text()
    assert "Table 10, side by side" in report and "| fuzzy | paper | 0.0287" in report
    assert "Every assumption" in report and "| `controller.cascade.tilt_limit` | `1` | rad |" in report
    figures = sorted(p.name for p in out.glob("*.png"))
    assert len(figures) == 8 and all(f"]({name})" in report for name in figures)
    assert "Table 10, reproduced" in capsys.readouterr().out


def test_existing_report_is_not_replaced(tmp_path):
    out = tmp_path / "mine"
    out.mkdir()
    (out / "notes.md").write_text("mine")  # a user's file does not count as a report (sims.output.policy)
    (out / "report.md").write_text("an earlier report")
    with pytest.raises(SystemExit) as exit_info:
        reproduce.main(["--out", str(out), "--no-sensitivity"])
    assert exit_info.value.code == 2
    assert (out / "notes.md").read_text() == "mine" and (out / "report.md").read_text() == "an earlier report"


def test_sensitivity_rows_change_one_thing_each():
    rows = sensitivity_rows()
    assert rows[0].name == "default" and all(len(row.configs) == 4 for row in rows)
    names = {row.name for row in rows}
    assert {"seed", "tilt_limit", "attitude_learning", "error_rate", "start", "mamdani", "variant"} <= names


def test_the_committed_report_numbers_are_reproduced():
    """Table 10's "ours" rows in docs/reproduction/report.md are what the code flies now (to the printed digits)."""
    import re
    from pathlib import Path

    from acnfc.critics import Critic
    from flights import spiral_config
    from sims.flight.metrics import rmse
    from sims.flight.run import run_flight

    report = (Path(__file__).resolve().parent.parent / "docs" / "reproduction" / "report.md").read_text()
    for critic in (Critic.PD, Critic.FUZZY):
        row = re.search(rf"^\| {critic.value} \| ours \|(.*)\|$", report, re.MULTILINE)
        assert row is not None, critic
        printed = [float(v) for v in row.group(1).split("|")]
        flown = []
        for disturbed in (False, True):
            flown += [round(float(v), 4) for v in rmse(run_flight(spiral_config(critic, disturbed=disturbed)))]
        assert flown == printed, (critic, flown, printed)
