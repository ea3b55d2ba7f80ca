"""Nothing lost, nothing silently replaced: the output and resume policy (``sims.output.policy``) on every command
that writes, and journals that keep every intact row.

The policy: a command's existing results are refused without ``--resume`` or ``--overwrite``; ``--overwrite``
removes only the command's own files; ``--resume`` needs a run of that command; a resumed run keeps its stored
parameters and its budgets only grow. Each test checks the exit status, the one-line message and the files on
disk before and after, byte for byte.
"""

from __future__ import annotations

import importlib.util
import json
import os
import re
import shlex
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Callable

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from sims.cli import benchmark as benchmark_cli
from sims.cli import campaign as campaign_cli
from sims.cli import figures as figures_cli
from sims.cli import fly as fly_cli
from sims.cli import reproduce as reproduce_cli
from sims.cli import spiral as spiral_cli
from sims.cli import stress as stress_cli
from sims.cli import train_rl as train_rl_cli
from sims.cli import tune as tune_cli
from sims.experiments.benchmark import BENCHMARK_OUTPUTS
from sims.experiments.reproduce import REPRODUCE_OUTPUTS
from sims.experiments.runs import Campaign
from sims.experiments.scenarios import PRESETS
from sims.experiments.store import CAMPAIGN_OUTPUTS, CampaignStore, journal_line, read_journal
from sims.experiments.stress import STRESS_OUTPUTS
from sims.experiments.train_rl import TRAINING_OUTPUTS
from sims.experiments.tuning.study import TUNE_OUTPUTS
from sims.output import policy
from sims.output.policy import MANIFEST, CommandOutputs, OutputRefused

HAS_SB3 = importlib.util.find_spec("stable_baselines3") is not None
needs_sb3 = pytest.mark.skipif(not HAS_SB3, reason="the rl extra (pip install -e .[rl]) is not installed")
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


# ------------------------------------------------------------------------------ the policy module itself
TOY = CommandOutputs("toy", "toy run", fixed=("a.json", "sub/b.txt"), patterns=(r"sub/c-[0-9]+\.bin",),
                     resumable=("a.json",), budgets=(("n", "--n"),))


def test_found_lists_fixed_numbered_and_manifest_names_only(tmp_path):
    mine = user_files(tmp_path)
    (tmp_path / "sub").mkdir()
    for name in ("a.json", "sub/b.txt", "sub/c-1.bin", "sub/c-22.bin", "sub/c-x.bin", "sub/c-1.bin.bak", "b.txt"):
        (tmp_path / name).write_bytes(b"x")
    (tmp_path / "sub" / "c-3.bin").mkdir()  # a folder of the pattern's name is not a file of the command
    assert TOY.found(tmp_path) == ["a.json", "sub/b.txt", "sub/c-1.bin", "sub/c-22.bin"]
    policy.record(TOY, tmp_path, ["extra.png", "../escape", "/abs"])
    (tmp_path / "extra.png").write_bytes(b"drawn")
    assert TOY.found(tmp_path) == ["a.json", "extra.png", "sub/b.txt", "sub/c-1.bin", "sub/c-22.bin"]
    assert policy.recorded(TOY, tmp_path) == ["a.json", "extra.png", "sub/b.txt", "sub/c-1.bin", "sub/c-22.bin"]
    assert TOY.found(tmp_path / "missing") == [] and not TOY.holds(tmp_path / "missing")
    elsewhere = tmp_path.parent / f"{tmp_path.name}-elsewhere"
    elsewhere.mkdir()
    (elsewhere / "b.txt").write_bytes(b"not in the folder")
    shutil.rmtree(tmp_path / "sub")
    (tmp_path / "sub").symlink_to(elsewhere)  # sub/b.txt now names a file outside the folder: not the command's
    assert TOY.found(tmp_path) == ["a.json", "extra.png"]
    policy.clear(TOY, tmp_path)
    assert (elsewhere / "b.txt").read_bytes() == b"not in the folder"
    assert all((tmp_path / name).read_bytes() == data for name, data in mine.items())


def test_clear_removes_only_the_commands_files_and_the_folders_it_emptied(tmp_path):
    mine = user_files(tmp_path)
    (tmp_path / "sub").mkdir()
    (tmp_path / "only").mkdir()
    for name in ("a.json", "sub/b.txt", "sub/c-1.bin", "sub/mine.txt", "only/drawn.png"):
        (tmp_path / name).write_bytes(name.encode())
    other = CommandOutputs("other", "other run", fixed=("o.txt",))
    (tmp_path / "o.txt").write_bytes(b"the other command's")
    policy.record(other, tmp_path)
    policy.record(TOY, tmp_path, ["only/drawn.png"])
    removed = policy.clear(TOY, tmp_path)
    assert removed == ["a.json", "only/drawn.png", "sub/b.txt", "sub/c-1.bin"]
    after = snapshot(tmp_path)
    assert set(after) == {*mine, "sub/mine.txt", "o.txt", MANIFEST}
    assert {name: after[name] for name in mine} == mine and after["sub/mine.txt"] == b"sub/mine.txt"
    assert not (tmp_path / "only").exists() and (tmp_path / "sub").is_dir()  # emptied: gone; the user's: kept
    assert json.loads(after[MANIFEST]) == {"commands": {"other": ["o.txt"]}}
    policy.clear(other, tmp_path)
    assert not (tmp_path / MANIFEST).exists() and set(snapshot(tmp_path)) == {*mine, "sub/mine.txt"}


