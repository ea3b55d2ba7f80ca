"""``sims.flight.loop.fly`` as one compiled loop, for the configurations it implements exactly.

Why here: the loop is where the controller and the plant meet (``sims.flight.loop``), and a compiled loop has to
wire both at once: the fused ACNFC kernel (``acnfc.kernels.fused.packed_step``: the controller knows nothing of
MuJoCo) and MuJoCo's own C ``mj_step`` with the plant's per-period arithmetic (``QuadrotorPlant
.native_stepping``: the plant knows nothing of controllers). Neither layer imports the other; this module,
in the scenario layer, imports both.

What one call of ``_fly_periods`` does per control period, in ``fly``'s order with the same IEEE operations:
the state (Euler angles from the quaternion, as ``QuadrotorPlant.state``) and the sensor noise added to
what the controller sees, the reference with its jerk (the library's closed forms evaluated in place, or a
row of a table of the trajectory's own ``__call__`` values), the controller (``packed_step``, or a baseline's
``acnfc.kernels.baselines.step``, timed with ``clock_gettime`` as ``fly`` times ``controller.step``), the
non-finite command check, the control delay's line of commands, inverted Eq. 7 with the clip
(``Mixer.clipped_rotor_speeds``), the plant's input writes (``QuadrotorPlant.set_inputs``: the wind, and the
rotor lag's state where the rotors lag), ``substeps`` calls of ``mj_step`` through its C symbol (the passive
forces come from the plant's native callback, as in every flight), MuJoCo's bad-acceleration warning, and the
divergence check. Python is entered only at chunk ends (``progress`` every 100 periods, a ``Monitor``'s
``every``, the next rows of a trajectory's table), and where something would raise or end the flight: then the
Python side reproduces ``fly``'s exact outcome (``DivergenceLimits.check`` decides divergence and writes its
message; the compiled check only flags a state that might cross a limit, with a margin, so a false alarm just
resumes).

Supported (``plan``): an ``acnfc.cascade.ACNFCCascade`` running on its fused kernel (PD or fuzzy critics, tuned or
not, every option set ``acnfc.kernels.fused.supports``: the reproduction, ``literal``, ``robust``, ``flight`` and
its ablations), or a fixed-gain baseline on its kernel (``acnfc.kernels.baselines.supported``: the PID, geometric,
INDI and L1 laws with any gains, so every design and ``-tuned`` file; the kernel takes the controller's memory
after fly's reset and ``finish`` gives it back), or the linear MPC (``acnfc.kernels.mpc``: its whole period, DAQP
called by address, is the kernel its own ``step`` calls, on its own memory), a ``QuadrotorPlant`` without faults
(with or without rotor lag), any finite disturbance torque, sensor noise and wind (rows of ``EffectPlan``), any
control delay, any ``DivergenceLimits``, and a library trajectory (``sims.trajectory.TRAJECTORIES``, optionally in
a ``SmoothStart``): the closed forms (``Spiral``, Eq. 20, ``Circle``, ``Helix``, ``FigureEight``, ``Hover``, and
the smooth start's time warp) are evaluated inside the loop (``_reference_at``), the splines tabulated by their own
``__call__`` at the loop's times, in chunks ahead of the periods that read them. Anything else, numba missing or
disabled, or ``SIMS_INTERPRETED_LOOP=1`` in the environment: ``fly`` runs its interpreted loop, unchanged.
``tests/test_fastloop.py`` checks that both give equal ``FlightResult``\\ s (every array ``==``), the same learned
consequents and the same plant bookkeeping; ``tests/test_fastloop_baselines.py`` (and ``test_mpc_kernel.py``) the same for the
baselines and the memory they are left with.

numba's cache: ``_fly_periods`` is ``cache=True``, and it compiles the fused kernel of ``acnfc/kernels/fused.py``
(with ``acnfc/kernels/fastpath.py``'s kernels and ``acnfc/learning.py``'s dead-zone and normalised gain) and the
baselines' of ``acnfc/kernels/baselines.py`` and the MPC's of ``acnfc/kernels/mpc.py`` into itself;
numba would not notice those files changing. So it carries a digest of their source as a compiled-in constant,
and ``_compiled`` recompiles it when the digest it reports differs from the files' (as ``sims.plant.native``
does for its struct layout).
"""

from __future__ import annotations

import ctypes
import glob
import math
import os
import warnings
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Callable

import numpy as np

from acnfc.kernels import aot as _aot
from acnfc.kernels import baselines as _baselines
from acnfc.kernels import fastpath as _fastpath
from acnfc.kernels import fused as _fused
from acnfc.kernels import jit as _numba
from acnfc.kernels import mpc as _mpc
from acnfc.kernels.addresses import call_void_pp as _call_mj_step
from acnfc.kernels.baselines import clipped_rotor_speeds as _clipped_rotor_speeds
from acnfc.kernels.addresses import monotonic_ns as _monotonic_ns
from acnfc.kernels.addresses import read_double as _read_double
from acnfc.kernels.addresses import read_int32 as _read_int32
from models.state import State
from sims.flight.result import FlightResult, Outcome

if TYPE_CHECKING:
    from sims.config.limits import DivergenceLimits
    from sims.flight.monitor import Monitor
    from sims.plant import QuadrotorPlant

__all__ = ["ENV_INTERPRETED", "Plan", "fly_compiled", "plan"]

#: Set to 1 to make ``fly`` run its interpreted loop always (tests, debugging).
ENV_INTERPRETED = "SIMS_INTERPRETED_LOOP"

# Statuses of ``_fly_periods``.
_DONE, _CHECK, _NONFINITE_COMMAND, _CONTROLLER_ERROR, _BAD_SPEEDS, _BAD_STATE = range(6)
# How the loop gets the reference: a table of the trajectory's own values, or Eq. 20's spiral in place.
# How the loop gets the reference: a table of the trajectory's own values, or the library's closed forms
# evaluated in place (Eq. 20's spiral, the circle, the helix, the figure-eight, the hover), each optionally in a
# SmoothStart (params[_SMOOTH] > 0: its duration).
_REF_TABLE, _REF_SPIRAL, _REF_CIRCLE, _REF_HELIX, _REF_FIGURE_EIGHT, _REF_HOVER = range(6)
_N_REF_PARAMS, _SMOOTH = 6, 5
# Columns of the record: one row per period, what fly's lists hold.
_C_TIME, _C_STATE, _C_REF_POS, _C_REF_VEL, _C_ATT_REF, _C_CONTROLS = 0, 1, 13, 16, 19, 22
_C_SPEEDS, _C_CLIPPED, _C_CRITIC, _C_RATE, _C_NORM = 26, 30, 31, 37, 43
_N_COLUMNS = 49
# Slots of ``ints`` (addresses and the plant's integers).
_I_MJ_STEP, _I_MODEL, _I_DATA, _I_TIME, _I_BADQACC, _I_CLOCK = range(6)
_I_QPOS_ADR, _I_DOF_ADR, _I_ACTUATORS, _I_SUBSTEPS, _I_GYROSCOPIC, _I_ROTOR_SUM_SLOT, _I_REF_MODE = (
    6, 7, 8, 12, 13, 14, 15)
