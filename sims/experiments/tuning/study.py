"""The Optuna study over a controller's design: definition, storage, samplers, pruning, workers, export.

What is tuned (``StudyDefinition.controller``, ``TUNABLE``): the ACNFC's critic (``acnfc-fuzzy``, ``acnfc-pd``:
Tables 3-7 in the flight preset, ``acnfc.tuning``), or a baseline law's design (``pid``, ``geometric``, ``mpc``,
``l1``, ``indi``: poles, bandwidths, Bryson weights, adaptation and filters, ``acnfc.baselines.designs``), each
with the same objective, samplers, pruning and flights, and each started at its shipped design (the paper's
critic, the baseline's textbook design): the first, enqueued trial.

A study is identified by its name and storage (an Optuna RDB URL; by default a SQLite file in the study
folder). Its definition (critic, sampler, budget, preset, split by name and digest) is written to
``definition.json`` in the folder and kept in the study's user attributes, so a worker on another machine
joining through ``--storage`` flies the same flights, or is refused if its code builds that split otherwise.
Every finished trial is committed to the storage when it ends: an interrupt (Ctrl-C marks the running trial
failed) or SIGKILL (the running trial's heartbeat stops; it is failed and its parameters re-queued once, when
a worker next starts after the grace period) loses no finished trial, and ``--resume`` continues to the
budget. A finished study's trials are also exported as a small table (``export_trials``: ``trials.parquet``)
that ``load_trials`` reads back as an in-memory study, for reports without the storage.
"""

from __future__ import annotations

import contextlib
import dataclasses
import datetime as _dt
import enum
import functools
import json
import math
import multiprocessing
import os
import signal
import socket
import sqlite3
import time
import warnings
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Callable, Sequence

import optuna
import sqlalchemy
from optuna.storages import RDBStorage
from optuna.trial import TrialState

from acnfc.baselines.designs import LAWS, SPACES as DESIGN_SPACES, DesignFile, shipped_point, write_design_file
from acnfc.cascade import CascadeOptions
from acnfc.critic_file import write_critic_file
from acnfc.critics import Critic
from acnfc.tuning import CriticParameters, Parameter, build, paper_point, space_of
from sims.config.tree import VARIANTS
from sims.config.options import flatten
from sims.experiments import interrupts
from sims.experiments.store import code_version, write_parquet
from sims.experiments.tuning.flights import QUICK_SPLIT, SPLITS, Split, flights_digest
from sims.experiments.tuning.objective import FlightScore, fly_candidate, fly_design, mean_cost
from sims.output.policy import CommandOutputs

__all__ = ["TUNABLE", "Sampler", "SplitMismatch", "result_file_name", "StudyDefinition", "best_parameters", "code_version", "export_trials",
           "finished_trials", "load_trials", "open_study", "optimize", "preset", "preset_name", "read_rows",
           "read_validation", "suggest", "write_rows", "write_validation"]

_FINISHED = (TrialState.COMPLETE, TrialState.PRUNED)

#: What a study can tune: the ACNFC with either critic, and every designed baseline law. The RL policy is
#: trained, not tuned (``sims.train_rl``).
TUNABLE: tuple[str, ...] = ("acnfc-fuzzy", "acnfc-pd", *LAWS)


class Sampler(enum.Enum):
    """Optuna's sampler of the study."""

    TPE = "tpe"  # multivariate tree-structured Parzen estimator
    CMAES = "cmaes"  # CMA-ES started at the paper's critic (needs the cmaes package)


def preset_name() -> str:
    """The cascade preset the study flies: the flight preset (``--variant flight``), the one to fly."""
    return "flight"


def preset() -> CascadeOptions:
    """``VARIANTS["flight"]()``, i.e. ``CascadeOptions.flight()``."""
    return VARIANTS[preset_name()]()


