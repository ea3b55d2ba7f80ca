"""The tuning report's page assembly: cases the first mutation run of tests/test_tuning_report_facts.py left
standing (a repeat that differs coming first, the searches that are the same, the pooled files' own code version
and date, the stored rows' metadata, a point whose breakpoints are fractions of the horizon, a study that kept its
storage). A file of its own, so that mutmut re-tests only the survivors of the functions these reach.
"""

from __future__ import annotations

import datetime
from dataclasses import replace

import pytest

from acnfc.critic_file import read_critic_file
from acnfc.critics import Critic
from sims.experiments.store import code_version
from sims.experiments.tuning import report, report_facts, report_markdown
from sims.experiments.tuning.objective import FlightScore
from sims.experiments.tuning.report_rows import ROWS_TABLE, read_stored, write_stored
from sims.experiments.tuning.study import Sampler, open_study, read_rows

from test_tuning_report_facts import (QUICK, STUDIES, _facts, _Figures, _folder, _rows, _trials_study,  # noqa: F401
                                      flights, pair)


def test_each_repeat_is_compared_with_the_reports_study_wherever_it_comes(pair, tmp_path):
    flight, seed10 = _folder(tmp_path, "fuzzy-flight", 0.3), _folder(tmp_path, "fuzzy-gains-seed10", 0.11)
    seed20 = _folder(tmp_path, "pd-gains-seed20", 0.21)
    repeats = [(Critic.FUZZY, report_facts.study_facts(flight)), (Critic.PD, report_facts.study_facts(seed20)),
               (Critic.FUZZY, report_facts.study_facts(seed10))]
    r = _facts(tmp_path, *pair, _rows(), repeats=repeats).repeats
    # the first repeat searched other flights; the second is the report's search with another seed
    assert r.differ == ("fuzzy-flight",) and [f.folder for f in r.fuzzy] == [pair[0], flight, seed10]


def test_the_same_search_ignores_the_sampler_and_for_pd_the_space_name(pair):
    fuzzy, pd = (report_facts.read_definition(f) for f in pair)
    assert report_facts._same_search(fuzzy, replace(fuzzy, sampler=Sampler.CMAES))  # another sampler
    slopes = report_facts.read_definition(STUDIES / "pd-slopes")
    assert (pd.space_name, slopes.space_name) == ("gains", "slopes")
    assert report_facts._same_search(pd, slopes)  # for the PD critic every --space searches the same rows


def test_the_pooled_files_carry_this_selections_code_version_and_date(pair, flights, tmp_path):
    pool = report.pool_candidates(QUICK, list(pair), 1)
    assert len(flights.flown) == 4  # both points as both critics, flown in this process (jobs 1)
    files = report._pooled_files(pool, list(pair), tmp_path)
    fuzzy = read_critic_file(files["ACNFC fuzzy, pooled"])
    source = read_critic_file(pair[1] / "critic.toml")  # the fuzzy critic's best on training: the PD study's point
    assert fuzzy.provenance["point_from_study"] == "pd-gains-seed10"
    # the code and the date of this selection, not those of the study the point comes from
    assert fuzzy.provenance["code_version"] == code_version() != source.provenance["code_version"]
    written = datetime.datetime.fromisoformat(fuzzy.provenance["date"])
    now = datetime.datetime.now(datetime.timezone.utc)
    assert written.tzinfo == datetime.timezone.utc and abs((now - written).total_seconds()) < 600


def test_the_stored_rows_are_the_table_and_not_kept_twice(tmp_path):
    rows = _rows()
    write_stored(tmp_path, {"rows": rows, "preset": "flight", "wall_s": 2.0, "pool": []})
    table, meta = read_rows(tmp_path / ROWS_TABLE)
    assert meta == {"preset": "flight", "wall_s": 2.0, "pool": []} and len(table) == len(rows)
    assert [(r["controller"], r["flight"]) for r in read_stored(tmp_path)["rows"]] == [
        (r["controller"], r["flight"]) for r in rows]  # (a lost flight's RMSE is nan: not compared with ==)


def test_a_point_with_its_breakpoints_as_fractions_is_pooled_with_the_training_horizon(tmp_path, monkeypatch):
    # the equal-effort PD study searched the x/y breakpoints as fractions of the training horizon: building its
    # point needs that horizon (from the file's provenance to check it, from the definition to fly it)
    folder = _folder(tmp_path, "pd-equal")
    point = dict(read_critic_file(folder / "critic.toml").point)
    assert "xy_break1_s" not in point and report.pool_point(folder) == point
    built = []
    monkeypatch.setattr(report, "fly_candidate", lambda params, critic, cascade, flights: built.append(params) or [
        FlightScore(f.label, 0.5, 0.5, False, None, 0.1) for f in flights])
    horizon = QUICK.split.training_horizon_s
    assert [c["training"] for c in report.pool_candidates(QUICK, [folder], 1)] == [0.5, 0.5]
    assert [p.critic for p in built] == list(Critic)
    for params in built:
        assert params.learning_rates == report.build(params.critic, point, horizon_s=horizon).learning_rates
        assert params.learning_rates != report.build(params.critic, point, horizon_s=2 * horizon).learning_rates


