"""sims.experiments.tuning.report refuses bad folders in one line, exit 2, before it flies or writes anything."""

from __future__ import annotations

from pathlib import Path

import pytest

from sims.experiments.tuning import report

STUDIES = Path(__file__).resolve().parents[1] / "studies"


@pytest.mark.parametrize("extra, message", [
    (["--repeat-pd", "NOPE"], "--repeat-pd NOPE: not a study folder (no definition.json or critic.toml"),
    (["--earlier", str(STUDIES / "fuzzy-flight"), "NOPE"], "--earlier NOPE: not a study folder"),
    # the slopes space has a saturation the PD critic cannot take: its point is not one both critics build from
    (["--pool", str(STUDIES / "fuzzy-slopes")], "not a study whose best point builds as both critics (unknown "
                                                "critic parameter(s) ['att_out_scale'"),
    (["--reuse", "--images", "IMAGES"], "--reuse: no stored validation rows"),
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
