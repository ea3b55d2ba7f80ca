"""python -m sims.tune: the objective, resuming a killed study (real SQLite, real Optuna), --quick end to end."""

from __future__ import annotations

import contextlib
import json
import os
import signal
import sqlite3
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import optuna
import pytest

from acnfc.critics import Critic
from acnfc.tuning import FUZZY_SLOPE_SPACE, FUZZY_SPACE, build, paper_point
from sims.cli import tune
from sims.config.tree import ACNFCController, FlightConfig
from sims.plant import PlantOptions
from sims.flight.result import Outcome
from sims.flight.run import run_flight
from sims.experiments.tuning import study as study_module
from sims.experiments.tuning.flights import (DEFAULT_SPLIT, QUICK_SPLIT, SPLITS, EffectCell, FlightSet, Split,
                                            flights_digest)
from sims.experiments.tuning.objective import divergence_penalty, fly_candidate
from sims.experiments.tuning.study import StudyDefinition, load_trials, optimize, preset, read_validation
from sims.trajectory import Circle

ROOT = Path(__file__).resolve().parents[1]


def _plain_cost(result, n_flights, duration):
    """A plain reference of the flight cost: sqrt(mean |p_ref - p|^2), or the divergence penalty."""
    if result.outcome is Outcome.COMPLETED:
        error = result.reference_position - result.state[:, 0:3]
        return float(np.sqrt(np.mean(np.sum(error * error, axis=1))))
    return n_flights * result.info["limits.max_position_error"] * (2 - result.n_periods * result.control_period
                                                                   / duration)


def test_objective_is_the_mean_of_the_flights_it_flies(tmp_path):
    definition = StudyDefinition(name="objective", quick=True, trials=2, pruner_startup_trials=100)
    study = optimize(definition, f"sqlite:///{tmp_path / 'study.db'}")
    flights = definition.split.training.flights()
    complete = [t for t in study.get_trials() if t.state is optuna.trial.TrialState.COMPLETE]
    assert len(complete) == 2 and complete[0].user_attrs["paper"] and complete[0].params == paper_point(Critic.FUZZY, learning=True)
    for trial in complete:
        params = build(Critic.FUZZY, trial.params, horizon_s=definition.split.training_horizon_s)
        costs = []
        for flight in flights:  # flown again here, outside the study, from the trial's stored parameters
            path = tmp_path / f"trial{trial.number}.toml"
            from acnfc.critic_file import write_critic_file
            write_critic_file(params, path)
            from sims.experiments.tuning.study import preset  # the study flies its candidates in this cascade preset

            config = flight.config.replace(controller=ACNFCController(cascade=preset(), critic_params=str(path)))
            costs.append(_plain_cost(run_flight(config), len(flights), config.duration))
        # Same flights, same seeds: the costs agree to the rounding of two ways of summing squares.
        assert trial.value == pytest.approx(sum(costs) / len(costs), rel=1e-12)
        assert trial.intermediate_values[len(flights) - 1] == trial.value


def test_a_divergence_outweighs_any_completed_flight():
    # A completed flight's 3-D RMSE is below the divergence limit (10 m), so the mean of completed flights is
    # too; one diverged flight among n adds at least n * 10 m / n = 10 m to the mean.
    n = len(DEFAULT_SPLIT.training)
    assert divergence_penalty(n, 10.0, 1.0) / n == 10.0
    assert divergence_penalty(n, 10.0, 0.1) > divergence_penalty(n, 10.0, 0.9)


def test_split_shares_no_trajectory_cell_or_seed():
    for split in SPLITS.values():
        t, v = split.training, split.validation
        assert not {n for n, _ in t.trajectories} & {n for n, _ in v.trajectories}
        assert not {c.name for c in t.cells} & {c.name for c in v.cells} and not set(t.seeds) & set(v.seeds)
    one = FlightSet((("circle", Circle()),), (EffectCell("nominal"),), (0,), 1.0)
    with pytest.raises(ValueError, match="share trajectories"):
        Split(one, one)