@dataclass(frozen=True)
class StudyDefinition:
    """What a study is: its name, critic, sampler, budget, seed, pruning and flights.

    Attributes:
        name: the study's name in its storage.
        critic: the critic tuned.
        sampler: TPE or CMA-ES.
        trials: the budget, finished (complete or pruned) trials.
        seed: the sampler's seed (worker k uses seed + k).
        quick: the ``--quick`` split (short flights) instead of ``split_name``'s.
        split_name: which of ``sims.experiments.tuning.flights.SPLITS`` the study flies (a definition.json without it is
            a first study's: ``spiral-catch-up``).
        learning_options: the flight preset's dead-zone and leakage searched with the critic
            (``acnfc.tuning.LEARNING_SPACE``); a definition.json without it is a critic-only study's.
        space_name: one of ``acnfc.tuning.SPACES``: ``full`` (Tables 4-7), ``scaling`` (the fuzzy critic's input
            scaling factors and Table 7), ``slopes`` or ``gains`` (the fuzzy critic's slopes at zero error on Table
            3's scale, with or without where r saturates); for PD every space is the PD space.
        heartbeat_s: s between a running trial's heartbeats; a trial silent for 3x that is failed.
        pruner_startup_trials: trials before the median pruner may prune.
    """

    name: str
    critic: Critic = Critic.FUZZY
    sampler: Sampler = Sampler.TPE
    trials: int = 200
    seed: int = 0
    quick: bool = False
    heartbeat_s: float = 10.0
    pruner_startup_trials: int = 10
    split_name: str = "smooth-starts-fresh"
    learning_options: bool = True
    space_name: str = "full"
    controller: str = ""

    def __post_init__(self) -> None:
        # "" is the critic's ACNFC (the definitions written before baselines were tuned name no controller)
        controller = self.controller or f"acnfc-{getattr(self.critic, 'value', self.critic)}"
        if controller not in TUNABLE:
            raise ValueError(f"cannot tune controller {controller!r}; choose from {', '.join(TUNABLE)}")
        object.__setattr__(self, "controller", controller)
        if controller.startswith("acnfc-"):
            object.__setattr__(self, "critic", Critic(controller.removeprefix("acnfc-")))
        if not self.name or any(c in self.name for c in "/\\ "):
            raise ValueError(f"study name must be a non-empty word without slashes or spaces, got {self.name!r}")
        if not isinstance(self.critic, Critic) or not isinstance(self.sampler, Sampler):
            raise ValueError("StudyDefinition.critic must be a Critic and sampler a Sampler")
        if isinstance(self.trials, bool) or not isinstance(self.trials, int) or self.trials < 1:
            raise ValueError(f"trials must be a whole number >= 1, got {self.trials!r}")
        if not (math.isfinite(self.heartbeat_s) and self.heartbeat_s > 0.0):
            raise ValueError(f"heartbeat_s must be > 0 s, got {self.heartbeat_s!r}")
        space_of(self.critic, self.learning_options, self.space_name)  # refuses an unknown space, naming it
        if self.law is not None and (self.space_name, self.learning_options) != ("full", True):
            raise ValueError(f"the {self.law} controller has one design space: --space and --critic-only are the "
                             f"ACNFC's critics' choices")
        if self.split_name not in SPLITS or self.split_name == "quick":
            raise ValueError(f"unknown split {self.split_name!r}; splits: "
                             f"{', '.join(n for n in SPLITS if n != 'quick')} (and --quick)")

    @property
    def split(self) -> Split:
        return QUICK_SPLIT if self.quick else SPLITS[self.split_name]

    @property
    def law(self) -> str | None:
        """The baseline law tuned (``acnfc.baselines.designs.LAWS``), None for the ACNFC's critic."""
        return None if self.controller.startswith("acnfc-") else self.controller

    @property
    def space(self) -> tuple[Parameter, ...]:
        if self.law is not None:
            return DESIGN_SPACES[self.law]
        return space_of(self.critic, self.learning_options, self.space_name)

    def start_point(self) -> dict[str, float]:
        """The first, enqueued trial: the paper's critic, or the baseline's shipped design."""
        if self.law is not None:
            return shipped_point(self.law)
        return paper_point(self.critic, self.learning_options, self.space_name)

    def to_json(self) -> dict:
        """JSON-ready: the fields, the preset (name and every field) and the split by name and digest.

        The split is ``{"name", "sha256", "training", "validation"}``: the name of the split flown (``quick`` for
        a ``--quick`` study), ``sims.experiments.tuning.flights.flights_digest`` of its flights, and each set's names, seeds
        and duration; ``from_json`` rebuilds the flights from the code and checks them against the digest.
        """
        split = self.split
        return {"name": self.name, "controller": self.controller, "critic": self.critic.value,
                "sampler": self.sampler.value,
                "trials": self.trials, "seed": self.seed, "quick": self.quick, "heartbeat_s": self.heartbeat_s,
                "pruner_startup_trials": self.pruner_startup_trials, "split_name": self.split_name,
                "learning_options": self.learning_options, "space_name": self.space_name,
                "preset": ({"name": preset_name(), "fields": flatten(preset())} if self.law is None
                           else {"name": "design", "fields": {}}),
                "space": [{"name": p.name, "low": p.low, "high": p.high, "paper": p.paper, "log": p.log,
                           "integer": p.integer, "help": p.help} for p in self.space],
                "objective": OBJECTIVE,
                "split": {"name": self.flown_split_name, "sha256": split.digest(),
                          "training": split.training.summary(), "validation": split.validation.summary()}}

    @property
    def flown_split_name(self) -> str:
        """The name of the split the study flies: ``quick`` for a ``--quick`` study, else ``split_name``."""
        return "quick" if self.quick else self.split_name

    @classmethod
    def from_json(cls, data: dict) -> StudyDefinition:
        """The definition ``to_json`` wrote, or one of the first form (the split with every flight).

        Raises:
            SplitMismatch: the split's flights as this code builds them are not the ones the definition records
                (its digest, or in the first form its flights): the split was changed after the study was defined.
            ValueError, KeyError: not a study definition.
        """
        definition = cls(name=data["name"], critic=Critic(data["critic"]), sampler=Sampler(data["sampler"]),
                         trials=int(data["trials"]), seed=int(data["seed"]), quick=bool(data["quick"]),
                         heartbeat_s=float(data["heartbeat_s"]),
                         pruner_startup_trials=int(data["pruner_startup_trials"]),
                         split_name=str(data.get("split_name", "spiral-catch-up")),
                         learning_options=bool(data.get("learning_options", False)),
                         space_name=str(data.get("space_name", "full")),
                         controller=str(data.get("controller", "")))
        definition.check_split(data.get("split"))
        return definition

    def check_split(self, stored: Any) -> None:
        """Refuse a recorded split (``to_json``'s ``split``, or the first form's) that this code no longer builds.

        Raises:
            SplitMismatch: in one line, naming the study, the split and both digests.
        """
        flown = self.flown_split_name
        if not isinstance(stored, dict):
            raise SplitMismatch(f"study {self.name!r}: its definition records no split (neither a digest nor the "
                                f"flights), so the flights of split {flown!r} cannot be checked")
        code = self.split.digest()
        first_form = all(isinstance(stored.get(part), dict) and "flights" in stored[part]
                         for part in ("training", "validation"))
        if first_form:
            recorded = flights_digest({part: stored[part]["flights"] for part in ("training", "validation")})
            if recorded != code:
                raise SplitMismatch(
                    f"study {self.name!r}: the flights its definition lists differ from split {flown!r} as this "
                    f"code builds it (sha256 {recorded[:12]} listed, {code[:12]} built): the split was changed "
                    f"after the study was defined")
            return
        if "name" in stored and stored["name"] != flown:
            raise SplitMismatch(f"study {self.name!r}: its definition records split {stored['name']!r} but flies "
                                f"{flown!r}")
        recorded = stored.get("sha256")
        if not isinstance(recorded, str):
            raise SplitMismatch(f"study {self.name!r}: its definition records no digest of split {flown!r} (and no "
                                f"flights), so its flights cannot be checked")
        if recorded != code:
            raise SplitMismatch(
                f"study {self.name!r}: split {flown!r} has changed since the study was defined (sha256 "
                f"{recorded[:12]} recorded, {code[:12]} built by this code); restore it in sims/experiments/tuning/flights.py "
                f"or define a new study")


    def check_space(self, stored: Any) -> None:
        """Refuse to continue a study whose recorded search space (``to_json``'s ``space``) is not this code's.

        Raises:
            ValueError: in one line, naming the study and the dimensions that differ (a study defined before the
                x/y breakpoints were searched within the first half of the training horizon searched them as
                fractions of the whole horizon, or earlier in seconds).
        """
        if not isinstance(stored, list):
            return  # the first definitions recorded no space rows; their names are checked by the trials
        recorded = [row.get("name") for row in stored if isinstance(row, dict)]
        searched = [p.name for p in self.space]
        if recorded != searched:
            gone, new = sorted(set(recorded) - set(searched)), sorted(set(searched) - set(recorded))
            raise ValueError(f"study {self.name!r} searched {', '.join(gone) or 'other rows'} where this code "
                             f"searches {', '.join(new) or 'other rows'}: continuing it would mix two spaces; "
                             f"define a new study (--study NEW)")


