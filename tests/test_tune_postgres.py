"""A tuning study on a real PostgreSQL server, shared by several worker processes, one of them SIGKILLed mid-trial.

The server is pgserver's (PostgreSQL 16 in a pip package, on a Unix socket in a temporary folder: nothing on
the network), started by the fixture; Optuna reaches it through SQLAlchemy's ``postgresql+psycopg`` driver, as
workers on other machines would through a host name (docs/tuning.md). Skipped, with the reason, where pgserver
or psycopg is not installed (``pip install -e '.[postgres]'``).
"""

from __future__ import annotations

import datetime as _dt
import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Callable

import pytest

pgserver = pytest.importorskip("pgserver", reason="needs pgserver (pip install -e '.[postgres]')")
pytest.importorskip("psycopg", reason="needs psycopg, SQLAlchemy's PostgreSQL driver (pip install -e '.[postgres]')")

import optuna  # noqa: E402
import sqlalchemy  # noqa: E402
from optuna.trial import TrialState  # noqa: E402

from sims.experiments.tuning.study import StudyDefinition, open_study, optimize  # noqa: E402

from servers import postgres_server  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
FINISHED = (TrialState.COMPLETE, TrialState.PRUNED)


@pytest.fixture(scope="module")
def server():
    with postgres_server() as srv:
        yield srv


@pytest.fixture
def database(server, request):
    """A fresh database on the server: its SQLAlchemy URL (``postgresql+psycopg://...?host=SOCKET_FOLDER``)."""
    name = "study_" + request.node.name.split("[")[0][-40:].lower()
    server.psql(f"DROP DATABASE IF EXISTS {name};")
    server.psql(f"CREATE DATABASE {name};")
    uri = server.get_uri()  # postgresql://postgres:@/postgres?host=/the/socket/folder
    return uri.replace("postgresql://", "postgresql+psycopg://", 1).replace("/postgres?", f"/{name}?", 1)


def _workers_of(pid: int) -> list[int]:
    """The tuning workers among ``pid``'s children (multiprocessing's spawned interpreters)."""
    # Per thread: a process started from a thread is listed under that thread's task.
    children = [c for task in Path(f"/proc/{pid}/task").iterdir() for c in (task / "children").read_text().split()]
    found = []
    for child in children:
        try:
            command = Path(f"/proc/{child}/cmdline").read_bytes().decode(errors="replace")
        except FileNotFoundError:
            continue
        if "spawn_main" in command and "resource_tracker" not in command:
            found.append(int(child))
    return found


#: One storage per URL for the polls: a read is then one query, in milliseconds (a new study per read connects
#: and checks the schema again, near a second on a busy machine, during which the trial read may end).
_STORAGES: dict[str, optuna.storages.RDBStorage] = {}


def _states(url: str, name: str) -> list[optuna.trial.FrozenTrial]:
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    try:
        if url not in _STORAGES:
            _STORAGES[url] = optuna.storages.RDBStorage(url)
        storage = _STORAGES[url]
        return storage.get_all_trials(storage.get_study_id_from_name(name), deepcopy=False)
    except KeyError:  # not created yet
        return []
    except sqlalchemy.exc.DBAPIError:  # the tables being created by the command at this moment: ask again
        return []


def _worker_pid(trial: optuna.trial.FrozenTrial) -> int:
    return int(trial.user_attrs.get("worker", ":0").rsplit(":", 1)[1])


def _kill_one_worker_mid_trial(url: str, name: str, pids: Callable[[], list[int]], alive: Callable[[], bool],
                               timeout_s: float = 240.0) -> int:
    """Once a trial has finished, SIGKILLs a worker (one of ``pids()``) in the middle of its trial: a RUNNING trial
    whose ``worker`` attribute names it and whose parameters are drawn (its flights begun). Not only one that has
    reported a flight: with two flights a trial, it may be pruned at that report, or be done with its last flight
    a second later, and on a busy machine no trial of the study may be found in the few ms between.

    Returns the number of that trial.
    """
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline and alive():
        trials = _states(url, name)
        found = set(pids())
        if any(t.state in FINISHED for t in trials):
            for t in trials:
                pid = _worker_pid(t)
                if t.state is TrialState.RUNNING and t.params and pid in found:
                    # What was read may be old by now (a busy machine: the trial finished since, its worker on to
                    # the next, and a kill there fails no trial or another one). Stopped, the worker writes nothing
                    # more; the trial read again is what the kill interrupts: still RUNNING, or let go and looked
                    # for again. The pause gives a write it had already sent the server the time to land. A stop
                    # longer than the grace period lets another worker fail the silent trial, as after a kill.
                    stopped_at = _dt.datetime.now()  # Optuna's naive local times
                    os.kill(pid, signal.SIGSTOP)
                    time.sleep(0.5)
                    now = next((u for u in _states(url, name) if u.number == t.number), None)
                    if now is not None and _worker_pid(now) == pid and (now.state is TrialState.RUNNING or (
                            now.state is TrialState.FAIL and now.datetime_complete is not None
                            and now.datetime_complete >= stopped_at)):
                        os.kill(pid, signal.SIGKILL)
                        return t.number
                    os.kill(pid, signal.SIGCONT)
                    break
        time.sleep(0.05)
    pytest.fail("no worker was found in the middle of a trial")


