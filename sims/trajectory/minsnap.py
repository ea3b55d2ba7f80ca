"""Minimum-snap piecewise polynomials through values at given times: the numerical core of ``Waypoints``.

Among all functions through the values v_0..v_N at times t_0 < ... < t_N, at rest at both ends (first, second
and third derivative zero), the one minimising the integral of the squared snap (4th derivative) is a 7th-order
polynomial on each segment (its Euler-Lagrange equation is d^8 p / dt^8 = 0) whose derivatives 1..6 are
continuous at the interior times (derivatives 1..3 because the cost must be finite, 4..6 as natural conditions;
only the 7th jumps). Those conditions are exactly as many linear equations as there are coefficients, so the
minimum-snap polynomial is the solution of one sparse, banded boundary-value system, solved here with SuperLU
(``scipy.sparse.linalg.splu``) for all axes at once. ``tests/test_trajectory_waypoints.py`` checks it against
the KKT system of the quadratic programme it replaces.

Each segment i is written in its normalised time tau = (t - t_i) / T_i in [0, 1] (T_i = t_{i+1} - t_i), which
keeps the system well conditioned for any time scale: p_i(tau) = sum_n c_{i,n} tau^n, n = 0..7, with
c_{i,0} = v_i substituted (so a waypoint is passed exactly: p_i(0) is v_i itself, not a solved approximation).
"""

import bisect
import math

import numpy as np

__all__ = ["ORDER", "PiecewisePolynomial", "minimum_snap_coefficients"]

ORDER = 7  # polynomial degree per segment: minimum snap (derivative 4) needs 2 * 4 - 1
_N_COEFFICIENTS = ORDER + 1
_REST_DERIVATIVES = 3  # velocity, acceleration and jerk are zero at both ends (rest to rest)
_JOIN_DERIVATIVES = 6  # derivatives 1..6 continuous at the interior times (2 * 4 - 2)


def minimum_snap_coefficients(times: np.ndarray, values: np.ndarray) -> np.ndarray:
    """(n_segments, 8, n_axes) coefficients c[i, n, axis] of p_i(tau) = sum_n c tau^n, tau = (t - t_i) / T_i.

    times: (n_points,) strictly increasing; values: (n_points, n_axes), n_points >= 2. Rest to rest, continuous
    through the 6th derivative at every interior time (the minimum-snap conditions, module docstring).
    """
    t = np.asarray(times, dtype=float)
    v = np.asarray(values, dtype=float)
    if v.ndim == 1:
        v = v[:, None]
    n_segments = len(t) - 1
    if n_segments < 1 or v.shape[0] != len(t):
        raise ValueError(f"need at least 2 times and one value row per time, got {len(t)} times, {v.shape[0]} rows")
    durations = np.diff(t)
    if not np.all(durations > 0.0):
        raise ValueError("times must be strictly increasing")

    unknowns = ORDER  # c_1..c_7 per segment; c_0 is the segment's start value
    rows: list[int] = []
    cols: list[int] = []
    data: list[float] = []
    rhs = np.zeros((unknowns * n_segments, v.shape[1]))
    row = 0

    def column(segment: int, power: int) -> int:
        return unknowns * segment + power - 1

    # Rows are divided by k! so that their entries are binomial coefficients C(n, k): d^k/dtau^k tau^n / k!.
    for k in range(1, _REST_DERIVATIVES + 1):  # rest at the start: c_{0,k} = 0
        rows.append(row), cols.append(column(0, k)), data.append(1.0)
        row += 1
    for i in range(n_segments):  # segment i ends at the next value: sum_{n>=1} c_{i,n} = v_{i+1} - v_i
        for n in range(1, _N_COEFFICIENTS):
            rows.append(row), cols.append(column(i, n)), data.append(1.0)
        rhs[row] = v[i + 1] - v[i]
        row += 1
        if i + 1 < n_segments:  # derivative k continuous in t: p_i^(k)(1) / T_i^k = p_{i+1}^(k)(0) / T_{i+1}^k
            ratio = durations[i] / durations[i + 1]
            for k in range(1, _JOIN_DERIVATIVES + 1):
                for n in range(k, _N_COEFFICIENTS):
                    rows.append(row), cols.append(column(i, n)), data.append(float(math.comb(n, k)))
                rows.append(row), cols.append(column(i + 1, k)), data.append(-(ratio ** k))
                row += 1
    for k in range(1, _REST_DERIVATIVES + 1):  # rest at the end: p_{N-1}^(k)(1) = 0
        for n in range(k, _N_COEFFICIENTS):
            rows.append(row), cols.append(column(n_segments - 1, n)), data.append(float(math.comb(n, k)))
        row += 1
    assert row == unknowns * n_segments, "the boundary-value system must be square"

    # scipy here, not at the top: the CLIs import this module through the trajectory tree, and scipy.sparse
    # costs their --help ~0.2 s; only a waypoint trajectory's construction needs it.
    import scipy.sparse
    import scipy.sparse.linalg

    matrix = scipy.sparse.csc_matrix((data, (rows, cols)), shape=(row, row))
    solution = scipy.sparse.linalg.splu(matrix).solve(rhs)  # (7 n_segments, n_axes)
    coefficients = np.empty((n_segments, _N_COEFFICIENTS, v.shape[1]))
    coefficients[:, 0, :] = v[:-1]
    coefficients[:, 1:, :] = solution.reshape(n_segments, unknowns, v.shape[1])
    return coefficients


