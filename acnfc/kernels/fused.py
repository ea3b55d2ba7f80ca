"""One compiled call for a whole control period of ``ACNFCCascade``: the six ACNFCs and the glue of Fig. 2.

``ACNFCCascade.step`` interpreted costs six kernel calls plus some 60 lines of float arithmetic in Python
every 10 ms of flight; this module does the same operations, in the same order, inside one numba function
(``cascade_step``), so a period costs one dispatch. The interpreted path in ``cascade.py`` stays the
reference: ``tests/test_acnfc_fused.py`` checks that both give the same commands, diagnostics and learned
consequents bit for bit for every option set the kernel supports.

What the kernel supports (``supports``): every field of today's ``CascadeOptions`` with every value of its
Enums (so the reproduction default, ``literal()``, ``robust()``, ``flight()`` and every ablation of it, such as
``flight().without("leakage")``), PD and fuzzy critics with any ``MamdaniOptions`` and any tuned tables, gains
and schedules (``critics/*.toml``). The flight preset's robust switches are in it as ``ACNFCCascade.step`` and
``ACNFC.step`` do them: the jerk's tilt rate and the filtered attitude-reference rate in the attitude e_dot
(``ACNFCCascade._attitude_reference_rate``), the dead-zone on r and the normalised gain (``acnfc.learning``),
no update while the last command saturated a rotor (``ACNFCCascade.saturates``), then leakage and projection
(``_fastpath.leak_and_project``, the interpreted path's own kernel); the precision switches as
``ACNFCCascade`` does them (``_exact_tilt``, ``_exact_feedforward_tilt``, ``_feedforward_acceleration``,
``_tilt_acceleration``), the disturbance observers as ``_observe`` and ``_remember`` do them; each loop's numbers (dead-zone width,
normalisation scales, leakage per step, projection radius, seed) are read from the loop itself. A field the
kernel does not know (added to ``CascadeOptions`` later) is supported only at its default value, an Enum member
it does not know not at all; without numba (or with NUMBA_DISABLE_JIT=1) nothing is. In all those cases
``build`` returns None and the cascade runs its interpreted path.

State: the learned consequents and the firing strengths stay in each loop's own buffers (``ACNFC._w``,
``ACNFC._firing``), which the kernel updates in place, and each loop's ``_last`` is set as ``ACNFC.step``
sets it, so ``loop.consequents``, ``loop.diagnostics`` and ``loop.learning_signals()`` read the same values
on both paths. The cascade's memory (previous errors, previous attitude reference, the filtered reference rate
and its previous feedback part, whether the last command saturated, the jerk's tilt rate of this and the last
period, the observers' last period and estimates) lives in ``memory``.
When a loop would raise (non-finite input, no rule fires), the kernel stops before touching that loop and
the Python side calls the loop's own ``step`` with the same inputs, which raises the interpreted path's error.
"""

from __future__ import annotations

import math
import operator
from dataclasses import MISSING, fields
from typing import TYPE_CHECKING, Any

import numpy as np

from acnfc import learning
from acnfc import body_feedforward as _body
from acnfc import delay_test as _delay
from acnfc import rejoin as _rejoin
from acnfc.kernels import fastpath as _fastpath
from acnfc.interface import Command, LearningDiagnostics
from models.analytic import STATE_NAMES

if TYPE_CHECKING:
    from acnfc.options import CascadeOptions
    from models.state import State

__all__ = ["FusedCascade", "build", "cascade_step", "packed_step", "supports"]

_jit = _fastpath._jit

# Columns of the per-loop integer table.
_N_ERROR, _N_RATE, _MF_START, _FUZZY, _PARAMS_START, _PARAMS_STOP, _LAYOUT_START, _LAYOUT_STOP = range(8)
_SCRATCH_START, _SCRATCH_STOP, _RATES_START, _BREAKS_START, _N_BREAKS, _UPDATE_FIRST, _MU_START = range(8, 15)
_MAX_MIN, _TRANSPOSED_START, _AGGREGATE_ROW = range(15, 18)
# The robust learning of ``ACNFC.step`` (acnfc.learning): normalised gain on, leakage or projection on
# (``ACNFC._regularised``), where the loop's seed (the leakage target, the projection centre) starts.
_NORMALISED, _REGULARISED, _SEED_START = range(18, 21)
_N_INT = 21
# Columns of the per-loop float table: the critic's and Eq. 18's constants, then the robust learning's
# (``ACNFC._dead_zone``, ``_normalisation``, ``_leakage``, ``_projection_radius``; 0 where off).
_K1, _K2, _KAPPA, _SIGN, _OUTPUT_SCALE, _DEAD_ZONE, _NORMALISATION_E, _NORMALISATION_E_DOT, _LEAKAGE, _RADIUS = \
    range(10)
_N_FLOAT = 10
# The cascade's constants (floats) and switches (ints).
_DT, _GRAVITY, _MASS, _INERTIA_X, _INERTIA_Y, _INERTIA_Z, _TILT_LIMIT, _TILT_FLOOR = range(8)
# dt / (tau + dt) of attitude_reference_filter (NaN: none), Omega_max^2, then inverted Eq. 7's rows (16), then
# Eq. 4's drag factors k_x, k_y, k_z (``QuadrotorParams.drag_gains``, for drag_feedforward).
_REFERENCE_FILTER, _SQUARE_MAX, _INVERSE_MIXER = 8, 9, 10
_DRAG = _INVERSE_MIXER + 16
# Then the disturbance observers' dt / (tau + dt) (acceleration_observer, moment_observer; NaN: off) and Eq. 7's
# rows (16, for the realised controls of ``ACNFCCascade._remember``).
_ACCELERATION_GAIN, _MOMENT_GAIN, _MIXER = _DRAG + 3, _DRAG + 4, _DRAG + 5
# Then the re-join model's horizontal acceleration bound (``CascadeOptions.rejoin``; NaN: off) and the start gap
# it acts on, position and velocity (``ACNFCCascade._rejoin_start``).
_REJOIN_BOUND = _MIXER + 16
# Then the observers' faster dt / (tau + dt) while the delay test finds none (undelayed_moment_observer,
# undelayed_acceleration_observer; NaN: off), after the re-join bound's two start gaps.
_UNDELAYED_MOMENT_GAIN, _UNDELAYED_ACCELERATION_GAIN = _REJOIN_BOUND + 3, _REJOIN_BOUND + 4
(_POSITION_ACCELERATION, _THRUST_ACCELERATION, _ATTITUDE_ACCELERATION, _YAW_ROTATION, _FEEDFORWARD,
 _FINITE_DIFFERENCE, _HAS_TILT_LIMIT) = range(7)