class SplitMismatch(ValueError):
    """A study's recorded split is not the one this code builds under its name (the split was changed)."""


OBJECTIVE = ("mean over the training flights of the 3-D RMSE (m) of each completed flight; a diverged flight "
             "costs n_flights x max_position_error x (2 - fraction flown)")


# ---------------------------------------------------------------------------------------------- storage
def shown_storage(url: str) -> str:
    """``url`` as it may be printed or written into a file (a critic's provenance, timing.json): its password,
    if it has one, replaced by ``***``."""
    try:
        parsed = sqlalchemy.engine.make_url(url)
    except sqlalchemy.exc.ArgumentError:
        return url
    return parsed.render_as_string(hide_password=True) if parsed.password else url


#: The system attribute a stale trial (its heartbeat silent) gets just before it is failed: only such a trial is
#: flown again (``requeue_stale``); one failed otherwise (Ctrl-C, an error, never a heartbeat) is not.
STALE_ATTR = "sims:stale"
#: How many times a stale trial's parameters are flown again (a copy that falls silent too is not copied).
MAX_RETRY = 1


class _StudyStorage(RDBStorage):
    """Optuna's RDB storage that marks a stale trial (``STALE_ATTR``) before Optuna fails it.

    Optuna fails a trial whose heartbeat fell silent in ``fail_stale_trials`` (every worker calls it before each
    trial), from the ids this method returns. The mark is written while the trial is still RUNNING, so a FAIL
    carrying it is known to be a stale one, to be flown again, whoever failed it and whenever; a process killed
    between the mark and the fail leaves a marked RUNNING trial, failed by the next check.
    """

    def _get_stale_trial_ids(self, study_id: int) -> list[int]:
        ids = super()._get_stale_trial_ids(study_id)
        for trial_id in ids:
            try:
                self.set_trial_system_attr(trial_id, STALE_ATTR, True)
            except optuna.exceptions.UpdateFinishedTrialError:
                pass  # another worker failed it first (and marked it before)
        return ids


if not callable(getattr(RDBStorage, "_get_stale_trial_ids", None)):  # the hook above; Optuna 4.0-5.1 have it
    raise ImportError("this Optuna's RDBStorage has no _get_stale_trial_ids: stale trials could not be re-queued")


def storage_of(url: str, definition: Any) -> RDBStorage:
    """The RDB storage with heartbeats: a SIGKILLed worker's trial is failed (marked stale) and re-queued once.

    ``definition``: anything with ``heartbeat_s`` (a tuning or a fit study's definition). The copy of a stale
    trial is written by ``requeue_stale`` (from ``next_slot``), not by Optuna's ``RetryFailedTrialCallback``: that
    one writes it after the fail, in a second write, and a trial failed but not yet copied looked like a free slot.

    A SQLite file is put in write-ahead-log mode with synchronous=NORMAL: each of a trial's ~45 writes (one
    per parameter, one per intermediate value) then costs no fsync, which cut the storage's share of a
    trial from 0.9 s to 0.2 s here; a committed trial still survives a killed process (only a power loss
    could drop the last commits), and WAL lets several local workers read while one writes.
    """
    sqlite = url.startswith("sqlite:///")
    if sqlite:
        path = Path(url[len("sqlite:///"):])
        path.parent.mkdir(parents=True, exist_ok=True)
        with contextlib.closing(sqlite3.connect(path, timeout=60)) as connection:
            connection.execute("PRAGMA journal_mode=WAL")  # persistent: stored in the file
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # heartbeats are "experimental" in Optuna 5
        storage = _StudyStorage(url, heartbeat_interval=max(1, int(round(definition.heartbeat_s))),
                                grace_period=max(2, int(round(3 * definition.heartbeat_s))),
                                engine_kwargs={"connect_args": {"timeout": 60}} if sqlite else None)
    if sqlite:
        def _pragmas(connection: Any, _record: Any) -> None:
            connection.execute("PRAGMA synchronous=NORMAL")

        sqlalchemy.event.listen(storage.engine, "connect", _pragmas)
        storage.engine.dispose()  # connections opened before the listener get the pragma when reopened
    return storage


@contextlib.contextmanager
def retry_lock(storage: RDBStorage, *, poll_s: float = 0.05) -> Any:
    """Hold the storage's re-queue lock for the block: one process at a time decides which copies are missing.

    Released by the database or the kernel when the holding process dies (nothing to clean up, nothing that
    waits for a dead holder): PostgreSQL's session advisory lock on its own connection; for a SQLite file, an
    exclusive ``flock`` of the folder holding it (its workers share the machine; SQLite's own locks are POSIX
    locks on the file and do not interact with it). Another database (MySQL) takes none: two workers of such
    a study re-queueing in the same milliseconds could each write a copy. A holder keeps it for one read and
    the copies' writes (milliseconds); it is asked for without blocking, every ``poll_s`` inside
    ``interrupts.interruptible()``, so that a SIGINT or SIGTERM stops a worker waiting for it.
    """
    dialect = storage.engine.dialect.name
    if dialect == "postgresql":
        with storage.engine.connect() as connection:
            keys = {"a": _LOCK_CLASS, "b": 0}
            while not connection.execute(sqlalchemy.text("SELECT pg_try_advisory_lock(:a, :b)"), keys).scalar():
                connection.commit()
                with interrupts.interruptible():
                    time.sleep(poll_s)
            connection.commit()
            try:
                yield
            finally:
                connection.execute(sqlalchemy.text("SELECT pg_advisory_unlock(:a, :b)"), keys)
                connection.commit()
    elif dialect == "sqlite" and storage.engine.url.database not in (None, "", ":memory:"):
        import fcntl

        descriptor = os.open(Path(storage.engine.url.database).resolve().parent, os.O_RDONLY)
        try:
            while True:
                try:
                    fcntl.flock(descriptor, fcntl.LOCK_EX | fcntl.LOCK_NB)
                    break
                except BlockingIOError:
                    with interrupts.interruptible():
                        time.sleep(poll_s)
            yield
        finally:
            os.close(descriptor)  # releases the flock
    else:
        yield