def test_an_earlier_releases_manifest_is_sims_reproduces(tmp_path):
    (tmp_path / MANIFEST).write_text(json.dumps({"files": ["report.md", "fig-a.png", "../x"]}))
    assert policy.recorded(REPRODUCE_OUTPUTS, tmp_path) == ["report.md", "fig-a.png"]
    assert policy.recorded(CAMPAIGN_OUTPUTS, tmp_path) == []
    for bad in ("[1, 2]", "not json", '{"commands": [1]}', '{"commands": {"sims.reproduce": "report.md"}}'):
        (tmp_path / MANIFEST).write_text(bad)
        assert policy.recorded(REPRODUCE_OUTPUTS, tmp_path) == []


def test_check_folder_says_what_is_wrong_in_one_line(tmp_path):
    (tmp_path / "file").write_text("x")
    cases = [
        (dict(folder=tmp_path / "d", resume=True, overwrite=True), "--resume and --overwrite exclude each other"),
        (dict(folder=tmp_path / "file"), f"--out {tmp_path / 'file'} is a file, not a folder"),
        (dict(folder=tmp_path / "file" / "d"), f"--out {tmp_path / 'file' / 'd'}: {tmp_path / 'file'} is a file"),
        (dict(folder=Path("/proc/x/y")), "--out /proc/x/y: cannot write in /proc"),
        (dict(folder=tmp_path / "new", resume=True), f"--resume: {tmp_path / 'new'} holds no toy run to resume; "
                                                      f"drop --resume to start one"),
    ]
    for kwargs, message in cases:
        with pytest.raises(OutputRefused) as refused:
            policy.check_folder(TOY, **kwargs)
        assert str(refused.value).startswith(message) and "\n" not in str(refused.value)
    policy.check_folder(TOY, tmp_path / "a" / "b" / "c")  # missing parents: created by the command
    (tmp_path / "run").mkdir()
    (tmp_path / "run" / "a.json").write_text("{}")
    with pytest.raises(OutputRefused, match=r"holds a toy run \(a\.json\); pass --resume to continue it, "
                                            r"--overwrite to replace it, or choose another --out$"):
        policy.check_folder(TOY, tmp_path / "run")
    policy.check_folder(TOY, tmp_path / "run", resume=True)
    policy.check_folder(TOY, tmp_path / "run", overwrite=True)
    no_overwrite = CommandOutputs("t", "study", fixed=("a.json",), resumable=("a.json",), flag="--folder",
                                  overwrite=False)
    with pytest.raises(OutputRefused, match=r"pass --resume to continue it, or choose another --folder$"):
        policy.check_folder(no_overwrite, tmp_path / "run")
    assert not (tmp_path / "a").exists() and not (tmp_path / "new").exists()


def test_check_resumed_compares_every_parameter_and_budgets_only_grow(tmp_path):
    stored = {"seed": 1, "cells": ["a", "b"], "n": 10}
    assert policy.check_resumed(TOY, tmp_path, stored, {"seed": 1, "cells": ("a", "b"), "n": 10})["n"] == 10
    assert policy.check_resumed(TOY, tmp_path, stored, {"seed": 1, "cells": ["a", "b"], "n": 12})["n"] == 12
    assert policy.check_resumed(TOY, tmp_path, {"seed": 1, "cells": ["a", "b"]},  # an earlier release's: no n
                                {"seed": 1, "cells": ["a", "b"], "n": 3})["n"] == 3
    with pytest.raises(OutputRefused, match=r"holds a different toy run \(seed: 1 there, 2 here\)"):
        policy.check_resumed(TOY, tmp_path, stored, {"seed": 2, "cells": ["a", "b"], "n": 10})
    with pytest.raises(OutputRefused, match=r"\(cells: \[\"a\", \"b\"\] there, null here\)"):
        policy.check_resumed(TOY, tmp_path, stored, {"seed": 1, "n": 10})
    with pytest.raises(OutputRefused, match=rf"^--resume: {tmp_path} holds a toy run with n = 10; --n 9 cannot "
                                            r"lower it \(budgets only grow: drop --n, or pass 10 or more\)$"):
        policy.check_resumed(TOY, tmp_path, stored, {"seed": 1, "cells": ["a", "b"], "n": 9})
    with pytest.raises(OutputRefused, match=r"--n 9 cannot lower it"):  # the budget is said first
        policy.check_resumed(TOY, tmp_path, stored, {"seed": 2, "n": 9})


# ------------------------------------------------------------------------------ every command that writes a folder
#: Per command: its main, a tiny run's arguments into FOLDER, its outputs, and whether it has --resume and
#: --overwrite. sims.train_rl needs Stable-Baselines3; sims.tune has no --overwrite (its study may live in a
#: shared database: a new study is named instead).
FOLDER_COMMANDS: dict[str, tuple[Callable, Callable[[Path], list[str]], CommandOutputs]] = {
    "campaign": (campaign_cli.main, lambda d: ["--runs", "1", "--duration", "0.3", "--jobs", "1", "--no-figures",
                                               "--quiet", "--out", str(d)], CAMPAIGN_OUTPUTS),
    "benchmark": (benchmark_cli.main, lambda d: ["--controllers", "pid", "--trajectories", "hover", "--cells",
                                                 "nominal", "--seeds", "1", "--duration", "0.3", "--jobs", "1",
                                                 "--no-figure", "--quiet", "--out", str(d)], BENCHMARK_OUTPUTS),
    "stress": (stress_cli.main, lambda d: ["--effect", "payload", "--controllers", "pid", "--seeds", "1",
                                           "--duration", "2.5", "--no-figures", "--jobs", "1", "--quiet",
                                           "--out", str(d)], STRESS_OUTPUTS),
    "reproduce": (reproduce_cli.main, lambda d: ["--no-sensitivity", "--no-controllers", "--no-figures", "--jobs",
                                                 "1", "--quiet", "--out", str(d)], REPRODUCE_OUTPUTS),
    "train_rl": (train_rl_cli.main, lambda d: ["--steps", "64", "--n-envs", "1", "--eval-every", "1000000000",
                                               "--checkpoint-every", "1000000000", "--no-progress", "--out", str(d)],
                 TRAINING_OUTPUTS),
    "tune": (tune_cli.main, lambda d: ["--quick", "--trials", "1", "--study", "s", "--folder", str(d),
                                       "--no-progress", "--no-validate"], TUNE_OUTPUTS),
}


