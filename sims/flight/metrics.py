"""Tracking metrics of a flight: Eq. 19's RMSE and what else a comparison needs."""

from __future__ import annotations

import numpy as np

from sims.flight.result import FlightResult

__all__ = ["PAPER_CHANGE_PERCENT", "PAPER_RMSE_M", "max_abs_error", "rmse", "summary", "window_rmse_3d"]

#: Tables 8-10: RMSE in m of the ACNFC, keyed by (critic, disturbed) -> (x, y, z).
PAPER_RMSE_M: dict[tuple[str, bool], tuple[float, float, float]] = {
    ("pd", False): (0.0974, 0.1573, 0.0024),  # Table 8
    ("fuzzy", False): (0.0287, 0.0948, 0.0026),  # Table 8
    ("pd", True): (0.0980, 0.1540, 0.0023),  # Table 9
    ("fuzzy", True): (0.0274, 0.1358, 0.0025),  # Table 9
}

#: Table 10's "Change (%)" row as printed (fuzzy against PD): nominal x, y, z, then disturbed x, y, z. The
#: paper computed it from unrounded RMSEs, so it differs slightly from the rounded table entries.
PAPER_CHANGE_PERCENT: tuple[float, ...] = (-70.59, -39.78, 11.25, -72.01, -11.82, 7.71)


def rmse(result: FlightResult) -> np.ndarray:
    """(3,) Eq. 19 root-mean-square position error over all flown samples, m (NaN if none was flown).

    RMSE_j = sqrt(sum_k e_j(k)^2 / n) over the n flown control periods (a mean over n, not n - 1: Eq. 19
    measures this flight, it does not estimate a population's spread).
    """
    error = result.position_error
    if not len(error):  # a flight that diverged on its first period has no error to average
        return np.full(3, np.nan)
    return np.sqrt(np.mean(error * error, axis=0))


def window_rmse_3d(result: FlightResult, start: float, end: float) -> float:
    """3-D RMSE, m, over the flown samples with start <= t < end (Eq. 19's per-axis RMSEs combined as
    sqrt(x^2 + y^2 + z^2)); NaN if no flown sample lies in the window (a flight that diverged before it)."""
    error = result.position_error
    t = np.asarray(result.time)[: len(error)]
    inside = (t >= start) & (t < end)
    if not np.any(inside):
        return float("nan")
    part = error[inside]
    return float(np.sqrt(np.sum(np.mean(part * part, axis=0))))


def max_abs_error(result: FlightResult) -> np.ndarray:
    """(3,) largest |e| per axis over the flown samples, m (NaN if none was flown)."""
    error = result.position_error
    if not len(error):
        return np.full(3, np.nan)
    return np.abs(error).max(axis=0)


def summary(result: FlightResult) -> dict:
    """The JSON-ready metrics of a flight (``--metrics`` adds the configuration flown, ``result.info``).

    A flight that flew no period has no errors: RMSE and largest error are then None (JSON null), never 0.
    """
    x, y, z = (_number(v) for v in rmse(result))
    max_x, max_y, max_z = (_number(v) for v in max_abs_error(result))
    data = {
        "status": result.outcome.value,
        "message": result.message,
        "diverged_at_s": result.diverged_at,
        "rmse_m": {"x": x, "y": y, "z": z},
        "max_abs_error_m": {"x": max_x, "y": max_y, "z": max_z},
        "flown_s": result.flown_duration,
        "rotor_saturation_periods": int(np.count_nonzero(result.rotors_saturated)),
        "rotor_saturation_time_s": float(np.count_nonzero(result.rotors_saturated) * result.control_period),
        "rotor_saturation_events": int(np.sum(result.rotors_saturated)),
        "rmse_3d_m": float(np.sqrt(x * x + y * y + z * z)) if result.n_periods else None,
    }
    return data


def _number(value: float) -> float | None:
    return None if np.isnan(value) else float(value)
