"""The distance of a reading's four flights to the paper's Tables 8-10, and the flights that measure it.

The 18 cells: the 12 RMSEs of Tables 8-9 (PD and fuzzy, nominal and disturbed, x y z) as log-ratios
l = ln(ours / paper), and the six relative changes of Table 10 (fuzzy against PD, 100 (fuzzy - PD) / PD, nominal
then disturbed, x y z) as differences in points d = ours - paper. Each is normalised by the goal's tolerance:

    n_k = |l_k| / ln 1.1   (an RMSE within x1.1 of the paper's has n <= 1)
    n_j = |d_j| / 10       (a change within 10 points of the paper's has n <= 1)

The study minimises the worst cell, ``worst = max(n)``: the goal (every RMSE within x1.1 and every change within
10 points) is met exactly when ``worst <= 1``. ``rms = sqrt(mean(n^2))`` is recorded beside it. A reading whose
flights do not all complete has no RMSE to compare: it scores ``DIVERGED + sum over its diverged cases of
(1 - flown fraction)`` (above every reading that completes, an earlier divergence worse).
"""

from __future__ import annotations

import math
import shutil
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping, Sequence

from acnfc.critics import Critic
from sims.flight.metrics import PAPER_CHANGE_PERCENT, PAPER_RMSE_M
from sims.experiments.fit.space import CASES, Reading

__all__ = ["CELL_NAMES", "CHANGE_TOLERANCE_POINTS", "DIVERGED", "Fit", "OBJECTIVE", "RATIO_TOLERANCE", "fit_of",
           "fly_reading", "paper_changes", "relative_changes"]

#: The goal's tolerances: an RMSE within this factor of the paper's, a change within this many points.
RATIO_TOLERANCE = 1.1
CHANGE_TOLERANCE_POINTS = 10.0
#: The score of a reading with a diverged case: above any reading that completes all four (see the docstring).
DIVERGED = 100.0

OBJECTIVE = ("worst of the 18 normalised cells: |ln(ours/paper)| / ln 1.1 for the 12 RMSEs of Tables 8-9, "
             "|ours - paper| / 10 points for the 6 changes of Table 10 (<= 1: the goal met); a reading with a "
             f"diverged case scores {DIVERGED:g} + the sum over its diverged cases of (1 - flown fraction)")

_AXES = "xyz"
#: The cells' names, in the order of ``Fit.normalised``: 12 RMSEs (CASES' order, x y z), then 6 changes.
CELL_NAMES: tuple[str, ...] = (
    *(f"{c.value} {'disturbed' if d else 'nominal'} {a} RMSE" for c, d in CASES for a in _AXES),
    *(f"change {'disturbed' if d else 'nominal'} {a}" for d in (False, True) for a in _AXES),
)


def relative_changes(rmse: Mapping[tuple[Critic, bool], Sequence[float]]) -> tuple[float, ...]:
    """Table 10's change row, %: 100 (fuzzy - PD) / PD, nominal x y z then disturbed x y z."""
    return tuple(100.0 * (rmse[(Critic.FUZZY, d)][i] - rmse[(Critic.PD, d)][i]) / rmse[(Critic.PD, d)][i]
                 for d in (False, True) for i in range(3))


def paper_changes() -> tuple[float, ...]:
    """Table 10's change row as printed."""
    return tuple(PAPER_CHANGE_PERCENT)


@dataclass(frozen=True)
class Fit:
    """How far a reading's four flights are from Tables 8-10.

    Attributes:
        value: what the study minimises: ``worst``, or the divergence score.
        worst: max of ``normalised`` (NaN with a diverged case).
        rms: root mean square of ``normalised`` (NaN with a diverged case).
        log_ratios: (12,) ln(ours / paper), ``CASES``' order, x y z (NaN where diverged).
        change_errors: (6,) ours - paper, points (NaN where a case diverged).
        changes: (6,) our Table 10 change row, %.
        normalised: (18,) the normalised cells (``CELL_NAMES``).
        diverged: how many of the four cases diverged.
    """

    value: float
    worst: float
    rms: float
    log_ratios: tuple[float, ...]
    change_errors: tuple[float, ...]
    changes: tuple[float, ...]
    normalised: tuple[float, ...]
    diverged: int

    @property
    def worst_ratio(self) -> float:
        """The worst RMSE's factor from the paper's (>= 1, either way)."""
        return math.exp(max(abs(v) for v in self.log_ratios))

    @property
    def worst_change_error(self) -> float:
        """The worst change's distance from the paper's, points."""
        return max(abs(v) for v in self.change_errors)

    @property
    def goal_met(self) -> bool:
        return self.diverged == 0 and self.worst <= 1.0

    def to_json(self) -> dict[str, Any]:
        return {"value": self.value, "worst": self.worst, "rms": self.rms, "log_ratios": list(self.log_ratios),
                "change_errors": list(self.change_errors), "changes": list(self.changes),
                "diverged": self.diverged}