# The flight's inputs and the plant's wind and lag: noise rows given, control delay (periods), wind rows
# given, the block's wind slot, rotor lag on, the block's lag slots (start time, commands, start speeds).
_I_NOISE, _I_DELAY, _I_WIND, _I_WIND_SLOT, _I_LAGGING, _I_LAG_T0_SLOT, _I_LAG_COMMAND_SLOT, _I_LAG_START_SLOT = (
    range(16, 24))
# Which controller kernel steps: the fused ACNFC cascade, a fixed-gain baseline (acnfc.kernels.baselines) or the
# linear MPC (acnfc.kernels.mpc).
_I_CONTROLLER = 24
_N_INTS = 25
_CASCADE, _BASELINE, _MPC = 0, 1, 2
# Slots of ``floats``.
_F_PERIOD, _F_B, _F_JP, _F_SPEED_MAX, _F_SIGNS, _F_INVERSE, _F_MAX_TILT, _F_POSITION_CHECK, _F_REF_PARAMS = (
    0, 1, 2, 3, 4, 8, 24, 25, 26)
_F_LAG = _F_REF_PARAMS + _N_REF_PARAMS  # the rotor time constant, s
_N_FLOATS = _F_LAG + 1
# Slots of ``carry`` (floats kept between calls): the signed rotor sum of the last period, the controller's
# time (ns), data.time before the last period's mj_step, the last rotor speeds written, and the kernel's
# output of the period before the last (what a loop that fails keeps, see _controller_error); then the
# wind last written, the rotor lag's start speeds, command and start time, and the command the rotors flew
# in the last period (with a control delay, the one sent that many periods before).
_K_ROTOR_SUM, _K_CONTROLLER_NS, _K_BEGAN, _K_SPEEDS, _K_PREVIOUS_OUT = 0, 1, 2, 3, 7
_K_WIND = _K_PREVIOUS_OUT + _fused.OUT_SIZE
_K_LAG_START, _K_LAG_COMMAND, _K_LAG_T0, _K_APPLIED = _K_WIND + 3, _K_WIND + 7, _K_WIND + 11, _K_WIND + 12
_K_TRUE = _K_APPLIED + 4  # with sensor noise, the true state (without, the kernel's input is the state)
_N_CARRY = _K_TRUE + 12
# Slots of ``counts`` (integers kept between calls): ... and the delay line's oldest row.
_N_STOPPED, _N_CLIPPED, _N_WRITTEN, _N_BADQACC, _N_FAILED, _N_HEAD = range(6)
_N_COUNTS = 6
# A squared position error within this fraction below max_position_error^2 goes to DivergenceLimits.check,
# which decides: math.dist is not the plain root of the sum of squares, which may differ in the last bits
# (and the scaling by 1 / max_position_error adds a rounding of each term).
_POSITION_MARGIN = 1e-3
# Periods of the first chunk whose reference rows are evaluated before it flies (the chunks then double).
_FIRST_CHUNK = 128


def _dependency_digest() -> int:
    """A 62-bit digest of the sources compiled into ``_fly_periods`` from other modules: the kernels of the
    ``acnfc._compiled`` module (``acnfc.kernels.aot.SOURCES["acnfc"]``: the fused cascade, the fast path, the
    learning rules, the baselines', the MPC's, the calls by address and Eq. 1's rotation)."""
    return _aot.source_digest("acnfc")


# Compiled into _fly_periods as constants (numba freezes module globals when it compiles).
_DIGEST = _dependency_digest()
_WORK_STATE, _WORK_REFERENCE, _WORK_OUT, _OUT_LOOPS, _OUT_SIZE = (
    _fused.WORK_STATE, _fused.WORK_REFERENCE, _fused.WORK_OUT, _fused.OUT_LOOPS, _fused.OUT_SIZE)
_REFERENCE_SIZE = _fused.REFERENCE_SIZE  # position, velocity, acceleration, yaw, yaw rate, jerk
_packed_step = _fused.packed_step
_baseline_step = _baselines.step
_mpc_step = _mpc.step

_jit = _numba.njit(cache=True, nogil=True)


# ------------------------------------------------------------------------------- the compiled loop
@_jit
def _read_state(qpos: Any, qvel: Any, a: int, v: int, s: Any) -> None:
    """``QuadrotorPlant.state`` (``models.state.euler_from_quat_wxyz``) into s (12,)."""
    w, x, y, z = qpos[a + 3], qpos[a + 4], qpos[a + 5], qpos[a + 6]
    sin_theta = 2.0 * (w * y - x * z)
    sin_theta = 1.0 if sin_theta > 1.0 else (-1.0 if sin_theta < -1.0 else sin_theta)
    s[0], s[1], s[2] = qpos[a], qpos[a + 1], qpos[a + 2]
    s[3], s[4], s[5] = qvel[v], qvel[v + 1], qvel[v + 2]
    s[6] = math.atan2(2.0 * (y * z + w * x), 1.0 - 2.0 * (x * x + y * y))
    s[7] = math.asin(sin_theta)
    s[8] = math.atan2(2.0 * (x * y + w * z), 1.0 - 2.0 * (y * y + z * z))
    s[9], s[10], s[11] = qvel[v + 3], qvel[v + 4], qvel[v + 5]


