"""How a tuning study runs its trials, in this process and with a stand-in objective (no flight): ``optimize``
with one job, ``run_trials``, a worker's loop ``work`` (called here, not in a spawned process, so that the
mutation run sees it), ``run_workers`` with two spawned workers, and ``optimize``'s report of workers that died.

tests/test_tune.py checks the real worker processes from outside (budgets, SIGKILL, resume); these are fast
enough for the study module's mutation run.
"""

from __future__ import annotations

import os
import signal

import optuna
import pytest
from optuna.trial import TrialState

from sims.experiments import execution, interrupts
from sims.experiments.tuning import study as study_module
from sims.experiments.tuning.study import Progress, StudyDefinition, open_study, optimize, run_trials, storage_of

pytestmark = [pytest.mark.filterwarnings("ignore::optuna.exceptions.ExperimentalWarning"),
              pytest.mark.filterwarnings("ignore:Heartbeat of storage is supposed to be used with Study.optimize")]

DEFINITION = StudyDefinition(name="workers", heartbeat_s=1.0, quick=True, trials=3)


def _value(trial: optuna.Trial) -> float:
    """A stand-in objective: the first parameter of the space, as drawn."""
    point = study_module.suggest(trial, DEFINITION.space)
    return float(point[DEFINITION.space[0].name])


@pytest.fixture
def calls(monkeypatch):
    """The stand-in objective in place of the flights: the trials it was called for, in this process."""
    made: list[int] = []

    def objective_of(definition):
        assert definition == DEFINITION

        def objective(trial):
            made.append(trial.number)
            return _value(trial)
        return objective

    monkeypatch.setattr(study_module, "objective_of", objective_of)
    return made


def test_one_job_runs_in_this_process_to_the_total_and_reports_each_trial(tmp_path, calls):
    url = f"sqlite:///{tmp_path / 'study.db'}"
    seen: list[Progress] = []
    study = optimize(DEFINITION, url, jobs=1, total=2, on_progress=seen.append)
    assert calls == [0, 1]  # flown here, two trials: the total given, not the definition's budget of 3
    trials = study.get_trials()
    assert [t.state for t in trials] == [TrialState.COMPLETE] * 2
    # the paper's point first, marked
    assert trials[0].params == DEFINITION.start_point() and trials[0].user_attrs == {"paper": True}
    assert "paper" not in trials[1].user_attrs
    # where it starts (before any trial), then after each trial
    assert [(p.finished, p.best) for p in seen] == [(0, None), (1, trials[0].value),
                                                    (2, min(trials[0].value, trials[1].value))]
    # the budget by default; a resumed study is not given the paper's point again
    study = optimize(DEFINITION, url, jobs=1)
    assert calls == [0, 1, 2] and len(study.get_trials()) == 3
    assert [t.user_attrs.get("paper", False) for t in study.get_trials()] == [True, False, False]
    # no progress asked for: none reported, the trials still run
    assert len(optimize(DEFINITION, url, jobs=0, total=4).get_trials()) == 4 and calls == [0, 1, 2, 3]


def test_a_joined_session_opens_its_workers_joined(tmp_path, calls, monkeypatch):
    opened = []
    real = study_module._open_worker

    def open_worker(definition, url, joined, worker):
        opened.append((joined, worker))
        return real(definition, url, joined, worker)

    monkeypatch.setattr(study_module, "_open_worker", open_worker)
    url = f"sqlite:///{tmp_path / 'study.db'}"
    optimize(DEFINITION, url, total=1)
    optimize(DEFINITION, url, total=2, joined=True)
    assert opened == [(False, 0), (True, 0)]


def test_run_trials_fails_orphans_after_three_beats_and_passes_its_callbacks(tmp_path, monkeypatch):
    storage = storage_of(f"sqlite:///{tmp_path / 'study.db'}", DEFINITION)
    study = open_study(DEFINITION, storage, create=True)
    graces = []
    real = study_module.fail_orphans
    monkeypatch.setattr(study_module, "fail_orphans",
                        lambda s, st, grace_s: graces.append((s, st, grace_s)) or real(s, st, grace_s))
    ended = []
    optuna.logging.set_verbosity(optuna.logging.INFO)
    run_trials(study, storage, _value, 2, StudyDefinition(name="other", heartbeat_s=2.5),
               callbacks=[lambda s, t: ended.append(t.number)])
    assert graces == [(study, storage, 7.5)]  # 3 heartbeats of the definition given
    assert ended == [0, 1] and optuna.logging.get_verbosity() == optuna.logging.WARNING
    assert [t.state for t in study.get_trials()] == [TrialState.COMPLETE] * 2
    run_trials(study, storage, _value, 2, DEFINITION)  # the budget held already: no trial
    assert len(study.get_trials()) == 2


def test_an_interrupted_trial_is_recorded_as_failed_and_raised_on(tmp_path):
    storage = storage_of(f"sqlite:///{tmp_path / 'study.db'}", DEFINITION)
    study = open_study(DEFINITION, storage, create=True)

    def interrupted(trial):
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_trials(study, storage, interrupted, 2, DEFINITION)
    assert [t.state for t in study.get_trials()] == [TrialState.FAIL]


@pytest.fixture
def worker_process(monkeypatch):
    """``work``'s process set-up replaced by records (this is the test's process, not a spawned worker)."""
    done = []
    monkeypatch.setattr(execution, "die_with_parent", lambda: done.append("die_with_parent"))
    monkeypatch.setattr(interrupts, "install", lambda: done.append("install") or True)
    return done


