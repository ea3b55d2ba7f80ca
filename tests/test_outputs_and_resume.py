"""Nothing lost, nothing silently replaced: ``--overwrite`` touches only a command's own files, an existing run
is refused without ``--resume``, ``--resume`` needs something to resume, a damaged journal keeps its intact rows.

Each test checks the exit status, the one-line message and the files on disk before and after, byte for byte.
"""

from __future__ import annotations

import json
import importlib.util
import shutil
import subprocess
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from sims.cli import benchmark as benchmark_cli
from sims.cli import campaign as campaign_cli
from sims.cli import reproduce as reproduce_cli
from sims.cli import stress as stress_cli
from sims.cli import train_rl as train_rl_cli
from sims.cli import tune as tune_cli
from sims.experiments.runs import Campaign
from sims.experiments.scenarios import PRESETS
from sims.experiments.store import CampaignStore

needs_sb3 = pytest.mark.skipif(importlib.util.find_spec("stable_baselines3") is None,
                               reason="the rl extra (pip install -e .[rl]) is not installed")


ROOT = Path(__file__).resolve().parents[1]


def snapshot(folder: Path) -> dict[str, bytes]:
    """Every file under ``folder`` by its relative path, with its bytes ({} if there is no folder)."""
    if not folder.exists():
        return {}
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def user_files(folder: Path) -> dict[str, bytes]:
    """A user's own files, put into ``folder`` before a command runs there."""
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "notes").mkdir(exist_ok=True)
    (folder / "thesis.txt").write_bytes(b"chapter 1\n")
    (folder / "notes" / "n.csv").write_bytes(b"a,b\n1,2\n")
    return {"thesis.txt": b"chapter 1\n", "notes/n.csv": b"a,b\n1,2\n"}


def one_line_error(capsys, stop) -> str:
    """The one line a refused command printed on stderr (exit status 2 checked)."""
    assert stop.value.code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1, err
    return err.strip()


# ------------------------------------------------------------------------------ --overwrite: only our files
@pytest.mark.parametrize("where", ["victim", "."])
def test_reproduce_overwrite_replaces_only_the_report_and_its_figures(tmp_path, capsys, monkeypatch, where):
    victim = tmp_path / "victim"
    mine = user_files(victim)
    (victim / "report.md").write_bytes(b"an old report\n")
    (victim / "fig14-trajectory.png").write_bytes(b"an old figure")  # a --no-figures report drops it
    monkeypatch.chdir(victim if where == "." else tmp_path)
    status = reproduce_cli.main(["--no-sensitivity", "--no-controllers", "--no-figures", "--jobs", "1",
                                 "--out", where, "--overwrite"])
    assert status == 0
    assert capsys.readouterr().out.strip().splitlines()[-1] == f"report: {Path(where) / 'report.md'}"
    after = snapshot(victim)
    assert {name: after[name] for name in mine} == mine  # the user's files, byte for byte
    assert set(after) == set(mine) | {"report.md", ".acnfc-outputs.json"}
    assert after["report.md"].startswith(b"#") and b"Table 10" in after["report.md"]
    assert json.loads(after[".acnfc-outputs.json"])["files"] == ["report.md"]


def test_campaign_overwrite_keeps_a_users_files_beside_its_own(tmp_path):
    campaign = Campaign((SHORT,), runs=1)
    folder = tmp_path / "c"
    _journal(folder, campaign)
    mine = user_files(folder)
    (folder / "figures").mkdir()
    (folder / "figures" / "mine.png").write_bytes(b"my figure")
    (folder / "figures" / "rmse-paper-disturbed.png").write_bytes(b"an old figure")
    CampaignStore(folder, campaign, overwrite=True).close()
    after = snapshot(folder)
    assert {name: after[name] for name in mine} == mine and after["figures/mine.png"] == b"my figure"
    assert set(after) == {*mine, "figures/mine.png", CampaignStore.DEFINITION, CampaignStore.JOURNAL}
    assert after[CampaignStore.JOURNAL] == b""


