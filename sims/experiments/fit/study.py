"""The Optuna study over the readings of the paper: definition, storage, sampler, trials, export.

Stored and run as the critic studies are (``sims.experiments.tuning.study``, whose storage, worker loop and
export this reuses: budget slots, a killed worker's trial flown again, SIGINT/SIGTERM stopping the workers): a
folder under ``studies/`` holding ``definition.json`` (the space with every dimension's values and today's,
the objective, the cases, the sampler, the budget, the code version), the SQLite storage ``study.db`` (not
committed) and, when a run ends, ``trials.parquet`` (every trial: its parameters and the user attributes that
hold its RMSEs, changes and distance from the default), which the page reads. Each finished trial is
committed when it ends; an interrupt or a killed process loses none, and ``--resume`` continues to the budget.

The first trial of a new study is today's reading (enqueued), so the study's best is never worse than it.
"""

from __future__ import annotations

import enum
import functools
import math
import warnings
from dataclasses import dataclass
from typing import Any, Callable

import optuna
from optuna.storages import RDBStorage

from sims.experiments.fit.objective import OBJECTIVE, fly_reading
from sims.experiments.fit.space import CASES, SPACES, default_point, dimensions_of, distance_from_default, reading
from sims.experiments.store import code_version
from sims.experiments.tuning.study import finished_trials, run_trials, run_workers, storage_of

__all__ = ["FitDefinition", "FitSampler", "KIND", "SpaceMismatch", "open_fit_study", "optimize_fit", "suggest_point"]

#: What ``definition.json`` says this study is: a fit command refuses a folder of another kind (a critic study).
KIND = "reproduction-fit"


class FitSampler(enum.Enum):
    """The study's sampler."""

    TPE = "tpe"  # multivariate tree-structured Parzen estimator (categoricals and floats together)
    RANDOM = "random"  # independent uniform draws: what fANOVA's importances are least biased on


#: The fields of a stored dimension that say what was searched (the others are its description).
_SEARCHED = ("name", "option", "default", "values", "low", "high", "log", "space")


class SpaceMismatch(ValueError):
    """A stored study is not one of this space (another kind of study, or other dimensions or values)."""


@dataclass(frozen=True)
class FitDefinition:
    """What a fit study is: its name, space, sampler, budget and seed.

    Attributes:
        name: the study's name in its storage.
        space: ``text`` or ``stretch`` (``sims.experiments.fit.space.SPACES``).
        sampler: TPE or random.
        trials: the budget of finished trials.
        seed: the sampler's seed (worker k of session s uses seed + 1009 k + 100003 s).
        heartbeat_s: s between a running trial's heartbeats (``storage_of``).
    """

    name: str
    space: str = "text"
    sampler: FitSampler = FitSampler.TPE
    trials: int = 300
    seed: int = 0
    heartbeat_s: float = 10.0

    def __post_init__(self) -> None:
        if not self.name or any(c in self.name for c in "/\\ "):
            raise ValueError(f"study name must be a non-empty word without slashes or spaces, got {self.name!r}")
        if self.space not in SPACES:
            raise ValueError(f"unknown space {self.space!r}; spaces: {', '.join(SPACES)}")
        if not isinstance(self.sampler, FitSampler):
            raise ValueError(f"sampler must be a FitSampler, got {self.sampler!r}")
        if isinstance(self.trials, bool) or not isinstance(self.trials, int) or self.trials < 1:
            raise ValueError(f"trials must be a whole number >= 1, got {self.trials!r}")

    def to_json(self) -> dict[str, Any]:
        """JSON-ready: the fields, the space's dimensions (values, range, today's), the objective, the cases."""
        return {"kind": KIND, "name": self.name, "space": self.space, "sampler": self.sampler.value,
                "trials": self.trials, "seed": self.seed, "heartbeat_s": self.heartbeat_s,
                "dimensions": [d.to_json() for d in dimensions_of(self.space)], "objective": OBJECTIVE,
                "cases": [{"critic": c.value, "disturbed": d} for c, d in CASES],
                "flight": "Eq. 20's spiral (R 10 m, w 0.5 rad/s, c 1 m/s), 40 s, seed 0", "code_version": code_version()}

    @classmethod
    def from_json(cls, data: Any) -> FitDefinition:
        """The definition ``to_json`` wrote, checked against this code's space.

        Raises:
            SpaceMismatch: in one line: not a fit study, or its dimensions (names, values, ranges) are not this
                code's for its space.
        """
        if not isinstance(data, dict) or data.get("kind") != KIND:
            raise SpaceMismatch(f"study {data.get('name') if isinstance(data, dict) else '?'!r} is not a "
                                f"reproduction-fit study (its definition has no kind {KIND!r}); pass --study NEW")
        try:
            definition = cls(name=str(data["name"]), space=str(data["space"]), sampler=FitSampler(data["sampler"]),
                             trials=int(data["trials"]), seed=int(data["seed"]),
                             heartbeat_s=float(data.get("heartbeat_s", 10.0)))
        except (KeyError, TypeError, ValueError) as error:
            raise SpaceMismatch(f"study {data.get('name')!r}: its definition is not a fit definition ({error})") \
                from None
        # What is searched must match (names, values, ranges, scales, today's values); the prose may be reworded.
        stored = [{k: row.get(k) for k in _SEARCHED} for row in data.get("dimensions") or [] if isinstance(row, dict)]
        ours = [{k: d.to_json()[k] for k in _SEARCHED} for d in dimensions_of(definition.space)]
        if stored != ours:
            names = {row.get("name") for row in stored}
            changed = sorted({d["name"] for d in ours if d not in stored} | (names - {d["name"] for d in ours}))
            raise SpaceMismatch(f"study {definition.name!r} searched another space than this code's {definition.space!r} "
                                f"(dimensions differing: {', '.join(map(str, changed)) or 'their order'}): continuing "
                                f"it would mix two spaces; pass --study NEW")
        return definition