def _command(name: str):
    if name == "train_rl" and not HAS_SB3:
        pytest.skip("the rl extra (pip install -e .[rl]) is not installed")
    return FOLDER_COMMANDS[name]


def _old_results(folder: Path, outputs: CommandOutputs) -> dict[str, bytes]:
    """Every fixed file of ``outputs`` in ``folder``, as bytes no run writes."""
    old = {}
    for name in outputs.fixed:
        (folder / name).parent.mkdir(parents=True, exist_ok=True)
        # the set marker as a development benchmark wrote it (a folder of the other set is refused to this one)
        data = b'{"set": "dev", "digest": "old"}' if name == "benchmark-set.json" else b"old " + name.encode()
        (folder / name).write_bytes(data)
        old[name] = data
    return old


@pytest.mark.parametrize("name", sorted(FOLDER_COMMANDS))
def test_a_folder_holding_the_commands_results_is_refused(tmp_path, capsys, name):
    main, argv, outputs = _command(name)
    folder = tmp_path / "out"
    user_files(folder)
    marker = outputs.resumable[0] if outputs.resumable else outputs.fixed[0]
    (folder / marker).parent.mkdir(parents=True, exist_ok=True)
    (folder / marker).write_bytes(b"an old result")
    before = snapshot(folder)
    with pytest.raises(SystemExit) as stop:
        main(argv(folder))
    message = one_line_error(capsys, stop)
    assert f"{outputs.flag} {folder} holds a {outputs.noun} ({marker}" in message, message
    assert ("--overwrite to replace it" in message) == outputs.overwrite
    assert ("--resume" in message) == bool(outputs.resumable)
    assert snapshot(folder) == before


@pytest.mark.parametrize("name", sorted(n for n, (_, _, o) in FOLDER_COMMANDS.items() if o.overwrite))
def test_overwrite_removes_only_the_commands_files(tmp_path, capsys, name):
    main, argv, outputs = _command(name)
    folder = tmp_path / "out"
    mine = user_files(folder)
    old = _old_results(folder, outputs)
    for pattern_file in ("checkpoints/ppo-7.zip", "rounds/00/runs.jsonl", "figures/rmse-old.png"):
        if any(re.fullmatch(pattern, pattern_file) for pattern in outputs.patterns):
            (folder / pattern_file).parent.mkdir(parents=True, exist_ok=True)
            (folder / pattern_file).write_bytes(b"old numbered")
            old[pattern_file] = b"old numbered"
    (folder / "figures").mkdir(exist_ok=True)
    (folder / "figures" / "mine.png").write_bytes(b"my figure")  # beside a campaign's figures: the user's
    mine["figures/mine.png"] = b"my figure"
    (folder / "checkpoints").mkdir(exist_ok=True)
    (folder / "checkpoints" / "mine.txt").write_bytes(b"my checkpoint notes")
    mine["checkpoints/mine.txt"] = b"my checkpoint notes"
    result = main([*argv(folder), "--overwrite"])
    assert result == 0
    after = snapshot(folder)
    assert {n: after.get(n) for n in mine} == mine  # the user's files, byte for byte
    assert all(after.get(n) != data for n, data in old.items())  # every old result replaced or gone
    ours = set(after) - set(mine) - {MANIFEST}
    assert ours and ours <= set(outputs.found(folder))  # what is left besides the user's is the command's own
    listed = json.loads(after[MANIFEST])["commands"][outputs.command]
    assert set(listed) == set(outputs.found(folder)) - {MANIFEST}


@pytest.mark.parametrize("name", sorted(FOLDER_COMMANDS))
@pytest.mark.parametrize("exists", [False, True])
def test_resume_of_a_folder_that_holds_no_run_is_refused(tmp_path, capsys, name, exists):
    main, argv, outputs = _command(name)
    folder = tmp_path / "typo"
    before = user_files(folder) if exists else {}
    if exists:  # another command's results are not this one's run either
        other = REPRODUCE_OUTPUTS if outputs is not REPRODUCE_OUTPUTS else CAMPAIGN_OUTPUTS
        (folder / other.fixed[0]).write_bytes(b"another command's")
        policy.record(other, folder)
        before = snapshot(folder)
    with pytest.raises(SystemExit) as stop:
        main([*argv(folder), "--resume"])
    message = one_line_error(capsys, stop)
    if outputs.resumable:
        assert f"--resume: {folder} holds no {outputs.noun} to resume; drop --resume to start one" in message
    else:  # a report is one run: no --resume at all
        assert "unrecognized arguments: --resume" in message
    assert snapshot(folder) == before and folder.exists() == exists


@pytest.mark.parametrize("name", sorted(n for n, (_, _, o) in FOLDER_COMMANDS.items() if o.overwrite and o.resumable))
def test_resume_and_overwrite_together_are_refused(tmp_path, capsys, name):
    main, argv, outputs = _command(name)
    folder = tmp_path / "out"
    before = user_files(folder)
    with pytest.raises(SystemExit) as stop:
        main([*argv(folder), "--resume", "--overwrite"])
    assert "--resume and --overwrite exclude each other" in one_line_error(capsys, stop)
    assert snapshot(folder) == before


@pytest.mark.parametrize("name", ["campaign", "stress"])
def test_parents_of_the_folder_are_created(tmp_path, capsys, name):
    main, argv, outputs = _command(name)
    folder = tmp_path / "a" / "b" / "out"
    assert main(argv(folder)) == 0
    assert outputs.holds(folder)