@_jit
def _reference_at(k: int, period: float, mode: int, params: Any, table: Any, r: Any) -> None:
    """The reference of period k into r (14,: position, velocity, acceleration, yaw, yaw rate, jerk), at the
    time ``fly`` evaluates it: 0.0 for k = 0, else (k - 1) period + period (the previous period's t + period)."""
    if mode == _REF_TABLE:
        for i in range(_REFERENCE_SIZE):
            r[i] = table[k, i]
        return
    t = 0.0 if k == 0 else (k - 1) * period + period
    d = params[_SMOOTH]
    if d == 0.0:
        _shape_at(t, mode, params, r)
        return
    # sims.trajectory.SmoothStart.warp and __call__, operation for operation.
    if t <= 0.0:
        warped, s1, s2, s3 = 0.0, 0.0, 0.0, 0.0
    elif t >= d:
        warped, s1, s2, s3 = t - 0.5 * d, 1.0, 0.0, 0.0
    else:
        tau = t / d
        tau2 = tau * tau
        warped = d * tau2 * tau2 * (tau * (tau - 3.0) + 2.5)
        s1 = tau2 * tau * (tau * (6.0 * tau - 15.0) + 10.0)
        s2 = 30.0 * tau2 * (tau - 1.0) * (tau - 1.0) / d
        s3 = 60.0 * tau * (tau - 1.0) * (2.0 * tau - 1.0) / (d * d)
    _shape_at(warped, mode, params, r)
    s1_sq = s1 * s1
    for i in range(3):
        v, a, j = r[3 + i], r[6 + i], r[11 + i]
        r[3 + i] = v * s1
        r[6 + i] = a * s1_sq + v * s2
        r[11 + i] = j * s1_sq * s1 + 3.0 * a * s1 * s2 + v * s3
    r[10] = r[10] * s1


@_jit
def _shape_at(t: float, mode: int, params: Any, r: Any) -> None:
    """The ``__call__`` of the library's closed-form trajectory ``mode`` at t into r, operation for operation:
    ``sims.trajectory.shapes`` (params as ``_reference_kind`` packs them)."""
    if mode == _REF_HOVER:
        r[0], r[1], r[2] = params[0], params[1], params[2]
        for i in range(3, 9):
            r[i] = 0.0
        r[9], r[10] = params[3], 0.0
        r[11], r[12], r[13] = 0.0, 0.0, 0.0
        return
    if mode == _REF_FIGURE_EIGHT:
        ax, ay, w, h = params[0], params[1], params[2], params[3]
        c1, s1 = math.cos(w * t), math.sin(w * t)
        c2, s2 = math.cos(2.0 * w * t), math.sin(2.0 * w * t)
        r[0], r[1], r[2] = ax * s1, ay * s2, h
        r[3], r[4], r[5] = ax * w * c1, 2.0 * ay * w * c2, 0.0
        r[6], r[7], r[8] = -ax * w * w * s1, -4.0 * ay * w * w * s2, 0.0
        r[9], r[10] = params[4], 0.0
        r[11], r[12], r[13] = -ax * w * w * w * c1, -8.0 * ay * w * w * w * c2, 0.0
        return
    # Spiral (Eq. 20), Circle, Helix: R, w, then (c, yaw), (h, yaw), (c, h, yaw).
    radius, w = params[0], params[1]
    cw, sw = math.cos(w * t), math.sin(w * t)
    if mode == _REF_SPIRAL:
        c = params[2]
        r[0], r[1], r[2] = radius * (cw - 1.0), radius * sw, c * t
        r[5], r[9] = c, params[3]
    elif mode == _REF_CIRCLE:
        r[0], r[1], r[2] = radius * cw, radius * sw, params[2]
        r[5], r[9] = 0.0, params[3]
    else:
        c = params[2]
        r[0], r[1], r[2] = radius * cw, radius * sw, params[3] + c * t
        r[5], r[9] = c, params[4]
    r[3], r[4] = -radius * w * sw, radius * w * cw
    r[6], r[7], r[8] = -radius * w * w * cw, -radius * w * w * sw, 0.0
    r[10] = 0.0
    r[11], r[12], r[13] = radius * w * w * w * sw, -radius * w * w * w * cw, 0.0


