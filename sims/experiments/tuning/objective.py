"""The objective of the critic study: mean 3-D RMSE over the training flights, divergence as a penalty.

Each training flight costs its 3-D RMSE (sqrt(x^2 + y^2 + z^2) of Eq. 19's per-axis RMSEs) if it completes.
A diverged flight costs ``divergence_penalty`` = (number of training flights) x (the divergence limit on the
position error) x (2 - the fraction of the flight flown): a completed flight's 3-D RMSE is below that
limit (a larger error ends the flight as diverged), so one divergence lifts the mean above every
candidate that completes all flights — no diverging candidate can win — and an earlier divergence costs more,
which gives the sampler a slope to descend. The objective is the plain mean of the flight costs.
"""

from __future__ import annotations

import math
import os
import tempfile
import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from acnfc.cascade import CascadeOptions
from acnfc.critic_file import write_critic_file
from acnfc.critics import Critic
from acnfc.tuning import CriticParameters
from acnfc.baselines import Baseline
from acnfc.baselines.designs import DesignFile, write_design_file
from sims.config.tree import ACNFCController, BaselineController
from sims.flight.metrics import rmse
from sims.flight.result import FlightResult, Outcome
from sims.flight.run import run_flight
from sims.experiments.tuning.flights import TrainingFlight

__all__ = ["FlightScore", "divergence_penalty", "flight_cost", "fly_design", "fly_set", "mean_cost"]


@dataclass(frozen=True)
class FlightScore:
    """What one flight scored: its label, cost, 3-D RMSE (m, NaN if diverged), outcome and wall time (s)."""

    label: str
    cost: float
    rmse_3d: float
    diverged: bool
    diverged_at: float | None
    wall_s: float


def divergence_penalty(n_flights: int, max_position_error: float, flown_fraction: float) -> float:
    """The cost of a diverged flight: n_flights * limit * (2 - flown_fraction), in m (see the module doc)."""
    return n_flights * max_position_error * (2.0 - min(max(flown_fraction, 0.0), 1.0))


def flight_cost(result: FlightResult, n_flights: int, duration: float) -> tuple[float, float]:
    """(cost, 3-D RMSE) of one flight; the RMSE is NaN for a diverged flight."""
    if result.outcome is Outcome.COMPLETED:
        value = float(np.sqrt(np.sum(rmse(result) ** 2)))
        return value, value
    limit = float(result.info.get("limits.max_position_error", 10.0))
    return divergence_penalty(n_flights, limit, result.flown_duration / duration), math.nan


def mean_cost(scores: Sequence[FlightScore]) -> float:
    """The objective: the plain mean of the flight costs."""
    return float(sum(s.cost for s in scores) / len(scores))


def controller_for(critic: Critic, cascade: CascadeOptions, critic_file: str = "") -> ACNFCController:
    """The ACNFC a set is flown with: the critic, the preset, and the critic file ("" = the paper's)."""
    return ACNFCController(critic=critic, cascade=cascade, critic_params=critic_file)


def fly_set(flights: Sequence[TrainingFlight], controller: object, *,
            after_each: Callable[[int, list[FlightScore]], None] | None = None,
            n_for_penalty: int | None = None) -> list[FlightScore]:
    """Fly every flight with ``controller`` and score it; ``after_each(i, scores)`` after flight i (pruning).

    ``n_for_penalty`` is the number of flights the penalty scales with (default: ``len(flights)``).
    """
    n = n_for_penalty if n_for_penalty is not None else len(flights)
    scores: list[FlightScore] = []
    for i, flight in enumerate(flights):
        config = replace(flight.config, controller=controller)
        began = time.perf_counter()
        result = run_flight(config)
        cost, value = flight_cost(result, n, config.duration)
        scores.append(FlightScore(flight.label, cost, value, result.outcome is Outcome.DIVERGED, result.diverged_at,
                                  time.perf_counter() - began))
        if after_each is not None:
            after_each(i, scores)
    return scores


def fly_candidate(params: CriticParameters | None, critic: Critic, cascade: CascadeOptions,
                  flights: Sequence[TrainingFlight], *,
                  after_each: Callable[[int, list[FlightScore]], None] | None = None) -> list[FlightScore]:
    """Fly ``flights`` with the critic ``params`` (None: the paper's), through a critic file as users would."""
    if params is None:
        return fly_set(flights, controller_for(critic, cascade), after_each=after_each)
    handle, name = tempfile.mkstemp(prefix="critic-", suffix=".toml")
    os.close(handle)
    try:
        write_critic_file(params, name)
        return fly_set(flights, controller_for(critic, cascade, name), after_each=after_each)
    finally:
        Path(name).unlink(missing_ok=True)


def fly_design(law: str, point: dict | None, flights: Sequence[TrainingFlight], *,
               after_each: Callable[[int, list[FlightScore]], None] | None = None) -> list[FlightScore]:
    """Fly ``flights`` with the baseline ``law`` at design ``point`` (None: its shipped design), through a design
    file as users would (``--design``)."""
    if point is None:
        return fly_set(flights, BaselineController(Baseline(law)), after_each=after_each)
    handle, name = tempfile.mkstemp(prefix="design-", suffix=".toml")
    os.close(handle)
    try:
        write_design_file(DesignFile(law, point), name)
        return fly_set(flights, BaselineController(Baseline(law), design=name), after_each=after_each)
    finally:
        Path(name).unlink(missing_ok=True)