# ``ACNFCCascade._attitude_reference_rate`` in the attitude e_dot (attitude_reference_filter or
# jerk_feedforward), the jerk's tilt rate in it (jerk and reference feed-forward with angle outputs), the
# filter on, and saturation_freeze.
_REFERENCE_RATE, _JERK_RATE, _HAS_REFERENCE_FILTER, _SATURATION_FREEZE = range(7, 11)
# The precision switches: exact_tilt, drag_feedforward, tilt_acceleration_feedforward.
_EXACT_TILT, _DRAG_FEEDFORWARD, _TILT_ACCELERATION = range(11, 14)
# The disturbance observers: acceleration_observer, moment_observer.
_ACCELERATION_OBSERVER, _MOMENT_OBSERVER = range(14, 16)
# The re-join model (``rejoin``), the body-frame attitude feed-forward (``body_feedforward``).
_REJOIN, _BODY_FEEDFORWARD = 16, 17
# The delay test (undelayed_moment_observer), and the faster translational observer with it.
_DELAY_TEST, _UNDELAYED_ACCELERATION = 18, 19
# memory: previous e of x, y, z, phi, theta, psi (NaN: none yet), previous phi_d, theta_d, psi_d, and 1.0
# once there is a previous attitude reference; then the previous feedback part of phi_d, theta_d and 1.0 once
# there is one (``_previous_feedback_reference``), the filtered phi_d', theta_d'
# (``_filtered_reference_rate``), and 1.0 while the last command saturated a rotor (``_saturated``).
_FEEDBACK_PHI, _FEEDBACK_THETA, _HAS_FEEDBACK, _RATE_PHI, _RATE_THETA, _SATURATED = range(10, 16)
# Then the jerk's phi_d', theta_d' of this period (``_feedforward_rate``, 0 until set), those of the last period
# and 1.0 once there are some (``_previous_feedforward_rate``), for tilt_acceleration_feedforward.
_FF_RATE_PHI, _FF_RATE_THETA, _PREVIOUS_FF_PHI, _PREVIOUS_FF_THETA, _HAS_PREVIOUS_FF = range(16, 21)
# Then the observers' memory (``ACNFCCascade._observed``): the last period's vx, vy, vz, p, q, r, thrust direction
# and realised U1..U4 (13), 1.0 once there is one, and the two estimates (``_acceleration_disturbance``,
# ``_angular_disturbance``, 0 until set).
_OBSERVED, _HAS_OBSERVED = 21, 34
_ACCELERATION_DISTURBANCE, _ANGULAR_DISTURBANCE = 35, 38
# Then the re-join model's state (``ACNFCCascade._rejoin_state``, acnfc/rejoin.py), NaN before the first period
# and then 1.0 while it acts or 0.0 for a flight that started on the reference (``_rejoin_active``), and the
# reference with its offset added (the reference ``cascade_step`` flies in that period).
_REJOIN_STATE, _REJOIN_FLAG, _REJOIN_REFERENCE = 41, 41 + _rejoin.SIZE, 42 + _rejoin.SIZE
# Then body_feedforward's memory (``ACNFCCascade._body_memory``, acnfc/body_feedforward.py; zero at the start).
_BODY_MEMORY = _REJOIN_REFERENCE + 14
# Then the feed-forward phi_d, theta_d of this period (``_feedforward_tilt``, 0 until set), for body_feedforward.
_FF_TILT_PHI, _FF_TILT_THETA = _BODY_MEMORY + _body.SIZE, _BODY_MEMORY + _body.SIZE + 1
# Then the delay test's memory (``ACNFCCascade._delay_test``, acnfc/delay_test.py; zero at the start).
_DELAY_TEST_MEMORY = _FF_TILT_THETA + 1
_MEMORY = _DELAY_TEST_MEMORY + _delay.SIZE
# The reference: position, velocity, acceleration, yaw, yaw rate, jerk.
_REFERENCE = 14
# out: U1..U4, phi_d, theta_d, psi_d, then per loop (e, e_dot, r, eta, effort, consequent norm).
_LOOP_OUT = 7
_OUT = _LOOP_OUT + 6 * 6


@_jit
def _critic_max_min(e: float, e_dot: float, params: Any, layout: Any, transposed: Any, first_row: int,
                    critic_scratch: Any, aggregate: Any) -> float:
    """``_fastpath.fuzzy_critic_signal`` for max aggregation of min-implied sets (the default), faster.

    The same numbers in the same order: the rule levels alpha_o as there, then the aggregate
    A(+-y_k) = max_o min(alpha_o, mu_o(+-y_k)) of every sample at once, output set by output set, over the
    output memberships laid out set-major (rows ``first_row`` .. ``first_row + n_out - 1`` of ``transposed``,
    each mu_o at +y_1..+y_n_half then -y_1..-y_n_half) so that the compiler can vectorise it (max and min
    are exact: the order of the terms cannot change a bit); then the centroid's sums over k in the kernel's
    order. ``aggregate``: (>= 2 n_half,) work space.
    """
    n_error = layout[_fastpath.LAYOUT_N_ERROR]
    n_rate = layout[_fastpath.LAYOUT_N_RATE]
    n_out = layout[_fastpath.LAYOUT_N_OUT]
    n_half = layout[_fastpath.LAYOUT_N_HALF]
    product_and = layout[_fastpath.LAYOUT_AND] == _fastpath.AND_PRODUCT
    trapezoid = layout[_fastpath.LAYOUT_CENTROID] == _fastpath.CENTROID_TRAPEZOID
    n_mu = n_error + n_rate
    for j in range(n_mu):
        x = e if j < n_error else e_dot
        critic_scratch[j] = _fastpath.membership(params[3 * j], params[3 * j + 1], params[3 * j + 2], x)
    alpha_start = n_mu  # the per-set levels, after the memberships
    for o in range(n_out):
        critic_scratch[alpha_start + o] = 0.0
    i = 0
    for j in range(n_error):
        for k in range(n_rate):
            a = critic_scratch[j]
            b = critic_scratch[n_error + k]
            if product_and:
                strength = a * b
            else:
                strength = a if a < b else b
            o = layout[_fastpath.LAYOUT_RULES + i]
            if strength > critic_scratch[alpha_start + o]:
                critic_scratch[alpha_start + o] = strength
            i += 1

    zero_start = 3 * n_mu + n_half
    agg_zero = 0.0
    for o in range(n_out):
        level = critic_scratch[alpha_start + o]
        mu = params[zero_start + o]
        v = level if level < mu else mu
        if v > agg_zero:
            agg_zero = v
    n_all = 2 * n_half  # +y_k then -y_k
    # Contiguous rows and a loop over a range: what lets the compiler vectorise the min and max.
    for k in range(n_all):
        aggregate[k] = 0.0
    for o in range(n_out):
        level = critic_scratch[alpha_start + o]
        row = transposed[first_row + o]
        for k in range(n_all):
            mu = row[k]
            v = level if level < mu else mu
            current = aggregate[k]
            aggregate[k] = v if v > current else current

    y_start = 3 * n_mu
    num = 0.0
    den = agg_zero
    for k in range(n_half):
        agg_pos = aggregate[k]
        agg_neg = aggregate[n_half + k]
        if trapezoid and k == n_half - 1:
            agg_pos *= 0.5
            agg_neg *= 0.5
        num += params[y_start + k] * (agg_pos - agg_neg)
        den += agg_pos + agg_neg
    if not den > 0.0:
        return math.nan
    return num / den


# acnfc.learning's own scalar functions, compiled: the kernel shapes r and normalises Eq. 18's gain with the
# code ACNFC.step calls (numba's cache does not see learning.py change: see sims/flight/compiled.py's digest).
_dead_zone = _jit(learning.dead_zone)
_normalised_gain = _jit(learning.normalised_gain)