def _check_nothing_lost_or_counted_twice(trials: list[optuna.trial.FrozenTrial], total: int, workers: int,
                                         killed: int) -> None:
    finished = [t for t in trials if t.state in FINISHED]
    # The budget, reached and not passed (a worker starts a trial only for a free slot; two that check in the
    # same milliseconds could both start, hence the bound).
    assert total <= len(finished) <= total + workers - 2, [(t.number, t.state.name) for t in trials]
    assert len({t.number for t in finished}) == len(finished)
    params = [json.dumps(t.params, sort_keys=True) for t in finished]
    assert len(set(params)) == len(params)  # no trial flown and counted twice
    assert not [t for t in trials if t.state is TrialState.RUNNING]  # nothing left hanging
    failed = [t for t in trials if t.state is TrialState.FAIL]
    assert [t.number for t in failed] == [killed]  # the killed worker's trial, failed once
    # ... and not lost: its parameters were queued again (requeue_stale) and a live worker flew them.
    retried = [t for t in finished if t.system_attrs.get("failed_trial") == failed[0].number]
    assert len(retried) == 1, " ".join(f"{t.number}:{t.state.name}:{t.system_attrs.get('failed_trial')}"
                                       for t in trials)
    assert failed[0].params.items() <= retried[0].params.items()


@pytest.mark.long
def test_workers_on_postgres_finish_the_study_when_one_is_killed_mid_trial(database):
    total, workers = 7, 3
    definition = StudyDefinition(name="pg-workers", trials=total, quick=True, heartbeat_s=1.0,
                                 pruner_startup_trials=2)
    outcome: dict = {}
    open_study(definition, database, create=True)  # the tables, before this test's polls read them

    def run() -> None:
        try:
            outcome["study"] = optimize(definition, database, jobs=workers, poll_s=0.2)
        except BaseException as error:  # noqa: BLE001 - reported by the assertion below
            outcome["error"] = error

    thread = threading.Thread(target=run)
    thread.start()
    try:
        killed = _kill_one_worker_mid_trial(database, definition.name, lambda: _workers_of(os.getpid()),
                                            thread.is_alive)
    finally:
        thread.join(timeout=600)
    assert "error" not in outcome, outcome.get("error")  # a dead worker whose study the others finished
    _check_nothing_lost_or_counted_twice(_states(database, definition.name), total, workers, killed)


@pytest.mark.long
def test_two_commands_on_one_postgres_storage_finish_the_study_when_a_worker_is_killed(database, tmp_path):
    # As two machines would: one starts the study with two workers, the other joins it with --resume. 12 trials: with
    # 7, a loaded machine could finish the study before the poll below caught a worker in the middle of a trial (1 of
    # 6 fresh-clone CI runs, "no worker was found"); a longer study gives the poll more trials to catch, and every
    # assertion below scales with ``total``.
    total, name = 12, "pg-cli"
    common = ["--quick", "--study", name, "--storage", database, "--heartbeat", "1", "--no-validate"]
    env = {**os.environ, "PYTHONPATH": str(ROOT), "MUJOCO_GL": "disable"}
    first = subprocess.Popen([sys.executable, "-m", "sims.tune", *common, "--trials", str(total), "--jobs", "2",
                              "--folder", str(tmp_path / "a")], env=env, stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while not _states(database, name) and time.monotonic() < deadline and first.poll() is None:
        time.sleep(0.2)
    second = subprocess.Popen([sys.executable, "-m", "sims.tune", *common, "--resume", "--jobs", "1",
                               "--folder", str(tmp_path / "b")], env=env, stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True)
    try:
        # Three processes fly trials: the first command's two workers (one is killed) and the second command.
        killed = _kill_one_worker_mid_trial(database, name, lambda: _workers_of(first.pid),
                                            lambda: first.poll() is None and second.poll() is None)
        outputs = [p.communicate(timeout=600) for p in (first, second)]
    finally:
        for p in (first, second):
            if p.poll() is None:
                p.kill()
    for process, (out, err) in zip((first, second), outputs):
        assert process.returncode == 0, err
        assert "Traceback" not in err, err
    assert "1 worker(s) died (exit status -9); the others finished the study" in outputs[0][1]
    for folder in ("a", "b"):
        assert (tmp_path / folder / "critic.toml").exists()  # each machine exports the study's best
    _check_nothing_lost_or_counted_twice(_states(database, name), total, 3, killed)
