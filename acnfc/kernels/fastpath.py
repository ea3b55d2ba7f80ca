"""Kernels of the per-step hot path: TSK forward pass with update, and Mamdani critic.

One control step of six controllers must cost well under the 10 ms control period, and the
goal is <= 50 us (see docs/acnfc.md). A Mamdani centroid over a sampled universe touches every
sample, which plain Python or many tiny numpy calls cannot do that fast, so these kernels are
compiled with numba when it is installed.

Each kernel reads flat 1-D sequences and counts only (no shapes, no numpy calls), so the same
source runs compiled on numpy arrays or, without numba, interpreted on Python lists (list
indexing is several times cheaper than numpy scalar indexing). `COMPILED` says which; `buffer`
makes the matching container. The plain numpy reference implementations live in `tsk.py`,
`critics.py` and `learning.py`; the tests check these kernels against them.

The flight preset's learning modifications (acnfc.learning: dead-zone, normalised gain, freeze) only change
the scalar gain handed to ``tsk_step`` and are computed before it (in Python by ``ACNFC.step``, compiled by
``acnfc.kernels.fused``, the same operations); leakage and projection are the separate kernel ``leak_and_project``,
run after ``tsk_step`` only when one of them is on. ``tsk_step`` itself is unchanged, so the paper's path is
bit for bit what it was.

Membership functions are encoded as triples (code, center, shape):
    code SIGMOID_CODE:  shape = -sigma,       mu = 1 / (1 + exp(shape (x - c)))     (Eq. 11)
    code GAUSSIAN_CODE: shape = 2 sigma^2,    mu = exp(-(x - c)^2 / shape)          (Eq. 12)
which are the reference formulas of `membership.py` with the same operations in the same order.
"""

from __future__ import annotations

import math
from typing import Any, Callable, Sequence, TypeVar, cast

import numpy as np

from acnfc.membership import FuzzyPartition, MFKind

_F = TypeVar("_F", bound=Callable[..., Any])

from acnfc.kernels import jit as _numba

#: The kernels run compiled (numba installed, NUMBA_DISABLE_JIT unset): on arrays. Otherwise interpreted, on lists.
COMPILED: bool = _numba.ENABLED
# cache=True: compile once per machine, not once per process (a compile costs ~1 s). Deferred (acnfc.kernels.jit):
# importing this module does not import numba; the first kernel called does.
_jit = cast(Callable[[_F], _F], _numba.njit(cache=True, nogil=True))


SIGMOID_CODE = 0.0
GAUSSIAN_CODE = 1.0
# exp(709.78...) overflows; Python's math.exp raises there, numba's returns inf. Clamping keeps the
# compiled and interpreted kernels identical; the membership lost is below 1e-308.
_SIGMOID_EXP_LIMIT = 709.0

AND_MIN, AND_PRODUCT = 0, 1
IMPLICATION_MIN, IMPLICATION_PRODUCT = 0, 1
AGGREGATION_MAX, AGGREGATION_BOUNDED_SUM, AGGREGATION_SUM = 0, 1, 2
CENTROID_TRAPEZOID, CENTROID_SAMPLE_SUM = 0, 1

# Offsets into the critic's integer layout sequence.
LAYOUT_N_ERROR, LAYOUT_N_RATE, LAYOUT_N_OUT, LAYOUT_N_HALF = 0, 1, 2, 3
LAYOUT_AND, LAYOUT_IMPLICATION, LAYOUT_AGGREGATION, LAYOUT_CENTROID = 4, 5, 6, 7
LAYOUT_RULES = 8


def buffer(values: Sequence[float] | np.ndarray, *, integer: bool = False) -> Any:
    """A flat copy of `values` in the container the kernels run fastest on (array or list)."""
    flat = np.asarray(values, dtype=np.int64 if integer else np.float64).ravel()
    return flat.copy() if COMPILED else flat.tolist()