def _sampler(definition: FitDefinition, worker: int, session: int) -> optuna.samplers.BaseSampler:
    # As the critic study's: a resumed run must not replay the random draws of the run it continues.
    seed = definition.seed + 1009 * worker + 100_003 * session
    if definition.sampler is FitSampler.RANDOM:
        return optuna.samplers.RandomSampler(seed=seed)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # multivariate, group and constant_liar are "experimental"
        return optuna.samplers.TPESampler(seed=seed, multivariate=True, n_startup_trials=30, constant_liar=True)


def open_fit_study(definition: FitDefinition, url: str | RDBStorage, *, worker: int = 0,
                   create: bool = False) -> optuna.Study:
    """The study ``definition.name`` in ``url`` (or a storage) with the definition's sampler."""
    storage = url if isinstance(url, RDBStorage) else storage_of(url, definition)  # type: ignore[arg-type]
    session = 0
    if not create:
        session = len(storage.get_all_trials(storage.get_study_id_from_name(definition.name), deepcopy=False))
    common = dict(study_name=definition.name, storage=storage, sampler=_sampler(definition, worker, session))
    if create:
        study = optuna.create_study(direction="minimize", load_if_exists=True, **common)
        if "definition" not in study.user_attrs:
            study.set_user_attr("definition", definition.to_json())
        return study
    return optuna.load_study(**common)


def suggest_point(trial: optuna.Trial, space: str) -> dict[str, Any]:
    """One point of ``space`` from ``trial``: every dimension, also those another choice makes moot (the
    y_jacobian of angle outputs), so that every trial has every column."""
    point: dict[str, Any] = {}
    for d in dimensions_of(space):
        if d.categorical:
            point[d.name] = trial.suggest_categorical(d.name, list(d.values))
        else:
            point[d.name] = trial.suggest_float(d.name, d.low, d.high, log=d.log)
    return point


def objective_of(definition: FitDefinition) -> Callable[[optuna.Trial], float]:
    """The objective: build the reading, fly the four cases, record what they gave, return ``Fit.value``."""

    def objective(trial: optuna.Trial) -> float:
        point = suggest_point(trial, definition.space)
        fit, record = fly_reading(reading(point))
        for key, value in record.items():
            trial.set_user_attr(key, _json_safe(value))
        trial.set_user_attr("distance", distance_from_default(point))
        return fit.value

    return objective


def _json_safe(value: Any) -> Any:
    """NaN as None (Optuna's storage keeps user attributes as JSON)."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json_safe(v) for v in value]
    return value


def _open_worker(definition: FitDefinition, url: str,
                 worker: int) -> tuple[optuna.Study, RDBStorage, Callable[[optuna.Trial], float]]:
    """The fit study's ``Opener`` for ``run_workers`` (bound with ``functools.partial``)."""
    storage = storage_of(url, definition)
    return open_fit_study(definition, storage, worker=worker), storage, objective_of(definition)


def optimize_fit(definition: FitDefinition, url: str, *, jobs: int = 1,
                 on_progress: Callable[[int, int, float | None], None] | None = None,
                 poll_s: float = 2.0) -> tuple[optuna.Study, tuple[int, ...]]:
    """Run the study to its budget with ``jobs`` worker processes (1: in this process), as the tuning studies
    run (``sims.experiments.tuning.study.run_workers``: budget slots, a killed worker's trial flown again, SIGINT
    and SIGTERM recording the running trials as failed). Returns the study and the exit statuses of workers
    that died while the others finished it.

    ``on_progress(finished, total, best)`` after each trial (``jobs`` = 1) or each poll. Raises
    KeyboardInterrupt after stopping the workers (finished trials stay in the storage); RuntimeError if workers
    died before the budget was reached.
    """
    study = open_fit_study(definition, url, create=True)
    if not study.get_trials(deepcopy=False):
        study.enqueue_trial(default_point(definition.space), user_attrs={"default": True})

    def report(s: optuna.Study) -> None:
        if on_progress is not None:
            done = finished_trials(s)
            values = [t.value for t in done if t.value is not None]
            on_progress(len(done), definition.trials, min(values) if values else None)

    opener = functools.partial(_open_worker, definition, url)
    if jobs <= 1:
        worker_study, storage, objective = opener(0)
        run_trials(worker_study, storage, objective, definition.trials, definition,
                   callbacks=[lambda s, t: report(s)])
        return open_fit_study(definition, url), ()
    failed = run_workers(opener, definition, jobs, definition.trials, on_poll=lambda: report(study), poll_s=poll_s)
    report(study)
    done = len(finished_trials(study))
    if failed and done < definition.trials:
        raise RuntimeError(f"{len(failed)} fit worker(s) exited with codes {list(failed)} before the study reached "
                           f"{definition.trials} finished trials ({done}); the finished trials are kept in the "
                           f"storage, continue with --resume")
    return study, failed