@_jit
def _fly_periods(k_start: int, k_stop: int, ints: Any, floats: Any, qpos: Any, qvel: Any,
                 ctrl: Any, qfrc: Any, block: Any, table: Any, torques: Any, noise: Any, winds: Any, transit: Any,
                 work: Any, fdata: Any, idata: Any, rows: Any, buffers: Any, record: Any, carry: Any,
                 counts: Any) -> int:
    """Flies periods k_start .. k_stop - 1 as ``fly`` does (module docstring); returns a status and puts the
    period it stopped in (or k_stop) into ``counts[_N_STOPPED]``.

    record: (n, _N_COLUMNS) one row per period. carry, counts: state kept between calls (slot names above).
    noise: (n, 12) sensor noise added to the state the controller sees, winds: (n, 3) inertial wind, where
    ints say they are given; transit: (max(delay, 1), 4) the commands in transit, a ring from counts[_N_HEAD].
    work, fdata, idata, rows, buffers: ``FusedCascade.kernel_arguments()``. k_start < 0: a probe, which flies
    nothing and reports the dependencies' digest this code was compiled with in counts[0].
    """
    if k_start < 0:
        counts[0] = _DIGEST
        return _DONE
    period = floats[_F_PERIOD]
    mj_step, model, data = ints[_I_MJ_STEP], ints[_I_MODEL], ints[_I_DATA]
    clock = ints[_I_CLOCK]
    a, v = ints[_I_QPOS_ADR], ints[_I_DOF_ADR]
    k1, k2, k3, k4 = ints[_I_ACTUATORS], ints[_I_ACTUATORS + 1], ints[_I_ACTUATORS + 2], ints[_I_ACTUATORS + 3]
    substeps = ints[_I_SUBSTEPS]
    gyroscopic = ints[_I_GYROSCOPIC] != 0
    rotor_sum_slot = ints[_I_ROTOR_SUM_SLOT]
    mode = ints[_I_REF_MODE]
    b, jp, top = floats[_F_B], floats[_F_JP], floats[_F_SPEED_MAX]
    s1, s2, s3, s4 = floats[_F_SIGNS], floats[_F_SIGNS + 1], floats[_F_SIGNS + 2], floats[_F_SIGNS + 3]
    inverse = floats[_F_INVERSE:_F_INVERSE + 16]
    max_tilt, inverse_limit = floats[_F_MAX_TILT], floats[_F_POSITION_CHECK]
    ref_params = floats[_F_REF_PARAMS:_F_REF_PARAMS + _N_REF_PARAMS]
    noisy, delay, windy, lagging = ints[_I_NOISE] != 0, ints[_I_DELAY], ints[_I_WIND] != 0, ints[_I_LAGGING] != 0
    wind_slot, lag_t0_slot = ints[_I_WIND_SLOT], ints[_I_LAG_T0_SLOT]
    lag_command_slot, lag_start_slot = ints[_I_LAG_COMMAND_SLOT], ints[_I_LAG_START_SLOT]
    tau = floats[_F_LAG]
    cascade, mpc = ints[_I_CONTROLLER] == _CASCADE, ints[_I_CONTROLLER] == _MPC
    measured = work[_WORK_STATE:_WORK_STATE + 12]  # the kernel's inputs, written in place
    # The true state: the measured one itself without noise (fly passes the same State object).
    state = carry[_K_TRUE:_K_TRUE + 12] if noisy else measured
    wind = carry[_K_WIND:_K_WIND + 3]
    lag_start, lag_command = carry[_K_LAG_START:_K_LAG_START + 4], carry[_K_LAG_COMMAND:_K_LAG_COMMAND + 4]
    applied = carry[_K_APPLIED:_K_APPLIED + 4]
    reference = work[_WORK_REFERENCE:_WORK_REFERENCE + _REFERENCE_SIZE]
    out = work[_WORK_OUT:_WORK_OUT + _OUT_SIZE]
    previous = carry[_K_PREVIOUS_OUT:_K_PREVIOUS_OUT + _OUT_SIZE]
    speeds = carry[_K_SPEEDS:_K_SPEEDS + 4]
    w = np.empty(4)

    _read_state(qpos, qvel, a, v, state)
    _reference_at(k_start, period, mode, ref_params, table, reference)
    for k in range(k_start, k_stop):
        counts[_N_STOPPED] = k
        t = k * period
        row = record[k]
        row[_C_TIME] = t
        for i in range(12):
            row[_C_STATE + i] = state[i]
        if noisy:  # fly: State(*map(operator.add, state, noise[k]))
            for i in range(12):
                measured[i] = state[i] + noise[k, i]
        for i in range(_OUT_SIZE):
            previous[i] = out[i]
        began = _monotonic_ns(clock)
        if cascade:
            failed = _packed_step(t, work, fdata, idata, rows, buffers)
        elif mpc:
            failed = _mpc_step(t, work, fdata, idata, rows, buffers)
        else:
            failed = _baseline_step(t, work, fdata, idata, rows, buffers)
        if k:  # as fly: the first step may load kernels, it is not what a step costs
            carry[_K_CONTROLLER_NS] += _monotonic_ns(clock) - began
        if failed >= 0:
            counts[_N_FAILED] = failed
            return _CONTROLLER_ERROR
        for i in range(3):
            row[_C_REF_POS + i] = reference[i]
            row[_C_REF_VEL + i] = reference[3 + i]
            row[_C_ATT_REF + i] = out[4 + i]
        u1, u2, u3, u4 = out[0], out[1], out[2], out[3]
        row[_C_CONTROLS], row[_C_CONTROLS + 1], row[_C_CONTROLS + 2], row[_C_CONTROLS + 3] = u1, u2, u3, u4
        if cascade:  # the baselines have no learning diagnostics
            for i in range(6):
                base = _OUT_LOOPS + 6 * i
                row[_C_CRITIC + i] = out[base + 2]
                row[_C_RATE + i] = out[base + 3]
                row[_C_NORM + i] = out[base + 5]
        if not (math.isfinite(u1) and math.isfinite(u2) and math.isfinite(u3) and math.isfinite(u4)):
            return _NONFINITE_COMMAND
        if delay:  # fly's deque: the command joins the line, the oldest one flies
            head = counts[_N_HEAD]
            a1, a2, a3, a4 = transit[head, 0], transit[head, 1], transit[head, 2], transit[head, 3]
            transit[head, 0], transit[head, 1], transit[head, 2], transit[head, 3] = u1, u2, u3, u4
            counts[_N_HEAD] = (head + 1) % delay
            u1, u2, u3, u4 = a1, a2, a3, a4
        applied[0], applied[1], applied[2], applied[3] = u1, u2, u3, u4

        # models.mixing.Mixer.clipped_rotor_speeds, as QuadrotorPlant.step_controls calls it.
        clipped = _clipped_rotor_speeds(u1, u2, u3, u4, inverse, 0, top, w)
        w1, w2, w3, w4 = w[0], w[1], w[2], w[3]
        if not (math.isfinite(w1) and math.isfinite(w2) and math.isfinite(w3) and math.isfinite(w4)):
            return _BAD_SPEEDS  # QuadrotorPlant.step raises here: the Python side replays the period
        counts[_N_CLIPPED] += clipped

        # QuadrotorPlant.set_inputs without faults (the external force is zero).
        tx, ty, tz = torques[k, 0], torques[k, 1], torques[k, 2]
        if windy:  # written when it differs from the last (the tuple comparison; plan refused NaN)
            wx, wy, wz = winds[k, 0], winds[k, 1], winds[k, 2]
            if not (wx == wind[0] and wy == wind[1] and wz == wind[2]):
                wind[0], wind[1], wind[2] = wx, wy, wz
                block[wind_slot], block[wind_slot + 1], block[wind_slot + 2] = wx, wy, wz
        if lagging:  # QuadrotorPlant._set_lagged_inputs
            now = _read_double(ints[_I_TIME])
            decay = math.exp((carry[_K_LAG_T0] - now) / tau)
            for i in range(4):
                lag_start[i] = lag_command[i] + (lag_start[i] - lag_command[i]) * decay
            lag_command[0], lag_command[1], lag_command[2], lag_command[3] = w1, w2, w3, w4
            carry[_K_LAG_T0] = now
            block[lag_t0_slot] = now
            for i in range(4):
                block[lag_command_slot + i] = lag_command[i]
            for i in range(4):
                block[lag_start_slot + i] = lag_start[i]
            c1, c2, c3, c4 = lag_start[0], lag_start[1], lag_start[2], lag_start[3]
            ctrl[k1], ctrl[k2], ctrl[k3], ctrl[k4] = b * c1 * c1, b * c2 * c2, b * c3 * c3, b * c4 * c4
        else:
            rotor_sum = s1 * w1 + s2 * w2 + s3 * w3 + s4 * w4
            if gyroscopic:
                tz -= jp * (rotor_sum - carry[_K_ROTOR_SUM]) / period
            carry[_K_ROTOR_SUM] = rotor_sum
            block[rotor_sum_slot] = rotor_sum
            ctrl[k1], ctrl[k2], ctrl[k3], ctrl[k4] = b * w1 * w1, b * w2 * w2, b * w3 * w3, b * w4 * w4
        qfrc[v], qfrc[v + 1], qfrc[v + 2] = 0.0, 0.0, 0.0
        qfrc[v + 3], qfrc[v + 4], qfrc[v + 5] = tx, ty, tz
        speeds[0], speeds[1], speeds[2], speeds[3] = w1, w2, w3, w4
        counts[_N_WRITTEN] = k + 1

        # QuadrotorPlant.step: mj_step, and MuJoCo's bad-acceleration warning (it resets the data then).
        carry[_K_BEGAN] = _read_double(ints[_I_TIME])
        for _ in range(substeps):
            _call_mj_step(mj_step, model, data)
        seen = _read_int32(ints[_I_BADQACC])
        if seen != counts[_N_BADQACC]:
            counts[_N_BADQACC] = seen
            return _BAD_STATE
        if lagging:  # QuadrotorPlant.rotor_speed_values: the lagging rotors' speeds now
            decay = math.exp((carry[_K_LAG_T0] - _read_double(ints[_I_TIME])) / tau)
            for i in range(4):
                row[_C_SPEEDS + i] = lag_command[i] + (lag_start[i] - lag_command[i]) * decay
        else:
            for i in range(4):
                row[_C_SPEEDS + i] = w[i]
        row[_C_CLIPPED] = clipped

        _read_state(qpos, qvel, a, v, state)
        _reference_at(k + 1, period, mode, ref_params, table, reference)
        # A state DivergenceLimits.check might reject: the Python side decides, and says why.
        finite = True
        for i in range(12):
            if not math.isfinite(state[i]):
                finite = False
        # (position error / max_position_error)^2: no overflow for any limit; inf or NaN goes to Python too
        dx = (state[0] - reference[0]) * inverse_limit
        dy = (state[1] - reference[1]) * inverse_limit
        dz = (state[2] - reference[2]) * inverse_limit
        if (not finite or abs(state[6]) > max_tilt or abs(state[7]) > max_tilt
                or not dx * dx + dy * dy + dz * dz <= 1.0 - _POSITION_MARGIN):
            return _CHECK
    counts[_N_STOPPED] = k_stop
    return _DONE