def encode_partition(partition: FuzzyPartition) -> list[float]:
    """The (code, center, shape) triples of a partition, flat, in table order."""
    encoded: list[float] = []
    for mf in partition.sets:
        if mf.kind is MFKind.SIGMOID:
            encoded += [SIGMOID_CODE, mf.center, -mf.sigma]
        else:
            encoded += [GAUSSIAN_CODE, mf.center, 2.0 * mf.sigma**2]
    return encoded


@_jit
def membership(code: float, center: float, shape: float, x: float) -> float:
    """One membership value from an encoded triple (Eqs. 11-12)."""
    if code == SIGMOID_CODE:
        z = shape * (x - center)
        if z > _SIGMOID_EXP_LIMIT:
            return 0.0
        return 1.0 / (1.0 + math.exp(z))
    d = x - center
    return math.exp(-(d * d) / shape)


@_jit
def tsk_step(
    e: float,
    e_dot: float,
    gain: float,
    update_first: bool,
    mf: Any,
    n_error: int,
    n_rate: int,
    w: Any,
    firing: Any,
    mu: Any,
) -> float:
    """TSK output (Eqs. 8-10) and consequent update (Eq. 18) in one pass.

    Args:
        e, e_dot: the two inputs.
        gain: g = sign(J) eta kappa r; the update is a_i += g e u_i, b_i += g e_dot u_i, c_i += g u_i.
        update_first: True to update before computing the output (UpdateOrder.UPDATE_THEN_ACT).
        mf: encoded error MFs (3 n_error) then error-rate MFs (3 n_rate).
        n_error, n_rate: MF counts; rule i = j n_rate + k for error set j, rate set k.
        w: consequents, (n_rules * 3) flat, rows (a_i, b_i, c_i); updated in place.
        firing: out, normalised firing strengths u_i, (n_rules).
        mu: scratch, (n_error + n_rate).

    Returns:
        The network output f, or NaN (and no update) if no rule fires at all.
    """
    for j in range(n_error):
        mu[j] = membership(mf[3 * j], mf[3 * j + 1], mf[3 * j + 2], e)
    for k in range(n_rate):
        m = n_error + k
        mu[m] = membership(mf[3 * m], mf[3 * m + 1], mf[3 * m + 2], e_dot)
    n_rules = n_error * n_rate
    total = 0.0
    i = 0
    for j in range(n_error):
        for k in range(n_rate):
            u = mu[j] * mu[n_error + k]  # Eq. 8: product AND
            firing[i] = u
            total += u
            i += 1
    if not total > 0.0:
        return math.nan
    for i in range(n_rules):
        firing[i] = firing[i] / total  # Eq. 9
    if update_first:
        _update(e, e_dot, gain, n_rules, w, firing)
    f = 0.0
    for i in range(n_rules):
        f += firing[i] * (w[3 * i] * e + w[3 * i + 1] * e_dot + w[3 * i + 2])  # Eq. 10
    if not update_first:
        _update(e, e_dot, gain, n_rules, w, firing)
    return f


@_jit
def _update(e: float, e_dot: float, gain: float, n_rules: int, w: Any, firing: Any) -> None:
    gain_e = gain * e
    gain_e_dot = gain * e_dot
    for i in range(n_rules):
        u = firing[i]
        w[3 * i] += gain_e * u  # Eq. 18, a_i
        w[3 * i + 1] += gain_e_dot * u  # Eq. 18, b_i
        w[3 * i + 2] += gain * u  # Eq. 18, c_i


@_jit
def squared_norm(values: Any, n: int) -> float:
    """Sum of squares of the first n values (the squared Frobenius norm of the consequents)."""
    total = 0.0
    for i in range(n):
        total += values[i] * values[i]
    return total