#: The first key of the PostgreSQL advisory lock (``retry_lock``): any fixed 32-bit number ("sims" in ASCII).
_LOCK_CLASS = 0x73696D73


def _copied_numbers(trials: Sequence[optuna.trial.FrozenTrial]) -> set[int]:
    """The numbers of the trials a copy exists of: the last of each trial's ``retry_history`` (Optuna's
    ``failed_trial`` is the first of the chain; with one retry they are the same)."""
    copied = set()
    for t in trials:
        history = t.system_attrs.get("retry_history") or []
        if history:
            copied.add(int(history[-1]))
        elif t.system_attrs.get("failed_trial") is not None:
            copied.add(int(t.system_attrs["failed_trial"]))
    return copied


def awaiting_copy(trials: Sequence[optuna.trial.FrozenTrial]) -> list[optuna.trial.FrozenTrial]:
    """The failed trials to be flown again that have no copy yet: failed stale (``STALE_ATTR``), within
    ``MAX_RETRY`` (a copy's ``retry_history`` names the trials before it), none of the trials a copy of them."""
    copied = _copied_numbers(trials)
    return [t for t in trials if t.state is TrialState.FAIL and t.system_attrs.get(STALE_ATTR)
            and len(t.system_attrs.get("retry_history") or []) < MAX_RETRY and t.number not in copied]


def requeue_stale(study: optuna.Study, storage: RDBStorage) -> list[optuna.trial.FrozenTrial]:
    """Queue a copy (WAITING: the next trial a worker starts flies it) of every stale trial that has none, under
    ``retry_lock``; returns the study's trials as read under the lock, with the copies written.

    The copy is Optuna's ``RetryFailedTrialCallback``'s: the parameters, distributions and user attributes, and
    the system attributes ``failed_trial`` (the first trial of the chain) and ``retry_history``. Under the lock
    no two processes write a copy of one trial; and since the copy is written by whichever process next looks
    for a slot (not only by the one that failed the trial), a copy never fails to come: a process killed before
    its copy was committed (one transaction) leaves none, and the next look writes it.
    """
    with retry_lock(storage):
        trials = study.get_trials(deepcopy=False)
        missing = awaiting_copy(trials)
        for trial in missing:
            system_attrs = {"failed_trial": trial.number, "retry_history": [],
                            **{k: v for k, v in trial.system_attrs.items() if k != STALE_ATTR}}
            system_attrs["retry_history"] = [*system_attrs["retry_history"], trial.number]
            study.add_trial(optuna.trial.create_trial(
                state=TrialState.WAITING, params=trial.params, distributions=trial.distributions,
                user_attrs=trial.user_attrs, system_attrs=system_attrs))
        return study.get_trials(deepcopy=False) if missing else trials


def _sampler(definition: StudyDefinition, worker: int, session: int = 0,
             joined: bool = False) -> optuna.samplers.BaseSampler:
    # A resumed run must not replay the random draws of the run it continues (TPE's start-up trials are
    # plain random draws: the same seed would fly the same candidates again), so the seed also depends on
    # how many trials the storage held when this worker started (``session``).
    seed = definition.seed + 1009 * worker + 100_003 * session
    if joined:
        # A worker joining a running study (--resume, another machine on one --storage) cannot know the other
        # sessions' worker numbers: two that start while the storage holds the same number of trials would get
        # the same seed and fly the same candidates (measured: 2 of 4 two-command PostgreSQL runs flew a
        # candidate twice). Such a session is not reproducible anyway (it depends on when it joined), so its
        # seed also takes 32 bits from the operating system.
        seed += int.from_bytes(os.urandom(4), "little")
    seed %= 2**32
    if definition.sampler is Sampler.CMAES:
        x0 = definition.start_point()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # consider_pruned_trials is "experimental"
            return optuna.samplers.CmaEsSampler(x0=x0, sigma0=None, seed=seed, consider_pruned_trials=True)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # multivariate and constant_liar are "experimental"
        return optuna.samplers.TPESampler(seed=seed, multivariate=True, n_startup_trials=20, constant_liar=True)


def open_study(definition: StudyDefinition, url: str | RDBStorage, *, worker: int = 0,
               create: bool = False, joined: bool = False) -> optuna.Study:
    """The study ``definition.name`` in ``url`` (or a storage), with the definition's sampler and a median pruner."""
    pruner = optuna.pruners.MedianPruner(n_startup_trials=definition.pruner_startup_trials, n_warmup_steps=1)
    storage = url if isinstance(url, RDBStorage) else storage_of(url, definition)
    session = 0
    if not create:
        study_id = storage.get_study_id_from_name(definition.name)
        session = len(storage.get_all_trials(study_id, deepcopy=False))
    common = dict(study_name=definition.name, storage=storage, sampler=_sampler(definition, worker, session, joined),
                  pruner=pruner)
    if create:
        study = optuna.create_study(direction="minimize", load_if_exists=True, **common)
        if "definition" not in study.user_attrs:
            study.set_user_attr("definition", definition.to_json())
        return study
    return optuna.load_study(**common)