@dataclass
class _Native:
    run: Any  # the _fly_periods dispatcher
    mj_step: int  # address of MuJoCo's C mj_step
    clock_gettime: int  # address of libc's clock_gettime


_native: list[_Native] = []


def _library_mj_step() -> int:
    """The address of ``mj_step`` in the libmujoco the ``mujoco`` package ships (the one its bindings use)."""
    import mujoco

    candidates = sorted(glob.glob(os.path.join(os.path.dirname(mujoco.__file__), "libmujoco.so*")))
    if not candidates:
        raise OSError("no libmujoco shared library beside the mujoco package")
    library = ctypes.CDLL(candidates[0])  # loaded already by the bindings: the same handle, the same globals
    return int(ctypes.cast(library.mj_step, ctypes.c_void_p).value)


def _compiled() -> _Native:
    """The loop: ahead of time compiled (``sims._compiled``, acnfc.kernels.aot) where it is built from these sources,
    else numba's (from its disk cache; compiled on a fresh machine), checked against its dependencies."""
    if _native:
        return _native[0]
    compiled = _aot.module("sims")
    if compiled is not None and _probe(compiled.fly_periods) == _DIGEST:
        run = compiled.fly_periods
    else:
        _numba.compile_all()
        run = globals()["_fly_periods"]  # the dispatcher now (compile_all replaced the stand-in)
        if _probe(run) != _DIGEST:
            # numba's cache holds a loop compiled with older code of a module compiled into it.
            warnings.warn("sims/flight/compiled.py: numba's cached flight loop was compiled with other versions of "
                          "acnfc/kernels/fused.py, acnfc/kernels/fastpath.py, acnfc/learning.py, "
                          "acnfc/kernels/baselines.py, acnfc/kernels/mpc.py or acnfc/kernels/addresses.py; recompiling it", RuntimeWarning,
                          stacklevel=3)
            run._cache.flush()
            run = _jit(run.py_func)
            if _probe(run) != _DIGEST:
                raise RuntimeError("the recompiled flight loop reports a stale digest: delete the numba cache files "
                                   "(sims/flight/__pycache__/compiled*.nbi, *.nbc) and retry")
    libc = ctypes.CDLL(None)
    _native.append(_Native(run=run, mj_step=_library_mj_step(),
                           clock_gettime=int(ctypes.cast(libc.clock_gettime, ctypes.c_void_p).value)))
    return _native[0]


def _probe(run: Any) -> int:
    """The digest ``run`` was compiled with; the arguments have the real call's types (one specialisation)."""
    counts = np.zeros(_N_COUNTS, dtype=np.int64)
    one = np.zeros(1)
    run(-1, 0, np.zeros(_N_INTS, dtype=np.int64), np.zeros(_N_FLOATS), one, one, one, one, one,
        np.zeros((0, _REFERENCE_SIZE)), np.zeros((0, 3)), np.zeros((0, 12)), np.zeros((0, 3)), np.zeros((1, 4)),
        one, one, np.zeros(1, dtype=np.int64), np.zeros((1, 1)), (one,) * 12, np.zeros((0, _N_COLUMNS)),
        np.zeros(_N_CARRY), counts)
    return int(counts[0])


# ------------------------------------------------------------------------------------------ the plan
@dataclass(frozen=True, eq=False)
class Plan:
    """A flight ``fly_compiled`` flies exactly: the controller's kernel, the plant's stepping, the reference."""

    fused: Any  # acnfc.kernels.fused.FusedCascade, or None for a baseline
    stepping: Any  # sims.plant.plant.NativeStepping
    reference_mode: int
    reference_params: tuple[float, ...]  # _N_REF_PARAMS: the shape's (``_shape_at``), the smooth start's duration
    reference_table: np.ndarray  # (n + 1, 14) in table mode (``_fill``, row 0 filled), else (0, 14)
    torques: np.ndarray  # (n, 3) disturbance torques, float64, C order
    noise: np.ndarray | None  # (n, 12) sensor noise, float64, C order, or None
    winds: np.ndarray | None  # (n, 3) inertial wind, float64, C order, or None
    control_delay: int  # periods
    hover_thrust: float  # N: U1 of the commands a delay line starts with (U2..U4 = 0)
    baseline: Any = None  # acnfc.kernels.baselines.BaselineKernel or mpc.MPCKernel, or None for the cascade
    controller: Any = None  # the baseline controller (its own step raises a kernel's error)
    reference: Any = None  # the trajectory (the reference of a period whose controller raises)

    @property
    def kernel(self) -> Any:
        """The controller's kernel: the fused cascade's or the baseline's (``kernel_arguments``)."""
        return self.fused if self.fused is not None else self.baseline