def test_a_report_reads_the_trials_of_a_kept_storage(pair, tmp_path, monkeypatch):
    # a study that kept its storage (study.db) is read from it, opened with its definition
    figures = _Figures(monkeypatch)
    fuzzy = pair[0]
    (fuzzy / "trials.parquet").unlink()
    study = open_study(report_facts.read_definition(fuzzy), f"sqlite:///{fuzzy / 'study.db'}", create=True)
    for trial in _trials_study(0.05).get_trials():
        study.add_trial(trial)
    images = tmp_path / "rows"
    images.mkdir()
    write_stored(images, {"rows": _rows(), "preset": "flight", "wall_s": 3.0, "pool": []})
    out = tmp_path / "r.md"
    report.main(["--fuzzy", str(fuzzy), "--pd", str(pair[1]), "--out", str(out), "--images", str(images), "--reuse"])
    (studies,) = figures.given["history.png"]
    assert studies["fuzzy critic"].best_value == 0.05 and studies["PD critic"].best_value == 0.2
    assert out.read_text().startswith(report_markdown.TITLE + "\n")


def test_a_confirmatory_page_with_earlier_pairs_is_the_render_of_its_facts(pair, tmp_path, monkeypatch):
    figures = _Figures(monkeypatch)
    images = tmp_path / "rows"
    images.mkdir()
    rows = _rows()
    write_stored(images, {"rows": rows, "preset": "flight", "wall_s": 3.0, "pool": []})
    flight_f, flight_pd = _folder(tmp_path, "fuzzy-flight"), _folder(tmp_path, "pd-flight")
    out = tmp_path / "docs" / "tuning-pooled.md"
    report.main(["--fuzzy", str(pair[0]), "--pd", str(pair[1]), "--out", str(out), "--images", str(images), "--reuse",
                 "--validation", "smooth-starts-701", "--earlier", str(flight_f), str(flight_pd)])
    (found,) = figures.given["importance.png"]
    facts = report_facts.report_facts(
        out=out, images=images, figures=images, fuzzy=report_facts.study_facts(pair[0]),
        pd=report_facts.study_facts(pair[1]), rows=read_stored(images)["rows"], validation_s=3.0, importances=found,
        earlier=[(flight_f, flight_pd)], validation="smooth-starts-701")
    assert facts.validation == "smooth-starts-701" and len(facts.earlier) == 1
    assert out.read_text() == report_markdown.render(facts)


def test_the_folders_written_to_are_made_with_their_parents(pair, flights, tmp_path, monkeypatch):
    figures = _Figures(monkeypatch)
    monkeypatch.setattr(report, "read_definition", lambda folder: replace(report_facts.read_definition(folder),
                                                                          quick=True))
    out, images, drawn = (tmp_path / name / "new" / leaf for name, leaf in (("a", "page.md"), ("b", "rows"),
                                                                              ("c", "figs")))
    argv = ["--fuzzy", str(pair[0]), "--pd", str(pair[1]), "--out", str(out), "--images", str(images)]
    report.main([*argv, "--only", "pid", "--no-report"])
    assert {r["controller"] for r in read_stored(images)["rows"]} == {"pid"} and not out.parent.exists()
    report.main([*argv, "--figures", str(drawn)])
    assert out.is_file() and (images / ROWS_TABLE).is_file()
    assert sorted(p.name for p in drawn.iterdir()) == sorted([*figures.drawn, ".acnfc-outputs.json"])


def test_only_without_stored_rows_to_keep_is_refused_unless_no_report(pair, flights, tmp_path, capsys):
    # the page compares every row with the paper's critics: the named rows alone make no report (it was a
    # KeyError traceback after the flights)
    images = tmp_path / "rows"
    with pytest.raises(SystemExit) as exit_info:
        report.main(["--fuzzy", str(pair[0]), "--pd", str(pair[1]), "--out", str(tmp_path / "r.md"), "--images",
                     str(images), "--only", "pid"])
    assert exit_info.value.code == 2 and flights.flown == []
    assert capsys.readouterr().err.strip().splitlines()[-1] == (
        f"python -m sims.experiments.tuning.report: error: --only: no stored validation rows to keep "
        f"(validation.parquet in {images}); run without --only once, or add --no-report")
    assert not images.exists() and not (tmp_path / "r.md").exists()  # nothing flown or written


