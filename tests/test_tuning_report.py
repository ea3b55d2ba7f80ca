"""sims.experiments.tuning.report refuses bad folders in one line, exit 2, before it flies or writes anything; it reports
from a study's exported trials table and links figures stored once; the committed pages are what their header's
command renders from the committed data."""

from __future__ import annotations

import json
import math
import re
import shlex
import shutil
from pathlib import Path

import pytest

from acnfc.critics import Critic
from sims.experiments.tuning import report, report_facts, report_markdown, report_rows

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

    def flying(*args, **kwargs):  # a skipped refusal fails at once rather than fly the validation set (minutes)
        raise AssertionError("flew before refusing")

    for name in ("fly_validation", "pool_candidates"):
        monkeypatch.setattr(report, name, flying)
    argv = ["--fuzzy", str(STUDIES / "fuzzy-cmaes"), "--pd", str(STUDIES / "pd-cmaes"), "--out",
            str(tmp_path / "out.md"), *[a.replace("IMAGES", str(tmp_path / "images")) for a in extra]]
    with pytest.raises(SystemExit) as exit_info:
        report.main(argv)
    assert exit_info.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert message in err, err
    assert list(tmp_path.iterdir()) == []  # no report, no figures folder


@pytest.mark.long
def test_a_report_on_exported_trials_links_figures_stored_in_another_folder(tmp_path):
    # The flight pair kept trials.parquet, not its storage; the rows are any stored report rows (the committed
    # report's). --figures: the figures are drawn there and linked, none beside the rows.
    images, figures, out = tmp_path / "rows", tmp_path / "figs", tmp_path / "docs" / "report.md"
    images.mkdir()
    shutil.copy(ROOT / "docs" / "tuning" / "validation.parquet", images)
    report.main(["--fuzzy", str(STUDIES / "fuzzy-flight"), "--pd", str(STUDIES / "pd-flight"), "--out", str(out),
                 "--images", str(images), "--figures", str(figures), "--reuse"])
    assert sorted(p.name for p in images.iterdir()) == ["validation.parquet"]
    # the figures and the output policy's manifest of them (a later report may replace them, nothing else)
    assert sorted(p.name for p in figures.iterdir()) == sorted([*FIGURES, ".acnfc-outputs.json"])
    recorded = json.loads((figures / ".acnfc-outputs.json").read_text())["commands"]
    assert [sorted(names) for names in recorded.values()] == [sorted(FIGURES)]
    text = out.read_text()
    links = re.findall(r"!\[[^]]*\]\(([^)]+)\)", text)
    assert sorted(links) == sorted(f"../figs/{name}" for name in FIGURES)
    assert f"--out {out} --images {images} --figures {figures}" in text  # the command as run
    assert "| fuzzy | " in text and "ACNFC fuzzy, tuned" in text


def _recorded_study(folder: Path) -> report_facts.StudyFacts:
    """A committed study whose trials were not kept (no study.db, no trials.parquet): its definition and timing,
    and of its trials what timing.json recorded (the best and the paper's objective, the best trial's number)."""
    timing = json.loads((folder / "timing.json").read_text())
    trials = report_facts.TrialFacts(
        states={"COMPLETE": 0, "PRUNED": 0}, paper_value=timing["paper_value_m"], best_value=timing["best_value_m"],
        best_trial=timing["best_trial"], complete_with_divergence=0, mean_wall_s=math.nan, mean_flight_s=math.nan,
        mean_overhead_s=math.nan, span_s=math.nan, longest_gap_s=0.0)
    return report_facts.StudyFacts(folder, report_facts.read_definition(folder), timing, trials)


def _without_trial_lines(text: str) -> str:
    """The page without the lines only the studies' trials give: the rows of the training-objective and
    timing tables, and the most important parameters."""
    kept, section = [], ""
    for line in re.sub(r"Most important fuzzy parameters: .*\n\n", "", text).split("\n"):
        section = line if line.startswith("## ") else section
        if section in ("## Training objective", "## Where the time goes") and line.startswith(("| fuzzy |", "| PD |")):
            continue
        kept.append(line)
    return "\n".join(kept)


@pytest.mark.parametrize("page", ["tuning.md", "tuning-pooled.md"])
def test_the_committed_pages_are_what_their_header_command_renders_from_the_committed_data(page, monkeypatch):
    # The command in the page's header, parsed as the report parses it, over the committed studies and stored
    # rows (read from the repository root, as the command ran; nothing is written). The committed studies kept
    # neither study.db nor trials.parquet, so the few lines drawn from their trials (the training-objective and
    # timing rows, the importances) cannot be rendered here and are left out of both sides; the repeats' best
    # training objectives come from each study's timing.json. Every other byte of the page must be the same.
    monkeypatch.chdir(ROOT)
    text = (ROOT / "docs" / page).read_text(encoding="utf-8")
    command = re.search(r"^python -m sims\.experiments\.tuning\.report (.*)$", text, re.MULTILINE).group(1)
    args = report.build_parser().parse_args(shlex.split(command))
    images = args.images or args.out.parent / "tuning"
    stored = report_rows.read_stored(images)
    repeats = [(Critic.FUZZY, _recorded_study(f)) for f in args.repeat_fuzzy] + [
        (Critic.PD, _recorded_study(f)) for f in args.repeat_pd]  # in main's order
    facts = report_facts.report_facts(
        out=args.out, images=images, figures=args.figures or images, fuzzy=_recorded_study(args.fuzzy),
        pd=_recorded_study(args.pd), rows=stored["rows"], validation_s=stored.get("wall_s"), importances={},
        earlier=[tuple(pair) for pair in args.earlier], repeats=repeats, pool=stored.get("pool", []),
        validation=args.validation)
    rendered = report_markdown.render(facts)
    assert rendered.startswith(report_markdown.TITLE + "\n") and "issue" not in rendered.lower()
    assert _without_trial_lines(rendered) == _without_trial_lines(text)
    assert len(rendered.splitlines()) == len(text.splitlines()) - 2  # the importances line and its blank