# ------------------------------------------------------------------------------ sims.train_rl's run folder
def _old_run(folder: Path) -> dict[str, bytes]:
    """A finished training run's files beside a user's own, as bytes that no training writes."""
    user_files(folder)
    (folder / "checkpoints").mkdir()
    for name in ("policy.npz", "best_policy.npz", "runs.json", "best.json", "evaluations.jsonl", "episodes.jsonl",
                 "checkpoints/latest.zip", "checkpoints/latest-vecnormalize.pkl", "checkpoints/ppo-4096.zip"):
        (folder / name).write_bytes(b"old " + name.encode())
    return snapshot(folder)


@needs_sb3
def test_train_rl_refuses_an_existing_run_without_resume(tmp_path, capsys):
    from sims.cli.train_rl import main

    run = tmp_path / "R"
    before = _old_run(run)
    with pytest.raises(SystemExit) as stop:
        main(["--steps", "64", "--n-envs", "1", "--no-progress", "--out", str(run)])
    message = one_line_error(capsys, stop)
    assert f"--out {run} holds a training run" in message and "--resume" in message and "--overwrite" in message
    assert snapshot(run) == before


@needs_sb3
def test_train_rl_overwrite_replaces_only_the_runs_files(tmp_path, capsys):
    from sims.cli.train_rl import main

    run = tmp_path / "R"
    before = _old_run(run)
    (run / "checkpoints" / "mine.txt").write_bytes(b"kept")
    assert main(["--steps", "64", "--n-envs", "1", "--eval-every", "1000000000", "--checkpoint-every",
                 "1000000000", "--no-progress", "--out", str(run), "--overwrite"]) == 0
    assert capsys.readouterr().out.strip().splitlines()[-1].endswith(f"; policy in {run / 'policy.npz'}")
    after = snapshot(run)
    for name in ("thesis.txt", "notes/n.csv"):
        assert after[name] == before[name]
    assert after["checkpoints/mine.txt"] == b"kept"
    # The old run's files are gone (no evaluation ran: no best policy), the new run's are its own.
    assert set(after) == {"thesis.txt", "notes/n.csv", "checkpoints/mine.txt", "policy.npz", "runs.json",
                          "episodes.jsonl", "cpu_seconds.json", "training-curve.png", "checkpoints/latest.zip",
                          "checkpoints/latest-vecnormalize.pkl", "checkpoints/ppo-512.zip",
                          "checkpoints/ppo-512-vecnormalize.pkl"}
    assert all(after[name] != before[name] for name in ("policy.npz", "runs.json", "checkpoints/latest.zip"))
    assert [r["from_steps"] for r in json.loads(after["runs.json"])] == [0]


# ------------------------------------------------------------------------------ --resume with nothing to resume
_ENGINE = {
    "campaign": (campaign_cli.main, ["--runs", "1", "--duration", "0.3", "--jobs", "1", "--no-figures", "--quiet"],
                 "campaign"),
    "benchmark": (benchmark_cli.main, ["--controllers", "pid", "--trajectories", "hover", "--cells", "nominal",
                                       "--seeds", "1", "--duration", "0.3", "--jobs", "1", "--no-figure", "--quiet"],
                  "benchmark"),
    "stress": (stress_cli.main, ["--effect", "payload", "--controllers", "pid", "--seeds", "1", "--duration", "2.5",
                                 "--no-figures", "--jobs", "1", "--quiet"], "stress test"),
}


@pytest.mark.parametrize("command", sorted(_ENGINE))
@pytest.mark.parametrize("exists", [False, True])
def test_resume_of_a_folder_never_started_is_refused(tmp_path, capsys, command, exists):
    main, argv, noun = _ENGINE[command]
    out = tmp_path / "typo"
    before = user_files(out) if exists else {}
    with pytest.raises(SystemExit) as stop:
        main([*argv, "--out", str(out), "--resume"])
    message = one_line_error(capsys, stop)
    assert f"--resume: {out} holds no {noun} to resume; drop --resume to start one" in message
    assert snapshot(out) == before and out.exists() == exists


