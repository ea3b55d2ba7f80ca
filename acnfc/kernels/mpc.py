"""The linear MPC's control period (``acnfc.baselines.mpc.LinearMPC.step``) as one compiled kernel, DAQP called by
address.

Why: flown interpreted, one MPC period cost ~140 us, of which DAQP's own work was ~24 us and the rest numpy, the
Python around it and the interpreted flight loop. Here the whole period (the vector z, the stacked map
``_stacked @ z`` as plain loops, the bounds, DAQP's update and solve, the clip to the rotor box, the delay line,
the lag estimate, the attitude x_1 one period ahead) is one kernel that BOTH ``LinearMPC.step`` (through
``acnfc._compiled``, ``acnfc.kernels.aot.PYTHON_CALLED``) and the compiled flight loop (``sims.flight.compiled``)
call: the two paths are the same machine code, so a flight is bit for bit the same on either.

DAQP: its C functions are called at their addresses in the ``daqp`` extension module itself (it exports them:
``setup_daqp_main``, ``daqp_update_ldp``, ``daqp_solve``, ...), from compiled code through the intrinsics of
``acnfc.kernels.addresses``, which the flight loop calls ``mj_step`` with too (numba cannot cache or compile ahead of
time code that embeds a ctypes function object). ``DAQPSolver`` builds the workspace through the same C API, replicating what ``daqp.Model``'s
``setup``, ``settings``, ``update(f=, bupper=, blower=)`` and ``solve()`` do in DAQP 0.11 (``daqp.pyx``), so the
solutions are DAQP's own to the bit (``tests/test_mpc_kernel.py`` compares them with ``daqp.Model`` on random QPs of
the MPC's shape). The struct layouts are DAQP 0.11's ``types.h`` and ``api.h``; ``DAQPSolver`` checks, after set-up,
that the workspace reads back the problem's dimensions and the settings it was given, and refuses another DAQP
version (one line naming it).

Memory: one workspace per controller reset, freed (``free_daqp_workspace``, ``free_daqp_ldp``) when the next reset
replaces it or the controller is collected: a 300-trial study does not grow.

Arguments are ``acnfc.kernels.fused.packed_step``'s, ``(t, work, fdata, idata, rows, buffers)``: the state and the
reference in ``work`` at ``WORK_STATE``, ``WORK_REFERENCE`` (fused's layout), the command out at ``WORK_OUT``
(U1..U4, phi_d, theta_d, psi_d); the controller's memory (the thrusts the model last held, the lag estimate, the
commands in transit, DAQP's last exit flag and iterations, the tilt slack) after it. ``rows`` is the stacked map,
``buffers`` the QP's vectors (their addresses are in DAQP's problem and result structs).
"""

from __future__ import annotations

import ctypes
import math
import sys
from typing import Any

import numpy as np

from acnfc.kernels import fastpath as _fastpath
from acnfc.kernels import fused as _fused
from acnfc.kernels.addresses import call_int_pp as _daqp_update
from acnfc.kernels.addresses import call_void_pp as _daqp_solve
from acnfc.kernels.addresses import read_int32 as _read_int32
from acnfc.kernels.baselines import python_remainder

__all__ = ["DAQPSolver", "FAILED_DOMAIN", "FAILED_QP", "MPCKernel", "OK", "build", "step", "supported"]

_jit = _fastpath._jit

WORK_STATE, WORK_REFERENCE, WORK_OUT = _fused.WORK_STATE, _fused.WORK_REFERENCE, _fused.WORK_OUT
_STATE, _REF, _OUT = WORK_STATE, WORK_REFERENCE, WORK_OUT  # compiled in as constants
MEMORY = _fused.WORK_OUT + _fused.OUT_SIZE  # the controller's memory follows the output
# Memory: the thrusts the model last held (the 13th state's "previous"), the lag estimate c, DAQP's last exit flag,
# its iterations, the tilt slack, then the commands in transit (4 d, oldest first).
M_PREVIOUS, M_ROTOR, M_EXITFLAG, M_ITERATIONS, M_SLACK, M_TRANSIT = 0, 4, 8, 9, 10, 11