def test_each_folder_check_refuses_before_anything_is_flown(pair, flights, tmp_path, capsys):
    # In this process (--jobs 1) with the stand-in flights, so that a check skipped lets main go on at once and
    # the test fail, rather than fly the real validation set in a process pool.
    out = tmp_path / "o" / "r.md"
    base = ["--fuzzy", str(pair[0]), "--pd", str(pair[1]), "--out", str(out), "--jobs", "1"]

    def refused(argv) -> str:
        with pytest.raises(SystemExit) as exit_info:
            report.main(argv)
        assert exit_info.value.code == 2 and flights.flown == []
        return capsys.readouterr().err.strip().splitlines()[-1]

    (tmp_path / "empty").mkdir()
    assert refused([*base[:1], str(tmp_path / "empty"), *base[2:]]).endswith(
        f"--fuzzy {tmp_path / 'empty'}: not a study folder (no definition.json or critic.toml; sims.tune writes them)")
    bad = _folder(tmp_path, "fuzzy-gains", name="bad")
    (bad / "definition.json").write_text("{}")
    assert refused([*base[:1], str(bad), *base[2:]]).endswith(
        f"--fuzzy {bad}: no readable study definition (KeyError('name'))")
    no_rows = _folder(tmp_path, "fuzzy-gains", name="no-rows")
    (no_rows / "validation.parquet").unlink()
    assert refused([*base, "--earlier", str(no_rows), str(pair[1])]).endswith(
        f"--earlier {no_rows}: no validation rows (validation.parquet; sims.tune writes it)")
    no_trials = _folder(tmp_path, "pd-gains-seed10", name="no-trials")
    (no_trials / "trials.parquet").unlink()
    assert refused([*base[:2], "--pd", str(no_trials), *base[4:]]).endswith(
        f"--pd {no_trials}: no trials to report (neither study.db nor trials.parquet; sims.tune writes both)")
    assert refused([*base, "--validation", "spiral-catch-up"]).endswith(
        "--validation spiral-catch-up: its training flights are not the studies'")
    assert not out.parent.exists()
    # without a report, an earlier pair needs no rows and a study no trials: flown and stored
    report.main([*base[:2], "--pd", str(no_trials), *base[4:], "--earlier", str(no_rows), str(pair[1]),
                 "--only", "pid", "--no-report", "--images", str(tmp_path / "rows")])
    assert flights.flown and read_stored(tmp_path / "rows")["rows"]


def test_a_tie_on_training_is_not_the_fuzzy_critic_training_better():
    pool = [{"critic": c, "study": s, "training": t, "diverged": 0} for s, c, t in (
        ("a", "fuzzy", 0.2), ("a", "pd", 0.2), ("b", "fuzzy", 0.1), ("b", "pd", 0.3))]
    assert report_facts._pool([], pool).fuzzy_trains_better == 1  # b only


# ------------------------------------------------------------------ the second mutation run's survivors
def test_a_fuzzy_repeat_is_named_for_the_fuzzy_critic_and_only_flies_no_repeat(pair, flights, tmp_path):
    from sims.experiments.tuning.report_rows import repeat_name

    repeat = _folder(tmp_path, "fuzzy-gains", name="fuzzy-again")
    images = tmp_path / "rows"
    argv = ["--fuzzy", str(pair[0]), "--pd", str(pair[1]), "--out", str(tmp_path / "r.md"), "--images", str(images),
            "--jobs", "0", "--no-report", "--repeat-fuzzy", str(repeat)]
    report.main([*argv, "--only", "pid"])
    n = len(report.read_definition(pair[0]).split.validation.flights())
    assert len(flights.flown) == n  # pid alone: the repeat's critic not flown with --only
    report.main(argv)
    names = {r["controller"] for r in read_stored(images)["rows"]}
    assert repeat_name(Critic.FUZZY, repeat) == "ACNFC fuzzy, tuned (fuzzy-again)" and "ACNFC fuzzy, tuned (fuzzy-again)" in names


def test_the_stored_flight_time_is_this_runs_unless_only_adds_the_kept_rows(pair, flights, tmp_path, monkeypatch):
    import time

    monkeypatch.setattr(report, "read_definition", lambda folder: replace(report_facts.read_definition(folder),
                                                                          quick=True))
    images = tmp_path / "rows"
    argv = ["--fuzzy", str(pair[0]), "--pd", str(pair[1]), "--out", str(tmp_path / "r.md"), "--images", str(images),
            "--jobs", "0", "--no-report"]
    began = time.perf_counter()
    report.main([*argv, "--only", "pid"])
    elapsed = time.perf_counter() - began
    assert 0.0 <= read_stored(images)["wall_s"] <= elapsed  # a duration, not a clock reading
    stored = read_stored(images)
    write_stored(images, {**stored, "wall_s": 100.0})
    began = time.perf_counter()
    report.main(argv)  # every row flown again: the earlier run's time is not added
    assert read_stored(images)["wall_s"] <= time.perf_counter() - began
    write_stored(images, {**read_stored(images), "wall_s": None})
    began = time.perf_counter()
    report.main([*argv, "--only", "pid"])  # an earlier run without a time adds nothing
    assert read_stored(images)["wall_s"] <= time.perf_counter() - began


