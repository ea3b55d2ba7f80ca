"""A killed worker's trial is flown again, whatever the order of the writes: storage states built directly.

Each test builds, on a SQLite file and on a real PostgreSQL server (pgserver's, on a Unix socket, as in
tests/test_tune_postgres.py), the state a race leaves, with no timing: a trial failed for its silent heartbeat
whose copy was never written (the process that failed it killed, or slow, before the second write), beside other
workers' finished and running trials; then asks ``next_slot`` what a worker would. The state the race test of
tests/test_tune_postgres.py met under load (the budget filled by others before the copy, the copy then left
WAITING) is the first test's: before the fix, ``next_slot`` let a worker start a new trial there.
"""

from __future__ import annotations

import datetime as _dt
import threading

import optuna
import pytest
import sqlalchemy
from optuna.distributions import FloatDistribution
from optuna.trial import TrialState

from sims.experiments.tuning.study import (STALE_ATTR, StudyDefinition, awaiting_copy, next_slot, requeue_stale,
                                           retry_lock, storage_of)

from servers import postgres_server

# The states are built with Optuna's own calls outside study.optimize: its stale-trial check is "experimental",
# and a trial asked for by hand on a storage with heartbeats draws a reminder that optimize sends them.
pytestmark = [pytest.mark.filterwarnings("ignore::optuna.exceptions.ExperimentalWarning"),
              pytest.mark.filterwarnings("ignore:Heartbeat of storage is supposed to be used with Study.optimize")]

DEFINITION = StudyDefinition(name="retry", heartbeat_s=1.0, quick=True)
LONG_AGO = _dt.datetime(2000, 1, 1)


@pytest.fixture(scope="module")
def pg_server():
    pytest.importorskip("pgserver", reason="needs pgserver (pip install -e '.[postgres]')")
    pytest.importorskip("psycopg", reason="needs psycopg (pip install -e '.[postgres]')")
    with postgres_server() as srv:
        yield srv


@pytest.fixture(params=["sqlite", "postgresql"])
def url(request, tmp_path):
    if request.param == "sqlite":
        return f"sqlite:///{tmp_path / 'study.db'}"
    server = request.getfixturevalue("pg_server")
    name = "retry_" + request.node.name.split("[")[0][-40:].lower()
    server.psql(f"DROP DATABASE IF EXISTS {name};")
    server.psql(f"CREATE DATABASE {name};")
    return server.get_uri().replace("postgresql://", "postgresql+psycopg://", 1).replace("/postgres?", f"/{name}?", 1)


@pytest.fixture
def study(url):
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    storage = storage_of(url, DEFINITION)
    study = optuna.create_study(study_name=DEFINITION.name, storage=storage)
    yield study
    storage.engine.dispose()


def _rdb(study: optuna.Study) -> optuna.storages.RDBStorage:
    """The study's RDB storage (Optuna wraps it in a cache)."""
    return getattr(study._storage, "_backend", study._storage)


_X = FloatDistribution(0.0, 1.0)


def _trial(study: optuna.Study, x: float, state: TrialState) -> int:
    """A trial with parameter x in ``state`` (RUNNING: with a fresh heartbeat, a live worker's); its id."""
    storage = _rdb(study)
    trial_id = storage.create_new_trial(study._study_id)
    storage.set_trial_param(trial_id, "x", _X.to_internal_repr(x), _X)
    storage.record_heartbeat(trial_id)
    if state is not TrialState.RUNNING:
        storage.set_trial_state_values(trial_id, state, [x] if state is TrialState.COMPLETE else None)
    return trial_id