# Return values: OK, or where the interpreted step raises: a math domain error (nothing changed) or DAQP's
# exit flag < 0 (M_EXITFLAG, M_ITERATIONS set, nothing else changed).
OK, FAILED_DOMAIN, FAILED_QP = -1, 0, 1

# idata: dimensions, then addresses (the DAQP workspace, problem and result structs, two of its functions).
(I_N_VAR, I_N_TILT, I_DELAY, I_LAGGING, I_NZ, I_WORKSPACE, I_PROBLEM, I_RESULT, I_UPDATE, I_SOLVE,
 I_SIZE) = range(11)
# fdata: scalars, then Eq. 7's thrust-to-controls matrix (16, row major), Bd's attitude rows (12), the spin signs.
(F_QUARTER_WEIGHT, F_MIN_TRIM_COS, F_LOWER, F_UPPER, F_BETA, F_ONE_MINUS_BETA, F_SLACK_LINEAR, F_MAX_TILT,
 F_THRUST_COEFFICIENT, F_TO_CONTROLS, F_BD_ATTITUDE, F_SIGNS, F_SIZE) = (*range(9), 9, 25, 37, 41)
# buffers: z, the stacked map's output, DAQP's f, bupper, blower, x, lambda, the result struct (8 words), thrusts.
B_Z, B_DATA, B_F, B_UPPER, B_LOWER, B_X, B_LAM, B_RESULT, B_THRUSTS = range(9)
N_BUFFERS = 12  # packed_step's tuple

_INFINITY = 1e30  # DAQP's "no bound"
_UPDATE_V, _UPDATE_D = 4, 8  # DAQP_UPDATE_v | DAQP_UPDATE_d: what Model.update(f=, bupper=, blower=) sets
_TWO_PI = 2.0 * math.pi
# DAQPResult: x, lam (pointers), fval, soft_slack, then the int32s exitflag, iter, nodes (bytes 32, 36, 40).
_RESULT_EXITFLAG, _RESULT_ITER = 32, 36


