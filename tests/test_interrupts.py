"""SIGINT and SIGTERM in the long commands: exit 130, a line saying what was saved, a folder a resume finishes.

The module (sims.experiments.interrupts) is checked in this process with real signals sent to itself; the
campaign command in a subprocess, signalled at random moments.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from sims.experiments import interrupts
from sims.experiments.execution import execute
from sims.experiments.runs import RESULT_COLUMNS


@pytest.fixture
def guarded():
    assert interrupts.install()
    try:
        yield
    finally:
        interrupts.uninstall()


def _deliver(signum: int) -> None:
    """Sends ``signum`` to this process and gives the interpreter the bytecode boundaries to run its handler."""
    os.kill(os.getpid(), signum)
    for _ in range(1000):
        pass


# ------------------------------------------------------------------------------------------ the module
@pytest.mark.parametrize("signum", interrupts.SIGNALS)
def test_outside_an_interruptible_block_a_signal_is_kept_and_the_next_check_raises(guarded, signum):
    _deliver(signum)  # no exception here: the code between two checks runs to its end
    assert interrupts.received() == signum
    with pytest.raises(interrupts.Interrupted) as stop:
        interrupts.check()
    assert stop.value.signum == signum and isinstance(stop.value, KeyboardInterrupt)
    with pytest.raises(interrupts.Interrupted):  # kept: every later check raises too
        interrupts.check()


@pytest.mark.parametrize("signum", interrupts.SIGNALS)
def test_inside_an_interruptible_block_a_signal_raises_at_once(guarded, signum):
    reached = []
    with pytest.raises(interrupts.Interrupted):
        with interrupts.interruptible():
            _deliver(signum)
            reached.append(True)
            time.sleep(5)  # a wait: the handler runs at once
    assert not reached


def test_an_interrupt_swallowed_inside_the_block_is_raised_at_its_end(guarded):
    # What "Exception ignored in ... _get_module_lock" did: the KeyboardInterrupt raised inside a callback that
    # cannot pass it on; the interpreter printed it and went on.
    with pytest.raises(interrupts.Interrupted):
        with interrupts.interruptible():
            try:
                _deliver(signal.SIGINT)
                time.sleep(5)
            except KeyboardInterrupt:
                pass
            went_on = True
    assert went_on


def test_guard_restores_the_handlers_it_replaced_and_forgets_the_signal():
    before = {s: signal.getsignal(s) for s in interrupts.SIGNALS}
    with interrupts.guard():
        with interrupts.guard():  # nested: the outer one's
            assert signal.getsignal(signal.SIGTERM) is not before[signal.SIGTERM]
        assert signal.getsignal(signal.SIGTERM) is not before[signal.SIGTERM]
        _deliver(signal.SIGTERM)
    assert {s: signal.getsignal(s) for s in interrupts.SIGNALS} == before
    assert interrupts.received() is None
    interrupts.check()  # nothing to raise: no guard, Python's own handling


def test_without_a_guard_the_blocks_change_nothing():
    with interrupts.interruptible():
        interrupts.check()
    # Python's default handler, as a command has it before its guard: a pytest-xdist worker runs with SIGINT
    # ignored (measured: the signal then did nothing and the test failed under -n auto only)
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        with pytest.raises(KeyboardInterrupt):
            with interrupts.interruptible():
                _deliver(signal.SIGINT)
                time.sleep(5)
    finally:
        signal.signal(signal.SIGINT, previous)


def test_resume_command_adds_resume_once_and_drops_overwrite():
    assert interrupts.resume_command("python -m sims.campaign", ["--out", "my dir", "--overwrite"]) == \
        "python -m sims.campaign --out 'my dir' --resume"
    assert interrupts.resume_command("p", ["--resume", "--jobs", "2"]) == "p --resume --jobs 2"


# ------------------------------------------------------------------------------------------ the engine
def _swallowing_fly(spec: int) -> int:
    """A run during which the interrupt is raised and swallowed (as the import system's callback did)."""
    if spec == 1:
        try:
            _deliver(signal.SIGINT)
            time.sleep(5)
        except KeyboardInterrupt:
            pass
    return spec


def test_the_engine_stops_after_a_swallowed_interrupt(guarded):
    recorded = []
    with pytest.raises(KeyboardInterrupt):
        execute(list(range(5)), recorded.append, jobs=1, fly=_swallowing_fly)
    assert recorded == [0]  # the run that was interrupted is not reported as finished


def test_a_signal_during_on_result_lets_it_finish_then_stops(guarded):
    written = []

    def on_result(row: int) -> None:  # as the journal's append: a line is written whole or not at all
        written.append(f"{row}:")
        _deliver(signal.SIGTERM)
        written[-1] += "end"

    with pytest.raises(interrupts.Interrupted) as stop:
        execute(list(range(5)), on_result, jobs=1, fly=int)
    assert written == ["0:end"] and stop.value.signum == signal.SIGTERM


def _slow(spec: int) -> int:
    time.sleep(0.2 if spec < 2 else 30)
    return spec


def test_the_pool_stops_its_workers_at_once_and_keeps_what_finished(guarded):
    recorded = []
    began = time.monotonic()
    with pytest.raises(interrupts.Interrupted):
        # Signalled once runs 0 and 1 are both in, whichever came first (on a busy machine run 1's worker may
        # start first).
        execute(list(range(4)), lambda r: (recorded.append(r),
                                           set(recorded) == {0, 1} and os.kill(os.getpid(), signal.SIGTERM)),
                jobs=2, fly=_slow)
    # Runs 2 and 3 would take 30 s each: the workers were ended, not waited for.
    assert sorted(recorded) == [0, 1] and time.monotonic() - began < 15


# ---------------------------------------------------------------------------------- the campaign command
_ARGS = ["--runs", "2", "--duration", "1.5", "--controllers", "acnfc-fuzzy,pid", "--no-figures", "--quiet"]
_TRIES = 20


def _default_signals() -> None:
    # As a terminal starts a command: SIGINT at its default, whatever this test process inherited.
    signal.signal(signal.SIGINT, signal.SIG_DFL)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


def _wait_until_handled(pid: int, signum: int, timeout_s: float = 30.0) -> None:
    """Waits until process ``pid`` catches ``signum`` (its SigCgt mask in /proc has the bit)."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        try:
            status = Path(f"/proc/{pid}/status").read_text()
        except FileNotFoundError:
            return
        caught = int(next(line for line in status.splitlines() if line.startswith("SigCgt:")).split()[1], 16)
        if caught >> (signum - 1) & 1:
            return
        time.sleep(0.002)
    raise AssertionError(f"process {pid} did not handle signal {signum} within {timeout_s} s")


def _campaign(*args: str) -> list[str]:
    return [sys.executable, "-m", "sims.campaign", *_ARGS, *args]


def _rows(folder) -> list[dict]:
    return [{key: row[key] for key in RESULT_COLUMNS} for row in pq.read_table(folder / "runs.parquet").to_pylist()]


def _flown_after_ready(command: list[str], env: dict) -> tuple[subprocess.CompletedProcess, float]:
    """Runs ``command`` to its end: its result and its seconds from the moment it handles SIGTERM to its exit."""
    process = subprocess.Popen(command, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                               preexec_fn=_default_signals)
    _wait_until_handled(process.pid, signal.SIGTERM)
    ready = time.monotonic()
    out, err = process.communicate(timeout=120)
    return subprocess.CompletedProcess(command, process.returncode, out, err), time.monotonic() - ready


@pytest.mark.long
@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads the signal masks in /proc")
def test_sigint_and_sigterm_at_random_moments_end_in_130_and_a_resume_gives_the_uninterrupted_result(tmp_path):
    from sims.cli import campaign

    env = dict(os.environ, MUJOCO_GL="disable")
    whole, run_s = _flown_after_ready(_campaign("--out", str(tmp_path / "whole"), "--jobs", "1"), env)
    assert whole.returncode == 0, whole.stderr
    expected = _rows(tmp_path / "whole")
    rng = np.random.default_rng(20261224)
    moments, early = [], []
    # A try whose campaign ends before its signal (the machine less busy than when the uninterrupted one flew)
    # tests no signal: it is drawn again, up to as many times again as there are tries.
    for attempt in range(2 * _TRIES):
        if len(moments) == _TRIES:
            break
        k = len(moments)
        signum = interrupts.SIGNALS[k % 2]
        jobs = str(1 + (k // 2) % 2)  # in this process and on the pool, each with both signals
        # From the moment the command handles SIGTERM (the interpreter's own start-up comes before any code can:
        # there the kernel's default ends it) to 70 % of the shortest time a whole command took from that moment,
        # so the signal arrives before it ends unless the machine got quicker.
        moment = float(rng.uniform(0.0, 0.7 * run_s))
        out = tmp_path / f"try{attempt}"
        process = subprocess.Popen(_campaign("--out", str(out), "--jobs", jobs), env=env, stderr=subprocess.PIPE,
                                   text=True, preexec_fn=_default_signals)
        _wait_until_handled(process.pid, signal.SIGTERM)
        ready = time.monotonic()
        time.sleep(moment)
        if process.poll() is not None:  # it ended first: no signal tested, but what it wrote must be right
            _, err = process.communicate()
            assert process.returncode == 0 and _rows(out) == expected, (attempt, moment, err)
            run_s = min(run_s, time.monotonic() - ready)
            early.append(moment)
            continue
        process.send_signal(signum)
        try:
            _, err = process.communicate(timeout=60)
        except subprocess.TimeoutExpired:  # a hang is the failure: end it rather than leave it spinning
            process.kill()
            process.communicate()
            pytest.fail(f"try {k}: {signal.Signals(signum).name} at {moment:.3f} s: the command did not end in 60 s")
        if process.returncode == -signum and not err.strip() and _rows(out) == expected:
            # The signal landed after the command had finished and the interpreter was exiting (its handlers are
            # the kernel's again then: measured once under CI's load): nothing was lost, no signal was tested.
            run_s = min(run_s, time.monotonic() - ready)
            early.append(moment)
            continue
        moments.append(moment)
        name = signal.Signals(signum).name
        assert process.returncode == interrupts.EXIT_STATUS, (k, moment, name, err)
        lines = err.strip().splitlines()
        assert len(lines) == 1 and f"interrupted ({name})" in lines[0], (k, moment, err)
        if "continue with:" in lines[0]:  # what was saved and the command that resumes
            assert " runs are saved in " in lines[0] and lines[0].endswith(" --resume"), lines[0]
            assert (out / "campaign.json").exists()
            status = campaign.main(_ARGS + ["--out", str(out), "--jobs", "1", "--resume"])
        else:  # stopped before it wrote anything: nothing to resume, the same command starts it
            assert lines[0].endswith("before it began; nothing was written"), lines[0]
            assert not out.exists(), (k, moment, err)
            status = campaign.main(_ARGS + ["--out", str(out), "--jobs", "1"])
        assert status == 0
        assert _rows(out) == expected, (k, moment, name)
    assert len(moments) == _TRIES, f"only {len(moments)} of {_TRIES} tries were signalled; {len(early)} ended first"
    assert max(moments) > 0.5 * run_s  # the moments spread over the run, not only its start-up


# ------------------------------------------------------------------------------------ every long command
#: (command, arguments in a folder F, the file in F it writes once it has begun (past its imports and its checks of
#: the arguments; None: it writes nothing before its end), the phrase saying what was saved): each flies for
#: several seconds.
_LONG_COMMANDS = {
    "benchmark": (["--controllers", "pid,acnfc-fuzzy", "--trajectories", "circle", "--seeds", "8", "--duration", "3",
                   "--jobs", "1", "--no-figure", "--quiet", "--out", "F"], "campaign.json", " flights are saved in "),
    "stress": (["--effect", "wind", "--controllers", "pid", "--seeds", "4", "--duration", "3", "--jobs", "1",
                "--no-figures", "--quiet", "--out", "F"], "stress.json", "the finished flights are saved in "),
    "tune": (["--quick", "--trials", "30", "--jobs", "2", "--folder", "F", "--no-validate", "--no-progress"],
             "definition.json", " finished trials are saved in "),
    # The fit study's workers are the tuning study's (run_workers): the same stop, in readings.
    "reproduce fit": (["--trials", "30", "--jobs", "2", "--quiet", "--folder", "F"], "definition.json",
                      " finished readings are saved in "),
    # Interrupted before it began or while flying, it writes nothing and says so either way.
    "reproduce": (["--no-controllers", "--no-figures", "--jobs", "1", "--quiet", "--out", "F"], None,
                  "nothing was written"),
}


def _wait_until_begun(process: subprocess.Popen, marker: Path, timeout_s: float = 120.0) -> None:
    """Waits until ``process`` has written ``marker``: a signal before would find it in its imports, where the
    right answer is "before it began; nothing was written", not what was saved."""
    deadline = time.monotonic() + timeout_s
    while not marker.exists():
        assert process.poll() is None, process.communicate()
        assert time.monotonic() < deadline, f"{marker.name} not written within {timeout_s} s"
        time.sleep(0.05)


@pytest.mark.long
@pytest.mark.parametrize("command", sorted(_LONG_COMMANDS))
def test_every_long_command_ends_a_signal_in_130_with_one_line_saying_what_was_saved(tmp_path, command):
    args, began, saved = _LONG_COMMANDS[command]
    folder = tmp_path / "out"
    argv = [str(folder) if a == "F" else a for a in args]
    signum = interrupts.SIGNALS[sorted(_LONG_COMMANDS).index(command) % 2]
    module, *subcommand = command.split()
    process = subprocess.Popen([sys.executable, "-m", f"sims.{module}", *subcommand, *argv], stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True, env=dict(os.environ, MUJOCO_GL="disable"),
                               preexec_fn=_default_signals)
    if began is not None:
        _wait_until_begun(process, folder / began)
        time.sleep(1.0)  # into the flights
    else:
        _wait_until_handled(process.pid, signal.SIGTERM)
        time.sleep(3.0)  # past the imports, into the flights, on an idle machine
    assert process.poll() is None, process.communicate()
    process.send_signal(signum)
    _, err = process.communicate(timeout=60)
    assert process.returncode == interrupts.EXIT_STATUS, err
    line = [text for text in err.splitlines() if "interrupted" in text]
    assert len(line) == 1 and f"interrupted ({signal.Signals(signum).name})" in line[0] and saved in line[0], err
    assert "Traceback" not in err and "Exception ignored" not in err, err
    if command != "reproduce":  # the others continue where they stopped
        assert line[0].endswith(" --resume"), line[0]


def _deaf_worker() -> None:
    """A pool worker that SIGTERM cannot end (as one forked before its initializer ran, blocked)."""
    signal.signal(signal.SIGTERM, signal.SIG_IGN)


def test_an_interrupt_ends_even_a_pool_worker_that_sigterm_cannot():
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    from sims.experiments import execution

    pool = ProcessPoolExecutor(max_workers=1, mp_context=multiprocessing.get_context("fork"), initializer=_deaf_worker)
    try:
        assert pool.submit(os.getpid).result(timeout=60) != os.getpid()  # the worker runs, deaf to SIGTERM
        (worker,) = list(pool._processes.values())
        execution._stop_workers(pool)
        worker.join(timeout=10)
        assert not worker.is_alive() and worker.exitcode == -signal.SIGKILL
    finally:
        pool.shutdown(wait=True, cancel_futures=True)