@_jit
def fuzzy_critic_signal(e: float, e_dot: float, params: Any, layout: Any, scratch: Any) -> float:
    """Mamdani critic output r(e, e_dot): centroid of the aggregated output set.

    The universe is sampled symmetrically, y = 0 and +-y_k, and the centroid is summed folded,
    num = sum_k q_k y_k (A(y_k) - A(-y_k)), den = A(0) + sum_k q_k (A(y_k) + A(-y_k)), so that a
    mirror-symmetric aggregate gives exactly r = 0 and mirrored inputs give exactly -r. The
    weights q_k are 1, except 1/2 at the universe ends for the trapezoid rule.

    Args:
        e, e_dot: the two inputs.
        params: floats, concatenated: encoded error MFs (3 n_error), error-rate MFs (3 n_rate),
            y_k (n_half), output memberships at 0 (n_out), at +y_k (n_half * n_out, sample-major),
            at -y_k (same).
        layout: ints: n_error, n_rate, n_out, n_half, AND code, implication code, aggregation
            code, centroid code, then the output-set index of each rule (n_error * n_rate,
            error-major).
        scratch: (n_error + n_rate + n_rules + n_out) floats.

    Returns:
        r, or NaN if the aggregated output set is empty (no rule fires).
    """
    n_error = layout[LAYOUT_N_ERROR]
    n_rate = layout[LAYOUT_N_RATE]
    n_out = layout[LAYOUT_N_OUT]
    n_half = layout[LAYOUT_N_HALF]
    and_op = layout[LAYOUT_AND]
    implication_op = layout[LAYOUT_IMPLICATION]
    aggregation_op = layout[LAYOUT_AGGREGATION]
    trapezoid = layout[LAYOUT_CENTROID] == CENTROID_TRAPEZOID
    n_rules = n_error * n_rate
    n_mu = n_error + n_rate

    for j in range(n_mu):
        x = e if j < n_error else e_dot
        scratch[j] = membership(params[3 * j], params[3 * j + 1], params[3 * j + 2], x)
    # Rule strengths (AND of the antecedents), stored after the memberships.
    i = 0
    for j in range(n_error):
        for k in range(n_rate):
            a = scratch[j]
            b = scratch[n_error + k]
            if and_op == AND_MIN:
                scratch[n_mu + i] = a if a < b else b
            else:
                scratch[n_mu + i] = a * b
            i += 1

    y_start = 3 * n_mu
    zero_start = y_start + n_half
    pos_start = zero_start + n_out
    neg_start = pos_start + n_half * n_out
    alpha_start = n_mu + n_rules
    max_min = aggregation_op == AGGREGATION_MAX and implication_op == IMPLICATION_MIN

    if aggregation_op == AGGREGATION_MAX:
        # Max aggregation commutes with a monotone implication: max_i imp(w_i, mu) =
        # imp(max_i w_i, mu), so rules sharing an output set collapse to one level alpha_o.
        for o in range(n_out):
            scratch[alpha_start + o] = 0.0
        for i in range(n_rules):
            o = layout[LAYOUT_RULES + i]
            s = scratch[n_mu + i]
            if s > scratch[alpha_start + o]:
                scratch[alpha_start + o] = s

    # The sample y = 0 counts once.
    if max_min:
        agg_zero, _ = _pair_max_min(params, zero_start, zero_start, scratch, alpha_start, n_out)
    else:
        agg_zero, _ = _pair_general(
            params, zero_start, zero_start, scratch, layout, n_mu, alpha_start, n_rules, n_out,
            implication_op, aggregation_op,
        )
    num = 0.0
    den = agg_zero
    for k in range(n_half):
        pos = pos_start + k * n_out
        neg = neg_start + k * n_out
        if max_min:  # the default, kept branch-free inside
            agg_pos, agg_neg = _pair_max_min(params, pos, neg, scratch, alpha_start, n_out)
        else:
            agg_pos, agg_neg = _pair_general(
                params, pos, neg, scratch, layout, n_mu, alpha_start, n_rules, n_out,
                implication_op, aggregation_op,
            )
        if trapezoid and k == n_half - 1:
            agg_pos *= 0.5  # the universe ends carry half a sample spacing each
            agg_neg *= 0.5
        num += params[y_start + k] * (agg_pos - agg_neg)
        den += agg_pos + agg_neg
    if not den > 0.0:
        return math.nan
    return num / den