def fail_orphans(study: optuna.Study, storage: RDBStorage, grace_s: float) -> list[int]:
    """Fail RUNNING trials that never recorded a heartbeat and started more than ``grace_s`` ago.

    Optuna's own stale-trial check only sees trials with a heartbeat; a worker killed in the few
    milliseconds between creating a trial and its first heartbeat leaves a trial RUNNING for ever
    (measured: the resume test's SIGKILL, sent right after a trial ends, hit that window). Such a trial has
    not sampled its parameters yet (the heartbeat starts before the objective), so failing it loses nothing.
    A live trial records its heartbeat within milliseconds of starting, so this is safe with other workers
    running. Returns the failed trial numbers.
    """
    study_id = storage.get_study_id_from_name(study.study_name)
    with storage.engine.connect() as connection:
        ids = [row[0] for row in connection.execute(sqlalchemy.text(
            "SELECT t.trial_id FROM trials t LEFT JOIN trial_heartbeats h ON h.trial_id = t.trial_id "
            "WHERE t.study_id = :sid AND t.state = 'RUNNING' AND h.trial_id IS NULL"), {"sid": study_id})]
    failed = []
    cutoff = _dt.datetime.now() - _dt.timedelta(seconds=grace_s)  # Optuna stores naive local start times
    for trial_id in ids:
        trial = storage.get_trial(trial_id)
        if trial.datetime_start is not None and trial.datetime_start < cutoff:
            try:
                if storage.set_trial_state_values(trial_id, state=TrialState.FAIL):
                    failed.append(trial.number)
            except optuna.exceptions.UpdateFinishedTrialError:
                pass  # another worker got there first
    return failed


def finished_trials(study: optuna.Study) -> list[optuna.trial.FrozenTrial]:
    return study.get_trials(deepcopy=False, states=_FINISHED)


def suggest(trial: optuna.Trial, space: tuple[Parameter, ...]) -> dict[str, float]:
    """One point of ``space`` from ``trial``."""
    return {p.name: (trial.suggest_int(p.name, int(p.low), int(p.high)) if p.integer
                     else trial.suggest_float(p.name, p.low, p.high, log=p.log)) for p in space}


def objective_of(definition: StudyDefinition) -> Callable[[optuna.Trial], float]:
    """The objective: build the candidate, fly the training set, report the running mean after each flight."""
    flights = definition.split.training.flights()
    horizon = definition.split.training_horizon_s  # the x/y breakpoints are relative to it: within its first half
    cascade = preset()

    def objective(trial: optuna.Trial) -> float:
        began = time.perf_counter()
        # Which process flies it (several machines may share a study): provenance, and how a lost trial is traced.
        trial.set_user_attr("worker", f"{socket.gethostname()}:{os.getpid()}")
        point = suggest(trial, definition.space)

        def after_each(i: int, scores: list[FlightScore]) -> None:
            trial.report(mean_cost(scores), i)
            if trial.should_prune():
                trial.set_user_attr("flights", [s.label for s in scores])
                trial.set_user_attr("wall_s", time.perf_counter() - began)
                raise optuna.TrialPruned()

        if definition.law is not None:
            scores = fly_design(definition.law, point, flights, after_each=after_each)
        else:
            params = build(definition.critic, point, horizon_s=horizon)
            scores = fly_candidate(params, definition.critic, cascade, flights, after_each=after_each)
        trial.set_user_attr("rmse_3d_m", [s.rmse_3d if s.rmse_3d == s.rmse_3d else None for s in scores])
        trial.set_user_attr("diverged", sum(s.diverged for s in scores))
        trial.set_user_attr("flight_wall_s", sum(s.wall_s for s in scores))
        trial.set_user_attr("wall_s", time.perf_counter() - began)
        return mean_cost(scores)

    return objective


# -------------------------------------------------------------------------------------------- running
#: What a worker process opens (``run_workers``): called with the worker's number in the worker, it returns the
#: study (with that worker's sampler), its storage and the objective. Picklable (a module-level function, or a
#: ``functools.partial`` of one): the workers are spawned.
Opener = Callable[[int], "tuple[optuna.Study, RDBStorage, Callable[[optuna.Trial], float]]"]


def run_trials(study: optuna.Study, storage: RDBStorage, objective: Callable[[optuna.Trial], float], total: int,
               definition: Any, *, callbacks: Sequence[Callable] = ()) -> None:
    """Trials one at a time in this process while ``next_slot`` gives one (``total`` finished trials, counted over
    every worker of the storage). ``definition``: anything with ``heartbeat_s``.

    Each trial runs inside ``interrupts.interruptible()``: a SIGINT or SIGTERM under ``interrupts.guard`` stops it
    at once, Optuna records it as failed (a ``--resume`` need not wait for its heartbeat to fall silent, and it is
    not flown again: not stale) and the ``KeyboardInterrupt`` is raised on to the caller.
    """
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    fail_orphans(study, storage, 3 * definition.heartbeat_s)
    while next_slot(study, storage, total, definition):
        with interrupts.interruptible():
            study.optimize(objective, n_trials=1, gc_after_trial=False, catch=(), callbacks=list(callbacks))


def work(opener: Opener, definition: Any, worker: int, total: int) -> None:
    """A worker process of ``run_workers``: ``run_trials`` on what ``opener(worker)`` opens; returns quietly when
    interrupted (its running trial recorded as failed)."""
    # A SIGKILL of the command must not leave its workers flying on (measured: they did, orphaned); the finished
    # trials are in the storage and --resume continues.
    from sims.experiments.execution import die_with_parent

    die_with_parent()
    # SIGINT (a terminal's Ctrl-C) or SIGTERM (the parent stopping its workers): the running trial is interrupted,
    # Optuna records it as failed, and the loop ends quietly. The parent started this process with both signals
    # blocked: one sent during its start-up is delivered here, to this handler, not lost and not a traceback from
    # the middle of an import.
    interrupts.install()
    signal.pthread_sigmask(signal.SIG_UNBLOCK, interrupts.SIGNALS)
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    try:
        study, storage, objective = opener(worker)
        run_trials(study, storage, objective, total, definition)
    except KeyboardInterrupt:
        return