@needs_sb3
@pytest.mark.parametrize("exists", [False, True])
def test_train_rl_resume_of_a_folder_never_started_is_refused(tmp_path, capsys, exists):
    from sims.cli.train_rl import main

    out = tmp_path / "typo"
    before = user_files(out) if exists else {}
    with pytest.raises(SystemExit) as stop:
        main(["--steps", "64", "--n-envs", "1", "--no-progress", "--out", str(out), "--resume"])
    message = one_line_error(capsys, stop)
    assert f"--resume: {out} holds no training run to resume; drop --resume to start one" in message
    assert snapshot(out) == before and out.exists() == exists


def test_tune_resume_refuses_a_budget_below_the_finished_trials(tmp_path, capsys):
    from sims.cli import tune

    folder = tmp_path / "s"
    args = ["--quick", "--trials", "2", "--study", "s", "--folder", str(folder), "--no-progress", "--no-validate"]
    finished = tune.main(args)["finished_trials"]
    before = snapshot(folder)
    capsys.readouterr()
    with pytest.raises(SystemExit) as stop:
        tune.main(["--resume", *args[:2], "1", *args[3:]])
    message = one_line_error(capsys, stop)
    assert (f"--resume: study 's' has {finished} finished trials; --trials 1 cannot lower its budget below them"
            in message)
    assert snapshot(folder) == before


# ------------------------------------------------------------------------------ a damaged campaign journal
SHORT = PRESETS["paper-disturbed"].changed({"duration": 0.3})


def _journal(folder: Path, campaign: Campaign) -> list[bytes]:
    """A journal of one synthetic row per run of ``campaign`` in ``folder``; its lines."""
    store = CampaignStore(folder, campaign)
    for spec in campaign.specs():
        store.record({"run_id": spec.run_id, "status": "completed", "rmse": 0.125})
    store.close()
    return (folder / CampaignStore.JOURNAL).read_bytes().splitlines(keepends=True)


def test_a_damaged_line_in_the_middle_is_reported_and_every_row_after_it_kept(tmp_path, capsys):
    campaign = Campaign((SHORT,), runs=10)  # 20 runs
    lines = _journal(tmp_path / "c", campaign)
    assert len(lines) == 20
    journal = tmp_path / "c" / CampaignStore.JOURNAL
    journal.write_bytes(b"".join(lines[:2]) + lines[2][:30] + b"\n" + b"".join(lines[3:]))
    store = CampaignStore(tmp_path / "c", campaign, resume=True)
    store.close()
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"{journal}: line 3 is damaged" in err and "19 rows kept" in err
    assert len(store.rows) == 19
    assert [spec.run_id for spec in store.pending(campaign.specs())] == [json.loads(lines[2])["run_id"]]
    assert journal.read_bytes() == b"".join(lines[:2] + lines[3:])  # said, then rewritten without it


def test_a_damaged_tail_is_truncated_and_said_so(tmp_path, capsys):
    campaign = Campaign((SHORT,), runs=2)
    lines = _journal(tmp_path / "c", campaign)
    journal = tmp_path / "c" / CampaignStore.JOURNAL
    journal.write_bytes(b"".join(lines[:3]) + lines[3][:25])
    store = CampaignStore(tmp_path / "c", campaign, resume=True)
    store.close()
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"{journal}: line 4 was cut short" in err and "truncated" in err
    assert len(store.rows) == 3 and journal.read_bytes() == b"".join(lines[:3])