@_jit
def _loop(i: int, t: float, e: float, e_dot: float, adapt: bool, ints: Any, floats: Any, mf: Any, params: Any,
          layout: Any, transposed: Any, aggregate: Any, rates: Any, breaks: Any, seeds: Any, scratch: Any, w: Any,
          firing: Any, out: Any) -> bool:
    """``ACNFC.step(t, e, e_dot, adapt)`` of loop ``i`` (critic, Eq. 18 gain with the dead-zone and the
    normalisation, ``tsk_step``, leakage and projection); False, with nothing changed, where ``ACNFC.step``
    would raise. Writes e, e_dot, r, eta and the effort to ``out``."""
    base = _LOOP_OUT + 6 * i
    out[base] = e
    out[base + 1] = e_dot
    if not (math.isfinite(t) and math.isfinite(e) and math.isfinite(e_dot)):
        return False
    # bisect.bisect_right(breakpoints_s, t) over strictly increasing breakpoints.
    n_breaks = ints[i * _N_INT + _N_BREAKS]
    start = ints[i * _N_INT + _BREAKS_START]
    interval = 0
    while interval < n_breaks and breaks[start + interval] <= t:
        interval += 1
    eta = rates[ints[i * _N_INT + _RATES_START] + interval]
    if ints[i * _N_INT + _MAX_MIN] != 0:
        r = _critic_max_min(
            e, e_dot, params[ints[i * _N_INT + _PARAMS_START]:ints[i * _N_INT + _PARAMS_STOP]],
            layout[ints[i * _N_INT + _LAYOUT_START]:ints[i * _N_INT + _LAYOUT_STOP]], transposed, ints[i * _N_INT + _TRANSPOSED_START],
            scratch[ints[i * _N_INT + _SCRATCH_START]:ints[i * _N_INT + _SCRATCH_STOP]],
            aggregate[ints[i * _N_INT + _AGGREGATE_ROW]])
        if r != r:
            return False
    elif ints[i * _N_INT + _FUZZY] != 0:
        r = _fastpath.fuzzy_critic_signal(
            e, e_dot, params[ints[i * _N_INT + _PARAMS_START]:ints[i * _N_INT + _PARAMS_STOP]],
            layout[ints[i * _N_INT + _LAYOUT_START]:ints[i * _N_INT + _LAYOUT_STOP]],
            scratch[ints[i * _N_INT + _SCRATCH_START]:ints[i * _N_INT + _SCRATCH_STOP]])
        if r != r:
            return False
    else:
        r = floats[i * _N_FLOAT + _K1] * e + floats[i * _N_FLOAT + _K2] * e_dot
    # ACNFC.step: without a dead-zone the shaped signal is r itself, so the paper's gain is this expression too.
    shaped = _dead_zone(r, floats[i * _N_FLOAT + _DEAD_ZONE])
    gain = floats[i * _N_FLOAT + _SIGN] * eta * floats[i * _N_FLOAT + _KAPPA] * shaped
    if ints[i * _N_INT + _NORMALISED] != 0:
        gain = _normalised_gain(gain, e, e_dot, (floats[i * _N_FLOAT + _NORMALISATION_E],
                                                 floats[i * _N_FLOAT + _NORMALISATION_E_DOT]))
    if not adapt:
        gain = 0.0
    n_error = ints[i * _N_INT + _N_ERROR]
    n_rate = ints[i * _N_INT + _N_RATE]
    mf_start = ints[i * _N_INT + _MF_START]
    mu_start = ints[i * _N_INT + _MU_START]
    f = _fastpath.tsk_step(e, e_dot, gain, ints[i * _N_INT + _UPDATE_FIRST] != 0,
                           mf[mf_start:mf_start + 3 * (n_error + n_rate)], n_error, n_rate, w, firing,
                           scratch[mu_start:mu_start + n_error + n_rate])
    if f != f:
        return False
    if ints[i * _N_INT + _REGULARISED] != 0:
        seed_start = ints[i * _N_INT + _SEED_START]
        _fastpath.leak_and_project(w, seeds[seed_start:seed_start + len(w)], len(w), floats[i * _N_FLOAT + _LEAKAGE],
                                   floats[i * _N_FLOAT + _RADIUS])
    out[base + 2] = r
    out[base + 3] = eta
    out[base + 4] = floats[i * _N_FLOAT + _OUTPUT_SCALE] * f
    return True