# --------------------------------------------------------------------------------------------- the kernel
@_jit
def step(t: float, work: Any, fdata: Any, idata: Any, rows: Any, buffers: Any) -> int:
    """One MPC period (``LinearMPC.step``'s arithmetic, module docstring). Returns OK, FAILED_DOMAIN (where
    ``math.cos`` or ``math.remainder`` raise in the interpreted step: nothing changed) or FAILED_QP (DAQP's exit
    flag < 0: the flag and the iterations recorded, nothing else changed)."""
    s = work[_STATE:_STATE + 12]
    ref = work[_REF:_REF + 11]
    mem = work[MEMORY:MEMORY + M_TRANSIT + 4 * idata[I_DELAY]]
    out = work[_OUT:_OUT + 7]
    n_var, n_tilt, delay, lagging, nz = idata[I_N_VAR], idata[I_N_TILT], idata[I_DELAY], idata[I_LAGGING] != 0, \
        idata[I_NZ]
    z, data, f = buffers[B_Z], buffers[B_DATA], buffers[B_F]
    upper, lower, x, result, thrusts = buffers[B_UPPER], buffers[B_LOWER], buffers[B_X], buffers[B_RESULT], \
        buffers[B_THRUSTS]
    psi, phi, theta, yaw = s[8], s[6], s[7], ref[9]
    # math.cos / math.remainder of an infinity raise in Python: the interpreted step raises them itself.
    if math.isinf(psi) or math.isinf(phi) or math.isinf(theta) or math.isinf(psi - yaw):
        return FAILED_DOMAIN
    cpsi, spsi = math.cos(psi), math.sin(psi)
    rx, ry, rz, rvx, rvy, rvz, rax, ray, raz = ref[0], ref[1], ref[2], ref[3], ref[4], ref[5], ref[6], ref[7], ref[8]

    # The state in the heading frame, position relative to reference(t) (LinearMPC.step).
    dx, dy = s[0] - rx, s[1] - ry
    tilt = math.cos(phi) * math.cos(theta)
    floor = fdata[F_MIN_TRIM_COS]
    if floor > tilt:  # Python's max(tilt, floor): the first unless the second is larger
        tilt = floor
    trim = fdata[F_QUARTER_WEIGHT] / tilt
    top, bottom = fdata[F_UPPER], fdata[F_LOWER]
    if top < trim:  # min(trim, top)
        trim = top
    hvx, hvy = cpsi * rvx + spsi * rvy, -spsi * rvx + cpsi * rvy
    hax, hay = cpsi * rax + spsi * ray, -spsi * rax + cpsi * ray
    # z: the state x0, the lag estimate as deviations from the trim, the commands in transit, the trim and the
    # reference's derivatives in the heading frame (``_design``'s stacked map).
    z[0], z[1], z[2] = cpsi * dx + spsi * dy, -spsi * dx + cpsi * dy, s[2] - rz
    z[3], z[4], z[5] = cpsi * s[3] + spsi * s[4], -spsi * s[3] + cpsi * s[4], s[5]
    z[6], z[7], z[8] = phi, theta, python_remainder(psi - yaw, _TWO_PI)
    z[9], z[10], z[11] = s[9], s[10], s[11]
    # linear_hover.signed_rotor_speed_sum of the thrusts the model last held (CPython 3.11's sum: plain adds from 0)
    b = fdata[F_THRUST_COEFFICIENT]
    total = 0.0
    for i in range(4):
        thrust = mem[M_PREVIOUS + i]
        if 0.0 > thrust:  # max(thrust, 0.0)
            thrust = 0.0
        total += fdata[F_SIGNS + i] * math.sqrt(thrust / b)
    z[12] = total
    j = 13
    if lagging:
        for i in range(4):
            z[j + i] = mem[M_ROTOR + i] - trim
        j += 4
    for i in range(4 * delay):
        z[j + i] = mem[M_TRANSIT + i]
    j += 4 * delay
    z[j], z[j + 1], z[j + 2], z[j + 3] = trim, hvx, hvy, rvz
    z[j + 4], z[j + 5], z[j + 6], z[j + 7] = hax, hay, raz, ref[10]
    # data = stacked @ z, each row summed in z's order; ``rows`` is the map transposed (one z column a row), so the
    # inner loop runs over independent rows (vectorisable without reassociating any sum)
    n_rows = rows.shape[1]
    for r in range(n_rows):
        data[r] = 0.0
    for c in range(nz):
        zc = z[c]
        column = rows[c]
        for r in range(n_rows):
            data[r] += column[r] * zc
    n_f = n_var - 1
    for i in range(n_f):
        f[i] = data[i]
    f[n_f] = fdata[F_SLACK_LINEAR]
    # LinearMPC._bounds: the rotor box on U, s >= 0, then the two blocks of tilt rows.
    max_tilt = fdata[F_MAX_TILT]
    for i in range(n_f):
        upper[i] = top - trim
        lower[i] = bottom - trim
    upper[n_f], lower[n_f] = _INFINITY, 0.0
    for i in range(n_tilt):
        free = data[n_f + i]
        upper[n_var + i] = max_tilt - free
        lower[n_var + i] = -_INFINITY
        upper[n_var + n_tilt + i] = _INFINITY
        lower[n_var + n_tilt + i] = -max_tilt - free

    # daqp.Model.update(f=, bupper=, blower=) and solve(): the problem's pointers are these buffers.
    _daqp_update(idata[I_UPDATE], _UPDATE_V | _UPDATE_D, idata[I_WORKSPACE], idata[I_PROBLEM])
    for i in range(2, 8):  # a fresh DAQPResult {x, lam, 0, ...} (Model.solve)
        result[i] = 0.0
    _daqp_solve(idata[I_SOLVE], idata[I_RESULT], idata[I_WORKSPACE])
    exitflag = _read_int32(idata[I_RESULT] + _RESULT_EXITFLAG)
    mem[M_EXITFLAG] = exitflag
    mem[M_ITERATIONS] = _read_int32(idata[I_RESULT] + _RESULT_ITER)
    if exitflag < 0:
        return FAILED_QP
    mem[M_SLACK] = x[n_f]

    for i in range(4):  # np.minimum(np.maximum(u + trim, lower), upper): NaN stays NaN
        v = x[i] + trim
        if v < bottom:
            v = bottom
        if v > top:
            v = top
        thrusts[i] = v
    # The delay line: the command sent d periods ago flies in the coming period, "previous" of the next.
    if delay:
        a0, a1, a2, a3 = mem[M_TRANSIT], mem[M_TRANSIT + 1], mem[M_TRANSIT + 2], mem[M_TRANSIT + 3]
        for i in range(4 * (delay - 1)):
            mem[M_TRANSIT + i] = mem[M_TRANSIT + 4 + i]
        last = M_TRANSIT + 4 * (delay - 1)
        mem[last], mem[last + 1], mem[last + 2], mem[last + 3] = thrusts[0], thrusts[1], thrusts[2], thrusts[3]
    else:
        a0, a1, a2, a3 = thrusts[0], thrusts[1], thrusts[2], thrusts[3]
    if lagging:
        beta, gain = fdata[F_BETA], fdata[F_ONE_MINUS_BETA]
        a0 = beta * mem[M_ROTOR] + gain * a0
        a1 = beta * mem[M_ROTOR + 1] + gain * a1
        a2 = beta * mem[M_ROTOR + 2] + gain * a2
        a3 = beta * mem[M_ROTOR + 3] + gain * a3
        mem[M_ROTOR], mem[M_ROTOR + 1], mem[M_ROTOR + 2], mem[M_ROTOR + 3] = a0, a1, a2, a3
    mem[M_PREVIOUS], mem[M_PREVIOUS + 1], mem[M_PREVIOUS + 2], mem[M_PREVIOUS + 3] = a0, a1, a2, a3
    # U1..U4 (Eq. 7 of the thrusts), and the attitude the plan reaches one period ahead (psi inertial).
    for i in range(4):
        acc = 0.0
        for k in range(4):
            acc += fdata[F_TO_CONTROLS + 4 * i + k] * thrusts[k]
        out[i] = acc
    base = n_f + n_tilt
    for i in range(3):
        acc = 0.0
        for k in range(4):
            acc += fdata[F_BD_ATTITUDE + 4 * i + k] * thrusts[k]
        out[4 + i] = data[base + i] + acc
    out[6] += yaw
    return OK


