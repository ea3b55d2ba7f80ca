"""The fixed-gain baselines' ``step`` as compiled kernels, for a compiled flight loop (``sims.flight.compiled``).

Why: flown interpreted, the geometric controller's ``step`` costs ~50 us of a 10 ms period and the loop around
it ~35 us; the compiled loop calls ``step`` here instead and keeps the whole period in machine code. The
interpreted controllers stay the reference (and what ``fly``'s interpreted loop, every test and every other
caller steps): each kernel does the same IEEE operations, in the same order, as the ``step`` it stands for, so
a flight is bit for bit the interpreted one (``tests/test_fastloop_baselines.py``).

Supported (``build``): ``acnfc.baselines.pid.CascadedPID``, ``geometric.GeometricController``, ``indi
.INDIController`` and ``l1.L1AdaptiveGeometric`` (with L1Quad's matched compensation, not ``ForceCompensation
.FULL``), exact types, with any gains (every design, the ``-tuned`` files, a mismatched vehicle model). Where
Python's ``math`` differs from the C library, the kernel does what CPython does: ``math.hypot`` is CPython
3.11's ``vector_norm`` (``python_hypot``, a compensated sum, not libm's ``hypot``), ``math.remainder`` its
``m_remainder`` (``python_remainder``), ``min``/``max`` keep Python's choice between equal or NaN operands.

State: the controller's memory (integrators, filters, the L1 predictor, INDI's previous rates, the yaw
compensators' last U4) lives in the work array while the loop flies; ``BaselineKernel.__init__`` copies it
from the controller (after ``reset``) and ``store`` writes it back, so the controller after a compiled flight
is the one after the interpreted flight (a later ``step`` gives the same bits).

Errors: where the interpreted ``step`` would raise (a division by zero, ``math.cos`` of an infinity, a
non-finite command given to the mixer), the kernel restores the memory it had before the period and returns
0; the caller stores the memory into the controller and calls the controller's own ``step`` with the same
inputs, which raises the interpreted error.

The work array is ``acnfc.kernels.fused``'s layout (state, reference, output at ``WORK_STATE``,
``WORK_REFERENCE``, ``WORK_OUT``) so that one loop steps either kind; the memory follows the output.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from acnfc.kernels import fastpath as _fastpath
from models import analytic as _analytic
from acnfc.kernels import fused as _fused

__all__ = ["BaselineKernel", "build", "clipped_rotor_speeds", "python_hypot", "python_remainder", "step", "supported"]

_jit = _fastpath._jit

WORK_STATE, WORK_REFERENCE, WORK_OUT = _fused.WORK_STATE, _fused.WORK_REFERENCE, _fused.WORK_OUT
_OUT = WORK_OUT  # compiled in as constants
_MEMORY = _fused.WORK_OUT + _fused.OUT_SIZE  # the controller's memory, then its copy from before the period
# idata: the law, the memory's size.
_LAW, _SIZE = 0, 1
PID, GEOMETRIC, INDI, L1 = 1, 2, 3, 4

# Constants (fdata) of the geometric law, from ``_G_MASS``; L1 puts its baseline's at ``_L_GEOMETRIC``.
_G_MASS, _G_GRAVITY, _G_JX, _G_JY, _G_JZ, _G_KX, _G_KV, _G_KR, _G_KW, _G_MIN_FZ, _G_TAN_TILT, _G_YAW = range(12)
_G_SIZE = 12
# PID: g, m, T, the six loops' (kp, ki, kd) from _P_GAINS, limits, inverted Eq. 7 (16), the yaw ratio.
_P_GRAVITY, _P_MASS, _P_PERIOD, _P_GAINS = 0, 1, 2, 3
_P_VERTICAL_MAX, _P_VERTICAL_MIN, _P_TAN_TILT, _P_COS_TILT, _P_THRUST_MAX, _P_SQUARE_MAX, _P_INVERSE, _P_YAW = (
    21, 22, 23, 24, 25, 26, 27, 43)
# Inverted Eq. 7 and the rotor limit for ``indi.RealisedControls``: Mixer's inverse rows (16), Omega_max, Eq. 7 (16).
_R_INVERSE, _R_SPEED_MAX, _R_MATRIX, _R_SIZE = 0, 16, 17, 33
# INDI: m, T, k_x, k_v, k_R, k_W, min F_z, tan(max tilt), the reaction ratio, the yaw ratio, the inner loop's J
# and T, the inner and the outer Butterworth's (b0, b1, b2, a1, a2), then RealisedControls.
(_I_MASS, _I_PERIOD, _I_KX, _I_KV, _I_KR, _I_KW, _I_MIN_FZ, _I_TAN_TILT, _I_REACTION, _I_YAW, _I_JX, _I_JY, _I_JZ,
 _I_INNER_PERIOD, _I_INNER_FILTER, _I_OUTER_FILTER, _I_REALISED) = (*range(14), 14, 19, 24)
# L1: m, g, J, T, A_s (v, W), the adaptation gains, the filters' decays, the reaction ratio, the yaw ratio,
# RealisedControls, then the baseline's geometric constants.
(_L_MASS, _L_GRAVITY, _L_JX, _L_JY, _L_JZ, _L_PERIOD, _L_POLE_V, _L_POLE_W, _L_GAIN_V, _L_GAIN_W, _L_DECAY_F,
 _L_DECAY_M, _L_REACTION, _L_YAW, _L_REALISED) = range(15)
_L_GEOMETRIC = _L_REALISED + _R_SIZE

# Memory. Geometric: the yaw compensator's last U4. PID: the six integrators, then that.
_GM_YAW = 0
_PM_INTEGRAL, _PM_YAW = 0, 6
# INDI: the yaw compensator, the inner filter's s1 and s2 (6 each), whether there are previous rates, the
# rates, the moments applied, the measured angular acceleration; the outer filter's s1, s2; whether there is a
# previous velocity, the velocity, the previous b3, the thrust applied, the last realised U4; the last nu,
# a_ref and measured linear acceleration.
(_IM_YAW, _IM_INNER_S1, _IM_INNER_S2, _IM_HAS_RATES, _IM_RATES, _IM_APPLIED, _IM_ANGULAR, _IM_OUTER_S1,
 _IM_OUTER_S2, _IM_HAS_VELOCITY, _IM_VELOCITY, _IM_B3, _IM_THRUST, _IM_U4, _IM_NU, _IM_A_REF, _IM_LINEAR,
 _IM_SIZE) = (0, 1, 7, 13, 14, 17, 20, 23, 29, 35, 36, 39, 42, 43, 44, 47, 50, 53)
# L1: the baseline's yaw compensator, L1's own, whether there is a previous period, v^, W^, sigma^_v,
# sigma^_W, the filtered force (FULL only), the four filtered sigma^_m; the previous period's v, W, R e3, f and
# M; the baseline's last U4, the last realised U4; the matched, unmatched, force estimates and u_ad.
(_LM_BASELINE_YAW, _LM_YAW, _LM_STARTED, _LM_V_HAT, _LM_W_HAT, _LM_SIGMA_V, _LM_SIGMA_W, _LM_FILTERED_FORCE,
 _LM_FILTERED, _LM_V0, _LM_W0, _LM_E3, _LM_F0, _LM_M0, _LM_BASELINE_U4, _LM_APPLIED_U4, _LM_MATCHED,
 _LM_UNMATCHED, _LM_FORCE, _LM_ADAPTIVE, _LM_SIZE) = (
    0, 1, 2, 3, 6, 9, 12, 15, 18, 22, 25, 28, 31, 32, 35, 36, 37, 41, 43, 46, 50)

_T27 = 134217729.0  # 2^27 + 1: Veltkamp's split of a double into two halves whose products are exact


# --------------------------------------------------------------------------- CPython's own arithmetic
@_jit
def python_hypot(x: float, y: float) -> float:
    """``math.hypot(x, y)`` of CPython 3.11 (Modules/mathmodule.c ``math_hypot`` and ``vector_norm``): the
    squares split exactly (Dekker), summed with compensation, one Newton correction; not libm's hypot, which
    may differ in the last bit."""
    x, y = abs(x), abs(y)
    largest = 0.0
    if x > largest:
        largest = x
    if y > largest:
        largest = y
    if math.isinf(largest):
        return largest
    if x != x or y != y:
        return math.nan
    if largest == 0.0:
        return largest
    exponent = math.frexp(largest)[1]
    csum, frac1, frac2, frac3 = 1.0, 0.0, 0.0, 0.0
    if exponent >= -1023:
        scale = math.ldexp(1.0, -exponent)
        for value in (x, y):
            v = value * scale
            t = v * _T27
            hi = t - (t - v)
            lo = v - hi
            v = hi * hi
            old = csum
            csum += v
            frac1 += (old - csum) + v
            v = 2.0 * hi * lo
            old = csum
            csum += v
            frac2 += (old - csum) + v
            frac3 += lo * lo
        h = math.sqrt(csum - 1.0 + (frac1 + frac2 + frac3))
        v = h
        t = v * _T27
        hi = t - (t - v)
        lo = v - hi
        v = -hi * hi
        old = csum
        csum += v
        frac1 += (old - csum) + v
        v = -2.0 * hi * lo
        old = csum
        csum += v
        frac2 += (old - csum) + v
        v = -lo * lo
        old = csum
        csum += v
        frac3 += (old - csum) + v
        v = csum - 1.0 + (frac1 + frac2 + frac3)
        return (h + v / (2.0 * h)) / scale
    # A subnormal maximum: ldexp(1, -exponent) would overflow, so CPython divides by the maximum instead.
    for value in (x, y):
        v = value / largest
        v = v * v
        old = csum
        csum += v
        frac1 += (old - csum) + v
    return largest * math.sqrt(csum - 1.0 + frac1)


@_jit
def python_remainder(x: float, y: float) -> float:
    """``math.remainder(x, y)`` of CPython (``m_remainder``) for finite x and finite y != 0."""
    absx, absy = abs(x), abs(y)
    # C's fmod (exact, as every IEEE remainder is): Python's % is fmod for non-negative operands (numba has
    # no math.fmod).
    m = absx % absy
    c = absy - m
    if m < c:
        r = m
    elif m > c:
        r = -c
    else:  # half-way: the even multiple
        r = m - 2.0 * ((0.5 * (absx - m)) % absy)
    return math.copysign(1.0, x) * r


@_jit
def clipped_rotor_speeds(u1: float, u2: float, u3: float, u4: float, inverse: Any, start: int, top: float,
                         out: Any) -> int:
    """``models.mixing.Mixer.clipped_rotor_speeds`` into out[0:4]: inverted Eq. 7 (the 4 x 4 inverse row major at
    ``inverse[start:start + 16]``), each squared speed below 0 clipped to 0 and each speed above ``top`` to it.
    Returns how many rotors clipped. The INDI kernel's realised controls and the compiled flight loop's plant
    input both call it."""
    clipped = 0
    for i in range(4):
        b = start + 4 * i
        square = inverse[b] * u1 + inverse[b + 1] * u2 + inverse[b + 2] * u3 + inverse[b + 3] * u4
        if square < 0.0:
            out[i] = 0.0
            clipped += 1
        else:
            speed = math.sqrt(square)
            if speed > top:
                out[i] = top
                clipped += 1
            else:
                out[i] = speed
    return clipped


@_jit
def _realised(u1: float, u2: float, u3: float, u4: float, c: Any, out: Any) -> None:
    """``indi.RealisedControls(controls)`` into out[0:4] (finite controls): ``Mixer.clipped_rotor_speeds``,
    and where a rotor clipped, Eq. 7 of the clipped speeds."""
    clipped = clipped_rotor_speeds(u1, u2, u3, u4, c, _R_INVERSE, c[_R_SPEED_MAX], out)
    if clipped == 0:
        out[0], out[1], out[2], out[3] = u1, u2, u3, u4
        return
    s1, s2, s3, s4 = out[0] * out[0], out[1] * out[1], out[2] * out[2], out[3] * out[3]
    for i in range(4):
        b = _R_MATRIX + 4 * i
        out[i] = c[b] * s1 + c[b + 1] * s2 + c[b + 2] * s3 + c[b + 3] * s4


@_jit
def _butterworth(c: Any, values: Any, s1: Any, s2: Any, out: Any) -> None:
    """``indi.ButterworthLowPass.step`` on 6 channels; c = (b0, b1, b2, a1, a2)."""
    b0, b1, b2, a1, a2 = c[0], c[1], c[2], c[3], c[4]
    for i in range(6):
        x = values[i]
        y = b0 * x + s1[i]
        s1[i] = b1 * x - a1 * y + s2[i]
        s2[i] = b2 * x - a2 * y
        out[i] = y


# ------------------------------------------------------------------------------------- the laws
# Eq. 1's rotation row by row (r11, ..., r33): the analytic model's own function, compiled.
_rotation_zyx = _jit(_analytic.rotation_entries)


@_jit
def _desired_frame(b30: float, b31: float, b32: float, yaw: float) -> tuple:
    """The desired body axes b1, b2 of Lee et al. (2010) from the desired thrust axis b3 and the yaw: b2 = b3 x c1
    / |b3 x c1|, b1 = b2 x b3, c1 = (cos yaw, sin yaw, 0). Returns (n2, b10, b11, b12, b20, b21, b22), n2 = |b3 x c1|:
    0 where the frame is undefined (b3 along c1; the Python controllers' ZeroDivisionError), the axes then 0."""
    c10, c11, c12 = math.cos(yaw), math.sin(yaw), 0.0
    b20, b21, b22 = b31 * c12 - b32 * c11, b32 * c10 - b30 * c12, b30 * c11 - b31 * c10
    n2 = math.sqrt(b20 * b20 + b21 * b21 + b22 * b22)
    if n2 == 0.0:
        return n2, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    b20, b21, b22 = b20 / n2, b21 / n2, b22 / n2
    return n2, b21 * b32 - b22 * b31, b22 * b30 - b20 * b32, b20 * b31 - b21 * b30, b20, b21, b22


@_jit
def _geometric(s: Any, ref: Any, c: Any, mem: Any, out: Any) -> bool:
    """``GeometricController.step`` (Lee et al. 2010, Eqs. 15-16): out = U1..U4, phi_d, theta_d, psi_d; False
    where it would raise. c: the ``_G_*`` constants, mem: the yaw compensator's last U4."""
    m, g = c[_G_MASS], c[_G_GRAVITY]
    jx, jy, jz = c[_G_JX], c[_G_JY], c[_G_JZ]
    kx, kv, kr, kw = c[_G_KX], c[_G_KV], c[_G_KR], c[_G_KW]
    min_fz = c[_G_MIN_FZ]
    phi, theta, psi, psi_d = s[6], s[7], s[8], ref[9]
    if not (math.isfinite(phi) and math.isfinite(theta) and math.isfinite(psi) and math.isfinite(psi_d)):
        return False  # math.cos raises ValueError for an infinity

    fx = -kx * (s[0] - ref[0]) - kv * (s[3] - ref[3]) + m * ref[6]
    fy = -kx * (s[1] - ref[1]) - kv * (s[4] - ref[4]) + m * ref[7]
    fz = -kx * (s[2] - ref[2]) - kv * (s[5] - ref[5]) + m * (g + ref[8])
    limited = fz < min_fz
    if min_fz > fz:  # max(fz, min_fz)
        fz = min_fz
    horizontal = python_hypot(fx, fy)
    horizontal_max = fz * c[_G_TAN_TILT]
    if horizontal > horizontal_max:
        limited = True
        fx, fy = fx * horizontal_max / horizontal, fy * horizontal_max / horizontal

    r11, r12, r13, r21, r22, r23, r31, r32, r33 = _rotation_zyx(phi, theta, psi)
    thrust = fx * r13 + fy * r23 + fz * r33

    norm = math.sqrt(fx * fx + fy * fy + fz * fz)
    if norm < 1e-12:
        b30, b31, b32 = r13, r23, r33
    else:
        b30, b31, b32 = fx / norm, fy / norm, fz / norm
    n2, b10, b11, b12, b20, b21, b22 = _desired_frame(b30, b31, b32, psi_d)
    if n2 == 0.0:
        return False  # ZeroDivisionError

    e12, e13 = b10 * r12 + b11 * r22 + b12 * r32, b10 * r13 + b11 * r23 + b12 * r33
    e21, e23 = b20 * r11 + b21 * r21 + b22 * r31, b20 * r13 + b21 * r23 + b22 * r33
    e31, e32 = b30 * r11 + b31 * r21 + b32 * r31, b30 * r12 + b31 * r22 + b32 * r32
    er0, er1, er2 = 0.5 * (e32 - e23), 0.5 * (e13 - e31), 0.5 * (e21 - e12)

    yaw_rate = ref[10]
    wd0, wd1, wd2 = yaw_rate * e31, yaw_rate * e32, yaw_rate * (b30 * r13 + b31 * r23 + b32 * r33)
    if norm >= 1e-12 and not limited:  # the reference's jerk (every library trajectory has one)
        dfx, dfy, dfz = m * ref[11], m * ref[12], m * ref[13]
        along = b30 * dfx + b31 * dfy + b32 * dfz
        d0, d1, d2 = (dfx - along * b30) / norm, (dfy - along * b31) / norm, (dfz - along * b32) / norm
        w1, w2 = -(b20 * d0 + b21 * d1 + b22 * d2), b10 * d0 + b11 * d1 + b12 * d2
        e11, e22 = b10 * r11 + b11 * r21 + b12 * r31, b20 * r12 + b21 * r22 + b22 * r32
        wd0, wd1, wd2 = wd0 + w1 * e11 + w2 * e21, wd1 + w1 * e12 + w2 * e22, wd2 + w1 * e13 + w2 * e23
    p, q, r = s[9], s[10], s[11]
    ew0, ew1, ew2 = p - wd0, q - wd1, r - wd2
    gyro0, gyro1, gyro2 = (jz - jy) * q * r, (jx - jz) * p * r, (jy - jx) * p * q
    x0, x1, x2 = q * wd2 - r * wd1, r * wd0 - p * wd2, p * wd1 - q * wd0
    mx = -kr * er0 - kw * ew0 + gyro0 - jx * x0
    my = -kr * er1 - kw * ew1 + gyro1 - jy * x1
    mz = -kr * er2 - kw * ew2 + gyro2 - jz * x2

    ratio = c[_G_YAW]  # YawReactionCompensator.u4
    u4 = (mz + ratio * mem[_GM_YAW]) / (1.0 + ratio)
    mem[_GM_YAW] = u4
    out[0], out[1], out[2], out[3] = thrust, mx, my, u4
    _euler_zyx(b10, b11, b12, b20, b21, b22, b32, out)
    return True


@_jit
def _euler_zyx(b10: float, b11: float, b12: float, b20: float, b21: float, b22: float, b32: float,
               out: Any) -> None:
    """``geometric._euler_zyx`` (and ``indi``'s) into out[4:7]."""
    sin_theta = -b12
    if not sin_theta < 1.0:  # min(1.0, x): x where x < 1.0
        sin_theta = 1.0
    if not sin_theta > -1.0:  # max(-1.0, x): x where x > -1.0
        sin_theta = -1.0
    out[4], out[5], out[6] = math.atan2(b22, b32), math.asin(sin_theta), math.atan2(b11, b10)


@_jit
def _pid(s: Any, ref: Any, c: Any, mem: Any, out: Any) -> bool:
    """``CascadedPID.step``: out = U1..U4, phi_d, theta_d, psi_d; False where it would raise."""
    g, m, period = c[_P_GRAVITY], c[_P_MASS], c[_P_PERIOD]
    x, y, z, vx, vy, vz, phi, theta, psi, p, q, r = s[0], s[1], s[2], s[3], s[4], s[5], s[6], s[7], s[8], s[9], \
        s[10], s[11]
    psi_d = ref[9]
    if not (math.isfinite(phi) and math.isfinite(theta) and math.isfinite(psi)):
        return False  # math.cos / math.tan raise ValueError for an infinity
    k = _P_GAINS

    ex, ey, ez = ref[0] - x, ref[1] - y, ref[2] - z
    ax = c[k] * ex + c[k + 1] * mem[0] + c[k + 2] * (ref[3] - vx)
    ay = c[k + 3] * ey + c[k + 4] * mem[1] + c[k + 5] * (ref[4] - vy)
    az = c[k + 6] * ez + c[k + 7] * mem[2] + c[k + 8] * (ref[5] - vz)
    vertical = g + az
    vertical_max, vertical_min = c[_P_VERTICAL_MAX], c[_P_VERTICAL_MIN]
    z_limited = vertical > vertical_max or vertical < vertical_min
    if vertical_min > vertical:  # min(max(vertical, vertical_min), vertical_max)
        vertical = vertical_min
    if vertical_max < vertical:
        vertical = vertical_max
    horizontal_max = vertical * c[_P_TAN_TILT]
    horizontal = python_hypot(ax, ay)
    xy_limited = horizontal > horizontal_max
    if xy_limited:
        ax, ay = ax * horizontal_max / horizontal, ay * horizontal_max / horizontal

    cpsi, spsi = math.cos(psi), math.sin(psi)
    forward = cpsi * ax + spsi * ay
    left = -spsi * ax + cpsi * ay
    theta_d = math.atan2(forward, vertical)
    phi_d = math.atan2(-left * math.cos(theta_d), vertical)
    tilt = math.cos(phi) * math.cos(theta)
    cos_tilt = c[_P_COS_TILT]
    u1 = m * vertical / (cos_tilt if cos_tilt > tilt else tilt)
    if 0.0 > u1:  # min(max(u1, 0.0), 4 T_max)
        u1 = 0.0
    if c[_P_THRUST_MAX] < u1:
        u1 = c[_P_THRUST_MAX]

    sphi, cphi = math.sin(phi), math.cos(phi)
    ctheta, ttheta = math.cos(theta), math.tan(theta)
    if ctheta == 0.0:
        return False  # ZeroDivisionError
    phi_rate = p + sphi * ttheta * q + cphi * ttheta * r
    theta_rate = cphi * q - sphi * r
    psi_rate = (sphi * q + cphi * r) / ctheta
    ephi, etheta = phi_d - phi, theta_d - theta
    difference = psi_d - psi
    if math.isinf(difference):
        return False  # math.remainder raises ValueError
    epsi = difference if difference != difference else python_remainder(difference, 2.0 * math.pi)
    u2 = c[k + 9] * ephi + c[k + 10] * mem[3] - c[k + 11] * phi_rate
    u3 = c[k + 12] * etheta + c[k + 13] * mem[4] - c[k + 14] * theta_rate
    yaw_moment = c[k + 15] * epsi + c[k + 16] * mem[5] + c[k + 17] * (ref[10] - psi_rate)
    ratio = c[_P_YAW]
    u4 = (yaw_moment + ratio * mem[_PM_YAW]) / (1.0 + ratio)
    mem[_PM_YAW] = u4

    if not xy_limited:
        mem[0] += period * ex
        mem[1] += period * ey
    if not z_limited:
        mem[2] += period * ez
    saturates = False  # CascadedPID._saturates
    top = c[_P_SQUARE_MAX]
    for i in range(4):
        b = _P_INVERSE + 4 * i
        square = c[b] * u1 + c[b + 1] * u2 + c[b + 2] * u3 + c[b + 3] * u4
        if square < 0.0 or square > top:
            saturates = True
            break
    if not saturates:
        mem[3] += period * ephi
        mem[4] += period * etheta
        mem[5] += period * epsi
    out[0], out[1], out[2], out[3], out[4], out[5], out[6] = u1, u2, u3, u4, phi_d, theta_d, psi_d
    return True


@_jit
def _indi(s: Any, ref: Any, c: Any, mem: Any, out: Any) -> bool:
    """``INDIController.step``: out = U1..U4, phi_d, theta_d, psi_d; False where it would raise."""
    m, period = c[_I_MASS], c[_I_PERIOD]
    phi, theta, psi, yaw = s[6], s[7], s[8], ref[9]
    if not (math.isfinite(phi) and math.isfinite(theta) and math.isfinite(psi) and math.isfinite(yaw)):
        return False
    r11, r12, r13, r21, r22, r23, r31, r32, r33 = _rotation_zyx(phi, theta, psi)

    # Outer increment.
    vx, vy, vz = s[3], s[4], s[5]
    values = np.empty(6)
    filtered = np.empty(6)
    if mem[_IM_HAS_VELOCITY] == 0.0:
        values[0] = values[1] = values[2] = 0.0
    else:
        v = _IM_VELOCITY
        values[0], values[1], values[2] = (vx - mem[v]) / period, (vy - mem[v + 1]) / period, \
            (vz - mem[v + 2]) / period
    mem[_IM_HAS_VELOCITY] = 1.0
    mem[_IM_VELOCITY], mem[_IM_VELOCITY + 1], mem[_IM_VELOCITY + 2] = vx, vy, vz
    mem[_IM_LINEAR], mem[_IM_LINEAR + 1], mem[_IM_LINEAR + 2] = values[0], values[1], values[2]
    half_u1 = 0.5 * mem[_IM_THRUST]
    b = _IM_B3
    values[3], values[4], values[5] = half_u1 * (mem[b] + r13), half_u1 * (mem[b + 1] + r23), \
        half_u1 * (mem[b + 2] + r33)
    mem[b], mem[b + 1], mem[b + 2] = r13, r23, r33
    _butterworth(c[_I_OUTER_FILTER:_I_OUTER_FILTER + 5], values, mem[_IM_OUTER_S1:_IM_OUTER_S1 + 6],
                 mem[_IM_OUTER_S2:_IM_OUTER_S2 + 6], filtered)
    axf, ayf, azf, fxf, fyf, fzf = filtered[0], filtered[1], filtered[2], filtered[3], filtered[4], filtered[5]

    kx, kv = c[_I_KX], c[_I_KV]
    a0 = ref[6] - kx * (s[0] - ref[0]) - kv * (vx - ref[3])
    a1 = ref[7] - kx * (s[1] - ref[1]) - kv * (vy - ref[4])
    a2 = ref[8] - kx * (s[2] - ref[2]) - kv * (vz - ref[5])
    mem[_IM_A_REF], mem[_IM_A_REF + 1], mem[_IM_A_REF + 2] = a0, a1, a2
    fx = fxf + m * (a0 - axf)
    fy = fyf + m * (a1 - ayf)
    fz = fzf + m * (a2 - azf)
    min_fz = c[_I_MIN_FZ]
    if min_fz > fz:
        fz = min_fz
    horizontal = python_hypot(fx, fy)
    horizontal_max = fz * c[_I_TAN_TILT]
    if horizontal > horizontal_max:
        fx, fy = fx * horizontal_max / horizontal, fy * horizontal_max / horizontal
    thrust = fx * r13 + fy * r23 + fz * r33

    norm = math.sqrt(fx * fx + fy * fy + fz * fz)
    if norm == 0.0:
        return False
    b30, b31, b32 = fx / norm, fy / norm, fz / norm
    n2, b10, b11, b12, b20, b21, b22 = _desired_frame(b30, b31, b32, yaw)
    if n2 == 0.0:
        return False
    e12, e13 = b10 * r12 + b11 * r22 + b12 * r32, b10 * r13 + b11 * r23 + b12 * r33
    e21, e23 = b20 * r11 + b21 * r21 + b22 * r31, b20 * r13 + b21 * r23 + b22 * r33
    e31, e32 = b30 * r11 + b31 * r21 + b32 * r31, b30 * r12 + b31 * r22 + b32 * r32
    er0, er1, er2 = 0.5 * (e32 - e23), 0.5 * (e13 - e31), 0.5 * (e21 - e12)
    yaw_rate = ref[10]
    j0, j1, j2 = ref[11], ref[12], ref[13]  # the reference's jerk (every library trajectory has one)
    along = b30 * j0 + b31 * j1 + b32 * j2
    scale = m / norm
    h0, h1, h2 = scale * (j0 - along * b30), scale * (j1 - along * b31), scale * (j2 - along * b32)
    w1, w2 = -(h0 * b20 + h1 * b21 + h2 * b22), h0 * b10 + h1 * b11 + h2 * b12
    ww0 = w1 * b10 + w2 * b20 + yaw_rate * b30
    ww1 = w1 * b11 + w2 * b21 + yaw_rate * b31
    ww2 = w1 * b12 + w2 * b22 + yaw_rate * b32
    wd0 = r11 * ww0 + r21 * ww1 + r31 * ww2
    wd1 = r12 * ww0 + r22 * ww1 + r32 * ww2
    wd2 = r13 * ww0 + r23 * ww1 + r33 * ww2
    kr, kw = c[_I_KR], c[_I_KW]
    p, q, r = s[9], s[10], s[11]
    nu0 = -kr * er0 - kw * (p - wd0)
    nu1 = -kr * er1 - kw * (q - wd1)
    nu2 = -kr * er2 - kw * (r - wd2)
    mem[_IM_NU], mem[_IM_NU + 1], mem[_IM_NU + 2] = nu0, nu1, nu2

    # Inner increment (AngularAccelerationINDI.moments).
    if mem[_IM_HAS_RATES] == 0.0:
        values[0] = values[1] = values[2] = 0.0
    else:
        t, w = c[_I_INNER_PERIOD], _IM_RATES
        values[0], values[1], values[2] = (p - mem[w]) / t, (q - mem[w + 1]) / t, (r - mem[w + 2]) / t
    mem[_IM_HAS_RATES] = 1.0
    mem[_IM_RATES], mem[_IM_RATES + 1], mem[_IM_RATES + 2] = p, q, r
    mem[_IM_ANGULAR], mem[_IM_ANGULAR + 1], mem[_IM_ANGULAR + 2] = values[0], values[1], values[2]
    values[3], values[4], values[5] = mem[_IM_APPLIED], mem[_IM_APPLIED + 1], mem[_IM_APPLIED + 2]
    _butterworth(c[_I_INNER_FILTER:_I_INNER_FILTER + 5], values, mem[_IM_INNER_S1:_IM_INNER_S1 + 6],
                 mem[_IM_INNER_S2:_IM_INNER_S2 + 6], filtered)
    mx = filtered[3] + c[_I_JX] * (nu0 - filtered[0])
    my = filtered[4] + c[_I_JY] * (nu1 - filtered[1])
    mz = filtered[5] + c[_I_JZ] * (nu2 - filtered[2])
    ratio = c[_I_YAW]
    u4 = (mz + ratio * mem[_IM_YAW]) / (1.0 + ratio)
    mem[_IM_YAW] = u4
    if not (math.isfinite(thrust) and math.isfinite(mx) and math.isfinite(my) and math.isfinite(u4)):
        return False  # the mixer in RealisedControls raises ValueError

    _realised(thrust, mx, my, u4, c[_I_REALISED:_I_REALISED + _R_SIZE], filtered)
    u1r, u2r, u3r, u4r = filtered[0], filtered[1], filtered[2], filtered[3]
    yaw_moment = u4r + c[_I_REACTION] * (u4r - mem[_IM_U4])
    mem[_IM_U4] = u4r
    mem[_IM_THRUST] = u1r
    mem[_IM_APPLIED], mem[_IM_APPLIED + 1], mem[_IM_APPLIED + 2] = u2r, u3r, yaw_moment
    out[0], out[1], out[2], out[3] = thrust, mx, my, u4
    _euler_zyx(b10, b11, b12, b20, b21, b22, b32, out)
    return True


@_jit
def _l1(s: Any, ref: Any, c: Any, mem: Any, out: Any) -> bool:
    """``L1AdaptiveGeometric.step`` (matched compensation): out = U1..U4, phi_d, theta_d, psi_d; False where it
    would raise."""
    m, g = c[_L_MASS], c[_L_GRAVITY]
    jx, jy, jz = c[_L_JX], c[_L_JY], c[_L_JZ]
    period = c[_L_PERIOD]
    vx, vy, vz, p, q, r = s[3], s[4], s[5], s[9], s[10], s[11]
    phi, theta, psi = s[6], s[7], s[8]
    if not (math.isfinite(phi) and math.isfinite(theta) and math.isfinite(psi)):
        return False
    b10, b20, b30, b11, b21, b31, b12, b22, b32 = _rotation_zyx(phi, theta, psi)  # b_k: R's columns

    # 1. State predictor.
    vh, wh, sv, sw = _LM_V_HAT, _LM_W_HAT, _LM_SIGMA_V, _LM_SIGMA_W
    if mem[_LM_STARTED] == 0.0:
        vh0, vh1, vh2, wh0, wh1, wh2 = vx, vy, vz, p, q, r
    else:
        v0, w0, e3 = _LM_V0, _LM_W0, _LM_E3
        av, aw = c[_L_POLE_V], c[_L_POLE_W]
        fm = mem[_LM_F0] / m
        vh0 = mem[vh] + period * (mem[e3] * fm + mem[sv] + av * (mem[vh] - mem[v0]))
        vh1 = mem[vh + 1] + period * (mem[e3 + 1] * fm + mem[sv + 1] + av * (mem[vh + 1] - mem[v0 + 1]))
        vh2 = mem[vh + 2] + period * (-g + mem[e3 + 2] * fm + mem[sv + 2] + av * (mem[vh + 2] - mem[v0 + 2]))
        p0, q0, r0 = mem[w0], mem[w0 + 1], mem[w0 + 2]
        gyro0, gyro1, gyro2 = (jy - jz) * q0 * r0, (jz - jx) * p0 * r0, (jx - jy) * p0 * q0
        m0 = _LM_M0
        wh0 = mem[wh] + period * ((mem[m0] + gyro0) / jx + mem[sw] + aw * (mem[wh] - p0))
        wh1 = mem[wh + 1] + period * ((mem[m0 + 1] + gyro1) / jy + mem[sw + 1] + aw * (mem[wh + 1] - q0))
        wh2 = mem[wh + 2] + period * ((mem[m0 + 2] + gyro2) / jz + mem[sw + 2] + aw * (mem[wh + 2] - r0))
    mem[vh], mem[vh + 1], mem[vh + 2], mem[wh], mem[wh + 1], mem[wh + 2] = vh0, vh1, vh2, wh0, wh1, wh2

    # 2. Adaptation law.
    kv, kw = c[_L_GAIN_V], c[_L_GAIN_W]
    sv0, sv1, sv2 = -kv * (vh0 - vx), -kv * (vh1 - vy), -kv * (vh2 - vz)
    sw0, sw1, sw2 = -kw * (wh0 - p), -kw * (wh1 - q), -kw * (wh2 - r)
    mem[sv], mem[sv + 1], mem[sv + 2], mem[sw], mem[sw + 1], mem[sw + 2] = sv0, sv1, sv2, sw0, sw1, sw2
    sigma_f = m * (b30 * sv0 + b31 * sv1 + b32 * sv2)
    sigma_m1, sigma_m2, sigma_m3 = jx * sw0, jy * sw1, jz * sw2
    mem[_LM_MATCHED], mem[_LM_MATCHED + 1], mem[_LM_MATCHED + 2], mem[_LM_MATCHED + 3] = \
        sigma_f, sigma_m1, sigma_m2, sigma_m3
    mem[_LM_UNMATCHED] = m * (b10 * sv0 + b11 * sv1 + b12 * sv2)
    mem[_LM_UNMATCHED + 1] = m * (b20 * sv0 + b21 * sv1 + b22 * sv2)
    mem[_LM_FORCE], mem[_LM_FORCE + 1], mem[_LM_FORCE + 2] = m * sv0, m * sv1, m * sv2

    # 3. Low-pass filter.
    y = _LM_FILTERED
    df, dm = c[_L_DECAY_F], c[_L_DECAY_M]
    mem[y + 1] = dm * mem[y + 1] + (1.0 - dm) * sigma_m1
    mem[y + 2] = dm * mem[y + 2] + (1.0 - dm) * sigma_m2
    mem[y + 3] = dm * mem[y + 3] + (1.0 - dm) * sigma_m3
    mem[y] = df * mem[y] + (1.0 - df) * sigma_f
    y0, y1, y2, y3 = mem[y], mem[y + 1], mem[y + 2], mem[y + 3]
    mem[_LM_ADAPTIVE], mem[_LM_ADAPTIVE + 1], mem[_LM_ADAPTIVE + 2], mem[_LM_ADAPTIVE + 3] = -y0, -y1, -y2, -y3

    # Baseline, then u_b + u_ad.
    if not _geometric(s, ref, c[_L_GEOMETRIC:_L_GEOMETRIC + _G_SIZE], mem[_LM_BASELINE_YAW:_LM_BASELINE_YAW + 1],
                      out):
        return False
    f_b, mx_b, my_b, u4_b = out[0], out[1], out[2], out[3]
    reaction = c[_L_REACTION]
    mz_b = (1.0 + reaction) * u4_b - reaction * mem[_LM_BASELINE_U4]
    mem[_LM_BASELINE_U4] = u4_b
    thrust = f_b - y0
    moment0, moment1, moment2 = mx_b - y1, my_b - y2, mz_b - y3
    ratio = c[_L_YAW]
    u4 = (moment2 + ratio * mem[_LM_YAW]) / (1.0 + ratio)
    mem[_LM_YAW] = u4
    if not (math.isfinite(thrust) and math.isfinite(moment0) and math.isfinite(moment1) and math.isfinite(u4)):
        return False  # the mixer in RealisedControls raises ValueError
    realised = np.empty(4)
    _realised(thrust, moment0, moment1, u4, c[_L_REALISED:_L_REALISED + _R_SIZE], realised)
    u1r, u2r, u3r, u4r = realised[0], realised[1], realised[2], realised[3]
    yaw_moment = u4r + reaction * (u4r - mem[_LM_APPLIED_U4])
    mem[_LM_APPLIED_U4] = u4r
    mem[_LM_STARTED] = 1.0
    mem[_LM_V0], mem[_LM_V0 + 1], mem[_LM_V0 + 2] = vx, vy, vz
    mem[_LM_W0], mem[_LM_W0 + 1], mem[_LM_W0 + 2] = p, q, r
    mem[_LM_E3], mem[_LM_E3 + 1], mem[_LM_E3 + 2] = b30, b31, b32
    mem[_LM_F0] = u1r
    mem[_LM_M0], mem[_LM_M0 + 1], mem[_LM_M0 + 2] = u2r, u3r, yaw_moment
    out[0], out[1], out[2], out[3] = thrust, moment0, moment1, u4  # the attitude reference is the baseline's
    return True


@_jit
def step(t: float, work: Any, fdata: Any, idata: Any, rows: Any, buffers: Any) -> int:
    """One period of the controller ``idata`` names, on ``acnfc.kernels.fused.packed_step``'s arguments (rows and
    buffers unused): the state and the reference in ``work``, the command out at ``WORK_OUT``. Returns -1, or 0
    where the interpreted ``step`` would raise (the memory then as before the period)."""
    law, size = idata[_LAW], idata[_SIZE]
    memory = work[_MEMORY:_MEMORY + size]
    before = work[_MEMORY + size:_MEMORY + 2 * size]
    for i in range(size):
        before[i] = memory[i]
    s = work[WORK_STATE:WORK_STATE + 12]
    ref = work[WORK_REFERENCE:WORK_REFERENCE + 14]
    out = work[_OUT:_OUT + 7]
    if law == GEOMETRIC:
        ok = _geometric(s, ref, fdata, memory, out)
    elif law == PID:
        ok = _pid(s, ref, fdata, memory, out)
    elif law == INDI:
        ok = _indi(s, ref, fdata, memory, out)
    else:
        ok = _l1(s, ref, fdata, memory, out)
    if ok:
        return -1
    for i in range(size):
        memory[i] = before[i]
    return 0


# ------------------------------------------------------------------------------------ Python's side
def _geometric_constants(controller: Any) -> list[float]:
    p, gains = controller.params, controller.gains
    return [p.mass, p.gravity, *p.inertia, gains.position, gains.velocity, gains.attitude, gains.rate,
            controller._min_vertical_force, controller._tan_max_tilt, controller._yaw.ratio]


def _realised_constants(realised: Any) -> list[float]:
    mixer = realised._mixer
    return [v for row in mixer._inv_rows for v in row] + [mixer._speed_max] + [v for row in realised._rows
                                                                                  for v in row]


def _filter_constants(f: Any) -> list[float]:
    return [f.b0, f.b1, f.b2, f.a1, f.a2]


class BaselineKernel:
    """The compiled form of one fixed-gain baseline (module docstring), made by ``build`` after the controller's
    ``reset``: its constants and a copy of its memory, which ``store`` writes back."""

    def __init__(self, controller: Any, law: int) -> None:
        self.controller = controller
        self.law = law
        if law == GEOMETRIC:
            constants, size = _geometric_constants(controller), 1
        elif law == PID:
            constants, size = self._pid_constants(controller), 7
        elif law == INDI:
            constants, size = self._indi_constants(controller), _IM_SIZE
        else:
            constants, size = self._l1_constants(controller), _LM_SIZE
        self._fdata = np.array(constants, dtype=np.float64)
        self._idata = np.array([law, size], dtype=np.int64)
        self._work = np.zeros(_MEMORY + 2 * size)
        self._memory = self._work[_MEMORY:_MEMORY + size]
        self._rows = np.zeros((1, 1))
        self._buffers = (np.zeros(1),) * 12
        self._load()

    @staticmethod
    def _pid_constants(c: Any) -> list[float]:
        p, gains = c.params, c.gains
        loops = [v for axis in (gains.x, gains.y, gains.z, gains.phi, gains.theta, gains.psi)
                 for v in (axis.kp, axis.ki, axis.kd)]
        # step's own expressions, evaluated here once: the same IEEE operations give the same values.
        return [p.gravity, p.mass, c.control_period, *loops, c._thrust_total_max / p.mass, 0.05 * p.gravity,
                math.tan(gains.max_tilt), math.cos(gains.max_tilt), c._thrust_total_max, c._square_max,
                *[v for row in c._inv_rows for v in row], c._yaw.ratio]

    @staticmethod
    def _indi_constants(c: Any) -> list[float]:
        g, inner = c.gains, c._inner
        return [c.params.mass, c.control_period, g.position, g.velocity, g.attitude, g.rate, c._min_vertical_force,
                c._tan_max_tilt, c._reaction, c._yaw.ratio, *inner.inertia, inner.period,
                *_filter_constants(inner._filter), *_filter_constants(c._outer_filter),
                *_realised_constants(c._realised)]

    @staticmethod
    def _l1_constants(c: Any) -> list[float]:
        p, a = c.params, c.adaptation
        return [p.mass, p.gravity, *p.inertia, c.control_period, a.predictor_pole_velocity, a.predictor_pole_rate,
                c._gain_v, c._gain_w, c._decay_f, c._decay_m, c._reaction, c._yaw.ratio,
                *_realised_constants(c._realised), *_geometric_constants(c.baseline)]

    def kernel_arguments(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, tuple[np.ndarray, ...]]:
        """(work, fdata, idata, rows, buffers) for ``step(t, *arguments)``, as ``FusedCascade.kernel_arguments``."""
        return self._work, self._fdata, self._idata, self._rows, self._buffers

    def _load(self) -> None:
        """The controller's memory into the kernel's."""
        c, mem = self.controller, self._memory
        if self.law == GEOMETRIC:
            mem[_GM_YAW] = c._yaw._previous_u4
        elif self.law == PID:
            mem[_PM_INTEGRAL:_PM_INTEGRAL + 6] = c._integral
            mem[_PM_YAW] = c._yaw._previous_u4
        elif self.law == INDI:
            inner = c._inner
            mem[_IM_YAW] = c._yaw._previous_u4
            mem[_IM_INNER_S1:_IM_INNER_S1 + 6] = inner._filter._s1
            mem[_IM_INNER_S2:_IM_INNER_S2 + 6] = inner._filter._s2
            mem[_IM_HAS_RATES] = inner._previous_rates is not None
            mem[_IM_RATES:_IM_RATES + 3] = inner._previous_rates if inner._previous_rates is not None else (0.0,) * 3
            mem[_IM_APPLIED:_IM_APPLIED + 3] = inner._applied
            mem[_IM_ANGULAR:_IM_ANGULAR + 3] = inner.measured_acceleration
            mem[_IM_OUTER_S1:_IM_OUTER_S1 + 6], mem[_IM_OUTER_S2:_IM_OUTER_S2 + 6] = c._outer_filter._s1, \
                c._outer_filter._s2
            mem[_IM_HAS_VELOCITY] = c._previous_velocity is not None
            velocity = c._previous_velocity
            mem[_IM_VELOCITY:_IM_VELOCITY + 3] = velocity if velocity is not None else (0.0,) * 3
            mem[_IM_B3:_IM_B3 + 3] = c._previous_b3
            mem[_IM_THRUST], mem[_IM_U4] = c._applied_thrust, c._previous_u4
            mem[_IM_NU:_IM_NU + 3] = c.angular_acceleration_command
            mem[_IM_A_REF:_IM_A_REF + 3] = c.linear_acceleration_command
            mem[_IM_LINEAR:_IM_LINEAR + 3] = c.measured_linear_acceleration
        else:
            mem[_LM_BASELINE_YAW], mem[_LM_YAW] = c.baseline._yaw._previous_u4, c._yaw._previous_u4
            mem[_LM_STARTED] = c._previous is not None
            mem[_LM_V_HAT:_LM_V_HAT + 3], mem[_LM_W_HAT:_LM_W_HAT + 3] = c._v_hat, c._w_hat
            mem[_LM_SIGMA_V:_LM_SIGMA_V + 3], mem[_LM_SIGMA_W:_LM_SIGMA_W + 3] = c._sigma_v, c._sigma_w
            mem[_LM_FILTERED_FORCE:_LM_FILTERED_FORCE + 3] = c._filtered_force
            mem[_LM_FILTERED:_LM_FILTERED + 4] = c._filtered
            if c._previous is not None:
                v0, w0, e3, f0, m0 = c._previous
                mem[_LM_V0:_LM_V0 + 3], mem[_LM_W0:_LM_W0 + 3], mem[_LM_E3:_LM_E3 + 3] = v0, w0, e3
                mem[_LM_F0], mem[_LM_M0:_LM_M0 + 3] = f0, m0
            mem[_LM_BASELINE_U4], mem[_LM_APPLIED_U4] = c._baseline_u4, c._applied_u4
            mem[_LM_MATCHED:_LM_MATCHED + 4] = c.matched_estimate
            mem[_LM_UNMATCHED:_LM_UNMATCHED + 2] = c.unmatched_estimate
            mem[_LM_FORCE:_LM_FORCE + 3] = c.force_estimate
            mem[_LM_ADAPTIVE:_LM_ADAPTIVE + 4] = c.adaptive_input

    def store(self) -> None:
        """The kernel's memory into the controller, as the interpreted ``step`` leaves it (plain floats)."""
        c, values = self.controller, self._memory.tolist()

        def three(at: int) -> tuple[float, float, float]:
            return values[at], values[at + 1], values[at + 2]

        if self.law == GEOMETRIC:
            c._yaw._previous_u4 = values[_GM_YAW]
        elif self.law == PID:
            c._integral = values[_PM_INTEGRAL:_PM_INTEGRAL + 6]
            c._yaw._previous_u4 = values[_PM_YAW]
        elif self.law == INDI:
            inner = c._inner
            c._yaw._previous_u4 = values[_IM_YAW]
            inner._filter._s1 = values[_IM_INNER_S1:_IM_INNER_S1 + 6]
            inner._filter._s2 = values[_IM_INNER_S2:_IM_INNER_S2 + 6]
            inner._previous_rates = three(_IM_RATES) if values[_IM_HAS_RATES] else None
            inner._applied = three(_IM_APPLIED)
            inner.measured_acceleration = three(_IM_ANGULAR)
            c._outer_filter._s1 = values[_IM_OUTER_S1:_IM_OUTER_S1 + 6]
            c._outer_filter._s2 = values[_IM_OUTER_S2:_IM_OUTER_S2 + 6]
            c._previous_velocity = three(_IM_VELOCITY) if values[_IM_HAS_VELOCITY] else None
            c._previous_b3 = three(_IM_B3)
            c._applied_thrust, c._previous_u4 = values[_IM_THRUST], values[_IM_U4]
            c.angular_acceleration_command = three(_IM_NU)
            c.linear_acceleration_command = three(_IM_A_REF)
            c.measured_linear_acceleration = three(_IM_LINEAR)
        else:
            c.baseline._yaw._previous_u4, c._yaw._previous_u4 = values[_LM_BASELINE_YAW], values[_LM_YAW]
            c._v_hat, c._w_hat = three(_LM_V_HAT), three(_LM_W_HAT)
            c._sigma_v, c._sigma_w = three(_LM_SIGMA_V), three(_LM_SIGMA_W)
            c._filtered_force = three(_LM_FILTERED_FORCE)
            c._filtered = values[_LM_FILTERED:_LM_FILTERED + 4]
            c._previous = (three(_LM_V0), three(_LM_W0), three(_LM_E3), values[_LM_F0], three(_LM_M0)) \
                if values[_LM_STARTED] else None
            c._baseline_u4, c._applied_u4 = values[_LM_BASELINE_U4], values[_LM_APPLIED_U4]
            c.matched_estimate = tuple(values[_LM_MATCHED:_LM_MATCHED + 4])
            c.unmatched_estimate = tuple(values[_LM_UNMATCHED:_LM_UNMATCHED + 2])
            c.force_estimate = three(_LM_FORCE)
            c.adaptive_input = tuple(values[_LM_ADAPTIVE:_LM_ADAPTIVE + 4])

    def output(self) -> list[float]:
        """The last period's U1..U4, phi_d, theta_d, psi_d."""
        return self._work[_OUT:_OUT + 7].tolist()


def _law(controller: Any) -> int:
    """The kernel's law for ``controller``, 0 for none (module docstring)."""
    if not _fastpath.COMPILED or type(controller).__module__ not in _MODULES:
        return 0  # (and the baselines' modules are imported only for one of their controllers)
    from acnfc.baselines.geometric import GeometricController
    from acnfc.baselines.indi import INDIController
    from acnfc.baselines.l1 import ForceCompensation, L1AdaptiveGeometric
    from acnfc.baselines.pid import CascadedPID

    kind = type(controller)  # exact types: a subclass may override step
    if kind is GeometricController:
        return GEOMETRIC
    if kind is CascadedPID:
        return PID
    if kind is INDIController:
        return INDI
    if (kind is L1AdaptiveGeometric and controller.adaptation.force_compensation is ForceCompensation.MATCHED
            and type(controller.baseline) is GeometricController):
        return L1
    return 0


_MODULES = ("acnfc.baselines.geometric", "acnfc.baselines.pid", "acnfc.baselines.indi", "acnfc.baselines.l1")


def supported(controller: Any) -> bool:
    """Whether ``build`` makes a kernel of ``controller`` (one of the module docstring's, numba present)."""
    return _law(controller) != 0


def build(controller: Any) -> BaselineKernel | None:
    """The compiled form of ``controller`` (after its ``reset``), or None where only its interpreted ``step``
    flies it: another type (a subclass may override ``step``), L1's FULL force compensation, numba missing."""
    law = _law(controller)
    return BaselineKernel(controller, law) if law else None