@_jit
def cascade_step(t: float, s: Any, ref: Any, constants: Any, switches: Any, ints: Any, floats: Any, mf: Any,
                 params: Any, layout: Any, transposed: Any, aggregate: Any, rates: Any, breaks: Any, seeds: Any,
                 scratch: Any, ws: Any, firings: Any, memory: Any, out: Any) -> int:
    """One control period of ``ACNFCCascade.step`` (Fig. 2), the same operations in the same order.

    Args:
      t: s. s: (12,) state in ``STATE_NAMES`` order. ref: (14,) position, velocity, acceleration, yaw, yaw
        rate, jerk of the reference. constants, switches: the cascade's options and vehicle (see the module's
        column names). ints, floats: (6, ...) per-loop tables. mf, params, layout, rates, breaks, seeds: the
        loops' MF encodings, critic parameters and layouts, learning-rate schedules, initial consequents,
        concatenated. transposed: the max-min critics' output memberships set-major and their work space
        (``_critic_max_min``). scratch: work space. ws, firings: the six loops' consequent and
        firing-strength buffers (updated in place).
      memory: (_MEMORY,) the cascade's memory (updated). out: (43,) results (see ``_OUT``).

    Returns:
      -1, or the index of the loop whose ``ACNFC.step`` would raise (the loops before it have stepped).
    """
    dt = constants[_DT]
    g = constants[_GRAVITY]
    if switches[_REJOIN] != 0:
        ref = _rejoined(s, ref, constants, switches, memory)
    observe = switches[_ACCELERATION_OBSERVER] != 0 or switches[_MOMENT_OBSERVER] != 0
    if observe:
        _observe(s, constants, switches, memory)
    xd, yd, zd, vxd, vyd, vzd, axd, ayd, azd = ref[0], ref[1], ref[2], ref[3], ref[4], ref[5], ref[6], ref[7], ref[8]
    if switches[_DRAG_FEEDFORWARD] != 0:
        axd, ayd, azd, _jx, _jy, _jz = _feedforward_acceleration(ref, constants)
    if switches[_ACCELERATION_OBSERVER] != 0:
        d = _ACCELERATION_DISTURBANCE
        axd, ayd, azd = axd - memory[d], ayd - memory[d + 1], azd - memory[d + 2]
    ex, ey, ez = xd - s[0], yd - s[1], zd - s[2]
    finite_difference = switches[_FINITE_DIFFERENCE] != 0
    if finite_difference:
        ex_dot = _difference(ex, 0, dt, memory)
        ey_dot = _difference(ey, 1, dt, memory)
        ez_dot = _difference(ez, 2, dt, memory)
    else:
        ex_dot, ey_dot, ez_dot = vxd - s[3], vyd - s[4], vzd - s[5]

    freeze = switches[_SATURATION_FREEZE] != 0
    adapt = not (freeze and memory[_SATURATED] != 0.0)  # no update while the last command saturated
    if not _loop(0, t, ex, ex_dot, adapt, ints, floats, mf, params, layout, transposed, aggregate, rates,
                 breaks, seeds, scratch, ws[0], firings[0], out):
        return 0
    fx = out[_LOOP_OUT + 4]
    if not _loop(1, t, ey, ey_dot, adapt, ints, floats, mf, params, layout, transposed, aggregate, rates,
                 breaks, seeds, scratch, ws[1], firings[1], out):
        return 1
    fy = out[_LOOP_OUT + 6 + 4]
    if not _loop(2, t, ez, ez_dot, adapt, ints, floats, mf, params, layout, transposed, aggregate, rates,
                 breaks, seeds, scratch, ws[2], firings[2], out):
        return 2
    fz = out[_LOOP_OUT + 12 + 4]

    feedforward = switches[_FEEDFORWARD] != 0
    if switches[_POSITION_ACCELERATION] != 0:
        if feedforward:
            fx, fy = fx + axd, fy + ayd
        theta_d, phi_d = fx / g, -fy / g
    else:
        theta_d, phi_d = fx, fy
        if feedforward:
            theta_d, phi_d = theta_d + axd / g, phi_d - ayd / g
    yaw_rotation = switches[_YAW_ROTATION] != 0
    if yaw_rotation:
        c, sn = math.cos(s[8]), math.sin(s[8])
        theta_d, phi_d = theta_d * c - phi_d * sn, theta_d * sn + phi_d * c
    thrust_acceleration = switches[_THRUST_ACCELERATION] != 0
    if thrust_acceleration and feedforward:
        fz += azd
    if switches[_EXACT_TILT] != 0 and feedforward:  # ACNFCCascade._exact_tilt
        small_theta, small_phi = axd / g, -ayd / g
        if yaw_rotation:
            c, sn = math.cos(s[8]), math.sin(s[8])
            small_theta, small_phi = small_theta * c - small_phi * sn, small_theta * sn + small_phi * c
        exact_phi, exact_theta, _phi_rate, _theta_rate = _exact_feedforward_tilt(ref, s[8], g, constants, switches,
                                                                                 memory)
        theta_d, phi_d = theta_d - small_theta + exact_theta, phi_d - small_phi + exact_phi
    if switches[_HAS_TILT_LIMIT] != 0:
        limit = constants[_TILT_LIMIT]
        theta_d = -limit if theta_d < -limit else (limit if theta_d > limit else theta_d)
        phi_d = -limit if phi_d < -limit else (limit if phi_d > limit else phi_d)
    psi_d = ref[9]

    phi, theta = s[6], s[7]
    cphi, sphi, ctheta = math.cos(phi), math.sin(phi), math.cos(theta)
    mass = constants[_MASS]
    if thrust_acceleration:
        tilt = cphi * ctheta
        floor = constants[_TILT_FLOOR]
        u1 = mass * (g + fz) / (tilt if tilt > floor else floor)
    else:
        u1 = fz + (mass * azd if feedforward else 0.0)

    e_phi, e_theta, e_psi = phi_d - phi, theta_d - theta, psi_d - s[8]
    if finite_difference:
        e_phi_dot = _difference(e_phi, 3, dt, memory)
        e_theta_dot = _difference(e_theta, 4, dt, memory)
        e_psi_dot = _difference(e_psi, 5, dt, memory)
    else:
        q, r = s[10], s[11]
        ttheta = math.tan(theta)
        yaw_rate = ref[10]
        if switches[_REFERENCE_RATE] != 0:
            phi_d_rate, theta_d_rate = _attitude_reference_rate(phi_d, theta_d, ref, s[8], g, dt, constants,
                                                                switches, memory)
        elif memory[9] == 0.0:
            phi_d_rate = theta_d_rate = 0.0
        else:
            phi_d_rate, theta_d_rate = (phi_d - memory[6]) / dt, (theta_d - memory[7]) / dt
        e_phi_dot = phi_d_rate - (s[9] + sphi * ttheta * q + cphi * ttheta * r)
        e_theta_dot = theta_d_rate - (cphi * q - sphi * r)
        e_psi_dot = yaw_rate - (sphi * q + cphi * r) / ctheta
    memory[6], memory[7], memory[8], memory[9] = phi_d, theta_d, psi_d, 1.0
    out[4], out[5], out[6] = phi_d, theta_d, psi_d
    out[0] = u1

    if not _loop(3, t, e_phi, e_phi_dot, adapt, ints, floats, mf, params, layout, transposed, aggregate, rates,
                 breaks, seeds, scratch, ws[3], firings[3], out):
        return 3
    if not _loop(4, t, e_theta, e_theta_dot, adapt, ints, floats, mf, params, layout, transposed, aggregate, rates,
                 breaks, seeds, scratch, ws[4], firings[4], out):
        return 4
    if not _loop(5, t, e_psi, e_psi_dot, adapt, ints, floats, mf, params, layout, transposed, aggregate, rates,
                 breaks, seeds, scratch, ws[5], firings[5], out):
        return 5
    u2, u3, u4 = out[_LOOP_OUT + 18 + 4], out[_LOOP_OUT + 24 + 4], out[_LOOP_OUT + 30 + 4]
    if switches[_ATTITUDE_ACCELERATION] != 0:
        u2, u3, u4 = constants[_INERTIA_X] * u2, constants[_INERTIA_Y] * u3, constants[_INERTIA_Z] * u4
    if switches[_BODY_FEEDFORWARD] != 0:
        du2, du3, du4 = _attitude_moment(memory[_BODY_MEMORY:_BODY_MEMORY + _body.SIZE], memory[_FF_TILT_PHI],
                                         memory[_FF_TILT_THETA], memory[_FF_RATE_PHI], memory[_FF_RATE_THETA],
                                         ref[10], constants[_INERTIA_X], constants[_INERTIA_Y],
                                         constants[_INERTIA_Z], dt)
        u2, u3, u4 = u2 + du2, u3 + du3, u4 + du4
    elif switches[_TILT_ACCELERATION] != 0:  # ACNFCCascade._tilt_acceleration
        rate_phi, rate_theta = memory[_FF_RATE_PHI], memory[_FF_RATE_THETA]
        had_previous = memory[_HAS_PREVIOUS_FF] != 0.0
        previous_phi, previous_theta = memory[_PREVIOUS_FF_PHI], memory[_PREVIOUS_FF_THETA]
        memory[_PREVIOUS_FF_PHI], memory[_PREVIOUS_FF_THETA], memory[_HAS_PREVIOUS_FF] = rate_phi, rate_theta, 1.0
        if had_previous:
            phi_dd, theta_dd = (rate_phi - previous_phi) / dt, (rate_theta - previous_theta) / dt
        else:
            phi_dd = theta_dd = 0.0
        u2, u3 = u2 + constants[_INERTIA_X] * phi_dd, u3 + constants[_INERTIA_Y] * theta_dd
    if switches[_MOMENT_OBSERVER] != 0:
        d = _ANGULAR_DISTURBANCE
        u2, u3, u4 = (u2 - constants[_INERTIA_X] * memory[d], u3 - constants[_INERTIA_Y] * memory[d + 1],
                      u4 - constants[_INERTIA_Z] * memory[d + 2])
    if freeze:
        memory[_SATURATED] = 1.0 if _saturates(u1, u2, u3, u4, constants) else 0.0
    if observe:
        _remember(s, u1, u2, u3, u4, constants, memory)
    out[1], out[2], out[3] = u2, u3, u4
    for i in range(6):
        w = ws[i]
        out[_LOOP_OUT + 6 * i + 5] = math.sqrt(_fastpath.squared_norm(w, len(w)))
    return -1


_rejoin_update = _jit(_rejoin.rejoin_update)
_delay_test = _jit(_delay.delay_test)
_attitude_moment = _jit(_body.attitude_moment)


@_jit
def _rejoined(s: Any, ref: Any, constants: Any, switches: Any, memory: Any) -> Any:
    """``ACNFCCascade._rejoined``: the reference plus the re-join model's offset (in ``memory``, or ``ref``
    itself for a flight that started on the reference), then one period of the model. The reference's jerk is
    taken only where the cascade reads it (``_JERK_RATE``): a compiled flight loop writes it, ``FusedCascade.step``
    writes zeros, and the memory of both stays the same."""
    m = memory[_REJOIN_STATE:_REJOIN_STATE + _rejoin.SIZE]
    if memory[_REJOIN_FLAG] != memory[_REJOIN_FLAG]:  # NaN: the first period
        active = False
        for i in range(3):
            m[i] = s[i] - ref[i]
            m[3 + i] = s[3 + i] - ref[3 + i]
            m[6 + i] = 0.0
            m[9 + i] = 0.0
            if abs(m[i]) > constants[_REJOIN_BOUND + 1] or abs(m[3 + i]) > constants[_REJOIN_BOUND + 2]:
                active = True
        memory[_REJOIN_FLAG] = 1.0 if active else 0.0
    if memory[_REJOIN_FLAG] == 0.0:
        return ref
    shifted = memory[_REJOIN_REFERENCE:_REJOIN_REFERENCE + 14]
    shifted[9], shifted[10] = ref[9], ref[10]  # the yaw and its rate, as given; the rest offset below
    for i in range(3):
        shifted[i] = ref[i] + m[i]
        shifted[3 + i] = ref[3 + i] + m[3 + i]
        shifted[6 + i] = ref[6 + i] + m[6 + i]
        shifted[11 + i] = (ref[11 + i] if switches[_JERK_RATE] != 0 else 0.0) + m[9 + i]
    _rejoin_update(m, constants[_REJOIN_BOUND], constants[_DT])
    return shifted