def test_a_study_flies_the_split_and_space_its_definition_names():
    # The split and the space are part of a study's definition: a definition.json without a split name is one
    # of the first studies' (spiral-catch-up, listed flight by flight), one without learning_options a
    # critic-only study's.
    assert StudyDefinition("a").split is DEFAULT_SPLIT is SPLITS["smooth-starts-fresh"]
    bare = {k: v for k, v in StudyDefinition("a").to_json().items() if k not in ("split_name", "learning_options")}
    bare["split"] = SPLITS["spiral-catch-up"].describe()
    first = StudyDefinition.from_json(bare)
    assert first.split is SPLITS["spiral-catch-up"] and not first.learning_options
    assert [p.name for p in first.space] == [p.name for p in FUZZY_SPACE]
    smooth = StudyDefinition.from_json(StudyDefinition("a", split_name="smooth-starts").to_json())
    assert smooth.split is SPLITS["smooth-starts"] and smooth.learning_options
    assert [p.name for p in smooth.space] == [p.name for p in FUZZY_SPACE] + ["dead_zone", "leakage"]
    assert StudyDefinition("a", quick=True).split is QUICK_SPLIT
    spirals = [f.config for f in DEFAULT_SPLIT.training.flights() if f.label.startswith("spiral/")]
    assert spirals and all(c.smooth_start_s == 2.0 for c in spirals)
    catch_up = [f.config for f in SPLITS["spiral-catch-up"].training.flights() if f.label.startswith("spiral/")]
    assert catch_up and all(c.smooth_start_s == 0.0 for c in catch_up)
    assert len(DEFAULT_SPLIT.training) == 27 and len(DEFAULT_SPLIT.validation) == 128
    # The smooth-start splits train on the same flights and validate on pairwise disjoint seeds.
    smooth_splits = ("smooth-starts", "smooth-starts-fresh", "smooth-starts-401", "smooth-starts-501",
                     "smooth-starts-601", "smooth-starts-701")
    for i, a in enumerate(smooth_splits):
        assert SPLITS[a].training == DEFAULT_SPLIT.training
        for b in smooth_splits[i + 1:]:
            assert not set(SPLITS[a].validation.seeds) & set(SPLITS[b].validation.seeds), (a, b)
    slopes = StudyDefinition.from_json(StudyDefinition("a", split_name="smooth-starts-501",
                                                       space_name="slopes").to_json())
    assert slopes.split is SPLITS["smooth-starts-501"] and list(slopes.split.validation.seeds) == list(range(501, 517))
    assert [p.name for p in slopes.space] == [p.name for p in FUZZY_SLOPE_SPACE] + ["dead_zone", "leakage"]
    with pytest.raises(ValueError, match="unknown split 'quick'"):
        StudyDefinition("a", split_name="quick")
    with pytest.raises(ValueError, match="unknown split 'nope'"):
        StudyDefinition("a", split_name="nope")


def test_a_definition_stores_its_split_by_name_and_digest_and_reads_back_the_same():
    for definition in (StudyDefinition("a"), StudyDefinition("b", split_name="spiral-catch-up", learning_options=False),
                       StudyDefinition("c", split_name="smooth-starts-601", space_name="gains", seed=10),
                       StudyDefinition("d", quick=True, split_name="smooth-starts-501")):
        text = json.dumps(definition.to_json(), indent=1)
        data = json.loads(text)
        assert data["split"]["name"] == ("quick" if definition.quick else definition.split_name)
        assert data["split"]["sha256"] == definition.split.digest() and len(data["split"]["sha256"]) == 64
        assert '"flights"' not in text and len(text) < 16_000  # the first form held every flight: ~600 kB
        assert StudyDefinition.from_json(data) == definition
    # The digest is of the flights: one seed, one duration or one cell's effect more or less is another digest.
    digests = {name: split.digest() for name, split in SPLITS.items()}
    assert len(set(digests.values())) == len(SPLITS)
    changed = replace(DEFAULT_SPLIT, training=replace(DEFAULT_SPLIT.training, duration=19.0))
    assert changed.digest() != DEFAULT_SPLIT.digest()
    cells = (replace(DEFAULT_SPLIT.training.cells[0], plant=PlantOptions(rotor_time_constant=0.03)),
             *DEFAULT_SPLIT.training.cells[1:])
    assert replace(DEFAULT_SPLIT, training=replace(DEFAULT_SPLIT.training, cells=cells)).digest() != digests[
        "smooth-starts-fresh"]
    # ... and of the flights alone: each candidate replaces the controller, so its defaults are not hashed.
    described = {part: s["flights"] for part, s in DEFAULT_SPLIT.describe().items()}
    for flights in described.values():
        for flat in flights.values():
            flat["controller.critic"] = "pd"
    assert flights_digest(described) == DEFAULT_SPLIT.digest()