def run_workers(opener: Opener, definition: Any, jobs: int, total: int, *,
                on_poll: Callable[[], None] | None = None, poll_s: float = 1.0) -> tuple[int, ...]:
    """Run ``jobs`` worker processes (``work``) on one storage until the study holds ``total`` finished trials;
    ``on_poll()`` every ``poll_s`` while they run. Returns the non-zero exit statuses of workers that died (a
    SIGKILL, out of memory); whether the others finished the study is the caller's to say.

    A ``KeyboardInterrupt`` here (SIGINT or SIGTERM under ``interrupts.guard``; a terminal's Ctrl-C reaches the
    workers too) stops the workers (SIGTERM: each records its running trial as failed), gives them 10 s, kills
    those left, and is raised on. The finished trials are in the storage.
    """
    # Not the engine's pool (sims.experiments.execution.execute), which flies specs to results: each worker here
    # is one long Optuna loop against the shared storage, the storage being what divides the work. The engine
    # would fly a dead worker's "spec" again alone, i.e. the rest of the study on one core, where the right
    # answer is to stop and let --resume continue; it waits for a result where this loop polls the storage for
    # progress; and its Ctrl-C waits for every worker's current task, here possibly the whole study, where this
    # one gives them 10 s. spawn, not fork: this process holds an open storage (a database connection).
    context = multiprocessing.get_context("spawn")
    workers = [context.Process(target=work, args=(opener, definition, k, total), daemon=False) for k in range(jobs)]
    # Started with SIGINT and SIGTERM blocked (a child inherits the mask), unblocked in work once it handles them;
    # here they stay pending for the few milliseconds of the starts and are handled just after.
    blocked = signal.pthread_sigmask(signal.SIG_BLOCK, interrupts.SIGNALS)
    try:
        for w in workers:
            w.start()
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, blocked)
    try:
        while any(w.is_alive() for w in workers):
            if on_poll:
                on_poll()
            with interrupts.interruptible():
                time.sleep(poll_s)
    except KeyboardInterrupt:
        for w in workers:  # a terminal's Ctrl-C reached them too, a SIGTERM of this process did not
            if w.is_alive():
                w.terminate()
        for w in workers:  # give them time to record their running trial as failed
            w.join(timeout=10)
        for w in workers:
            if w.is_alive():
                w.kill()
        raise
    for w in workers:
        w.join()
    return tuple(w.exitcode for w in workers if w.exitcode)


def _open_worker(definition: StudyDefinition, url: str, joined: bool,
                 worker: int) -> tuple[optuna.Study, RDBStorage, Callable[[optuna.Trial], float]]:
    """A tuning study's ``Opener`` (bound with ``functools.partial``)."""
    storage = storage_of(url, definition)
    return open_study(definition, storage, worker=worker, joined=joined), storage, objective_of(definition)


def next_slot(study: optuna.Study, storage: RDBStorage, total: int, definition: Any, *,
              poll_s: float = 0.5) -> bool:
    """Whether a worker may start another trial: False once ``total`` trials are finished, True while fewer are
    finished or running; otherwise (every slot left is held by a running trial, of any worker on any machine)
    it waits until one ends. ``definition``: anything with ``heartbeat_s``.

    A slot held by a worker that died (SIGKILL, a machine lost) frees itself: its trial's heartbeat falls
    silent, the wait fails it (Optuna's stale-trial check, marking it ``STALE_ATTR``), and its copy is queued
    for the next trial (``requeue_stale``) so that a live worker flies it. Without the wait the live workers
    would finish the budget first and leave that trial RUNNING, its parameters never flown; starting a trial
    whenever fewer than ``total`` are finished would also overshoot the budget by up to one trial per worker.
    Two workers that check in the same few milliseconds can still both start (by one trial over the budget);
    the budget can thus be reached with a dead worker's trial still RUNNING, so a worker returns False only
    when no trial is running or awaiting its copy, and flies a queued copy even past the budget.

    The slot of a stale trial is held until its copy exists, with no time limit: the trials are counted as read
    under the re-queue lock, after the missing copies were written, so a trial failed but not yet copied (the
    fail and the copy are two writes, possibly of two processes) never looks like a free slot, and the look that
    would free it writes the copy. A copy whose writer died is thus written by the next look: none is waited for.
    A copy, once queued (WAITING), is the next trial any worker starts.
    """
    while True:
        trials = requeue_stale(study, storage)
        finished = sum(t.state in _FINISHED for t in trials)
        running = sum(t.state is TrialState.RUNNING for t in trials)
        awaiting = len(awaiting_copy(trials))
        if finished >= total:
            # The budget is reached, but a stale trial's parameters are not flown yet when its copy is queued
            # (WAITING: flown next, by this worker) or it is still RUNNING with its heartbeat going silent (two
            # workers that started in the same milliseconds can reach the budget before it is failed; measured:
            # the PostgreSQL test left the killed worker's trial RUNNING). So the study ends only when no trial
            # is running or awaiting its copy; a live worker's running trial just ends in its own time.
            if any(t.state is TrialState.WAITING and t.system_attrs.get("failed_trial") is not None
                   for t in trials):
                return True
            if not running and not awaiting:
                return False
        elif finished + running + awaiting < total:
            return True
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # fail_stale_trials is "experimental" in Optuna 5
            optuna.storages.fail_stale_trials(study)
        fail_orphans(study, storage, 3 * definition.heartbeat_s)
        with interrupts.interruptible():
            time.sleep(poll_s)


@dataclass
class Progress:
    """What ``optimize`` reports after each poll: finished trials and the best value so far."""

    finished: int
    best: float | None
    pruned: int = 0
    failed: int = 0
    extra: dict = field(default_factory=dict)
    lost_workers: tuple[int, ...] = ()  # exit statuses of workers that died (reported once, at the end)


def progress_of(study: optuna.Study) -> Progress:
    trials = study.get_trials(deepcopy=False)
    complete = [t.value for t in trials if t.state is TrialState.COMPLETE and t.value is not None]
    pruned = sum(t.state is TrialState.PRUNED for t in trials)
    failed = sum(t.state is TrialState.FAIL for t in trials)
    return Progress(len(complete) + pruned, min(complete) if complete else None, pruned, failed)