@_jit
def _saturates(u1: float, u2: float, u3: float, u4: float, constants: Any) -> bool:
    """``ACNFCCascade.saturates``: inverted Eq. 7 needs a squared rotor speed outside [0, Omega_max^2]."""
    top = constants[_SQUARE_MAX]
    for i in range(4):
        row = _INVERSE_MIXER + 4 * i
        square = constants[row] * u1 + constants[row + 1] * u2 + constants[row + 2] * u3 + constants[row + 3] * u4
        if square < 0.0 or square > top:
            return True
    return False


@_jit
def _attitude_reference_rate(phi_d: float, theta_d: float, ref: Any, psi: float, g: float, dt: float,
                             constants: Any, switches: Any, memory: Any) -> tuple[float, float]:
    """``ACNFCCascade._attitude_reference_rate``: (phi_d', theta_d'), the differenced feedback part of the
    reference through the first-order filter, plus the jerk's tilt rate (updates ``memory``)."""
    feedforward_phi = feedforward_theta = 0.0
    jerk_phi = jerk_theta = 0.0
    if switches[_JERK_RATE] != 0:
        if switches[_EXACT_TILT] != 0:
            feedforward_phi, feedforward_theta, jerk_phi, jerk_theta = _exact_feedforward_tilt(ref, psi, g, constants,
                                                                                               switches, memory)
        else:
            if switches[_DRAG_FEEDFORWARD] != 0:
                ax, ay, _az, jx, jy, _jz = _feedforward_acceleration(ref, constants)
            else:
                ax, ay = ref[6], ref[7]
                jx, jy = ref[11], ref[12]
            if switches[_ACCELERATION_OBSERVER] != 0:
                ax, ay = ax - memory[_ACCELERATION_DISTURBANCE], ay - memory[_ACCELERATION_DISTURBANCE + 1]
            feedforward_phi, feedforward_theta = -ay / g, ax / g
            jerk_phi, jerk_theta = -jy / g, jx / g
            if switches[_YAW_ROTATION] != 0:
                c, sn = math.cos(psi), math.sin(psi)
                feedforward_theta, feedforward_phi = (feedforward_theta * c - feedforward_phi * sn,
                                                      feedforward_theta * sn + feedforward_phi * c)
                jerk_theta, jerk_phi = jerk_theta * c - jerk_phi * sn, jerk_theta * sn + jerk_phi * c
    memory[_FF_RATE_PHI], memory[_FF_RATE_THETA] = jerk_phi, jerk_theta
    memory[_FF_TILT_PHI], memory[_FF_TILT_THETA] = feedforward_phi, feedforward_theta
    feedback_phi, feedback_theta = phi_d - feedforward_phi, theta_d - feedforward_theta
    had_previous = memory[_HAS_FEEDBACK] != 0.0
    previous_phi, previous_theta = memory[_FEEDBACK_PHI], memory[_FEEDBACK_THETA]
    memory[_FEEDBACK_PHI], memory[_FEEDBACK_THETA], memory[_HAS_FEEDBACK] = feedback_phi, feedback_theta, 1.0
    if not had_previous:
        return jerk_phi, jerk_theta
    raw_phi, raw_theta = (feedback_phi - previous_phi) / dt, (feedback_theta - previous_theta) / dt
    if switches[_HAS_REFERENCE_FILTER] == 0:
        rate_phi, rate_theta = raw_phi, raw_theta
    else:
        a = constants[_REFERENCE_FILTER]
        rate_phi, rate_theta = memory[_RATE_PHI], memory[_RATE_THETA]
        rate_phi, rate_theta = rate_phi + a * (raw_phi - rate_phi), rate_theta + a * (raw_theta - rate_theta)
        memory[_RATE_PHI], memory[_RATE_THETA] = rate_phi, rate_theta
    return rate_phi + jerk_phi, rate_theta + jerk_theta


@_jit
def _thrust_direction(phi: float, theta: float, psi: float) -> tuple[float, float, float]:
    """``acnfc.cascade._thrust_direction``: the body z axis in the inertial frame."""
    cphi, sphi, ctheta, stheta = math.cos(phi), math.sin(phi), math.cos(theta), math.sin(theta)
    cpsi, spsi = math.cos(psi), math.sin(psi)
    return (cphi * stheta * cpsi + sphi * spsi, cphi * stheta * spsi - sphi * cpsi, cphi * ctheta)


@_jit
def _observe(s: Any, constants: Any, switches: Any, memory: Any) -> None:
    """``ACNFCCascade._observe``: the two disturbance estimates updated from the last period's memory."""
    if memory[_HAS_OBSERVED] == 0.0:
        return
    o = _OBSERVED
    vx, vy, vz, p0, q0, r0 = memory[o], memory[o + 1], memory[o + 2], memory[o + 3], memory[o + 4], memory[o + 5]
    bx, by, bz = memory[o + 6], memory[o + 7], memory[o + 8]
    u1, u2, u3, u4 = memory[o + 9], memory[o + 10], memory[o + 11], memory[o + 12]
    dt, g = constants[_DT], constants[_GRAVITY]
    ix, iy, iz = constants[_INERTIA_X], constants[_INERTIA_Y], constants[_INERTIA_Z]
    raw_p = raw_q = raw_r = 0.0
    if switches[_MOMENT_OBSERVER] != 0:
        raw_p = (s[9] - p0) / dt - (u2 + (iy - iz) * q0 * r0) / ix
        raw_q = (s[10] - q0) / dt - (u3 + (iz - ix) * r0 * p0) / iy
        raw_r = (s[11] - r0) / dt - (u4 + (ix - iy) * p0 * q0) / iz
    b = constants[_MOMENT_GAIN]
    a = constants[_ACCELERATION_GAIN]
    b_tilt = b
    if switches[_DELAY_TEST] != 0 and _delay_test(memory[_DELAY_TEST_MEMORY:_DELAY_TEST_MEMORY + _delay.SIZE],
                                                  raw_p, raw_q, u2, u3, ix, iy, dt):
        b_tilt = constants[_UNDELAYED_MOMENT_GAIN]
        if switches[_UNDELAYED_ACCELERATION] != 0:
            a = constants[_UNDELAYED_ACCELERATION_GAIN]
    if switches[_ACCELERATION_OBSERVER] != 0:
        cx, cy, cz = _thrust_direction(s[6], s[7], s[8])
        bx, by, bz = 0.5 * (bx + cx), 0.5 * (by + cy), 0.5 * (bz + cz)
        ax, ay, az = (s[3] - vx) / dt, (s[4] - vy) / dt, (s[5] - vz) / dt
        m = constants[_MASS]
        if switches[_DRAG_FEEDFORWARD] != 0:
            kx, ky, kz = constants[_DRAG], constants[_DRAG + 1], constants[_DRAG + 2]
            ax, ay, az = ax + kx * vx * abs(vx) / m, ay + ky * vy * abs(vy) / m, az + kz * vz * abs(vz) / m
        raw_z = az - (u1 / m * bz - g)
        lift = (g + az) / (bz if bz > 0.1 else 0.1)
        raw_x, raw_y = ax - lift * bx, ay - lift * by
        d = _ACCELERATION_DISTURBANCE
        dx, dy, dz = memory[d], memory[d + 1], memory[d + 2]
        memory[d], memory[d + 1], memory[d + 2] = dx + a * (raw_x - dx), dy + a * (raw_y - dy), dz + a * (raw_z - dz)
    if switches[_MOMENT_OBSERVER] != 0:
        d = _ANGULAR_DISTURBANCE
        dp, dq, dr = memory[d], memory[d + 1], memory[d + 2]
        memory[d], memory[d + 1], memory[d + 2] = \
            dp + b_tilt * (raw_p - dp), dq + b_tilt * (raw_q - dq), dr + b * (raw_r - dr)