def test_a_split_changed_since_the_study_was_defined_is_refused_in_one_line(monkeypatch):
    data = StudyDefinition("s", split_name="smooth-starts-501").to_json()
    original = SPLITS["smooth-starts-501"]
    monkeypatch.setitem(SPLITS, "smooth-starts-501", replace(original, validation=replace(
        original.validation, seeds=tuple(range(502, 518)))))
    with pytest.raises(study_module.SplitMismatch) as error:
        StudyDefinition.from_json(data)
    message = str(error.value)
    assert "\n" not in message
    assert "study 's': split 'smooth-starts-501' has changed since the study was defined" in message
    assert data["split"]["sha256"][:12] in message and SPLITS["smooth-starts-501"].digest()[:12] in message
    # A definition whose split block names another split than it flies, or records no digest, is refused too.
    monkeypatch.setitem(SPLITS, "smooth-starts-501", original)
    with pytest.raises(study_module.SplitMismatch, match="records split 'smooth-starts-601' but flies"):
        StudyDefinition.from_json({**data, "split": {**data["split"], "name": "smooth-starts-601"}})
    with pytest.raises(study_module.SplitMismatch, match="records no digest"):
        StudyDefinition.from_json({**data, "split": {"name": "smooth-starts-501"}})
    with pytest.raises(study_module.SplitMismatch, match="records no split"):
        StudyDefinition.from_json({k: v for k, v in data.items() if k != "split"})


def test_the_first_form_of_a_definition_is_still_read_and_its_flights_checked():
    # What to_json wrote before the digest: the split with every flight's flat configuration.
    definition = StudyDefinition("old", split_name="smooth-starts", learning_options=False)
    old = {**definition.to_json(), "split": SPLITS["smooth-starts"].describe()}
    assert "flights" in old["split"]["training"]
    assert StudyDefinition.from_json(json.loads(json.dumps(old))) == definition
    # One stored flight that the code now builds otherwise: told, naming the study and the split.
    label = next(iter(old["split"]["validation"]["flights"]))
    old["split"]["validation"]["flights"][label]["realism.control_delay"] = 7
    with pytest.raises(study_module.SplitMismatch, match="the flights its definition lists differ from split "
                                                         "'smooth-starts' as this code builds it"):
        StudyDefinition.from_json(old)
    # The committed definitions: all compact, their splits built unchanged, but the two first studies', whose
    # cells were renamed and extended after they ran (left in the first form: they list their own flights).
    for path in sorted((ROOT / "studies").glob("*/definition.json")):
        if path.parent.name.startswith("fit-"):
            continue  # the reproduction-fit studies (sims.experiments.fit), defined by their own space
        data = json.loads(path.read_text())
        if path.parent.name in ("fuzzy-tpe", "pd-tpe"):
            assert "flights" in data["split"]["training"]
            with pytest.raises(study_module.SplitMismatch, match="differ from split 'spiral-catch-up'"):
                StudyDefinition.from_json(data)
        else:
            assert "flights" not in data["split"]["training"], path
            assert StudyDefinition.from_json(data).name == data["name"]