@_jit
def _pair_max_min(
    params: Any, pos: int, neg: int, scratch: Any, alpha_start: int, n_out: int
) -> tuple[float, float]:
    """Aggregate A(+y), A(-y) of one sample pair: max over sets of min(alpha_o, mu_o)."""
    agg_pos = 0.0
    agg_neg = 0.0
    for o in range(n_out):
        level = scratch[alpha_start + o]
        mu_pos = params[pos + o]
        mu_neg = params[neg + o]
        v_pos = level if level < mu_pos else mu_pos
        v_neg = level if level < mu_neg else mu_neg
        if v_pos > agg_pos:
            agg_pos = v_pos
        if v_neg > agg_neg:
            agg_neg = v_neg
    return agg_pos, agg_neg


@_jit
def _pair_general(
    params: Any,
    pos: int,
    neg: int,
    scratch: Any,
    layout: Any,
    n_mu: int,
    alpha_start: int,
    n_rules: int,
    n_out: int,
    implication_op: int,
    aggregation_op: int,
) -> tuple[float, float]:
    """Aggregate A(+y), A(-y) of one sample pair for any implication and aggregation."""
    if aggregation_op == AGGREGATION_MAX:
        levels_start = alpha_start  # one level per output set
        n_terms = n_out
    else:
        levels_start = n_mu  # one term per rule
        n_terms = n_rules
    agg_pos = 0.0
    agg_neg = 0.0
    for t in range(n_terms):
        # The -y side walks the terms in mirrored order (rule j, k <-> n-1-j, n-1-k is term
        # n-1-t), so that for mirror-symmetric tables both sides add the same numbers in the
        # same order and sums stay exactly symmetric.
        t_neg = n_terms - 1 - t
        level_pos = scratch[levels_start + t]
        level_neg = scratch[levels_start + t_neg]
        if aggregation_op == AGGREGATION_MAX:
            o_pos = t
            o_neg = t_neg
        else:
            o_pos = layout[LAYOUT_RULES + t]
            o_neg = layout[LAYOUT_RULES + t_neg]
        mu_pos = params[pos + o_pos]
        mu_neg = params[neg + o_neg]
        if implication_op == IMPLICATION_MIN:
            v_pos = level_pos if level_pos < mu_pos else mu_pos
            v_neg = level_neg if level_neg < mu_neg else mu_neg
        else:
            v_pos = level_pos * mu_pos
            v_neg = level_neg * mu_neg
        if aggregation_op == AGGREGATION_MAX:
            if v_pos > agg_pos:
                agg_pos = v_pos
            if v_neg > agg_neg:
                agg_neg = v_neg
        else:
            agg_pos += v_pos
            agg_neg += v_neg
    if aggregation_op == AGGREGATION_BOUNDED_SUM:
        if agg_pos > 1.0:
            agg_pos = 1.0
        if agg_neg > 1.0:
            agg_neg = 1.0
    return agg_pos, agg_neg


@_jit
def leak_and_project(w: Any, seed: Any, n: int, leakage: float, radius: float) -> None:
    """In place: w <- w - leakage (w - seed), then w projected onto |w - seed| <= radius if radius > 0.

    The per-step form of ``acnfc.learning.leak_and_project`` (plain reference), same operations in the
    same order. Only called when one of the two is on, so the paper's path never runs it.
    """
    if leakage > 0.0:
        for i in range(n):
            w[i] -= leakage * (w[i] - seed[i])
    if radius > 0.0:
        total = 0.0
        for i in range(n):
            d = w[i] - seed[i]
            total += d * d
        distance = math.sqrt(total)
        if distance > radius:
            factor = radius / distance
            for i in range(n):
                w[i] = seed[i] + (w[i] - seed[i]) * factor