@_jit
def _remember(s: Any, u1: float, u2: float, u3: float, u4: float, constants: Any, memory: Any) -> None:
    """``ACNFCCascade._remember``: this period's velocity, rates, thrust direction and realised U1..U4."""
    top = constants[_SQUARE_MAX]
    s1 = s2 = s3 = s4 = 0.0
    for i in range(4):
        row = _INVERSE_MIXER + 4 * i
        square = constants[row] * u1 + constants[row + 1] * u2 + constants[row + 2] * u3 + constants[row + 3] * u4
        square = 0.0 if square < 0.0 else (top if square > top else square)
        if i == 0:
            s1 = square
        elif i == 1:
            s2 = square
        elif i == 2:
            s3 = square
        else:
            s4 = square
    o = _OBSERVED
    for i in range(4):
        row = _MIXER + 4 * i
        memory[o + 9 + i] = constants[row] * s1 + constants[row + 1] * s2 + constants[row + 2] * s3 + \
            constants[row + 3] * s4
    bx, by, bz = _thrust_direction(s[6], s[7], s[8])
    memory[o], memory[o + 1], memory[o + 2], memory[o + 3], memory[o + 4], memory[o + 5] = \
        s[3], s[4], s[5], s[9], s[10], s[11]
    memory[o + 6], memory[o + 7], memory[o + 8] = bx, by, bz
    memory[_HAS_OBSERVED] = 1.0


@_jit
def _feedforward_acceleration(ref: Any, constants: Any) -> tuple[float, float, float, float, float, float]:
    """``ACNFCCascade._feedforward_acceleration`` with drag_feedforward: the reference acceleration and jerk
    with Eq. 4's drag at the reference velocity cancelled (a_x, a_y, a_z, j_x, j_y, j_z)."""
    m = constants[_MASS]
    kx, ky, kz = constants[_DRAG], constants[_DRAG + 1], constants[_DRAG + 2]
    vx, vy, vz = ref[3], ref[4], ref[5]
    ax, ay, az = ref[6], ref[7], ref[8]
    return (ax + kx * vx * abs(vx) / m, ay + ky * vy * abs(vy) / m, az + kz * vz * abs(vz) / m,
            ref[11] + 2.0 * kx * abs(vx) * ax / m, ref[12] + 2.0 * ky * abs(vy) * ay / m,
            ref[13] + 2.0 * kz * abs(vz) * az / m)


@_jit
def _exact_feedforward_tilt(ref: Any, psi: float, g: float, constants: Any, switches: Any,
                            memory: Any) -> tuple[float, float, float, float]:
    """``ACNFCCascade._exact_feedforward_tilt``: (phi_ff, theta_ff, phi_ff', theta_ff') from the exact inverse
    of Eq. 3 and the chain rule with the reference jerk."""
    if switches[_DRAG_FEEDFORWARD] != 0:
        ax, ay, az, jx, jy, jz = _feedforward_acceleration(ref, constants)
    else:
        ax, ay, az, jx, jy, jz = ref[6], ref[7], ref[8], ref[11], ref[12], ref[13]
    if switches[_ACCELERATION_OBSERVER] != 0:  # the horizontal estimate only: the lift stays the reference's
        ax, ay = ax - memory[_ACCELERATION_DISTURBANCE], ay - memory[_ACCELERATION_DISTURBANCE + 1]
    if switches[_YAW_ROTATION] != 0:
        c, sn = math.cos(psi), math.sin(psi)
        ax, ay = ax * c + ay * sn, ay * c - ax * sn
        jx, jy = jx * c + jy * sn, jy * c - jx * sn
    lift = g + az
    if lift <= 0.1 * g:
        lift, jz = 0.1 * g, 0.0
    u = ax / lift
    theta = math.atan(u)
    theta_rate = (jx - u * jz) / lift / (1.0 + u * u)
    ct, st = math.cos(theta), math.sin(theta)
    v = -ay * ct / lift
    phi = math.atan(v)
    v_rate = (-jy * ct + ay * st * theta_rate - v * jz) / lift
    return phi, theta, v_rate / (1.0 + v * v), theta_rate


# Where each piece lives in the packed arrays ``step`` hands the kernel: a call with 19 arguments costs
# numba's dispatcher several microseconds, one with 6 a fraction of that.
(_H_CONSTANTS, _H_FLOATS, _H_MF, _H_PARAMS, _H_RATES, _H_BREAKS, _H_SEEDS, _H_F_END, _H_SWITCHES, _H_INTS,
 _H_LAYOUT, _H_I_END) = range(12)
_HEADER = 12
# The work array: state (12), reference (14), memory, out, then the scratch.
_W_STATE, _W_REFERENCE = 0, 12
_W_MEMORY = _W_REFERENCE + _REFERENCE
_W_OUT = _W_MEMORY + _MEMORY
_W_SCRATCH = _W_OUT + _OUT
#: Public names of the work array's sections, for callers of ``FusedCascade.kernel_arguments``; the reference
#: is REFERENCE_SIZE values: position, velocity, acceleration, yaw, yaw rate, jerk.
WORK_STATE, WORK_REFERENCE, WORK_OUT, REFERENCE_SIZE = _W_STATE, _W_REFERENCE, _W_OUT, _REFERENCE
#: In the output: U1..U4 at 0, phi_d, theta_d, psi_d at 4, then loop i's (e, e_dot, r, eta, effort, norm) at
#: OUT_LOOPS + 6 i; OUT_SIZE values in all.
OUT_LOOPS, OUT_SIZE = _LOOP_OUT, _OUT


@_jit
def packed_step(t: float, work: Any, fdata: Any, idata: Any, rows: Any, buffers: Any) -> int:
    """``cascade_step`` on packed arguments (see ``FusedCascade``): buffers = the six loops' consequents,
    then their firing strengths; rows = the max-min critics' set-major rows, then one work row per loop."""
    return cascade_step(
        t, work[_W_STATE:_W_REFERENCE], work[_W_REFERENCE:_W_MEMORY], fdata[idata[_H_CONSTANTS]:idata[_H_FLOATS]],
        idata[idata[_H_SWITCHES]:idata[_H_INTS]], idata[idata[_H_INTS]:idata[_H_LAYOUT]],
        fdata[idata[_H_FLOATS]:idata[_H_MF]], fdata[idata[_H_MF]:idata[_H_PARAMS]],
        fdata[idata[_H_PARAMS]:idata[_H_RATES]], idata[idata[_H_LAYOUT]:idata[_H_I_END]],
        rows, rows,  # whole: a slice of the 2-D array would lose its C layout, and the vectorised loops with it
        fdata[idata[_H_RATES]:idata[_H_BREAKS]], fdata[idata[_H_BREAKS]:idata[_H_SEEDS]],
        fdata[idata[_H_SEEDS]:idata[_H_F_END]], work[_W_SCRATCH:],
        buffers[:6], buffers[6:], work[_W_MEMORY:_W_OUT], work[_W_OUT:_W_SCRATCH])