@_jit
def _update_and_solve(addresses: Any, result: Any) -> int:
    """The kernel's DAQP calls alone (``DAQPSolver.update_and_solve``): addresses as ``DAQPSolver.addresses``."""
    _daqp_update(addresses[3], _UPDATE_V | _UPDATE_D, addresses[0], addresses[1])
    for i in range(2, 8):
        result[i] = 0.0
    _daqp_solve(addresses[4], addresses[2], addresses[0])
    return _read_int32(addresses[2] + _RESULT_EXITFLAG)


# ------------------------------------------------------------------------------------------ DAQP's set-up
class _Problem(ctypes.Structure):  # DAQPProblem (types.h)
    _fields_ = [("n", ctypes.c_int), ("m", ctypes.c_int), ("ms", ctypes.c_int),
                ("H", ctypes.c_void_p), ("f", ctypes.c_void_p), ("A", ctypes.c_void_p),
                ("bupper", ctypes.c_void_p), ("blower", ctypes.c_void_p), ("sense", ctypes.c_void_p),
                ("break_points", ctypes.c_void_p), ("nh", ctypes.c_int), ("problem_type", ctypes.c_int)]


class _Settings(ctypes.Structure):  # DAQPSettings (types.h)
    _fields_ = [("primal_tol", ctypes.c_double), ("dual_tol", ctypes.c_double), ("zero_tol", ctypes.c_double),
                ("pivot_tol", ctypes.c_double), ("progress_tol", ctypes.c_double), ("cycle_tol", ctypes.c_int),
                ("iter_limit", ctypes.c_int), ("fval_bound", ctypes.c_double), ("eps_prox", ctypes.c_double),
                ("eta_prox", ctypes.c_double), ("rho_soft", ctypes.c_double), ("rel_subopt", ctypes.c_double),
                ("abs_subopt", ctypes.c_double), ("sing_tol", ctypes.c_double), ("refactor_tol", ctypes.c_double),
                ("time_limit", ctypes.c_double), ("w_soft", ctypes.c_double), ("eq_reduction", ctypes.c_int),
                ("presolve", ctypes.c_int)]


_P = ctypes.c_void_p