def _killed(study: optuna.Study, x: float) -> int:
    """A trial whose worker was killed mid-trial and whose heartbeat then fell silent, failed by the stale-trial
    check of Optuna every worker runs, its copy not written: what a process killed (or descheduled for seconds)
    between the fail and the copy leaves. Its number."""
    trial_id = _trial(study, x, TrialState.RUNNING)
    storage = _rdb(study)
    with storage.engine.begin() as connection:  # its last heartbeat long ago: stale
        connection.execute(sqlalchemy.text("UPDATE trial_heartbeats SET heartbeat = :t WHERE trial_id = :id"),
                           {"t": LONG_AGO, "id": trial_id})
    optuna.storages.fail_stale_trials(study)
    failed = storage.get_trial(trial_id)
    assert failed.state is TrialState.FAIL and failed.system_attrs.get(STALE_ATTR)  # marked before it was failed
    with storage.engine.begin() as connection:  # failed long ago too: no time window may decide this
        connection.execute(sqlalchemy.text("UPDATE trials SET datetime_complete = :t WHERE trial_id = :id"),
                           {"t": LONG_AGO, "id": trial_id})
    assert not [t for t in study.get_trials() if t.state is TrialState.WAITING]  # no copy yet
    return failed.number


def _copies(study: optuna.Study, number: int) -> list[optuna.trial.FrozenTrial]:
    return [t for t in study.get_trials() if t.system_attrs.get("failed_trial") == number]


def test_the_start_after_a_copyless_stale_trial_flies_its_copy_not_a_new_trial(study):
    # Budget 3: one finished, one running on a live worker, the third slot the killed trial's. Before the fix the
    # killed trial (failed, no copy, failed more than 2 s ago) held no slot: a worker started a new trial, the
    # budget filled, and the copy written later stayed WAITING for ever.
    _trial(study, 0.1, TrialState.COMPLETE)
    running = _trial(study, 0.2, TrialState.RUNNING)
    killed = _killed(study, 0.3)
    storage = _rdb(study)
    assert next_slot(study, storage, 3, DEFINITION)
    (copy,) = _copies(study, killed)  # written by the look for a slot, once
    assert copy.state is TrialState.WAITING and copy.params == {"x": 0.3}
    assert copy.system_attrs["retry_history"] == [killed] and STALE_ATTR not in copy.system_attrs
    started = study.ask()  # what study.optimize starts next: the copy
    assert started.number == copy.number and started.params == {"x": 0.3}
    study.tell(started, 0.3)
    storage.set_trial_state_values(running, TrialState.COMPLETE, [0.2])
    assert not next_slot(study, storage, 3, DEFINITION)
    states = [t.state for t in study.get_trials()]
    assert states.count(TrialState.COMPLETE) == 3 and TrialState.WAITING not in states
    assert len(_copies(study, killed)) == 1


def test_a_budget_reached_beside_a_silent_trial_waits_for_it_and_flies_its_copy(study):
    # Budget 2, already finished by two live workers that started in the same milliseconds, while a killed
    # worker's trial is still RUNNING (its heartbeat silent, not yet failed): the state the PostgreSQL test met.
    # Ending there left that trial RUNNING and its parameters never flown; the look waits, fails it (stale),
    # queues its copy and gives the slot for it, one over the budget; once flown, the study ends.
    _trial(study, 0.1, TrialState.COMPLETE)
    _trial(study, 0.2, TrialState.COMPLETE)
    silent = _trial(study, 0.3, TrialState.RUNNING)
    storage = _rdb(study)
    with storage.engine.begin() as connection:
        connection.execute(sqlalchemy.text("UPDATE trial_heartbeats SET heartbeat = :t WHERE trial_id = :id"),
                           {"t": LONG_AGO, "id": silent})
    assert next_slot(study, storage, 2, DEFINITION, poll_s=0.01)
    failed = storage.get_trial(silent)
    assert failed.state is TrialState.FAIL and failed.system_attrs.get(STALE_ATTR)
    (copy,) = _copies(study, failed.number)
    assert copy.state is TrialState.WAITING
    started = study.ask()
    assert started.number == copy.number and started.params == {"x": 0.3}
    study.tell(started, 0.3)
    assert not next_slot(study, storage, 2, DEFINITION)
    assert [t.state for t in study.get_trials()].count(TrialState.COMPLETE) == 3