@_jit
def _difference(e: float, index: int, dt: float, memory: Any) -> float:
    """``ACNFCCascade._differences`` for one error: (e - e_before) / dt, 0 without an earlier e."""
    before = memory[index]
    memory[index] = e
    return 0.0 if before != before else (e - before) / dt


def supports(options: CascadeOptions) -> bool:
    """Whether ``cascade_step`` implements every field of ``options`` (see the module docstring)."""
    from acnfc.options import AttitudeOutput, ErrorRate, PositionOutput, Seed, ThrustOutput, YJacobian
    from acnfc.critics import Aggregation, Defuzzification, FuzzyAnd, Implication
    from acnfc.learning import LearningRateMode

    known: dict[str, tuple[Any, ...] | None] = {  # None: any value (numbers, the gains, handled in __init__)
        "seed": tuple(Seed), "position_output": tuple(PositionOutput), "thrust_output": tuple(ThrustOutput),
        "attitude_output": tuple(AttitudeOutput), "tilt_limit": None, "thrust_tilt_floor": None,
        "yaw_rotation": None, "reference_feedforward": None, "position_learning": tuple(LearningRateMode),
        "attitude_learning": tuple(LearningRateMode), "error_rate": tuple(ErrorRate),
        "y_jacobian": tuple(YJacobian), "gains": None, "mamdani": None,
        # The robust switches (the flight preset's), read by the loops and by __init__ as numbers and flags.
        "jerk_feedforward": None, "attitude_reference_filter": None, "leakage": None, "critic_dead_zone": None,
        "noise_floor": None, "consequent_bound": None, "normalised_learning": None, "normalisation_scales": None,
        "saturation_freeze": None,
        # The precision switches (flags, read by __init__).
        "exact_tilt": None, "drag_feedforward": None, "tilt_acceleration_feedforward": None,
        # The disturbance observers (time constants or None, read by __init__ from the cascade).
        "acceleration_observer": None, "moment_observer": None,
        # The re-join model (a bound or None) and the body-frame attitude feed-forward (a flag), read by __init__.
        "rejoin": None, "body_feedforward": None,
        # The delay test's faster observers (time constants or None, read by __init__ from the cascade).
        "undelayed_moment_observer": None, "undelayed_acceleration_observer": None,
    }
    # Enum members are listed as they are today: a member added later is not one the kernel implements.
    if {len(Seed), len(PositionOutput), len(ThrustOutput), len(AttitudeOutput), len(ErrorRate), len(YJacobian),
            len(LearningRateMode)} != {2}:
        return False
    mamdani = options.mamdani
    if (len(FuzzyAnd), len(Implication), len(Aggregation), len(Defuzzification)) != (2, 2, 3, 2) \
            or {f.name for f in fields(mamdani)} != {"and_operator", "implication", "aggregation",
                                                      "defuzzification", "universe"}:
        return False
    for f in fields(options):
        value = getattr(options, f.name)
        if f.name in known:
            allowed = known[f.name]
            if allowed is not None and value not in allowed:
                return False
        else:  # a switch added after this kernel: only its default is the behaviour implemented here
            default = f.default if f.default is not MISSING else (
                f.default_factory() if f.default_factory is not MISSING else MISSING)
            if default is MISSING or value != default:
                return False
    return True


_state_values = operator.attrgetter(*STATE_NAMES)