def optimize(definition: StudyDefinition, url: str, *, jobs: int = 1, total: int | None = None,
             on_progress: Callable[[Progress], None] | None = None, poll_s: float = 1.0,
             joined: bool = False) -> optuna.Study:
    """Run the study to ``total`` (default: the budget) finished trials with ``jobs`` worker processes.

    ``joined``: this session continues a study others may be running too (``--resume``): its samplers' seeds also
    take 32 bits from the operating system (``_sampler``), so that no two sessions fly the same candidates.

    The first trial of a new study is the paper's critic (enqueued), so the best is never worse than the
    hand-tuned critic on the training set. ``jobs`` = 1 runs in this process; more start that many processes
    (each an independent Optuna worker on the shared storage, as workers on other machines would be).
    Raises KeyboardInterrupt after stopping the workers (finished trials stay in the storage).
    """
    total = definition.trials if total is None else total
    study = open_study(definition, url, create=True)
    if not study.get_trials(deepcopy=False):
        study.enqueue_trial(definition.start_point(), user_attrs={"paper": True})
    opener = functools.partial(_open_worker, definition, url, joined)
    if jobs <= 1:
        callbacks = [lambda s, t: on_progress(progress_of(s))] if on_progress else []
        if on_progress:  # where it starts (a resumed study's count), before the first trial's seconds
            on_progress(progress_of(study))
        study, storage, objective = opener(0)
        run_trials(study, storage, objective, total, definition, callbacks=callbacks)
        return study
    failed = run_workers(opener, definition, jobs, total, poll_s=poll_s,
                         on_poll=(lambda: on_progress(progress_of(study))) if on_progress else None)
    done = progress_of(study)
    if on_progress:
        on_progress(replace(done, lost_workers=failed))
    if failed and done.finished < total:
        raise RuntimeError(f"{len(failed)} tuning worker(s) exited with codes {list(failed)} before the study "
                           f"reached {total} finished trials ({done.finished}); the finished trials are kept in the "
                           f"storage, continue with --resume")
    # A worker that died (killed, out of memory) while the others finished the study lost only its running
    # trial: failed by its silent heartbeat and flown again (``requeue_stale``) by a worker still running.
    return study


def best_parameters(study: optuna.Study, definition: StudyDefinition, url: str) -> CriticParameters | DesignFile:
    """The best complete trial's critic (or baseline design) with its provenance."""
    best = study.best_trial
    trials = study.get_trials(deepcopy=False)
    split = definition.split
    provenance = {
        "study": definition.name, "storage": shown_storage(url), "trial": best.number, "sampler": definition.sampler.value,
        "budget_trials": definition.trials,
        "finished_trials": sum(t.state in _FINISHED for t in trials),
        "pruned_trials": sum(t.state is TrialState.PRUNED for t in trials),
        "objective": OBJECTIVE, "objective_value": float(best.value),
        "preset": preset_name() if definition.law is None else "design", "quick": definition.quick,
        "split": definition.split_name,
        "training_horizon_s": split.training_horizon_s,
        "training": [f.label for f in split.training.flights()],
        "validation": [f.label for f in split.validation.flights()],
        "code_version": code_version(),
        "date": _dt.datetime.now(_dt.timezone.utc).replace(microsecond=0).isoformat(),
    }
    if definition.law is not None:
        provenance["controller"] = definition.law
        provenance["flight_seconds_per_trial"] = len(split.training) * split.training.duration
        return DesignFile(definition.law, dict(best.params), provenance)
    return build(definition.critic, best.params, provenance)  # breakpoints relative to the provenance's horizon


def write_definition(definition: StudyDefinition, folder: Path) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "definition.json"
    path.write_text(json.dumps(definition.to_json(), indent=1) + "\n", encoding="utf-8")
    return path


def export_best(study: optuna.Study, definition: StudyDefinition, url: str,
                path: Path) -> CriticParameters | DesignFile:
    """Write the best trial's critic file (a baseline's: its design file) to ``path`` and return its values."""
    params = best_parameters(study, definition, url)
    if isinstance(params, DesignFile):
        write_design_file(params, path)
    else:
        write_critic_file(params, path)
    return params


def result_file_name(definition: StudyDefinition) -> str:
    """The study folder's file of the best trial: ``critic.toml`` (the ACNFC's) or ``controller.toml``."""
    return "critic.toml" if definition.law is None else "controller.toml"


# ------------------------------------------------------------------------------------------- tables
#: A finished study's trials beside its definition: what reports read when the storage is not there.
TRIALS_TABLE = "trials.parquet"
#: The validation flights of a study's tuned and paper critic (``validate``), beside its definition.
VALIDATION_TABLE = "validation.parquet"
#: What a study writes into its folder (``sims.output.policy``): a folder holding a study is refused to a new one
#: (``--resume`` continues it; no ``--overwrite``: a study's trials may live in a shared database).
TUNE_OUTPUTS = CommandOutputs("sims.tune", "tuning study",
                              fixed=("definition.json", "study.db", "study.db-wal", "study.db-shm",
                                     "study.db-journal", "critic.toml", "controller.toml", TRIALS_TABLE,
                                     VALIDATION_TABLE, "timing.json"),
                              resumable=("definition.json", "study.db"), budgets=(("trials", "--trials"),),
                              flag="--folder", overwrite=False)
_META_KEY = b"sims"  # the Parquet schema metadata key holding a table's JSON metadata

_SCORE_TYPES = {"label": "string", "cost": "float64", "rmse_3d": "float64", "diverged": "bool",
                "diverged_at": "float64", "wall_s": "float64"}


def score_columns() -> list[tuple[str, str]]:
    """(name, Arrow type name) of a ``FlightScore`` row, in field order (a new field without a type fails here)."""
    return [(f.name, _SCORE_TYPES[f.name]) for f in dataclasses.fields(FlightScore)]


def write_rows(path: Path, rows: Sequence[dict], columns: Sequence[tuple[str, str]], meta: Any = None) -> Path:
    """Write ``rows`` (dicts with exactly the ``columns``' keys) as a Parquet table, ``meta`` as JSON in its metadata.

    Compressed and atomic (``sims.experiments.store.write_parquet``).

    Raises:
        ValueError: a row whose keys are not the columns (Arrow would drop an unknown key without a word).
    """
    import pyarrow as pa

    names = [name for name, _ in columns]
    for row in rows:
        if list(row) != names and set(row) != set(names):
            raise ValueError(f"{path.name}: a row has the keys {sorted(row)}, the table the columns {names}")
    schema = pa.schema([(name, pa.type_for_alias(kind)) for name, kind in columns],
                       metadata={_META_KEY: json.dumps(meta).encode()})
    return write_parquet(pa.Table.from_pylist(list(rows), schema=schema), path)


def read_rows(path: Path) -> tuple[list[dict], Any]:
    """The rows and the metadata ``write_rows`` wrote to ``path``."""
    import pyarrow.parquet as pq

    table = pq.read_table(path)
    meta = (table.schema.metadata or {}).get(_META_KEY)
    return table.to_pylist(), json.loads(meta) if meta is not None else None