class _Workspace(ctypes.Structure):  # DAQPWorkspace (types.h), zeroed as Model's calloc
    _fields_ = [("qp", _P), ("n", ctypes.c_int), ("m", ctypes.c_int), ("ms", ctypes.c_int),
                ("M", _P), ("dupper", _P), ("dlower", _P), ("Rinv", _P), ("v", _P), ("sense", _P), ("scaling", _P),
                ("RinvD", _P), ("x", _P), ("xold", _P), ("lam", _P), ("lam_star", _P), ("u", _P),
                ("fval", ctypes.c_double), ("L", _P), ("D", _P), ("xldl", _P), ("zldl", _P),
                ("reuse_ind", ctypes.c_int), ("WS", _P), ("n_active", ctypes.c_int), ("iterations", ctypes.c_int),
                ("sing_ind", ctypes.c_int), ("prox_mask", _P), ("n_prox", ctypes.c_int),
                ("soft_slack", ctypes.c_double), ("settings", ctypes.POINTER(_Settings)), ("bnb", _P),
                ("outer_iter", ctypes.c_int), ("hierarchy", _P), ("avi", _P), ("eq", _P), ("timer", _P), ("Mu", _P),
                ("rho_ls", _P), ("rho_us", _P), ("w_ls", _P), ("w_us", _P), ("state", ctypes.c_int)]


_DAQP_VERSION = "0.11.0"  # the version whose structs the classes above lay out


class _Library:
    """The daqp extension module's C functions (the same loaded library ``daqp`` uses)."""

    def __init__(self) -> None:
        import importlib.metadata

        import daqp

        version = importlib.metadata.version("daqp")
        if version != _DAQP_VERSION:
            raise RuntimeError(f"the MPC kernel lays out DAQP {_DAQP_VERSION}'s structs, but daqp {version} is "
                               f"installed: pip install daqp=={_DAQP_VERSION}")
        lib = ctypes.CDLL(daqp.__file__)
        self.allocate_settings = lib.allocate_daqp_settings
        self.allocate_settings.argtypes, self.allocate_settings.restype = [ctypes.c_void_p], None
        self.setup = lib.setup_daqp_main
        self.setup.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_int]
        self.setup.restype = ctypes.c_int
        self.free_workspace = lib.free_daqp_workspace
        self.free_ldp = lib.free_daqp_ldp
        for function in (self.free_workspace, self.free_ldp):
            function.argtypes, function.restype = [ctypes.c_void_p], None
        self.update_address = ctypes.cast(lib.daqp_update_ldp, ctypes.c_void_p).value
        self.solve_address = ctypes.cast(lib.daqp_solve, ctypes.c_void_p).value
        self.lib = lib  # keeps the handle (and so the addresses) alive


_library: _Library | None = None


def _daqp() -> _Library:
    global _library
    if _library is None:
        _library = _Library()
    return _library


def _free(library: _Library, workspace: _Workspace) -> None:
    """daqp.Model.__dealloc__ (the struct itself is Python's)."""
    library.free_workspace(ctypes.addressof(workspace))
    library.free_ldp(ctypes.addressof(workspace))