def _count_finished(path):
    """Finished trials, read with plain sqlite3 (read-only, so the poll cannot slow the study's writes)."""
    if not path.exists():
        return 0
    try:
        with contextlib.closing(sqlite3.connect(f"file:{path}?mode=ro", uri=True, timeout=1)) as db:
            return db.execute("SELECT count(*) FROM trials WHERE state IN ('COMPLETE', 'PRUNED')").fetchone()[0]
    except sqlite3.OperationalError:  # tables not created yet, or busy: ask again
        return 0


def _finished(url, name):
    study = optuna.load_study(study_name=name, storage=url)
    return study, [t for t in study.get_trials() if t.state in (optuna.trial.TrialState.COMPLETE,
                                                                optuna.trial.TrialState.PRUNED)]


@pytest.mark.long
def test_resume_after_sigkill_loses_no_trial_and_adds_no_duplicate(tmp_path):
    folder = tmp_path / "study"
    url, name = f"sqlite:///{folder / 'study.db'}", "fuzzy-tpe-quick"
    args = ["--quick", "--trials", "5", "--heartbeat", "1", "--folder", str(folder), "--no-progress", "--no-validate"]
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    log = tmp_path / "first-run.log"
    with open(log, "w") as out:
        process = subprocess.Popen([sys.executable, "-m", "sims.tune", *args], cwd=tmp_path, env=env,
                                   stdout=out, stderr=subprocess.STDOUT)
    try:
        deadline = time.monotonic() + 180
        while time.monotonic() < deadline and process.poll() is None:
            if _count_finished(folder / "study.db") >= 2:
                break
            time.sleep(0.2)
        else:
            pytest.fail(f"the study did not finish 2 trials in time; its output: {log.read_text()[-2000:]}")
    finally:
        process.send_signal(signal.SIGKILL)  # no chance to clean up: what a crash or kill -9 does
        process.wait()
    _, before = _finished(url, name)
    kept = {t.number: (t.params, t.value, t.state) for t in before}
    assert 2 <= len(kept) < 5
    # The killed trial's heartbeat (1 s) is stale after the 3 s grace period, as Optuna compares it: SQLite's
    # CURRENT_TIMESTAMP in whole seconds, so a heartbeat at x.06 s and a check at x + 3.6 s differ by 3 s, not
    # "more than 3" (seen in CI: 3.5 s of sleep, the killed trial left RUNNING). 4.5 s is past it either way.
    time.sleep(4.5)
    tune.main(["--resume", *args])
    study, after = _finished(url, name)
    assert len(after) == 5  # resumed to the budget exactly (one worker)
    assert {t.number: (t.params, t.value, t.state) for t in after if t.number in kept} == kept
    states = [t.state for t in study.get_trials()]
    # Failed twice with a 3.5 s sleep above (once under heavy load, once in CI): the whole-second clock. The
    # trials' states and start times in the message say which window a future failure hit.
    assert optuna.trial.TrialState.RUNNING not in states, [(t.number, t.state.name, str(t.datetime_start))
                                                           for t in study.get_trials()]
    params = [json.dumps(t.params, sort_keys=True) for t in after]
    assert len(set(params)) == len(params)  # no finished trial repeats another
    for failed in (t for t in study.get_trials() if t.state is optuna.trial.TrialState.FAIL):
        # The killed trial was re-queued once with the parameters it had sampled (maybe only some, if the kill
        # came mid-sampling) and flown again by the resumed run: not lost.
        assert any(failed.params.items() <= t.params.items() for t in after)


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as stat:
            return stat.read().rsplit(")", 1)[1].split()[0] != "Z"  # a zombie has ended
    except FileNotFoundError:
        return False