class PiecewisePolynomial:
    """A piecewise polynomial in time from ``minimum_snap_coefficients``, held constant outside its times.

    Before the first time it holds the first value, after the last time the last value (derivatives zero); the
    last time itself gives the last value exactly. Evaluation: ``derivatives(t, max_order)`` (plain floats, for
    the control loop), ``evaluate(times, order)`` (vectorised) and ``segment_derivative`` (one segment, either
    side of a join, for tests).
    """

    def __init__(self, times: np.ndarray, values: np.ndarray, coefficients: np.ndarray) -> None:
        self.times = np.asarray(times, dtype=float)  # (n_points,) s
        self.values = np.asarray(values, dtype=float).reshape(len(self.times), -1)  # (n_points, n_axes)
        self.coefficients = np.asarray(coefficients, dtype=float)  # (n_segments, 8, n_axes), in tau
        self.durations = np.diff(self.times)  # (n_segments,) s
        self.n_axes = self.values.shape[1]
        # Derivative k in t of segment i as coefficients in tau: c_n n! / (n - k)! / T_i^k, for n = k..7.
        self._derivative_coefficients = []  # [k] -> (n_segments, 8 - k, n_axes)
        for k in range(_N_COEFFICIENTS):
            falling = np.array([math.perm(n, k) for n in range(k, _N_COEFFICIENTS)], dtype=float)
            self._derivative_coefficients.append(
                self.coefficients[:, k:, :] * falling[None, :, None] / self.durations[:, None, None] ** k)
        # The same as plain nested tuples [k][segment][axis] -> highest power first, for Horner in floats.
        self._horner = [[[tuple(float(c) for c in d[i, ::-1, axis]) for axis in range(self.n_axes)]
                         for i in range(len(self.durations))] for d in self._derivative_coefficients]
        self._breaks = [float(x) for x in self.times]
        self._first = tuple(float(x) for x in self.values[0])
        self._last = tuple(float(x) for x in self.values[-1])

    def derivatives(self, t: float, max_order: int) -> list[tuple[float, ...]]:
        """[k] -> (n_axes,) derivative k (k = 0..max_order) at time t, in plain floats."""
        zeros = (0.0,) * self.n_axes
        if t < self._breaks[0] or t >= self._breaks[-1]:
            held = self._first if t < self._breaks[0] else self._last
            return [held] + [zeros] * max_order
        i = bisect.bisect_right(self._breaks, t) - 1
        tau = (t - self._breaks[i]) / (self._breaks[i + 1] - self._breaks[i])
        out = []
        for k in range(max_order + 1):
            per_axis = []
            for highest_first in self._horner[k][i]:
                acc = 0.0
                for c in highest_first:
                    acc = acc * tau + c
                per_axis.append(acc)
            out.append(tuple(per_axis))
        return out

    def evaluate(self, times: np.ndarray, order: int = 0) -> np.ndarray:
        """(n, n_axes) derivative ``order`` at the (n,) times, vectorised (same arithmetic as ``derivatives``)."""
        t = np.asarray(times, dtype=float).reshape(-1)
        n_segments = len(self.durations)
        i = np.clip(np.searchsorted(self.times, t, side="right") - 1, 0, n_segments - 1)
        tau = (t - self.times[i]) / (self.times[i + 1] - self.times[i])
        d = self._derivative_coefficients[order]  # (n_segments, 8 - order, n_axes)
        acc = np.zeros((len(t), self.n_axes))
        for power in range(d.shape[1] - 1, -1, -1):
            acc = acc * tau[:, None] + d[i, power, :]
        held = np.zeros(self.n_axes) if order > 0 else None
        before, after = t < self.times[0], t >= self.times[-1]
        acc[before] = held if held is not None else self.values[0]
        acc[after] = held if held is not None else self.values[-1]
        return acc

    def segment_derivative(self, segment: int, tau: float, order: int) -> np.ndarray:
        """(n_axes,) derivative ``order`` in t of segment ``segment``'s polynomial at normalised time tau."""
        d = self._derivative_coefficients[order][segment]  # (8 - order, n_axes)
        return sum(d[p] * tau ** p for p in range(d.shape[0]))