def write_validation(folder: Path, scores: dict[str, list[FlightScore]]) -> Path:
    """``validate``'s flights as ``VALIDATION_TABLE`` in ``folder``: one row per (candidate, flight).

    The column ``candidate`` is ``tuned`` or ``paper``; the others are ``FlightScore``'s. A ``validation.json``
    beside it (the former form of the same rows) is superseded and removed.
    """
    rows = [{"candidate": which, **dataclasses.asdict(score)} for which, values in scores.items() for score in values]
    path = write_rows(folder / VALIDATION_TABLE, rows, [("candidate", "string"), *score_columns()])
    (folder / "validation.json").unlink(missing_ok=True)
    return path


def read_validation(folder: Path) -> dict[str, list[dict]]:
    """``{"tuned": rows, "paper": rows}`` of a study folder: its ``VALIDATION_TABLE``, or a former
    ``validation.json`` (the same rows as pretty-printed JSON); each row a ``FlightScore`` as a dict.

    Raises:
        FileNotFoundError: the folder holds neither.
    """
    path = folder / VALIDATION_TABLE
    if not path.exists() and (folder / "validation.json").exists():
        return json.loads((folder / "validation.json").read_text(encoding="utf-8"))
    rows, _ = read_rows(path)
    out: dict[str, list[dict]] = {}
    for row in rows:
        out.setdefault(row.pop("candidate"), []).append(row)
    return out


def export_trials(study: optuna.Study, path: Path) -> Path:
    """Write every trial of ``study`` to ``path`` as a compressed Parquet table, one row per trial.

    Columns: ``number``, ``state``, ``value``, ``datetime_start``, ``datetime_complete``, ``intermediate`` (the
    reported steps and values), ``user_attrs`` (JSON text) and ``params.NAME`` per parameter (Optuna's
    internal representation, null where a trial has none); the study's name and direction and the parameters'
    distributions are the file's metadata. The samplers' system attributes are left out: the table is for
    reading a study (``load_trials``), not for sampling on.

    Raises:
        ValueError: a parameter with different distributions in different trials (one column cannot say).
    """
    import pyarrow as pa

    trials = study.get_trials(deepcopy=False)
    distributions: dict[str, optuna.distributions.BaseDistribution] = {}
    for t in trials:
        for name, distribution in t.distributions.items():
            if distributions.setdefault(name, distribution) != distribution:
                raise ValueError(f"study {study.study_name!r}: parameter {name!r} has different distributions in "
                                 f"different trials")
    rows = [{"number": t.number, "state": t.state.name, "value": t.value, "datetime_start": t.datetime_start,
             "datetime_complete": t.datetime_complete,
             "intermediate": [{"step": k, "value": v} for k, v in sorted(t.intermediate_values.items())],
             "user_attrs": json.dumps(t.user_attrs),
             **{f"params.{name}": (d.to_internal_repr(t.params[name]) if name in t.params else None)
                for name, d in distributions.items()}} for t in trials]
    meta = {"study_name": study.study_name, "direction": study.direction.name,
            "distributions": {name: optuna.distributions.distribution_to_json(d) for name, d in distributions.items()}}
    schema = pa.schema([("number", pa.int64()), ("state", pa.string()), ("value", pa.float64()),
                        ("datetime_start", pa.timestamp("us")), ("datetime_complete", pa.timestamp("us")),
                        ("intermediate", pa.list_(pa.struct([("step", pa.int64()), ("value", pa.float64())]))),
                        ("user_attrs", pa.string()), *((f"params.{name}", pa.float64()) for name in distributions)],
                       metadata={_META_KEY: json.dumps(meta).encode()})
    return write_parquet(pa.Table.from_pylist(rows, schema=schema), path)


def load_trials(path: Path) -> optuna.Study:
    """The study ``export_trials`` wrote to ``path``, as an in-memory Optuna study (same trial numbers).

    Raises:
        ValueError: not such a table.
    """
    import pyarrow.parquet as pq

    table = pq.read_table(path)
    meta = (table.schema.metadata or {}).get(_META_KEY)
    if meta is None:
        raise ValueError(f"{path}: not a trials table (no {_META_KEY.decode()!r} metadata; export_trials writes it)")
    meta = json.loads(meta)
    distributions = {name: optuna.distributions.json_to_distribution(text)
                     for name, text in meta["distributions"].items()}
    trials = []
    for row in table.to_pylist():
        params = {name: d.to_external_repr(row[f"params.{name}"]) for name, d in distributions.items()
                  if row[f"params.{name}"] is not None}
        trials.append(optuna.trial.FrozenTrial(
            number=row["number"], state=TrialState[row["state"]], value=row["value"],
            datetime_start=row["datetime_start"], datetime_complete=row["datetime_complete"], params=params,
            distributions={name: distributions[name] for name in params}, user_attrs=json.loads(row["user_attrs"]),
            system_attrs={}, intermediate_values={i["step"]: i["value"] for i in row["intermediate"]},
            trial_id=row["number"]))
    verbosity = optuna.logging.get_verbosity()
    optuna.logging.set_verbosity(optuna.logging.WARNING)  # not "A new study created in memory" on every read
    try:
        study = optuna.create_study(study_name=meta["study_name"], direction=meta["direction"].lower())
        study.add_trials(trials)
    finally:
        optuna.logging.set_verbosity(verbosity)
    numbers = [t.number for t in study.get_trials(deepcopy=False)]
    if numbers != [t.number for t in trials]:  # the in-memory study numbers its trials 0, 1, ...
        raise ValueError(f"{path}: trial numbers {numbers[:3]}... are not 0, 1, ... in order")
    return study


def validate(definition: StudyDefinition, params: CriticParameters | DesignFile) -> dict[str, list[FlightScore]]:
    """Fly the validation set with the tuned and the paper's critic (a baseline: the tuned and the shipped
    design; never inside the objective). The rows keep the names ``tuned`` and ``paper``."""
    flights = definition.split.validation.flights()
    if isinstance(params, DesignFile):
        return {"tuned": fly_design(params.law, params.point, flights),
                "paper": fly_design(params.law, None, flights)}
    cascade = preset()
    return {"tuned": fly_candidate(params, definition.critic, cascade, flights),
            "paper": fly_candidate(None, definition.critic, cascade, flights)}