@pytest.mark.long
@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="PR_SET_PDEATHSIG is Linux's")
def test_sigkill_of_the_command_ends_its_workers(tmp_path):
    # Measured before the fix: after kill -9 of sims.tune --jobs 2 its two workers went on tuning, orphaned.
    folder = tmp_path / "study"
    args = ["--quick", "--trials", "200", "--jobs", "2", "--folder", str(folder), "--no-progress", "--no-validate"]
    process = subprocess.Popen([sys.executable, "-m", "sims.tune", *args], cwd=tmp_path,
                               env={**os.environ, "PYTHONPATH": str(ROOT)}, stdout=subprocess.DEVNULL,
                               stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 180
        while _count_finished(folder / "study.db") < 2 and time.monotonic() < deadline and process.poll() is None:
            time.sleep(0.2)
        assert process.poll() is None, "the study ended before it could be killed"
        children = Path(f"/proc/{process.pid}/task/{process.pid}/children").read_text().split()
        workers = [int(c) for c in children if "spawn_main" in Path(f"/proc/{c}/cmdline").read_text()
                   and "resource_tracker" not in Path(f"/proc/{c}/cmdline").read_text()]
        assert len(workers) == 2
    finally:
        process.send_signal(signal.SIGKILL)
        process.wait()
    deadline = time.monotonic() + 10
    while any(_alive(w) for w in workers) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not any(_alive(w) for w in workers)


def test_quick_study_end_to_end(tmp_path):
    folder = tmp_path / "q"
    summary = tune.main(["--quick", "--folder", str(folder), "--no-progress"])
    assert summary["finished_trials"] >= 4 and summary["best_value_m"] <= summary["paper_value_m"]
    controller = ACNFCController(cascade=preset(), critic_params=str(folder / "critic.toml"))
    tuned = controller.tuned_critic()
    for key in ("study", "trial", "budget_trials", "training", "validation", "objective", "objective_value",
                "code_version", "date", "preset"):
        assert key in tuned.provenance
    assert tuned.provenance["training"] == [f.label for f in QUICK_SPLIT.training.flights()]
    # Its horizon is the quick split's 2 s flights, and its schedule was searched within them.
    assert tuned.provenance["training_horizon_s"] == QUICK_SPLIT.training_horizon_s == 2.0
    assert all(0 < t <= 2.0 for schedule in tuned.learning_rates.values() for t in schedule.breakpoints_s)
    FlightConfig(controller=controller, duration=60.0)  # every rate flown in training: no flight refuses it
    assert not (folder / "validation.json").exists()
    validation = read_validation(folder)
    assert {k: len(v) for k, v in validation.items()} == {"tuned": 2, "paper": 2}
    definition = json.loads((folder / "definition.json").read_text())
    assert definition["split"]["name"] == "quick" and definition["split"]["sha256"] == QUICK_SPLIT.digest()
    assert StudyDefinition.from_json(definition).split is QUICK_SPLIT
    assert [f.label for f in QUICK_SPLIT.validation.flights()] == tuned.provenance["validation"]
    # The validation numbers are the flights of the stored file, flown again.
    again = fly_candidate(tuned, Critic.FUZZY, preset(), QUICK_SPLIT.validation.flights())
    assert [s.rmse_3d for s in again] == [row["rmse_3d"] for row in validation["tuned"]]
    # The exported trials table reads back as the storage's trials.
    stored = optuna.load_study(study_name="fuzzy-tpe-quick", storage=f"sqlite:///{folder / 'study.db'}")
    table = load_trials(folder / "trials.parquet")
    keys = ("number", "state", "value", "params", "distributions", "user_attrs", "intermediate_values",
            "datetime_start", "datetime_complete")
    assert ([[getattr(t, k) for k in keys] for t in table.get_trials()]
            == [[getattr(t, k) for k in keys] for t in stored.get_trials()])


def test_cmaes_sampler_runs_from_the_paper_critic(tmp_path, capsys):
    summary = tune.main(["--quick", "--critic", "pd", "--sampler", "cmaes", "--trials", "3", "--folder",
                         str(tmp_path / "c"), "--no-progress", "--no-validate"])
    # The summary is JSON for scripts; the last line says, in plain words, where the critic went.
    out = capsys.readouterr().out
    head, _, last = out.rstrip("\n").rpartition("\n")
    assert json.loads(head) == json.loads((tmp_path / "c" / "timing.json").read_text())
    critic_file = tmp_path / "c" / "critic.toml"
    assert last == f"wrote {critic_file} (fly it with --critic-params {critic_file})"
    assert summary["sampler"] == "cmaes" and summary["finished_trials"] >= 3
    assert summary["best_value_m"] <= summary["paper_value_m"]
    tuned = ACNFCController(critic=Critic.PD, cascade=preset(),
                            critic_params=str(tmp_path / "c" / "critic.toml")).tuned_critic()
    assert set(tuned.pd_gains) == {a for a in tuned.pd_gains} and tuned.provenance["sampler"] == "cmaes"


def test_resume_refuses_flags_that_would_change_the_study(tmp_path, capsys, monkeypatch):
    folder = tmp_path / "s"
    args = ["--quick", "--trials", "2", "--study", "s", "--folder", str(folder), "--no-progress", "--no-validate"]
    tune.main(args)
    for extra, says in ((["--critic", "pd"], "critic = fuzzy; --critic cannot change it"),
                        (["--split", "smooth-starts"], "split_name = smooth-starts-fresh; --split cannot change it"),
                        (["--critic-only"], "learning_options = True; --critic-only cannot change it")):
        before = (folder / "definition.json").read_text()
        capsys.readouterr()
        with pytest.raises(SystemExit) as stop:
            tune.main(["--resume", *args, *extra])
        assert stop.value.code == 2
        message = capsys.readouterr().err.strip()
        assert "\n" not in message and says in message
        assert (folder / "definition.json").read_text() == before  # nothing rewritten
    # The same values, or none, resume; --trials extends the budget.
    summary = tune.main(["--resume", *args[:2], "3", *args[3:], "--split", "smooth-starts-fresh"])
    assert summary["finished_trials"] >= 3
    # A split changed in the code since the study was defined (here the quick split's validation seeds) is
    # refused: the resumed trials would fly other flights than the stored ones.
    monkeypatch.setattr(study_module, "QUICK_SPLIT", replace(QUICK_SPLIT, validation=replace(
        QUICK_SPLIT.validation, seeds=(103, 104))))
    before = (folder / "definition.json").read_text()
    capsys.readouterr()
    with pytest.raises(SystemExit) as stop:
        tune.main(["--resume", *args])
    assert stop.value.code == 2
    message = capsys.readouterr().err.strip()
    assert "\n" not in message and "split 'quick' has changed since the study was defined" in message, message
    assert (folder / "definition.json").read_text() == before  # nothing rewritten
    monkeypatch.undo()
    # A study defined with the x/y breakpoints in seconds (before they were relative to the training horizon), or
    # as fractions of the whole horizon (before the last rate was bounded to cover half of it), is not continued.
    for old_names in (("xy_break1_s", "xy_gap_s"), ("xy_break1_frac", "xy_break2_frac")):
        definition = json.loads(before)
        renamed = dict(zip(("xy_break1_ratio", "xy_break2_half"), old_names))
        definition["space"] = [{**row, "name": renamed.get(row["name"], row["name"])} for row in definition["space"]]
        (folder / "definition.json").write_text(json.dumps(definition))
        optuna.load_study(study_name="s", storage=f"sqlite:///{folder / 'study.db'}").set_user_attr("definition",
                                                                                                  definition)
        capsys.readouterr()
        with pytest.raises(SystemExit) as stop:
            tune.main(["--resume", *args])
        assert stop.value.code == 2
        message = capsys.readouterr().err.strip()
        assert "\n" not in message and (f"searched {', '.join(old_names)} where this code searches "
                                        "xy_break1_ratio, xy_break2_half") in message, message


def test_a_storage_password_is_never_printed_or_written():
    from sims.experiments.tuning.study import shown_storage

    assert shown_storage("postgresql+psycopg://tuner:s3cret@db:5432/studies") == \
        "postgresql+psycopg://tuner:***@db:5432/studies"
    for url in ("sqlite:////tmp/x/study.db", "postgresql+psycopg://postgres:@/postgres?host=/tmp/pg"):
        assert shown_storage(url) == url  # nothing to hide: the URL as given