# ------------------------------------------------------------------------------ a resumed run is the stored run
def test_campaign_resume_keeps_its_parameters_and_its_runs_only_grow(tmp_path, capsys):
    folder = tmp_path / "c"
    main, argv, _ = FOLDER_COMMANDS["campaign"]
    args = [a if a != "1" else "2" for a in argv(folder)[:2]] + argv(folder)[2:]  # --runs 2
    assert main(args) == 0
    before = snapshot(folder)
    capsys.readouterr()
    for extra, message in ((["--runs", "1"], f"--resume: {folder} holds a campaign with runs = 2; --runs 1 cannot "
                                             f"lower it (budgets only grow: drop --runs, or pass 2 or more)"),
                           (["--campaign-seed", "5"], f"--resume: {folder} holds a different campaign "
                                                      f"(campaign_seed: 0 there, 5 here)")):
        with pytest.raises(SystemExit) as stop:
            main([*args, *extra, "--resume"])
        assert message in one_line_error(capsys, stop)
        assert snapshot(folder) == before
    assert main([*args, "--runs", "3", "--resume"]) == 0  # a larger budget extends it
    assert len(read_journal((folder / CampaignStore.JOURNAL).read_bytes()).rows) == 6


def test_benchmark_resume_refuses_fewer_seeds(tmp_path, capsys):
    folder = tmp_path / "b"
    main, argv, _ = FOLDER_COMMANDS["benchmark"]
    args = argv(folder)
    args[args.index("--seeds") + 1] = "2"
    assert main(args) == 0
    before = snapshot(folder)
    capsys.readouterr()
    args[args.index("--seeds") + 1] = "1"
    with pytest.raises(SystemExit) as stop:
        main([*args, "--resume"])
    assert (f"--resume: {folder} holds a benchmark with runs = 2; --seeds 1 cannot lower it"
            in one_line_error(capsys, stop))
    assert snapshot(folder) == before


def test_stress_resume_refuses_other_seeds(tmp_path, capsys):
    folder = tmp_path / "s"
    main, argv, _ = FOLDER_COMMANDS["stress"]
    assert main(argv(folder)) == 0
    before = snapshot(folder)
    capsys.readouterr()
    args = argv(folder)
    args[args.index("--seeds") + 1] = "2"
    with pytest.raises(SystemExit) as stop:
        main([*args, "--resume"])
    assert f"--resume: {folder} holds a different stress test (seeds: 1 there, 2 here)" in one_line_error(capsys, stop)
    assert snapshot(folder) == before


def test_tune_resume_refuses_a_budget_below_the_stored_one(tmp_path, capsys):
    folder = tmp_path / "s"
    args = ["--quick", "--trials", "2", "--study", "s", "--folder", str(folder), "--no-progress", "--no-validate"]
    assert tune_cli.main(args)["finished_trials"] == 2
    assert tune_cli.main(["--resume", *args[:2], "3", *args[3:]])["finished_trials"] == 3  # grows: fine
    before = snapshot(folder)
    capsys.readouterr()
    # 3 finished trials, a budget of 3: --trials 2 would lower the budget (it was accepted down to the finished
    # count before; budgets only grow now, as every command's)
    for trials in ("2", "1"):
        with pytest.raises(SystemExit) as stop:
            tune_cli.main(["--resume", *args[:2], trials, *args[3:]])
        assert (f"--resume: study 's' has a budget of 3 trials; --trials {trials} cannot lower it (budgets only "
                f"grow: drop --trials, or pass 3 or more)") in one_line_error(capsys, stop)
        assert snapshot(folder) == before


def test_tune_refuses_a_new_study_in_a_folder_holding_another(tmp_path, capsys):
    folder = tmp_path / "s"
    args = ["--quick", "--trials", "1", "--folder", str(folder), "--no-progress", "--no-validate"]
    tune_cli.main([*args, "--study", "first"])
    before = snapshot(folder)
    capsys.readouterr()
    with pytest.raises(SystemExit) as stop:  # it would replace first's critic.toml, trials and timing
        tune_cli.main([*args, "--study", "second"])
    message = one_line_error(capsys, stop)
    assert f"--folder {folder} holds a tuning study (" in message and "choose another --folder" in message
    assert snapshot(folder) == before


def test_tune_with_storage_resumes_from_its_folder_or_another(tmp_path):
    # A study in --storage is continued by any worker: from the folder it was started in, or from a machine's
    # own empty folder; the folder policy does not stand in the way of --resume there.
    url = f"sqlite:///{tmp_path / 'shared.db'}"
    args = ["--quick", "--study", "s", "--storage", url, "--no-progress", "--no-validate"]
    assert tune_cli.main([*args, "--trials", "1", "--folder", str(tmp_path / "here")])["finished_trials"] == 1
    assert tune_cli.main([*args, "--trials", "2", "--folder", str(tmp_path / "here"),
                          "--resume"])["finished_trials"] == 2
    assert tune_cli.main([*args, "--trials", "3", "--folder", str(tmp_path / "elsewhere"),
                          "--resume"])["finished_trials"] == 3
    assert TUNE_OUTPUTS.holds(tmp_path / "elsewhere")


# ------------------------------------------------------------------------------ commands that write one file
def _fly(path: Path) -> list[str]:
    return ["--trajectory", "hover", "--duration", "0.2", "--recording", str(path), "--quiet"]


def _spiral(path: Path) -> list[str]:
    return ["--duration", "0.2", "--recording", str(path), "--quiet"]


def _figures(path: Path) -> list[str]:
    return ["--only", "fig07_network_mfs_psi", "--dpi", "20", "--out", str(path.parent)]


FILE_COMMANDS = {"fly": (fly_cli.main, _fly, "x.rrd"), "spiral": (spiral_cli.main, _spiral, "x.rrd"),
                 "figures": (figures_cli.main, _figures, None)}