def _reference_kind(reference: Any) -> tuple[int, tuple[float, ...]] | None:
    """How the loop gets ``reference``'s values (the mode and ``_N_REF_PARAMS`` parameters), or None for a
    trajectory it does not know."""
    from sims.trajectory import TRAJECTORIES, Circle, FigureEight, Helix, Hover, SmoothStart, Spiral
    from sims.trajectory.shapes import _TWO_PI

    smooth = type(reference) is SmoothStart
    base = reference.trajectory if smooth else reference
    duration = float(reference.duration) if smooth else 0.0
    kind = type(base)
    shape: tuple[int, tuple[float, ...]] | None = None
    if kind is Spiral:
        shape = _REF_SPIRAL, (base.radius, base.angular_rate, base.climb_rate, base.yaw)
    elif kind is Circle:
        shape = _REF_CIRCLE, (base.radius, base.angular_rate, base.height, base.yaw)
    elif kind is Helix:
        shape = _REF_HELIX, (base.radius, base.angular_rate, base.climb_rate, base.height, base.yaw)
    elif kind is FigureEight:  # w = 2 pi / period as __call__ computes it
        shape = _REF_FIGURE_EIGHT, (base.amplitude_x, base.amplitude_y, _TWO_PI / base.period, base.height, base.yaw)
    elif kind is Hover:
        shape = _REF_HOVER, (*base.position, base.yaw)
    if shape is not None:
        mode, values = shape
        params = [float(v) for v in values] + [0.0] * (_N_REF_PARAMS - len(values))
        params[_SMOOTH] = duration  # SmoothStart's is > 0 (it refuses 0)
        return mode, tuple(params)
    if kind in TRAJECTORIES.values():  # the library's splines: pure functions of t, tabulated
        return _REF_TABLE, (0.0,) * _N_REF_PARAMS
    return None  # a user's callable may keep state or have side effects: fly calls it as it always has


def _fill(table: np.ndarray, reference: Callable[[float], Any], start: int, stop: int,
          period: float) -> tuple[int, bool, Exception | None]:
    """Rows start .. stop - 1 of the (n + 1, 14) table: the values of ``reference`` at the times ``fly`` evaluates
    it (see ``_reference_at``). Returns the rows filled (stop, or the row whose call raised), whether every one had
    a jerk (one without has zero jerk, as ``ACNFCCascade`` reads it) and the error raised, if one was."""
    jerk = True
    for k in range(start, stop):
        try:
            ref = reference(0.0 if k == 0 else (k - 1) * period + period)
        except Exception as error:  # noqa: BLE001 - the caller raises it where fly would
            return k, jerk, error
        jerk = jerk and hasattr(ref, "jerk")
        table[k, 0:3] = ref.position
        table[k, 3:6] = ref.velocity
        table[k, 6:9] = ref.acceleration
        table[k, 9] = ref.yaw
        table[k, 10] = ref.yaw_rate
        table[k, 11:14] = getattr(ref, "jerk", (0.0, 0.0, 0.0))
    return stop, jerk, None


def plan(plant: Any, controller: Any, reference: Any, *, n: int, measurement_noise: Any, wind_velocity: Any,
         control_delay: int, disturbance_torque: np.ndarray, limits: Any) -> Plan | None:
    """The compiled form of this flight, or None where ``fly`` runs its interpreted loop (module docstring).

    Called after ``fly`` has reset the plant and the controller.
    """
    if os.environ.get(ENV_INTERPRETED, "") not in ("", "0") or not _fastpath.COMPILED:
        return None
    from acnfc.cascade import ACNFCCascade
    from sims.config.limits import DivergenceLimits
    from sims.plant.plant import QuadrotorPlant

    # Exact types: a subclass may override step (the controller's) or step_controls (the plant's).
    if type(plant) is not QuadrotorPlant or type(limits) is not DivergenceLimits:
        return None
    fused = baseline = None
    if type(controller) is ACNFCCascade:
        fused = controller.kernel  # the cascade's public handle on its fused kernel, None without one
        if type(fused) is not _fused.FusedCascade:
            return None
    elif not (_baselines.supported(controller) or _mpc.supported(controller)):
        return None
    # A copy (writable, C order: one compiled specialisation); a non-finite torque raises in fly's loop.
    torques = np.array(disturbance_torque, dtype=np.float64, order="C")
    if torques.shape != (n, 3) or not np.all(np.isfinite(torques)):
        return None
    # Non-finite noise or wind, or wind without drag: fly's loop raises or flies them as it always has.
    noise = winds = None
    if measurement_noise is not None:
        noise = np.array(measurement_noise, dtype=np.float64, order="C")
        if noise.shape != (n, 12) or not np.all(np.isfinite(noise)):
            return None
    if wind_velocity is not None:
        winds = np.array(wind_velocity, dtype=np.float64, order="C")
        if winds.shape != (n, 3) or not np.all(np.isfinite(winds)):
            return None
    kind = _reference_kind(reference)
    if kind is None:
        return None
    stepping = plant.native_stepping()
    if stepping is None or (winds is not None and not stepping.drag and np.any(winds != 0.0)):
        return None
    mode, params = kind
    if mode == _REF_TABLE:
        # Row 0 here, the others as the flight reaches them (fly_compiled): a flight that diverges early does not
        # evaluate the whole trajectory first.
        table = np.empty((n + 1, _REFERENCE_SIZE))
        _, jerk, error = _fill(table, reference, 0, 1, plant.control_period)
        if error is not None:  # the interpreted loop raises it where it would
            return None
    else:
        table, jerk = np.zeros((0, _REFERENCE_SIZE)), True  # the closed forms' references carry their jerk
    if fused is None:
        # The baselines' kernels read the reference's jerk where the interpreted laws find one; built last
        # (it copies the controller's memory, which nothing above changes).
        if not jerk:
            return None
        baseline = _mpc.build(controller) if _mpc.supported(controller) else _baselines.build(controller)
        if baseline is None:
            return None
    return Plan(fused=fused, stepping=stepping, reference_mode=mode, reference_params=params,
                reference_table=table, torques=torques, noise=noise, winds=winds, control_delay=int(control_delay),
                hover_thrust=float(plant.params.hover_thrust), baseline=baseline,
                controller=controller if baseline is not None else None, reference=reference)