class FusedCascade:
    """The compiled form of one ``ACNFCCascade``: built by ``build``, stepped by ``ACNFCCascade.step``."""

    def __init__(self, cascade: Any) -> None:  # an acnfc.cascade.ACNFCCascade, which imports this module
        from acnfc.options import AttitudeOutput, ErrorRate, PositionOutput, ThrustOutput

        o, p = cascade.options, cascade.params
        self._cascade = cascade
        self._loops = cascade._ordered
        ints = np.zeros((6, _N_INT), dtype=np.int64)
        floats = np.zeros((6, _N_FLOAT), dtype=np.float64)
        mf: list[float] = []
        params: list[float] = []
        layout: list[int] = []
        rates: list[float] = []
        breaks: list[float] = []
        seeds: list[float] = []
        transposed: list[np.ndarray] = []  # one row per output set of each max-min critic
        scratch = 0
        for i, loop in enumerate(self._loops):
            row = ints[i]
            row[_N_ERROR], row[_N_RATE], row[_MF_START] = loop._n_error, loop._n_rate, len(mf)
            mf += list(loop._mf)
            row[_MU_START] = scratch
            scratch += loop._n_error + loop._n_rate
            if loop._critic_args is not None:
                critic_params, critic_layout, critic_scratch = loop._critic_args
                row[_FUZZY] = 1
                row[_PARAMS_START], row[_PARAMS_STOP] = len(params), len(params) + len(critic_params)
                params += list(critic_params)
                row[_LAYOUT_START], row[_LAYOUT_STOP] = len(layout), len(layout) + len(critic_layout)
                layout += [int(v) for v in critic_layout]
                row[_SCRATCH_START], row[_SCRATCH_STOP] = scratch, scratch + len(critic_scratch)
                scratch += len(critic_scratch)
                n_mu = int(critic_layout[_fastpath.LAYOUT_N_ERROR]) + int(critic_layout[_fastpath.LAYOUT_N_RATE])
                n_out, n_half = int(critic_layout[_fastpath.LAYOUT_N_OUT]), int(critic_layout[_fastpath.LAYOUT_N_HALF])
                if (int(critic_layout[_fastpath.LAYOUT_AGGREGATION]) == _fastpath.AGGREGATION_MAX
                        and int(critic_layout[_fastpath.LAYOUT_IMPLICATION]) == _fastpath.IMPLICATION_MIN):
                    row[_MAX_MIN], row[_TRANSPOSED_START] = 1, len(transposed)
                    pos_start = 3 * n_mu + n_half + n_out
                    samples = np.asarray(critic_params, dtype=np.float64)[pos_start:pos_start + 2 * n_half * n_out]
                    # (2, n_half, n_out) sample-major in the kernel's layout -> (n_out, 2 n_half) set-major.
                    transposed += list(samples.reshape(2, n_half, n_out).transpose(2, 0, 1).reshape(n_out, -1))
            row[_RATES_START], row[_BREAKS_START], row[_N_BREAKS] = len(rates), len(breaks), len(loop._breaks)
            rates += list(loop._rates)
            breaks += list(loop._breaks)
            row[_UPDATE_FIRST] = loop._update_first
            # The robust learning as the loop holds it (ACNFC.step reads the same attributes).
            normalisation = loop._normalisation if loop._normalisation is not None else (math.nan, math.nan)
            row[_NORMALISED], row[_REGULARISED] = loop._normalisation is not None, loop._regularised
            row[_SEED_START] = len(seeds)
            seeds += list(loop._seed)
            floats[i] = (loop._k1, loop._k2, loop._kappa, loop._sign, loop._output_scale, loop._dead_zone,
                         normalisation[0], normalisation[1], loop._leakage, loop._projection_radius)
        ints[:, _AGGREGATE_ROW] = len(transposed) + np.arange(6)  # each loop's work row, after the set rows
        # Packed: one float array, one int array (a header of offsets first), one 2-D array of rows.
        reference_filter = cascade._reference_filter  # dt / (tau + dt), as the interpreted path holds it
        constants = [cascade.control_period, p.gravity, p.mass, p.inertia_x, p.inertia_y, p.inertia_z,
                     o.tilt_limit if o.tilt_limit is not None else math.nan, o.thrust_tilt_floor,
                     reference_filter if reference_filter is not None else math.nan, cascade._square_max]
        constants += [c for row in cascade._inv_rows for c in row]
        constants += list(p.drag_gains)
        nan = math.nan
        constants += [cascade._acceleration_gain if cascade._acceleration_gain is not None else nan,
                      cascade._moment_gain if cascade._moment_gain is not None else nan]
        constants += [c for row in cascade._mix_rows for c in row]
        constants += [o.rejoin if o.rejoin is not None else nan, *cascade._rejoin_start]
        constants += [cascade._undelayed_moment_gain if cascade._undelayed_moment_gain is not None else nan,
                      cascade._undelayed_acceleration_gain if cascade._undelayed_acceleration_gain is not None else nan]
        angle = o.position_output is PositionOutput.ANGLE
        switches = [o.position_output is PositionOutput.ACCELERATION, o.thrust_output is ThrustOutput.ACCELERATION,
                    o.attitude_output is AttitudeOutput.ANGULAR_ACCELERATION, o.yaw_rotation,
                    o.reference_feedforward, o.error_rate is ErrorRate.FINITE_DIFFERENCE, o.tilt_limit is not None,
                    reference_filter is not None or o.jerk_feedforward,
                    o.jerk_feedforward and o.reference_feedforward and angle, reference_filter is not None,
                    o.saturation_freeze, o.exact_tilt, o.drag_feedforward, o.tilt_acceleration_feedforward,
                    o.acceleration_observer is not None, o.moment_observer is not None, o.rejoin is not None,
                    o.body_feedforward, cascade._undelayed_moment_gain is not None,
                    cascade._undelayed_acceleration_gain is not None]
        self._jerk = bool(switches[_JERK_RATE])  # the only case the interpreted path reads reference.jerk
        float_pieces = (constants, floats.ravel().tolist(), mf, params, rates, breaks, seeds)
        int_pieces = ([int(v) for v in switches], ints.ravel().tolist(), layout)
        header = [0] * _HEADER
        offset = 0
        for k, piece in enumerate(float_pieces):
            header[_H_CONSTANTS + k] = offset
            offset += len(piece)
        header[_H_F_END] = offset
        offset = _HEADER
        for k, piece in enumerate(int_pieces):
            header[_H_SWITCHES + k] = offset
            offset += len(piece)
        header[_H_I_END] = offset
        width = max((len(row) for row in transposed), default=1)
        self._fdata = np.array([v for piece in float_pieces for v in piece], dtype=np.float64)
        self._idata = np.array(header + [v for piece in int_pieces for v in piece], dtype=np.int64)
        self._rows = np.zeros((len(transposed) + 6, width), dtype=np.float64)
        for k, values in enumerate(transposed):
            self._rows[k, :len(values)] = values
        self._work = np.zeros(_W_SCRATCH + scratch, dtype=np.float64)
        self._memory = self._work[_W_MEMORY:_W_OUT]
        # The loops' own buffers: the kernel updates them in place, so every reader of a loop sees the state.
        self._buffers = tuple(loop._w for loop in self._loops) + tuple(loop._firing for loop in self._loops)
        self.reset()

    def reset(self) -> None:
        """No memory of earlier errors, attitude references, filtered rates or saturation (the loops reset
        themselves)."""
        self._memory[:] = math.nan
        self._memory[9] = 0.0
        self._memory[_HAS_FEEDBACK] = 0.0
        self._memory[_RATE_PHI] = self._memory[_RATE_THETA] = 0.0
        self._memory[_SATURATED] = 0.0
        self._memory[_FF_RATE_PHI] = self._memory[_FF_RATE_THETA] = 0.0
        self._memory[_HAS_PREVIOUS_FF] = 0.0
        self._memory[_HAS_OBSERVED] = 0.0
        self._memory[_ACCELERATION_DISTURBANCE:_ACCELERATION_DISTURBANCE + 6] = 0.0
        self._memory[_BODY_MEMORY:_BODY_MEMORY + _body.SIZE] = 0.0
        self._memory[_FF_TILT_PHI] = self._memory[_FF_TILT_THETA] = 0.0
        self._memory[_DELAY_TEST_MEMORY:_DELAY_TEST_MEMORY + _delay.SIZE] = 0.0

    def delay_test_memory(self) -> np.ndarray:
        """The delay test's memory (acnfc/delay_test.py), as ``ACNFCCascade._delay_test`` holds it."""
        return self._memory[_DELAY_TEST_MEMORY:_DELAY_TEST_MEMORY + _delay.SIZE]

    def step(self, t: float, state: State, reference: Any) -> Command:
        """``ACNFCCascade.step`` through ``cascade_step``."""
        t = float(t)  # an int would make numba compile another specialisation
        work = self._work
        (xd, yd, zd), (vxd, vyd, vzd), (axd, ayd, azd) = reference.position, reference.velocity, \
            reference.acceleration
        if self._jerk:
            jx, jy, jz = getattr(reference, "jerk", (0.0, 0.0, 0.0))
        else:
            jx = jy = jz = 0.0
        work[_W_STATE:_W_MEMORY] = (*_state_values(state), xd, yd, zd, vxd, vyd, vzd, axd, ayd, azd, reference.yaw,
                                    reference.yaw_rate, jx, jy, jz)
        failed = packed_step(t, work, self._fdata, self._idata, self._rows, self._buffers)
        out = self.finish(t, failed)
        return Command((out[0], out[1], out[2], out[3]), (out[4], out[5], out[6]),
                       LearningDiagnostics(tuple(out[9::6]), tuple(out[10::6]), tuple(out[12::6])))

    def kernel_arguments(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, tuple[np.ndarray, ...]]:
        """(work, fdata, idata, rows, buffers): what ``packed_step(t, *arguments)`` steps, for a caller that
        runs the kernel itself (``sims.flight.compiled``, a compiled flight loop). Before each call it writes the
        state and the reference into ``work`` (``WORK_STATE``, ``WORK_REFERENCE``: ``step``'s packing); the
        results are then at ``WORK_OUT`` (``_OUT`` layout). After its last call it calls ``finish``."""
        return self._work, self._fdata, self._idata, self._rows, self._buffers

    def finish(self, t: float, failed: int) -> list[float]:
        """Completes the period ``packed_step(t, ...)`` returned ``failed`` for, as ``step`` does: sets each
        stepped loop's ``_last`` from the kernel's output (so the loops' diagnostics read the same values as
        on the interpreted path) and, where a loop would raise (``failed`` >= 0), raises its error.
        Returns the kernel's output as floats."""
        out = self._work[_W_OUT:_W_SCRATCH].tolist()
        loops = self._loops
        stepped = 6 if failed < 0 else failed
        for i in range(stepped):
            loop = loops[i]
            b = _LOOP_OUT + 6 * i
            loop._last = (t, out[b], out[b + 1], out[b + 2], out[b + 3], out[b + 4])
            loop._diagnostics = None
        if failed >= 0:
            b = _LOOP_OUT + 6 * failed
            loops[failed].step(t, out[b], out[b + 1])  # raises the interpreted path's error
            raise RuntimeError(f"the fused cascade kernel stopped at loop {failed} but its step did not raise")
        return out


def build(cascade: Any) -> FusedCascade | None:
    """The compiled form of ``cascade`` (an ``acnfc.cascade.ACNFCCascade``), or None where the interpreted path
    must run (see the module docstring)."""
    if not _fastpath.COMPILED or not supports(cascade.options):
        return None
    return FusedCascade(cascade)