class DAQPSolver:
    """One DAQP workspace for min z^T H z / 2 + f^T z s.t. blower <= (z_simple; A z) <= bupper, set up as
    ``daqp.Model().setup(H, f, A, bupper, blower)`` followed by ``settings = {"iter_limit": iter_limit}``.

    ``f``, ``bupper``, ``blower`` are this object's arrays (the problem struct points at them): write them, then
    ``update`` and ``solve`` (or the kernel's calls at ``addresses``). Freed when collected (``close``)."""

    def __init__(self, hessian: np.ndarray, f: np.ndarray, constraints: np.ndarray, bupper: np.ndarray,
                 blower: np.ndarray, *, iter_limit: int) -> None:
        import weakref

        library = _daqp()
        n, m, m_rows = hessian.shape[0], bupper.shape[0], constraints.shape[0]
        # Model.setup's contiguous double copies, kept alive: the problem struct points into them.
        self.hessian = np.array(hessian, dtype=np.float64, order="C")
        self.constraints = np.array(constraints, dtype=np.float64, order="C")
        self.f = np.array(f, dtype=np.float64)
        self.bupper = np.array(bupper, dtype=np.float64)
        self.blower = np.array(blower, dtype=np.float64)
        self.sense = np.zeros(m, dtype=np.intc)
        self.x = np.zeros(n)
        self.lam = np.zeros(m)
        self.result = np.zeros(8)  # DAQPResult: x, lam, fval, soft_slack, exitflag, iter, nodes, solve/setup time
        self.result[0:2] = np.array([self.x.ctypes.data, self.lam.ctypes.data], dtype=np.int64).view(np.float64)
        self._problem = _Problem(n, m, m - m_rows, self.hessian.ctypes.data, self.f.ctypes.data,
                                 self.constraints.ctypes.data, self.bupper.ctypes.data, self.blower.ctypes.data,
                                 self.sense.ctypes.data, None, 0, 0)
        self._workspace = _Workspace()
        workspace = ctypes.addressof(self._workspace)
        library.allocate_settings(workspace)
        setup_time = ctypes.c_double(0.0)
        flag = library.setup(ctypes.addressof(self._problem), workspace, ctypes.addressof(setup_time), 0)
        if flag < 0:
            library.free_workspace(workspace)
            raise RuntimeError(f"DAQP set-up failed: exit flag {flag}")
        self._finalizer = weakref.finalize(self, _free, library, self._workspace)
        settings = self._workspace.settings.contents
        settings.iter_limit = int(iter_limit)
        work = self._workspace
        if (work.n, work.m, work.ms) != (n, m, m - m_rows) or settings.cycle_tol <= 0:
            raise RuntimeError(f"the DAQP workspace does not read back as DAQP {_DAQP_VERSION}'s (n {work.n}, m "
                               f"{work.m}, ms {work.ms}): another DAQP build?")
        #: (workspace, problem, result, daqp_update_ldp, daqp_solve) addresses for the kernel's idata
        self.addresses = (workspace, ctypes.addressof(self._problem), self.result.ctypes.data,
                          library.update_address, library.solve_address)

    def update_and_solve(self) -> tuple[np.ndarray, int, int]:
        """``Model.update(f=self.f, bupper=self.bupper, blower=self.blower)`` then ``Model.solve()``, through the
        kernel's calls by address: (x (a copy), exitflag, iterations)."""
        exitflag = _update_and_solve(np.array(self.addresses, dtype=np.int64), self.result)
        return self.x.copy(), int(exitflag), int(self.result[4:5].view(np.int32)[1])

    def close(self) -> None:
        """Frees DAQP's memory now (otherwise when collected)."""
        self._finalizer()

    def __repr__(self) -> str:  # no addresses: two equal controllers print the same
        return f"DAQPSolver(n={self.x.shape[0]}, m={self.lam.shape[0]})"


# ------------------------------------------------------------------------------------ the compiled loop's
class MPCKernel:
    """A ``LinearMPC`` for a compiled flight loop: its own kernel arguments (its memory lives in them, so that
    nothing is copied in or out: ``store`` has nothing to do)."""

    def __init__(self, controller: Any) -> None:
        self.controller = controller

    def kernel_arguments(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, tuple[np.ndarray, ...]]:
        """(work, fdata, idata, rows, buffers) for ``step(t, *arguments)``."""
        return self.controller.kernel_arguments()

    def store(self) -> None:
        """The controller's memory is the kernel's own."""

    def raise_failure(self, t: float, state: Any, reference: Any, status: int) -> None:
        """The interpreted step's error for a period ``step`` returned ``status`` for."""
        self.controller.raise_failure(t, state, reference, status)


def supported(controller: Any) -> bool:
    """Whether ``controller`` is a ``LinearMPC`` (exact type: a subclass may override ``step``), numba present."""
    kind = type(controller)
    if not _fastpath.COMPILED or kind.__module__ != "acnfc.baselines.mpc":
        return False
    return kind is sys.modules[kind.__module__].LinearMPC  # (imported: it defines the controller's type)


def build(controller: Any) -> MPCKernel | None:
    """The compiled form of ``controller`` (after its ``reset``), or None where ``supported`` says no."""
    return MPCKernel(controller) if supported(controller) else None