def test_a_worker_opens_its_study_and_runs_trials_to_the_total(tmp_path, worker_process):
    url = f"sqlite:///{tmp_path / 'study.db'}"
    open_study(DEFINITION, url, create=True)
    opened = []

    def opener(worker):
        opened.append(worker)
        storage = storage_of(url, DEFINITION)
        return open_study(DEFINITION, storage, worker=worker), storage, _value

    blocked = signal.pthread_sigmask(signal.SIG_BLOCK, interrupts.SIGNALS)
    try:
        optuna.logging.set_verbosity(optuna.logging.INFO)
        assert study_module.work(opener, DEFINITION, 3, 2) is None
        # the signals the parent blocked for the start are handled from now on
        assert not set(interrupts.SIGNALS) & signal.pthread_sigmask(signal.SIG_BLOCK, [])
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, blocked)
    assert worker_process == ["die_with_parent", "install"]
    assert opened == [3] and optuna.logging.get_verbosity() == optuna.logging.WARNING
    study = open_study(DEFINITION, url)
    assert [t.state for t in study.get_trials()] == [TrialState.COMPLETE] * 2


def test_an_interrupted_worker_returns_quietly_with_its_trial_failed(tmp_path, worker_process):
    url = f"sqlite:///{tmp_path / 'study.db'}"
    open_study(DEFINITION, url, create=True)

    def interrupted(trial):
        raise KeyboardInterrupt

    def opener(worker):
        storage = storage_of(url, DEFINITION)
        return open_study(DEFINITION, storage, worker=worker), storage, interrupted

    assert study_module.work(opener, DEFINITION, 0, 2) is None
    assert [t.state for t in open_study(DEFINITION, url).get_trials()] == [TrialState.FAIL]

    def never_opened(worker):
        raise KeyboardInterrupt  # a signal while the worker opens its storage

    assert study_module.work(never_opened, DEFINITION, 0, 2) is None


def _spawned_opener(url: str, worker: int):
    """A worker's opener (module level: spawned workers unpickle it by name); worker 1 dies at once."""
    if worker == 1 and url.endswith("dies.db"):
        os._exit(3)
    storage = storage_of(url, DEFINITION)
    return open_study(DEFINITION, storage, worker=worker), storage, _value


@pytest.mark.long
def test_two_spawned_workers_finish_the_study_and_a_dead_one_is_reported(tmp_path):
    import functools

    url = f"sqlite:///{tmp_path / 'study.db'}"
    open_study(DEFINITION, url, create=True)
    polls = []
    failed = study_module.run_workers(functools.partial(_spawned_opener, url), DEFINITION, 2, 3,
                                      on_poll=lambda: polls.append(1), poll_s=0.05)
    assert failed == () and polls  # polled while they ran
    trials = open_study(DEFINITION, url).get_trials()
    assert sum(t.state is TrialState.COMPLETE for t in trials) >= 3  # two workers can both take the last slot
    # one worker exits with status 3 before its first trial: its status is returned, the other finishes
    dies = f"sqlite:///{tmp_path / 'dies.db'}"
    open_study(DEFINITION, dies, create=True)
    assert study_module.run_workers(functools.partial(_spawned_opener, dies), DEFINITION, 2, 2) == (3,)
    assert sum(t.state is TrialState.COMPLETE for t in open_study(DEFINITION, dies).get_trials()) == 2


def test_optimize_with_workers_reports_the_dead_ones_and_refuses_an_unfinished_study(tmp_path, monkeypatch):
    url = f"sqlite:///{tmp_path / 'study.db'}"
    asked = []

    def run_workers(opener, definition, jobs, total, *, on_poll=None, poll_s=1.0):
        asked.append((opener.func, opener.args, definition, jobs, total, poll_s))
        if on_poll:
            on_poll()
        return (-9,)

    monkeypatch.setattr(study_module, "run_workers", run_workers)
    seen: list[Progress] = []
    with pytest.raises(RuntimeError) as error:
        optimize(DEFINITION, url, jobs=2, on_progress=seen.append, poll_s=0.25)
    assert str(error.value) == ("1 tuning worker(s) exited with codes [-9] before the study reached 3 finished "
                                "trials (0); the finished trials are kept in the storage, continue with --resume")
    assert asked == [(study_module._open_worker, (DEFINITION, url, False), DEFINITION, 2, 3, 0.25)]
    assert seen == [Progress(0, None), Progress(0, None, lost_workers=(-9,))]  # a poll, then the end
    # a dead worker beside others that finished the study is only reported
    storage = storage_of(url, DEFINITION)
    study = open_study(DEFINITION, storage)
    study.optimize(_value, n_trials=4)
    seen.clear()
    assert len(optimize(DEFINITION, url, jobs=3, total=3, on_progress=seen.append).get_trials()) == 4
    assert seen[-1].lost_workers == (-9,) and seen[-1].finished == 4
    assert asked[-1][3:5] == (3, 3) and asked[-1][5] == 1.0  # the poll interval's default
    assert optimize(DEFINITION, url, jobs=2, total=2, joined=True)  # no progress asked for: nothing reported
    assert asked[-1][1] == (DEFINITION, url, True)


def test_a_worker_opens_the_definitions_study_with_its_own_sampler(tmp_path, calls):
    url = f"sqlite:///{tmp_path / 'study.db'}"
    open_study(DEFINITION, url, create=True)

    def draw(worker: int, joined: bool) -> int:
        study, storage, objective = study_module._open_worker(DEFINITION, url, joined, worker)
        assert study.study_name == DEFINITION.name and isinstance(storage, study_module.RDBStorage)
        assert objective.__name__ == "objective"  # objective_of(definition)'s (the stand-in here)
        return study.sampler._rng.rng.randint(2**31)

    assert draw(0, False) == draw(0, False) != draw(1, False)  # reproducible, one seed per worker
    # a session joining a running study also takes its seed from the operating system: never the same twice
    assert draw(0, True) != draw(0, True)