def fit_of(rmse: Mapping[tuple[Critic, bool], Sequence[float] | None],
           flown_fraction: Mapping[tuple[Critic, bool], float] | None = None) -> Fit:
    """The distance to the paper of the four cases' RMSEs (m, x y z; None for a diverged case).

    ``flown_fraction`` gives, for a diverged case, the fraction of the flight flown (default 0).
    A pure function of its arguments; the module docstring states the formula.
    """
    flown_fraction = flown_fraction or {}
    diverged = [case for case in CASES if rmse[case] is None]
    if diverged:
        value = DIVERGED + sum(1.0 - min(max(flown_fraction.get(case, 0.0), 0.0), 1.0) for case in diverged)
        nan6 = (math.nan,) * 6
        ratios = tuple(math.nan if rmse[(c, d)] is None else math.log(rmse[(c, d)][i] / PAPER_RMSE_M[(c.value, d)][i])
                       for c, d in CASES for i in range(3))
        return Fit(value, math.nan, math.nan, ratios, nan6, nan6, (math.nan,) * 18, len(diverged))
    ratios = tuple(math.log(float(rmse[(c, d)][i]) / PAPER_RMSE_M[(c.value, d)][i]) for c, d in CASES for i in range(3))
    changes = relative_changes({case: [float(v) for v in rmse[case]] for case in CASES})  # type: ignore[union-attr]
    errors = tuple(ours - paper for ours, paper in zip(changes, paper_changes()))
    normalised = (tuple(abs(v) / math.log(RATIO_TOLERANCE) for v in ratios)
                  + tuple(abs(v) / CHANGE_TOLERANCE_POINTS for v in errors))
    worst = max(normalised)
    rms = math.sqrt(sum(v * v for v in normalised) / len(normalised))
    return Fit(worst, worst, rms, ratios, errors, changes, normalised, 0)


def fly_reading(reading: Reading, *, trajectory: Any = None, seed: int = 0) -> tuple[Fit, dict[str, Any]]:
    """Fly the four cases of ``reading`` (on ``trajectory``, default Eq. 20's spiral, with ``seed``) and score them.

    Returns the fit and what a trial records: the RMSEs (None where diverged), the divergence times, the wall
    time. A flight that raises (a fuzzy critic where no rule fires, say) counts as diverged at its start.
    """
    from sims.flight.metrics import rmse as rmse_of
    from sims.flight.result import Outcome
    from sims.flight.run import run_flight

    began = time.perf_counter()
    folder = Path(tempfile.mkdtemp(prefix="fit-"))
    rmses: dict[tuple[Critic, bool], list[float] | None] = {}
    flown: dict[tuple[Critic, bool], float] = {}
    diverged_at: dict[str, float | None] = {}
    errors: dict[str, str] = {}
    try:
        for case, config in zip(CASES, reading.configs(folder, trajectory=trajectory, seed=seed)):
            label = f"{case[0].value} {'disturbed' if case[1] else 'nominal'}"
            try:
                result = run_flight(config)
            except (ValueError, ArithmeticError) as error:  # the controller refused a state: no flight to score
                rmses[case], flown[case], diverged_at[label] = None, 0.0, 0.0
                errors[label] = f"{type(error).__name__}: {error}"[:200]
                continue
            if result.outcome is Outcome.COMPLETED:
                rmses[case] = [float(v) for v in rmse_of(result)]
                diverged_at[label] = None
            else:
                rmses[case] = None
                flown[case] = result.flown_duration / config.duration
                diverged_at[label] = result.diverged_at
    finally:
        shutil.rmtree(folder, ignore_errors=True)
    fit = fit_of(rmses, flown)
    record = {"rmse_m": {f"{c.value} {'disturbed' if d else 'nominal'}": rmses[(c, d)] for c, d in CASES},
              "diverged_at_s": diverged_at, "wall_s": time.perf_counter() - began, **fit.to_json()}
    if errors:
        record["errors"] = errors
    return fit, record