def _target(name: str, folder: Path) -> Path:
    if FILE_COMMANDS[name][2] is not None:
        return folder / FILE_COMMANDS[name][2]
    from sims.output.figures import DOC_FIGURES

    return folder / DOC_FIGURES["fig07_network_mfs_psi"].filename


@pytest.mark.parametrize("name", sorted(FILE_COMMANDS))
def test_file_commands_refuse_an_existing_file_and_overwrite_only_it(tmp_path, capsys, name):
    main, argv, _ = FILE_COMMANDS[name]
    folder = tmp_path / "out"
    mine = user_files(folder)
    target = _target(name, folder)
    target.write_bytes(b"an old result")
    before = snapshot(folder)
    with pytest.raises(SystemExit) as stop:
        main(argv(target))
    message = one_line_error(capsys, stop)
    assert str(target) in message and "exists" in message and "--overwrite" in message
    assert snapshot(folder) == before
    assert main([*argv(target), "--overwrite"]) in (0, None)
    after = snapshot(folder)
    assert {n: after[n] for n in mine} == mine and after[str(target.relative_to(folder))] != b"an old result"
    assert set(after) == set(before)  # nothing else written beside the one file


# ------------------------------------------------------------------------------ the docs generators
def _effort(folder: Path) -> list[str]:
    return ["--no-windows", "--studies", str(folder / "no-studies"), "--out", str(folder / "page.md")]


def _adaptive(folder: Path) -> list[str]:
    return ["--seeds", "0", "--json", str(folder / "rows.json")]  # no flight: the rows file alone


def _tuning_report(folder: Path) -> list[str]:  # refused before its study folders are read
    return ["--fuzzy", str(folder / "f"), "--pd", str(folder / "p"), "--out", str(folder / "page.md")]


def _fit_report(folder: Path) -> list[str]:
    return ["--folder", str(folder / "f"), "--out", str(folder / "page.md"), "--no-guard"]


def _stress_all(folder: Path) -> list[str]:
    return ["--effects", "payload", "--out", str(folder / "stress"), "--images", str(folder)]


def _main_of(module: str) -> Callable:
    return importlib.import_module(module).main


#: name: (its main, its arguments writing into a folder, the files a user may already have there (relative), and
#: whether a run is cheap enough to test --overwrite and the replacement of its own output). The policy
#: (``policy.check_generated``): a generator replaces its own earlier output (listed in the folder's manifest,
#: or committed in its default docs/ folder) and refuses any other existing file without --overwrite.
GENERATORS: dict[str, tuple[Callable[[], Callable], Callable[[Path], list[str]], list[str], bool]] = {
    "tuning.effort": (lambda: _main_of("sims.experiments.tuning.effort"), _effort, ["page.md"], True),
    "reports.adaptive": (lambda: _main_of("sims.experiments.reports.adaptive"), _adaptive, ["rows.json"], True),
    "tuning.report": (lambda: _main_of("sims.experiments.tuning.report"), _tuning_report,
                      ["page.md", "tuning/history.png", "tuning/validation.parquet"], False),
    "fit-report": (lambda: reproduce_cli.main, lambda d: ["fit-report", *_fit_report(d)],
                   ["page.md", "images/reproduction-fit.png"], False),
    "reports.stress_all": (lambda: _main_of("sims.experiments.reports.stress_all"), _stress_all,
                           ["stress-payload.png"], False),
}


def _one_line_refusal(capsys, stop) -> str:
    """Like ``one_line_error``, for a parser's own exit (``parser.exit(2, line)``) or its ``error``."""
    assert stop.value.code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1, err
    return err.strip()


@pytest.mark.parametrize("name", sorted(GENERATORS))
@pytest.mark.parametrize("which", [0, -1])
def test_a_generator_refuses_to_replace_a_file_it_did_not_write(tmp_path, capsys, name, which):
    main, argv, theirs, _ = GENERATORS[name]
    folder = tmp_path / "out"
    mine = user_files(folder)
    target = folder / theirs[which]
    target.parent.mkdir(parents=True, exist_ok=True)
    target.write_bytes(b"my own page")
    before = snapshot(folder)
    with pytest.raises(SystemExit) as stop:
        main()(argv(folder))
    message = _one_line_refusal(capsys, stop)
    assert f"{target} exists and was not written by" in message and "--overwrite" in message, message
    assert snapshot(folder) == before and {n: before[n] for n in mine} == mine


@pytest.mark.parametrize("name", sorted(n for n, g in GENERATORS.items() if g[3]))
def test_a_generator_replaces_its_own_output_and_with_overwrite_only_the_files_it_writes(tmp_path, capsys, name):
    main, argv, theirs, _ = GENERATORS[name]
    folder = tmp_path / "out"
    mine = user_files(folder)
    (folder / theirs[0]).write_bytes(b"my own page")
    assert main()([*argv(folder), "--overwrite"]) in (0, None)
    after = snapshot(folder)
    assert after[theirs[0]] != b"my own page" and {n: after[n] for n in mine} == mine
    assert set(after) == set(mine) | {theirs[0], MANIFEST}  # nothing else written beside it
    (folder / theirs[0]).write_bytes(b"stale generated page")  # its own output, as an older release wrote it
    capsys.readouterr()
    assert main()(argv(folder)) in (0, None)  # listed in the manifest as its own: replaced without --overwrite
    assert (folder / theirs[0]).read_bytes() != b"stale generated page"
    assert {n: snapshot(folder)[n] for n in mine} == mine