def test_a_confirmatory_split_flies_its_own_validation_flights(pair, flights, tmp_path):
    from sims.experiments.tuning.flights import SPLITS

    report.main(["--fuzzy", str(pair[0]), "--pd", str(pair[1]), "--out", str(tmp_path / "r.md"), "--images",
                 str(tmp_path / "rows"), "--jobs", "0", "--no-report", "--only", "pid", "--validation",
                 "smooth-starts-701"])
    wanted = [f.label for f in SPLITS["smooth-starts-701"].validation.flights()]
    assert [label for _, label in flights.flown] == wanted
    assert set(wanted).isdisjoint(f.label for f in report.read_definition(pair[0]).split.validation.flights())


def test_each_output_refusal_names_its_flag_and_overwrite_replaces_the_users_file(pair, flights, tmp_path, capsys,
                                                                                  monkeypatch):
    _Figures(monkeypatch)
    images = tmp_path / "rows"
    base = ["--fuzzy", str(pair[0]), "--pd", str(pair[1]), "--images", str(images), "--jobs", "0"]
    images.mkdir()
    write_stored(images, {"rows": _rows(), "preset": "flight", "wall_s": 3.0, "pool": []})  # rows to reuse

    def refused(argv) -> str:
        with pytest.raises(SystemExit):
            report.main(argv)
        return capsys.readouterr().err.strip().splitlines()[-1]

    out = tmp_path / "o" / "r.md"
    out.parent.mkdir()
    out.write_text("mine")
    assert f": error: --out {out} exists and was not written by" in refused([*base, "--out", str(out), "--reuse"])
    (images / "history.png").write_text("mine")
    assert f": error: --images {images / 'history.png'} exists" in refused(
        [*base, "--out", str(tmp_path / "o" / "n.md"), "--reuse"])
    figures = tmp_path / "figs"
    figures.mkdir()
    (figures / "importance.png").write_text("mine")
    assert f": error: --figures {figures / 'importance.png'} exists" in refused(
        [*base, "--out", str(tmp_path / "o" / "n.md"), "--reuse", "--figures", str(figures)])
    assert out.read_text() == "mine" and (figures / "importance.png").read_text() == "mine"
    (images / "history.png").unlink()
    report.main([*base, "--out", str(out), "--reuse", "--overwrite"])  # the user's page replaced, as asked
    assert out.read_text().startswith(report_markdown.TITLE + "\n")


def test_a_default_folder_holds_the_commands_page_without_a_manifest(pair, flights, tmp_path, monkeypatch):
    # docs/ and docs/tuning*/ are the command's own (their committed pages are its output): replaced without
    # --overwrite, and no manifest written beside them
    _Figures(monkeypatch)
    docs = tmp_path / "docs"
    monkeypatch.setattr(report, "DEFAULT_FOLDERS", (docs, docs / "tuning"))
    (docs / "tuning").mkdir(parents=True)
    (docs / "tuning.md").write_text("committed")
    (docs / "tuning" / "history.png").write_text("committed")
    base = ["--fuzzy", str(pair[0]), "--pd", str(pair[1]), "--jobs", "0", "--out", str(docs / "tuning.md")]
    write_stored(docs / "tuning", {"rows": _rows(), "preset": "flight", "wall_s": 3.0, "pool": []})
    report.main([*base, "--reuse"])
    assert (docs / "tuning.md").read_text().startswith(report_markdown.TITLE + "\n")
    assert not (docs / ".acnfc-outputs.json").exists() and not (docs / "tuning" / ".acnfc-outputs.json").exists()


def test_a_pairing_whose_interval_reaches_one_is_not_below_one(pair, monkeypatch):
    fuzzy, pd = report_facts.study_facts(pair[0]), report_facts.study_facts(pair[1])
    for upper, below in ((1.0, 0), (0.999, 1)):
        monkeypatch.setattr(report_facts, "paired", lambda rows, a, b, upper=upper: report_facts.Paired(
            n=5, ratio_ci=(0.5, upper)))
        repeats = report_facts._repeats([], fuzzy, pd, [])
        assert (repeats.below, repeats.pairings) == (below, 1)