_CAMPAIGN = Campaign((SHORT,), runs=5)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_a_journal_damaged_at_a_random_byte_keeps_every_intact_row(tmp_path_factory, data):
    folder = tmp_path_factory.mktemp("c")
    lines = _journal(folder, _CAMPAIGN)
    whole = b"".join(lines)
    at = data.draw(st.integers(0, len(whole) - 1), label="byte")
    damage = data.draw(st.sampled_from(["replace", "cut", "delete"]), label="damage")
    if damage == "replace":
        damaged = whole[:at] + bytes([data.draw(st.integers(0, 255), label="value")]) + whole[at + 1:]
    elif damage == "cut":
        damaged = whole[:at]
    else:
        damaged = whole[:at] + whole[at + data.draw(st.integers(1, 40), label="length"):]
    (folder / CampaignStore.JOURNAL).write_bytes(damaged)
    kept_lines = damaged.splitlines(keepends=True)
    intact = [json.loads(line) for line in kept_lines if line in lines]
    store = CampaignStore(folder, _CAMPAIGN, resume=True)
    store.close()
    # A damaged line that still reads as some run's row cannot be told from a good one; every other intact row
    # is kept, and only the runs without one are flown again.
    readable = {}
    for line in kept_lines:
        if line not in lines:
            try:
                readable[json.loads(line)["run_id"]] = True
            except (ValueError, KeyError, TypeError):
                pass
    for row in intact:
        assert store.rows[row["run_id"]] == row or row["run_id"] in readable
    pending = {spec.run_id for spec in store.pending(_CAMPAIGN.specs())}
    assert pending == {spec.run_id for spec in _CAMPAIGN.specs()} - set(store.rows)
    assert pending.isdisjoint(row["run_id"] for row in intact)
    reread = CampaignStore(folder, _CAMPAIGN, resume=True)  # the rewritten journal reads back whole
    reread.close()
    assert reread.rows == store.rows


def test_campaign_resume_keeps_the_rows_after_a_damaged_line(tmp_path, capsys):
    out = tmp_path / "c"
    args = ["--runs", "10", "--duration", "0.3", "--jobs", "1", "--no-figures", "--quiet", "--out", str(out)]
    assert campaign_cli.main(args) == 0
    mine = user_files(out)
    journal = out / CampaignStore.JOURNAL
    lines = journal.read_bytes().splitlines(keepends=True)
    assert len(lines) == 20
    journal.write_bytes(b"".join(lines[:2]) + lines[2][:40] + b"\n" + b"".join(lines[3:]))
    capsys.readouterr()
    assert campaign_cli.main(args + ["--resume"]) == 0
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"{journal}: line 3 is damaged" in err
    after = journal.read_bytes().splitlines(keepends=True)
    assert after[:19] == lines[:2] + lines[3:]  # the 17 rows after the damaged line kept, in place
    assert len(after) == 20 and json.loads(after[19])["run_id"] == json.loads(lines[2])["run_id"]
    assert {name: data for name, data in snapshot(out).items() if name in mine} == mine


@pytest.mark.skipif(shutil.which("git") is None or not (ROOT / ".git").exists(), reason="not a git checkout")
def test_every_commands_default_output_folder_is_git_ignored():
    # A run with the defaults must not leave untracked results for `git add .` to commit. The commands whose
    # defaults are committed documents (reproduce, figures: docs/...) or committed studies (tune without
    # --quick) are left out on purpose.
    defaults = {"campaign": campaign_cli.DEFAULT_OUT, "benchmark": benchmark_cli.DEFAULT_OUT,
                "benchmark --quick": benchmark_cli.QUICK_OUT, "stress": stress_cli.DEFAULT_OUT,
                "train_rl": train_rl_cli.build_parser().get_default("out"),
                "tune --quick": tune_cli._study_of(tune_cli.parse_args(["--quick"]))[1]}
    for command, folder in defaults.items():
        probe = folder / "summary.md"  # any file the command writes there
        ignored = subprocess.run(["git", "check-ignore", "-q", str(probe)], cwd=ROOT).returncode == 0
        assert ignored, f"{command}: its default output {folder}/ is not in .gitignore"