def test_a_generator_replaces_its_committed_pages_in_docs_without_overwrite(tmp_path):
    # In its default folder a generator's declared names are its own (the committed pages carry no manifest);
    # the same name anywhere else is not.
    from sims.experiments.tuning import effort

    page = effort.DOC_PATH
    policy.check_generated(effort.EFFORT_OUTPUTS, page.parent, [page.name], overwrite=False,
                           default_folders=(page.parent,))
    (tmp_path / page.name).write_bytes(b"a user's file of that name")
    with pytest.raises(OutputRefused, match="was not written by"):
        policy.check_generated(effort.EFFORT_OUTPUTS, tmp_path, [page.name], overwrite=False,
                               default_folders=(page.parent,))


def test_the_faults_report_refuses_a_folder_holding_another_campaign(tmp_path, capsys):
    from sims.experiments.reports import faults

    folder = tmp_path / "out"
    folder.mkdir()
    (folder / "campaign.json").write_text(json.dumps({"runs": 1, "scenarios": ["another"]}))
    before = snapshot(folder)
    with pytest.raises(SystemExit) as stop:
        faults.main(["--seeds", "1", "--duration", "0.3", "--jobs", "1", "--out", str(folder)])
    assert "holds a different campaign" in _one_line_refusal(capsys, stop)
    assert snapshot(folder) == before


# ------------------------------------------------------------------------------ sims.train_rl (case 10)
TINY_TRAINING = ["--n-envs", "2", "--eval-every", "1000000000", "--checkpoint-every", "256", "--no-progress"]


@needs_sb3
@pytest.mark.parametrize("argv, message", [
    (["--seed", "-1"], "--seed: must be a whole number from 0 to 4294967039"),
    (["--seed", "4294967296"], "--seed: must be a whole number from 0 to 4294967039"),
    (["--seed", "x"], "--seed: not a whole number: 'x'"),
    (["--out", "FILE"], "--out FILE is a file, not a folder"),
    (["--out", "FILE/run"], "--out FILE/run: FILE is a file, not a folder"),
    (["--out", "/proc/x"], "--out /proc/x: cannot write in /proc"),
    (["--export", "."], "--export path . is a directory"),
    (["--export", "/proc/x/p.npz"], "--export folder /proc/x does not exist"),
    (["--export", "/proc/p.npz"], "cannot write --export /proc/p.npz"),
    (["--export", "FILE"], "--export FILE exists; pass --overwrite to replace it"),
    (["--export", "R/policy.npz"], "is the run's own policy.npz"),
])
def test_train_rl_refuses_before_training(tmp_path, capsys, monkeypatch, argv, message):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "FILE").write_bytes(b"a user's file")
    before = snapshot(tmp_path)
    with pytest.raises(SystemExit) as stop:
        train_rl_cli.main(["--steps", "64", *TINY_TRAINING, "--out", "R", *argv])
    assert message in one_line_error(capsys, stop)
    assert snapshot(tmp_path) == before and not (tmp_path / "R").exists()


@needs_sb3
def test_train_rl_resume_keeps_seed_and_environments_and_steps_only_grow(tmp_path, capsys):
    run = tmp_path / "R"
    args = ["--steps", "512", *TINY_TRAINING, "--seed", "3", "--out", str(run)]
    assert train_rl_cli.main(args) == 0
    (run / "thesis.txt").write_bytes(b"a user's file")
    assert json.loads((run / "training.json").read_text()) == {"seed": 3, "n_envs": 2, "steps": 512}
    before = snapshot(run)
    capsys.readouterr()
    for change, message in (
            (["--seed", "4"], f"--resume: {run} holds a different training run (seed: 3 there, 4 here)"),
            (["--n-envs", "1"], f"--resume: {run} holds a different training run (n_envs: 2 there, 1 here)"),
            (["--steps", "256"], f"--resume: {run} holds a training run with steps = 512; --steps 256 cannot lower "
                                 f"it (budgets only grow: drop --steps, or pass 512 or more)"),
            (["--export", str(run / "thesis.txt")], f"--export {run / 'thesis.txt'} exists; a resumed run exports to "
                                                    f"a new file")):
        with pytest.raises(SystemExit) as stop:
            train_rl_cli.main([*args, *change, "--resume"])
        assert message in one_line_error(capsys, stop)
        assert snapshot(run) == before
    # A run of an earlier release has no training.json: its seed and environments are read from the checkpoint.
    (run / "training.json").unlink()
    before = snapshot(run)
    for change, message in ((["--seed", "4"], "(seed: 3 there, 4 here)"),
                            (["--n-envs", "1"], "(n_envs: 2 there, 1 here)")):
        with pytest.raises(SystemExit) as stop:
            train_rl_cli.main([*args, *change, "--resume"])
        assert message in one_line_error(capsys, stop)
        assert snapshot(run) == before