# ---------------------------------------------------------------------------------------- the flight
def fly_compiled(plan: Plan, plant: QuadrotorPlant, *, n: int, period: float, disturbance_torque: np.ndarray,
                 limits: DivergenceLimits, progress: Callable[[int, int], None] | None, monitor: Monitor | None,
                 every: int, info: dict | None) -> FlightResult:
    """The rest of ``fly`` for a ``plan`` (after fly's set-up): the same ``FlightResult``, bit for bit.

    ``disturbance_torque`` is fly's (n, 3) array (zeros when none), recorded as fly records it.
    """
    native = _compiled()
    st = plan.stepping
    if period != st.control_period:
        raise RuntimeError(f"fly's period {period} s is not the plant's control period {st.control_period} s")
    ints = np.zeros(_N_INTS, dtype=np.int64)
    ints[_I_MJ_STEP], ints[_I_MODEL], ints[_I_DATA] = native.mj_step, st.model_address, st.data_address
    ints[_I_TIME], ints[_I_BADQACC], ints[_I_CLOCK] = st.time_address, st.badqacc_address, native.clock_gettime
    ints[_I_QPOS_ADR], ints[_I_DOF_ADR] = st.qpos_address, st.dof_address
    ints[_I_ACTUATORS:_I_ACTUATORS + 4] = st.actuators
    ints[_I_SUBSTEPS], ints[_I_GYROSCOPIC] = st.substeps, int(st.gyroscopic)
    ints[_I_ROTOR_SUM_SLOT], ints[_I_REF_MODE] = st.rotor_sum_slot, plan.reference_mode
    ints[_I_NOISE], ints[_I_DELAY], ints[_I_WIND] = plan.noise is not None, plan.control_delay, plan.winds is not None
    ints[_I_WIND_SLOT], ints[_I_LAGGING] = st.wind_slot, st.lagging
    ints[_I_LAG_T0_SLOT], ints[_I_LAG_COMMAND_SLOT], ints[_I_LAG_START_SLOT] = st.lag_slots
    ints[_I_CONTROLLER] = (_CASCADE if plan.fused is not None
                           else _MPC if isinstance(plan.baseline, _mpc.MPCKernel) else _BASELINE)
    floats = np.zeros(_N_FLOATS)
    floats[_F_PERIOD], floats[_F_B], floats[_F_JP] = period, st.thrust_coefficient, st.rotor_inertia
    floats[_F_SPEED_MAX] = st.rotor_speed_max
    floats[_F_SIGNS:_F_SIGNS + 4] = st.spin_signs
    floats[_F_INVERSE:_F_INVERSE + 16] = [c for row in st.inverse_mixer for c in row]
    floats[_F_MAX_TILT] = limits.max_tilt
    floats[_F_POSITION_CHECK] = 1.0 / limits.max_position_error  # the error is compared in its units
    floats[_F_REF_PARAMS:_F_REF_PARAMS + _N_REF_PARAMS] = plan.reference_params
    floats[_F_LAG] = st.lag_time_constant
    work, fdata, idata, rows, buffers = plan.kernel.kernel_arguments()
    record = np.zeros((n, _N_COLUMNS))
    carry = np.zeros(_N_CARRY)
    carry[_K_ROTOR_SUM] = st.rotor_sum
    carry[_K_LAG_START:_K_LAG_START + 4], carry[_K_LAG_COMMAND:_K_LAG_COMMAND + 4] = st.lag_start, st.lag_command
    carry[_K_LAG_T0] = st.lag_t0  # the wind starts calm (native_stepping)
    # fly's delay line: until the first command arrives the rotors hold the hover command.
    transit = np.zeros((max(plan.control_delay, 1), 4))
    transit[:, 0] = plan.hover_thrust
    noise = plan.noise if plan.noise is not None else np.zeros((0, 12))
    winds = plan.winds if plan.winds is not None else np.zeros((0, 3))
    counts = np.zeros(_N_COUNTS, dtype=np.int64)
    counts[_N_BADQACC] = st.badqacc_seen
    run = native.run

    def fly_until(k: int, stop: int) -> tuple[int, int]:
        status = run(k, stop, ints, floats, st.qpos, st.qvel, st.ctrl, st.qfrc_applied, st.block,
                     plan.reference_table, plan.torques, noise, winds, transit, work, fdata, idata, rows, buffers,
                     record, carry, counts)
        return status, int(counts[_N_STOPPED])

    finished = False

    def finish(last_step: int) -> None:
        """The controller's loops and the plant's bookkeeping as fly leaves them after period last_step (once)."""
        nonlocal finished
        if finished:
            return
        finished = True
        if plan.baseline is not None:
            plan.baseline.store()
        elif last_step >= 0:
            plan.fused.finish(last_step * period, -1)
        if counts[_N_WRITTEN]:
            lag = (tuple(carry[_K_LAG_START:_K_LAG_START + 4].tolist()),
                   tuple(carry[_K_LAG_COMMAND:_K_LAG_COMMAND + 4].tolist()), float(carry[_K_LAG_T0]))
            plant.resume(tuple(carry[_K_SPEEDS:_K_SPEEDS + 4].tolist()), float(carry[_K_ROTOR_SUM]),
                         int(counts[_N_CLIPPED]), wind=tuple(carry[_K_WIND:_K_WIND + 3].tolist()),
                         lag=lag if st.lagging else None)

    # The table's rows are filled ahead of the periods that read them, in chunks that double (at most twice the
    # evaluations the flight needs). Where the trajectory raises for row j, the row is NaN: the loop stops
    # at the end of period j - 1 (its check fails), where fly's call of reference(t + period) raises it.
    filled = 1 if plan.reference_mode == _REF_TABLE else n + 1
    chunk, failed_row = _FIRST_CHUNK, n + 1
    failure: Exception | None = None

    def fill(upto: int) -> None:
        """Rows up to ``upto`` (inclusive) filled, or NaN from the first that raises."""
        nonlocal filled, failure, failed_row
        stop = min(upto + 1, n + 1)
        if filled >= stop or failure is not None:
            return
        reached, jerk, error = _fill(plan.reference_table, plan.reference, filled, stop, period)
        if not jerk and plan.baseline is not None:  # (Reference has one: not seen with a library trajectory)
            raise RuntimeError("a library trajectory gave a reference without a jerk: the baselines' kernels read it")
        if error is not None:
            failure, failed_row = error, reached
            plan.reference_table[reached] = math.nan
            reached += 1
        filled = reached

    outcome, message, diverged_at = Outcome.COMPLETED, f"flew {n * period:g} s", None
    count = logged = k = 0
    last_step = -1  # the last period the controller stepped in
    try:
        while k < n:
            stop = n
            if progress is not None:
                stop = min(stop, (k // 100 + 1) * 100)
            if every:
                stop = min(stop, (k // every + 1) * every)
            if filled <= n:  # the end of period stop - 1 reads row stop
                stop = min(stop, k + chunk)
                chunk *= 2
                fill(stop)
                stop = min(stop, failed_row)
            status, at = fly_until(k, stop)
            t = at * period
            last_step = at
            if status == _DONE:
                count = k = at
                last_step = at - 1
            elif status == _CHECK and at + 1 == failed_row:
                last_step = at
                raise failure  # fly's reference(t + period) after this period: as after it (finish, below)
            elif status == _CHECK:
                count = at + 1
                true = carry[_K_TRUE:_K_TRUE + 12] if plan.noise is not None else work[_WORK_STATE:_WORK_STATE + 12]
                state = State(*true.tolist())
                reason = limits.check(state, tuple(work[_WORK_REFERENCE:_WORK_REFERENCE + 3].tolist()))
                if reason is not None:
                    outcome, message, diverged_at = Outcome.DIVERGED, f"{reason} at t = {t + period:.2f} s", t + period
                    break
                k = at + 1  # a false alarm: fly on
            elif status == _NONFINITE_COMMAND:
                count = at
                outcome, message, diverged_at = Outcome.DIVERGED, f"non-finite command at t = {t:.2f} s", t
                break
            elif status == _BAD_STATE:
                count = at
                began = float(carry[_K_BEGAN])  # QuadrotorPlant.step's PlantDivergedError, word for word
                message = (f"MuJoCo reported invalid accelerations at t = {began + period:.3f} s "
                           f"(in the period from {began:.3f} s)")
                outcome, diverged_at = Outcome.DIVERGED, t
                break
            elif status == _BAD_SPEEDS:
                finish(at)
                # The plant raises its error for these controls, which fly does not catch.
                plant.step_controls(tuple(carry[_K_APPLIED:_K_APPLIED + 4].tolist()),
                                    disturbance_torque=disturbance_torque.tolist()[at],
                                    wind_velocity=None if plan.winds is None else plan.winds[at].tolist())
                raise RuntimeError("the compiled loop found unflyable rotor speeds but the plant accepted them")
            elif plan.baseline is not None:
                _baseline_error(plan, work, at, int(counts[_N_FAILED]), period, finish)
            else:
                _controller_error(plan, work, carry, at, int(counts[_N_FAILED]), period, finish)
            if progress is not None and k % 100 == 0:
                progress(k, n)
            if every and k % every == 0:
                monitor.log(_assemble(record, logged, k, disturbance_torque, plan, period, outcome, message, diverged_at, {}))
                logged = k
    except BaseException:
        finish(last_step)  # a callback raised: the plant and the controller as after the last period flown
        raise
    finish(last_step)
    if progress is not None:
        progress(count, n)
    if monitor is not None and count > logged:
        monitor.log(_assemble(record, logged, count, disturbance_torque, plan, period, outcome, message, diverged_at,
                              {}))
    result = _assemble(record, 0, count, disturbance_torque, plan, period, outcome, message, diverged_at,
                       dict(info or {}))
    # fly's figure: the controller's time per period after the first (here the kernel's, without the Python
    # around ``controller.step`` that the compiled loop does not have).
    result.timing["controller_us_per_step"] = float(carry[_K_CONTROLLER_NS]) * 1e-3 / max(count - 1, 1)
    result.timing["loop"] = "compiled"
    return result


def _controller_error(plan: Plan, work: np.ndarray, carry: np.ndarray, at: int, failed: int, period: float,
                      finish: Callable[[int], None]) -> None:
    """Period ``at``'s kernel stopped before loop ``failed``: leave every loop as ``FusedCascade.step`` would
    have (the loops after ``failed`` as after period at - 1, those before it as in period at) and raise the
    failing loop's own error."""
    out = work[_WORK_OUT:_WORK_OUT + _OUT_SIZE]
    current = out.copy()
    out[:] = carry[_K_PREVIOUS_OUT:_K_PREVIOUS_OUT + _OUT_SIZE]
    finish(at - 1)
    out[:] = current
    plan.fused.finish(at * period, failed)  # raises
    raise RuntimeError("the compiled loop's controller stopped but its failing loop did not raise")


def _baseline_error(plan: Plan, work: np.ndarray, at: int, failed: int, period: float,
                    finish: Callable[[int], None]) -> None:
    """Period ``at``'s baseline kernel found that the interpreted ``step`` raises (its memory is as after period
    at - 1): the controller steps itself on the same inputs and raises its own error. The MPC's kernel is its
    ``step`` (a second solve would start from the failed one's active set): it raises the error of the status
    ``failed`` the kernel returned."""
    finish(at - 1)
    measured = State(*work[_WORK_STATE:_WORK_STATE + 12].tolist())
    reference = plan.reference(0.0 if at == 0 else (at - 1) * period + period)
    if isinstance(plan.baseline, _mpc.MPCKernel):
        plan.baseline.raise_failure(at * period, measured, reference, failed)
    plan.controller.step(at * period, measured, reference)
    raise RuntimeError("the compiled loop's baseline kernel stopped but the controller's step did not raise")


def _assemble(record: np.ndarray, start: int, stop: int, disturbance_torque: np.ndarray, plan: Plan, period: float,
              outcome: Outcome, message: str, diverged_at: float | None, info: dict) -> FlightResult:
    """``sims.flight.loop._assemble`` of the record's rows ``start:stop``."""
    rows = record[start:stop]
    count = stop - start
    learning = stop > 0 and plan.fused is not None  # the cascade returns learning diagnostics in every period
    true_state = np.array(rows[:, _C_STATE:_C_STATE + 12], dtype=float)
    return FlightResult(
        time=np.array(rows[:, _C_TIME], dtype=float),
        state=true_state,
        reference_position=np.array(rows[:, _C_REF_POS:_C_REF_POS + 3], dtype=float),
        reference_velocity=np.array(rows[:, _C_REF_VEL:_C_REF_VEL + 3], dtype=float),
        attitude_reference=np.array(rows[:, _C_ATT_REF:_C_ATT_REF + 3], dtype=float),
        controls=np.array(rows[:, _C_CONTROLS:_C_CONTROLS + 4], dtype=float),
        rotor_speeds=np.array(rows[:, _C_SPEEDS:_C_SPEEDS + 4], dtype=float),
        rotors_saturated=np.array(rows[:, _C_CLIPPED], dtype=int).reshape(count),
        disturbance_torque=np.array(disturbance_torque[start:stop], dtype=float).reshape(count, 3),
        critic_signal=np.array(rows[:, _C_CRITIC:_C_CRITIC + 6], dtype=float) if learning else None,
        learning_rate=np.array(rows[:, _C_RATE:_C_RATE + 6], dtype=float) if learning else None,
        consequent_norm=np.array(rows[:, _C_NORM:_C_NORM + 6], dtype=float) if learning else None,
        outcome=outcome,
        message=message,
        diverged_at=diverged_at,
        control_period=period,
        info=info,
        measured_state=true_state + plan.noise[start:stop] if plan.noise is not None else None,
        wind_velocity=np.array(plan.winds[start:stop], dtype=float) if plan.winds is not None else None,
    )
