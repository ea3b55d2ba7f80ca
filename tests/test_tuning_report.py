"""sims.experiments.tuning.report refuses bad folders in one line, exit 2, before it flies or writes anything; it reports
from a study's exported trials table and links figures stored once."""

from __future__ import annotations

import re
import shutil
from pathlib import Path

import pytest

from sims.experiments.tuning import report

ROOT = Path(__file__).resolve().parents[1]
STUDIES = ROOT / "studies"
FIGURES = ["history.png", "importance.png", *(f"{kind}_{axis}.png" for kind in ("mfs", "surface")
                                              for axis in ("x", "z", "phi"))]


@pytest.mark.parametrize("extra, message", [
    (["--repeat-pd", "NOPE"], "--repeat-pd NOPE: not a study folder (no definition.json or critic.toml"),
    (["--earlier", str(STUDIES / "fuzzy-flight"), "NOPE"], "--earlier NOPE: not a study folder"),
    # the slopes space has a saturation the PD critic cannot take: its point is not one both critics build from
    (["--pool", str(STUDIES / "fuzzy-slopes")], "not a study whose best point builds as both critics (unknown "
                                                "critic parameter(s) ['att_out_scale'"),
    (["--reuse", "--images", "IMAGES"], "--reuse: no stored validation rows"),
    # the committed CMA-ES pair kept neither its storage nor a trials table: no figures, no training tables
    ([], "fuzzy-cmaes: no trials to report (neither study.db nor trials.parquet"),
    # the first studies' stored flights are not what the code builds under their split's name any more
    (["--earlier", str(STUDIES / "fuzzy-tpe"), str(STUDIES / "pd-tpe")],
     "fuzzy-tpe: study 'fuzzy-tpe': the flights its definition lists differ from split 'spiral-catch-up'"),
])
def test_bad_folders_are_refused_in_one_line_before_anything_is_written(extra, message, tmp_path, capsys,
                                                                         monkeypatch):
    monkeypatch.chdir(tmp_path)
    argv = ["--fuzzy", str(STUDIES / "fuzzy-cmaes"), "--pd", str(STUDIES / "pd-cmaes"), "--out",
            str(tmp_path / "out.md"), *[a.replace("IMAGES", str(tmp_path / "images")) for a in extra]]
    with pytest.raises(SystemExit) as exit_info:
        report.main(argv)
    assert exit_info.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert message in err, err
    assert list(tmp_path.iterdir()) == []  # no report, no figures folder


def test_a_report_on_exported_trials_links_figures_stored_in_another_folder(tmp_path):
    # The flight pair kept trials.parquet, not its storage; the rows are any stored report rows (the committed
    # report's). --figures: the figures are drawn there and linked, none beside the rows.
    images, figures, out = tmp_path / "rows", tmp_path / "figs", tmp_path / "docs" / "report.md"
    images.mkdir()
    shutil.copy(ROOT / "docs" / "tuning" / "validation.parquet", images)
    report.main(["--fuzzy", str(STUDIES / "fuzzy-flight"), "--pd", str(STUDIES / "pd-flight"), "--out", str(out),
                 "--images", str(images), "--figures", str(figures), "--reuse"])
    assert sorted(p.name for p in images.iterdir()) == ["validation.parquet"]
    assert sorted(p.name for p in figures.iterdir()) == sorted(FIGURES)
    text = out.read_text()
    links = re.findall(r"!\[[^]]*\]\(([^)]+)\)", text)
    assert sorted(links) == sorted(f"../figs/{name}" for name in FIGURES)
    assert f"--out {out} --images {images} --figures {figures}" in text  # the command as run
    assert "| fuzzy | " in text and "ACNFC fuzzy, tuned" in text