@pytest.mark.long
@needs_sb3
def test_train_rl_ctrl_c_saves_and_says_how_to_resume(tmp_path):
    run = tmp_path / "R"
    args = ["--steps", "200000", *TINY_TRAINING, "--seed", "1", "--out", str(run)]
    env = dict(os.environ, MUJOCO_GL="disable", PYTHONPATH=str(ROOT))
    process = subprocess.Popen([sys.executable, "-m", "sims.train_rl", *args], stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True, env=env, cwd=tmp_path,
                               preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    deadline = time.monotonic() + 60
    while not (run / "checkpoints" / "ppo-256.zip").exists():  # training has begun: the first checkpoint
        assert process.poll() is None and time.monotonic() < deadline, process.communicate()
        time.sleep(0.05)
    process.send_signal(signal.SIGINT)
    out, err = process.communicate(timeout=60)
    assert process.returncode == 130, err
    assert "Traceback" not in err and err.count("\n") == 1, err
    steps = int(err.split("interrupted at ")[1].split(" ")[0])
    assert 256 <= steps < 200000
    resume = train_rl_cli.resume_command(args)
    assert err.strip() == (f"python -m sims.train_rl: interrupted at {steps} of 200000 steps; saved "
                           f"{run / 'checkpoints' / 'latest.zip'} and {run / 'policy.npz'}; continue with: {resume}")
    files = snapshot(run)
    assert {"policy.npz", "checkpoints/latest.zip", "checkpoints/latest-vecnormalize.pkl",
            f"checkpoints/ppo-{steps}.zip", "training.json"} <= set(files)
    assert json.loads(files["cpu_seconds.json"])["steps"] == steps
    assert resume.endswith(" --resume") and "--overwrite" not in resume


def _interrupt_when(path: Path) -> threading.Thread:
    """A thread sending this process SIGINT (as Ctrl-C does) once ``path`` exists (at most 60 s)."""
    def watch() -> None:
        deadline = time.monotonic() + 60
        while not path.exists() and time.monotonic() < deadline:
            time.sleep(0.02)
        os.kill(os.getpid(), signal.SIGINT)

    thread = threading.Thread(target=watch, daemon=True)
    thread.start()
    return thread


@needs_sb3
def test_train_rl_resumes_with_the_command_an_interrupt_printed(tmp_path, capsys):
    run = tmp_path / "R"
    args = ["--steps", "200000", *TINY_TRAINING, "--seed", "1", "--out", str(run)]
    _interrupt_when(run / "checkpoints" / "ppo-256.zip")
    assert train_rl_cli.main(args) == 130
    err = capsys.readouterr().err
    steps = int(err.split("interrupted at ")[1].split(" ")[0])
    resume = shlex.split(err.strip().split("continue with: ")[1])
    assert resume[:3] == ["python", "-m", "sims.train_rl"] and resume[3:] == [*args, "--resume"]
    first = snapshot(run)
    # The command it printed continues that run: PPO's step count goes on from where it stopped (its next
    # checkpoint, 256 steps on, is written), and the run's record says so; Ctrl-C ends it the same way.
    following = (steps // 256 + 1) * 256
    _interrupt_when(run / "checkpoints" / f"ppo-{following}.zip")
    assert train_rl_cli.main(resume[3:]) == 130
    assert f"of 200000 steps; saved {run / 'checkpoints' / 'latest.zip'}" in capsys.readouterr().err
    assert [r["from_steps"] for r in json.loads((run / "runs.json").read_text())] == [0, steps]
    assert json.loads((run / "cpu_seconds.json").read_text())["steps"] > following
    assert (run / "checkpoints" / "ppo-256.zip").read_bytes() == first["checkpoints/ppo-256.zip"]  # kept as it was


@needs_sb3
def test_train_rl_overwrite_replaces_only_the_runs_files(tmp_path, capsys):
    run = tmp_path / "R"
    user_files(run)
    (run / "checkpoints").mkdir()
    old = {}
    for name in ("policy.npz", "best_policy.npz", "runs.json", "best.json", "evaluations.jsonl", "episodes.jsonl",
                 "checkpoints/latest.zip", "checkpoints/latest-vecnormalize.pkl", "checkpoints/ppo-4096.zip"):
        (run / name).write_bytes(b"old " + name.encode())
        old[name] = b"old " + name.encode()
    (run / "checkpoints" / "mine.txt").write_bytes(b"kept")
    before = snapshot(run)
    assert train_rl_cli.main(["--steps", "64", "--n-envs", "1", "--eval-every", "1000000000", "--checkpoint-every",
                              "1000000000", "--no-progress", "--out", str(run), "--overwrite"]) == 0
    assert capsys.readouterr().out.strip().splitlines()[-1].endswith(f"; policy in {run / 'policy.npz'}")
    after = snapshot(run)
    for name in ("thesis.txt", "notes/n.csv", "checkpoints/mine.txt"):
        assert after[name] == before[name]
    # The old run's files are gone (no evaluation ran: no best policy), the new run's are its own.
    assert set(after) == {"thesis.txt", "notes/n.csv", "checkpoints/mine.txt", "policy.npz", "runs.json",
                          "training.json", "episodes.jsonl", "cpu_seconds.json", "training-curve.png",
                          "checkpoints/latest.zip", "checkpoints/latest-vecnormalize.pkl", "checkpoints/ppo-512.zip",
                          "checkpoints/ppo-512-vecnormalize.pkl", MANIFEST}
    assert all(after[name] != before[name] for name in ("policy.npz", "runs.json", "checkpoints/latest.zip"))
    assert [r["from_steps"] for r in json.loads(after["runs.json"])] == [0]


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
    assert set(after) == set(mine) | {"report.md", MANIFEST}
    assert after["report.md"].startswith(b"#") and b"Table 10" in after["report.md"]
    assert json.loads(after[MANIFEST]) == {"commands": {"sims.reproduce": ["report.md"]}}


# ------------------------------------------------------------------------------ journals that cannot lose rows
SHORT = PRESETS["paper-disturbed"].changed({"duration": 0.3})


def _journal(folder: Path, campaign: Campaign) -> list[bytes]:
    """A journal of one synthetic row per run of ``campaign`` in ``folder``; its lines."""
    store = CampaignStore(folder, campaign)
    for spec in campaign.specs():
        store.record({"run_id": spec.run_id, "status": "completed", "rmse": 0.125})
    store.close()
    return (folder / CampaignStore.JOURNAL).read_bytes().splitlines(keepends=True)


def test_a_journal_line_is_json_with_its_checksum_last():
    line = journal_line({"run_id": "a|b|0", "status": "completed", "rmse": float("nan")})
    assert line.startswith('{"run_id": "a|b|0", "status": "completed", "rmse": NaN,"crc32":"') and line.endswith('"}\n')
    assert set(json.loads(line)) == {"run_id", "status", "rmse", "crc32"}  # other readers still read JSON
    read = read_journal(line.encode())
    assert read.damaged == [] and read.cut is None and read.legacy == 0
    assert read.rows[0]["status"] == "completed" and "crc32" not in read.rows[0]


def test_a_damaged_line_that_still_reads_as_a_row_is_found(tmp_path, capsys):
    campaign = Campaign((SHORT,), runs=10)  # 20 runs
    lines = _journal(tmp_path / "c", campaign)
    journal = tmp_path / "c" / CampaignStore.JOURNAL
    changed = lines[4].replace(b"0.125", b"0.126")  # still a JSON row: only its checksum tells
    assert json.loads(changed)["rmse"] == 0.126
    journal.write_bytes(b"".join(lines[:4]) + changed + b"".join(lines[5:]))
    store = CampaignStore(tmp_path / "c", campaign, resume=True)
    store.close()
    err = capsys.readouterr().err
    assert err == f"{journal}: line 5 is damaged (dropped, flown again); 19 rows kept\n"
    assert [spec.run_id for spec in store.pending(campaign.specs())] == [json.loads(lines[4])["run_id"]]
    assert journal.read_bytes() == b"".join(lines[:4] + lines[5:])  # said, then rewritten without it


def test_a_damaged_line_in_the_middle_is_reported_and_every_row_after_it_kept(tmp_path, capsys):
    campaign = Campaign((SHORT,), runs=10)
    lines = _journal(tmp_path / "c", campaign)
    journal = tmp_path / "c" / CampaignStore.JOURNAL
    journal.write_bytes(b"".join(lines[:2]) + lines[2][:30] + b"\n" + b"".join(lines[3:]))
    store = CampaignStore(tmp_path / "c", campaign, resume=True)
    store.close()
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"{journal}: line 3 is damaged" in err and "19 rows kept" in err
    assert len(store.rows) == 19
    assert [spec.run_id for spec in store.pending(campaign.specs())] == [json.loads(lines[2])["run_id"]]
    assert journal.read_bytes() == b"".join(lines[:2] + lines[3:])


def test_a_damaged_tail_is_truncated_and_said_so(tmp_path, capsys):
    campaign = Campaign((SHORT,), runs=2)
    lines = _journal(tmp_path / "c", campaign)
    journal = tmp_path / "c" / CampaignStore.JOURNAL
    journal.write_bytes(b"".join(lines[:3]) + lines[3][:25])
    store = CampaignStore(tmp_path / "c", campaign, resume=True)
    store.close()
    err = capsys.readouterr().err
    assert err == f"{journal}: line 4 was cut short (truncated, flown again); 3 rows kept\n"
    assert len(store.rows) == 3 and journal.read_bytes() == b"".join(lines[:3])


def test_an_earlier_releases_journal_resumes_and_is_checksummed(tmp_path, capsys):
    campaign = Campaign((SHORT,), runs=2)
    lines = _journal(tmp_path / "c", campaign)
    rows = [read_journal(line).rows[0] for line in lines]
    journal = tmp_path / "c" / CampaignStore.JOURNAL
    journal.write_bytes(b"".join(json.dumps(row).encode() + b"\n" for row in rows))  # as earlier releases wrote
    store = CampaignStore(tmp_path / "c", campaign, resume=True)
    store.close()
    assert list(store.rows.values()) == rows and store.pending(campaign.specs()) == []
    assert capsys.readouterr().err == (f"{journal}: 4 rows of an earlier release had no checksums (kept as they "
                                       f"read, now checksummed); 4 rows kept\n")
    assert journal.read_bytes() == b"".join(lines)  # rewritten with checksums: the lines this release writes
    CampaignStore(tmp_path / "c", campaign, resume=True).close()
    assert capsys.readouterr().err == ""  # said once


_CAMPAIGN = Campaign((SHORT,), runs=5)


@pytest.mark.long
@settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_a_journal_damaged_at_a_random_byte_keeps_every_intact_row(tmp_path_factory, data):
    folder = tmp_path_factory.mktemp("c")
    lines = _journal(folder, _CAMPAIGN)
    whole = b"".join(lines)
    at = data.draw(st.integers(0, len(whole) - 1), label="byte")
    damage = data.draw(st.sampled_from(["replace", "cut", "delete", "insert"]), label="damage")
    value = bytes([data.draw(st.integers(0, 255), label="value")])
    if damage == "replace":
        damaged = whole[:at] + value + whole[at + 1:]
    elif damage == "cut":
        damaged = whole[:at]
    elif damage == "insert":
        damaged = whole[:at] + value + whole[at:]
    else:
        damaged = whole[:at] + whole[at + data.draw(st.integers(1, 40), label="length"):]
    (folder / CampaignStore.JOURNAL).write_bytes(damaged)
    *complete, last = damaged.split(b"\n")
    kept_lines = [line + b"\n" for line in complete]
    intact = [read_journal(line).rows[0] for line in kept_lines if line in lines]
    store = CampaignStore(folder, _CAMPAIGN, resume=True)
    store.close()
    # Every damaged line is found, even one that still reads as JSON (its checksum tells): exactly the rows of
    # the lines left as they were are kept, and exactly the other runs are flown again.
    assert list(store.rows.values()) == intact
    pending = {spec.run_id for spec in store.pending(_CAMPAIGN.specs())}
    assert pending == {spec.run_id for spec in _CAMPAIGN.specs()} - {row["run_id"] for row in intact}
    read = read_journal(damaged)
    assert read.damaged == [n for n, line in enumerate(kept_lines, start=1) if line not in lines]
    assert read.cut == (len(kept_lines) + 1 if last else None)
    reread = CampaignStore(folder, _CAMPAIGN, resume=True)  # the rewritten journal reads back whole
    reread.close()
    assert reread.rows == store.rows
    assert (folder / CampaignStore.JOURNAL).read_bytes() == b"".join(line for line in kept_lines if line in lines)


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