def test_a_budget_reached_waits_for_a_live_workers_running_trial(study):
    # The same budget reached with a live worker's trial RUNNING (its heartbeat fresh): no copy, no new slot;
    # the look waits until that trial ends, then the study ends.
    _trial(study, 0.1, TrialState.COMPLETE)
    _trial(study, 0.2, TrialState.COMPLETE)
    running = _trial(study, 0.3, TrialState.RUNNING)
    storage = _rdb(study)
    threading.Timer(0.3, lambda: storage.set_trial_state_values(running, TrialState.COMPLETE, [0.3])).start()
    assert not next_slot(study, storage, 2, DEFINITION, poll_s=0.05)
    assert storage.get_trial(running).state is TrialState.COMPLETE and not _copies(study, 2)


def test_a_copyless_stale_trial_holds_its_slot_until_its_copy_is_written(study):
    # Budget 2, one finished: the killed trial's slot is the last. Counted before its copy exists, the slot is
    # held (not given to a new trial); the look that counts it writes the copy, so it is not waited for either.
    _trial(study, 0.1, TrialState.COMPLETE)
    killed = _killed(study, 0.3)
    trials = study.get_trials()
    assert [t.number for t in awaiting_copy(trials)] == [killed]
    assert next_slot(study, _rdb(study), 2, DEFINITION, poll_s=60.0)  # returns at once: no wait for a copy
    assert len(_copies(study, killed)) == 1 and not awaiting_copy(study.get_trials())
    assert next_slot(study, _rdb(study), 2, DEFINITION)  # asked again: no second copy
    assert len(_copies(study, killed)) == 1


def test_a_copy_written_already_is_not_written_again(study):
    # Optuna's RetryFailedTrialCallback's form (a copy written by the process that failed the trial).
    _trial(study, 0.1, TrialState.COMPLETE)
    killed = _killed(study, 0.3)
    study.add_trial(optuna.trial.create_trial(state=TrialState.WAITING, params={"x": 0.3}, distributions={"x": _X},
                                              system_attrs={"failed_trial": killed, "retry_history": [killed]}))
    assert next_slot(study, _rdb(study), 3, DEFINITION)
    assert len(_copies(study, killed)) == 1


def test_only_a_stale_trial_is_copied_and_only_once(study):
    storage = _rdb(study)
    _trial(study, 0.1, TrialState.COMPLETE)
    interrupted = storage.get_trial(_trial(study, 0.2, TrialState.FAIL)).number  # Ctrl-C, an error: not flown again
    killed = _killed(study, 0.3)
    requeue_stale(study, storage)
    (copy,) = _copies(study, killed)
    assert not _copies(study, interrupted)
    # The copy killed too: failed stale, not copied again (one retry), and it holds no slot.
    assert storage.set_trial_state_values(copy._trial_id, TrialState.RUNNING)
    storage.record_heartbeat(copy._trial_id)
    with storage.engine.begin() as connection:
        connection.execute(sqlalchemy.text("UPDATE trial_heartbeats SET heartbeat = :t WHERE trial_id = :id"),
                           {"t": LONG_AGO, "id": copy._trial_id})
    optuna.storages.fail_stale_trials(study)
    assert storage.get_trial(copy._trial_id).state is TrialState.FAIL
    requeue_stale(study, storage)
    assert len(_copies(study, killed)) == 1 and not awaiting_copy(study.get_trials())
    assert next_slot(study, storage, 2, DEFINITION)  # 1 finished, nothing running or awaited: a free slot


def test_the_requeue_lock_lets_one_process_write_a_copy(study):
    # Another process holding the lock (a separate connection, a separate flock): the requeue waits for it, then
    # finds the copy missing and writes it once. What the waiting thread sees is decided by the lock, not by
    # when it runs: while the lock is held it cannot have written anything.
    _trial(study, 0.1, TrialState.COMPLETE)
    killed = _killed(study, 0.3)
    other = storage_of(str(_rdb(study).engine.url.render_as_string(hide_password=False)), DEFINITION)
    done = threading.Event()
    with retry_lock(other):
        thread = threading.Thread(target=lambda: (requeue_stale(study, _rdb(study)), done.set()))
        thread.start()
        thread.join(timeout=1.0)
        assert not done.is_set() and not _copies(study, killed)
    thread.join(timeout=60)
    assert done.is_set() and len(_copies(study, killed)) == 1
    requeue_stale(study, other)
    assert len(_copies(study, killed)) == 1
    other.engine.dispose()
