"""The plant's in-stage forces as a native MuJoCo passive callback, and the parameter block it reads.

MuJoCo calls ``mjcb_passive`` inside each of the four RK4 stages of every ``mj_step`` (and in ``mj_forward``),
for every model and data in the process: the callback is process-wide. A Python callback there costs a
trip into the interpreter per stage and breaks every other model (MuJoCo's compiler cannot run it: "engine
error: Python exception raised"). This module's callback is a numba ``@cfunc`` with C's signature
``void (const mjModel* m, mjData* d)``; nothing in it enters Python, so other models compile and step
beside the plant.

What it computes (the same arithmetic, operation for operation, as the Python callback it replaces):

* Eq. 4 air drag on the airspeed v - w: qfrc_passive[v + i] -= k_i a_i |a_i| for a = v - w (wind w);
* without rotor lag: the gyroscopic torques of Eq. 5 with the period's signed rotor sum Omega,
  qfrc_passive[p] -= Jp Omega q and qfrc_passive[q] += Jp Omega p;
* with rotor lag tau: the rotor speeds at the stage's time, Omega_i(t) = c_i + (s_i - c_i) exp((t0 - t) / tau),
  written into ``ctrl`` as thrusts b Omega_i(t)^2, and (gyroscopic on) the two torques above with Omega(t)
  plus the yaw reaction qfrc_passive[r] -= Jp Omega_dot(t).

Where its inputs live. Each MjData the plant flies carries a ``BLOCK_SIZE`` block of doubles at the end
of ``data.userdata`` (``models.loader.load_model(..., reserve_userdata=BLOCK_SIZE)`` reserves it; the
MJCF itself stays untouched). The plant writes its parameters there from Python between steps: per-data
state, so plants never see each other's forces. The block's first slot holds ``MAGIC``; for any other
model or data (no userdata, too little, or other numbers in it) the callback returns without touching
anything. A copy of a plant's MjData (``mj_copyData``, ``Physics.copy``) copies the block and is flown as
the same plant; ``mj_resetData`` zeroes it, so ``QuadrotorPlant.reset`` writes it again.

Where MjData's fields live. A ``@cfunc`` gets raw pointers, so it needs the byte offsets of
``time``, ``qvel``, ``ctrl``, ``qfrc_passive`` and ``userdata`` in ``mjData`` and of ``nuserdata`` in
``mjModel``. They are found at run time, not written down: two probe models of different sizes are compiled,
and their structs' memory (from the bindings' ``_address``) is searched for the known buffer addresses
(``data.qvel.ctypes.data``...), the time and nuserdata values. An offset must agree between the probes, or
the first plant's construction fails naming the field. (All of this happens on the first ``install()``,
not at import.) The offsets are compiled into the callback as constants; since numba's
disk cache does not notice a changed constant (a MuJoCo upgrade under an unchanged source), the callback
reports the constants it was compiled with (called with a NULL model) and is recompiled if they differ.
"""

from __future__ import annotations

import ctypes
import functools
import math
import struct
import warnings
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np

from acnfc.kernels.jit import intrinsic

__all__ = [
    "BLOCK_SIZE",
    "MAGIC",
    "StructLayout",
    "install",
    "parameter_block",
    "passive_callback",
    "struct_layout",
]

# ------------------------------------------------------------------------------ the parameter block
#: Marks a quadrotor-plant block (an arbitrary double no other program writes into userdata by chance).
MAGIC: float = struct.unpack("<d", b"ACNFCqd\x7f")[0]

# Slots of the block (indices into the BLOCK_SIZE doubles at the end of data.userdata).
MAGIC_SLOT = 0
DRAG = 1  # 1.0: Eq. 4 drag on, 0.0: off
GYROSCOPIC = 2  # 1.0: Eq. 5 gyroscopic terms on
LAGGING = 3  # 1.0: first-order rotor lag (the callback writes the stage's thrusts into ctrl)
DOF = 4  # dof address of the free joint (qvel[DOF:DOF + 6] = v_x, v_y, v_z, p, q, r)
ACTUATORS = 5  # 4 slots: actuator ids of rotor1..rotor4 (where the thrusts go in ctrl)
DRAG_GAINS = 9  # 3 slots: k_x, k_y, k_z of Eq. 4, N s^2/m^2
WIND = 12  # 3 slots: inertial wind velocity over the period, m/s
ROTOR_INERTIA = 15  # Jp, kg m^2
ROTOR_SUM = 16  # signed rotor sum Omega of the period (no lag), rad/s
THRUST_COEFFICIENT = 17  # b, N s^2/rad^2
LAG_TIME_CONSTANT = 18  # tau, s
LAG_START_TIME = 19  # t0: the period's start, s
LAG_COMMAND = 20  # 4 slots: the held commands c_i, rad/s
LAG_START = 24  # 4 slots: the rotor speeds s_i at t0, rad/s
SPIN_SIGNS = 28  # 4 slots: the signs of Eq. 5's signed sum (models.mixing.ROTOR_SPIN_SIGNS)
#: Doubles the plant needs at the end of data.userdata.
BLOCK_SIZE = 32


# ------------------------------------------------------------------------------- struct layout
@dataclass(frozen=True)
class StructLayout:
    """Byte offsets of the fields the callback reads in MuJoCo's C structs (found at run time)."""

    data_time: int  # bytes, mjData.time (mjtNum)
    data_qvel: int  # bytes, mjData.qvel (mjtNum*)
    data_ctrl: int  # bytes, mjData.ctrl (mjtNum*)
    data_qfrc_passive: int  # bytes, mjData.qfrc_passive (mjtNum*)
    data_userdata: int  # bytes, mjData.userdata (mjtNum*)
    model_nuserdata: int  # bytes, mjModel.nuserdata (mjtSize, int64 in MuJoCo 4)


_PROBE_XML = """
<mujoco>
  <size nuserdata="{nuserdata}"/>
  <worldbody>{bodies}</worldbody>
  <actuator>{actuators}</actuator>
</mujoco>
"""
_WORD = 8  # bytes: every field searched for is 8 bytes and 8-aligned (pointers, mjtNum, mjtSize)
_CHUNK_WORDS = 64
_MAX_WORDS = 1 << 17  # 1 MiB: far beyond sizeof(mjData) (~160 kB in MuJoCo 4.0): a search that gets here has failed


def _probe(n_bodies: int, nuserdata: int, time: float, *, integrator_actuator: bool) -> tuple[mujoco.MjModel, mujoco.MjData]:
    bodies = "".join(f'<body pos="{k} 0 0"><freejoint/><geom size=".1" mass="1"/><site name="s{k}"/></body>'
                     for k in range(n_bodies))
    actuators = "".join(f'<motor site="s{k}"/>' for k in range(n_bodies))
    if integrator_actuator:  # na = 1: act and act_dot get real storage, which separates act_dot from userdata
        actuators += '<general site="s0" dyntype="integrator"/>'
    model = mujoco.MjModel.from_xml_string(_PROBE_XML.format(nuserdata=nuserdata, bodies=bodies, actuators=actuators))
    data = mujoco.MjData(model)
    data.time = time
    return model, data


def _words_until(address: int, wanted: dict[str, int], *, what: str) -> dict[str, list[int]]:
    """Reads the struct at ``address`` word by word until every value in ``wanted`` has been seen.

    Returns, for each name, the offsets (bytes) at which its value occurs, reading one chunk past the
    last first sighting. A field's own offset is the LAST of these: MuJoCo allocates the arrays in the
    buffer in the order of the struct's pointers, so a zero-size array declared just before a field (act_dot
    before userdata when na = 0, the buffer pointer itself before qpos) holds the same address, and no
    later pointer can (the field's array, not empty, comes first).
    """
    seen: dict[str, list[int]] = {name: [] for name in wanted}
    words = 0
    extra = None
    while extra is None or words < extra:
        if words >= _MAX_WORDS:
            missing = [name for name, found in seen.items() if not found]
            raise RuntimeError(f"cannot find {missing} in MuJoCo {mujoco.__version__}'s {what} struct: the native "
                               f"passive callback of sims/plant/native.py does not support this MuJoCo version")
        chunk = np.frombuffer(ctypes.string_at(address + words * _WORD, _CHUNK_WORDS * _WORD), dtype=np.uint64)
        for name, value in wanted.items():
            for k in np.flatnonzero(chunk == np.uint64(value)):
                seen[name].append((words + int(k)) * _WORD)
        words += _CHUNK_WORDS
        if extra is None and all(seen.values()):
            extra = words + _CHUNK_WORDS
    return seen


def _as_word(value: float) -> int:
    return struct.unpack("<Q", struct.pack("<d", value))[0]


def _discover_layout() -> StructLayout:
    """Finds the offsets by searching two different probe models' structs (module docstring)."""
    probes = [_probe(1, 3, 1234.5678, integrator_actuator=False),
              _probe(3, 17, 0.0078125, integrator_actuator=True)]
    seen_in: list[dict[str, list[int]]] = []
    nuserdata_candidates: list[set[int]] = []
    for model, data in probes:
        pointers = {name: getattr(data, name).ctypes.data for name in ("qvel", "ctrl", "qfrc_passive", "userdata")}
        seen_in.append(_words_until(data._address, {"time": _as_word(data.time), **pointers}, what="mjData"))
        # nuserdata sits among mjModel's sizes, before the array pointers: read up to body_mass's pointer.
        model_seen = _words_until(model._address, {"nuserdata": model.nuserdata, "body_mass": model.body_mass.ctypes.data},
                                  what="mjModel")
        nuserdata_candidates.append({k for k in model_seen["nuserdata"] if k < model_seen["body_mass"][0]})
    nuserdata = sorted(nuserdata_candidates[0] & nuserdata_candidates[1])  # other sizes equal 3 and 17 by chance
    # A field's offset is where both probes hold their own (different) value. Another word of the memory
    # searched may equal one probe's pointer by chance (seen once in a full test run, 2026-12-18: "appears at
    # different offsets"), hardly both probes' at the same offset. Of the offsets both share, the last is the
    # field (_words_until: a zero-size array declared before it aliases its pointer).
    f: dict[str, int] = {}
    for name in ("time", "qvel", "ctrl", "qfrc_passive", "userdata"):
        common = sorted(set(seen_in[0][name]) & set(seen_in[1][name]))
        if not common:
            raise RuntimeError(f"mjData.{name} appears at different offsets in two probe models "
                               f"({seen_in[0][name]} and {seen_in[1][name]} bytes) in MuJoCo {mujoco.__version__}: "
                               f"the native passive callback of sims/plant/native.py cannot locate it")
        f[name] = common[-1]
    return StructLayout(data_time=f["time"], data_qvel=f["qvel"], data_ctrl=f["ctrl"],
                        data_qfrc_passive=f["qfrc_passive"], data_userdata=f["userdata"],
                        model_nuserdata=nuserdata[0])


# Word indices (offset / 8) compiled into the callback as constants; set by passive_callback() before it compiles.
_D_TIME = _D_QVEL = _D_CTRL = _D_QFRC_PASSIVE = _D_USERDATA = _M_NUSERDATA = -1
_N_LAYOUT = 6


# ------------------------------------------------------------------------------------ the callback
@intrinsic
def _address_of(typingctx, pointer):
    """The integer address of a void pointer (an integer, as the ahead-of-time module's export takes, is itself)."""
    from numba import types

    if isinstance(pointer, types.Integer):
        return types.intp(pointer), lambda context, builder, signature, args: args[0]
    sig = types.intp(types.voidptr)

    def codegen(context, builder, signature, args):
        return builder.ptrtoint(args[0], context.get_value_type(types.intp))
    return sig, codegen


@intrinsic
def _doubles_at(typingctx, address):
    """A double* at an integer address."""
    from numba import types

    sig = types.CPointer(types.float64)(types.intp)

    def codegen(context, builder, signature, args):
        return builder.inttoptr(args[0], context.get_value_type(types.CPointer(types.float64)))
    return sig, codegen


@intrinsic
def _words_at(typingctx, address):
    """An int64* at an integer address."""
    from numba import types

    sig = types.CPointer(types.int64)(types.intp)

    def codegen(context, builder, signature, args):
        return builder.inttoptr(args[0], context.get_value_type(types.CPointer(types.int64)))
    return sig, codegen


def _passive(model, data):  # void (const mjModel*, mjData*): see the module docstring
    m = _address_of(model)
    d = _address_of(data)
    if m == 0:  # not MuJoCo: a request for the offsets this code was compiled with (int64[6] at data)
        report = carray(_words_at(d), (_N_LAYOUT,))
        report[0] = _D_TIME
        report[1] = _D_QVEL
        report[2] = _D_CTRL
        report[3] = _D_QFRC_PASSIVE
        report[4] = _D_USERDATA
        report[5] = _M_NUSERDATA
        return
    nuserdata = carray(_words_at(m), (_M_NUSERDATA + 1,))[_M_NUSERDATA]
    if nuserdata < BLOCK_SIZE:
        return
    words = carray(_words_at(d), (_D_USERDATA + 1,))
    p = carray(_doubles_at(words[_D_USERDATA] + 8 * (nuserdata - BLOCK_SIZE)), (BLOCK_SIZE,))
    if p[MAGIC_SLOT] != MAGIC:
        return
    v = int(p[DOF])
    qvel = carray(_doubles_at(words[_D_QVEL]), (v + 6,))
    qfrc = carray(_doubles_at(words[_D_QFRC_PASSIVE]), (v + 6,))
    if p[DRAG] != 0.0:
        vx = qvel[v] - p[WIND]  # airspeed (x - 0.0 is x, bit for bit)
        vy = qvel[v + 1] - p[WIND + 1]
        vz = qvel[v + 2] - p[WIND + 2]
        qfrc[v] -= p[DRAG_GAINS] * vx * abs(vx)
        qfrc[v + 1] -= p[DRAG_GAINS + 1] * vy * abs(vy)
        qfrc[v + 2] -= p[DRAG_GAINS + 2] * vz * abs(vz)
    if p[LAGGING] != 0.0:
        t = carray(_doubles_at(d + 8 * _D_TIME), (1,))[0]
        decay = math.exp((p[LAG_START_TIME] - t) / p[LAG_TIME_CONSTANT])
        c1, c2, c3, c4 = p[LAG_COMMAND], p[LAG_COMMAND + 1], p[LAG_COMMAND + 2], p[LAG_COMMAND + 3]
        w1 = c1 + (p[LAG_START] - c1) * decay
        w2 = c2 + (p[LAG_START + 1] - c2) * decay
        w3 = c3 + (p[LAG_START + 2] - c3) * decay
        w4 = c4 + (p[LAG_START + 3] - c4) * decay
        k1, k2, k3, k4 = int(p[ACTUATORS]), int(p[ACTUATORS + 1]), int(p[ACTUATORS + 2]), int(p[ACTUATORS + 3])
        ctrl = carray(_doubles_at(words[_D_CTRL]), (max(max(k1, k2), max(k3, k4)) + 1,))
        b = p[THRUST_COEFFICIENT]
        ctrl[k1] = b * w1 * w1
        ctrl[k2] = b * w2 * w2
        ctrl[k3] = b * w3 * w3
        ctrl[k4] = b * w4 * w4
        if p[GYROSCOPIC] != 0.0:
            s1, s2, s3, s4 = p[SPIN_SIGNS], p[SPIN_SIGNS + 1], p[SPIN_SIGNS + 2], p[SPIN_SIGNS + 3]
            jp = p[ROTOR_INERTIA]
            h = jp * (s1 * w1 + s2 * w2 + s3 * w3 + s4 * w4)
            rate = (s1 * (c1 - w1) + s2 * (c2 - w2) + s3 * (c3 - w3) + s4 * (c4 - w4)) / p[LAG_TIME_CONSTANT]
            qfrc[v + 3] -= h * qvel[v + 4]
            qfrc[v + 4] += h * qvel[v + 3]
            qfrc[v + 5] -= jp * rate
    elif p[GYROSCOPIC] != 0.0:
        h = p[ROTOR_INERTIA] * p[ROTOR_SUM]  # rotor angular momentum along body z, kg m^2/s
        qfrc[v + 3] -= h * qvel[v + 4]
        qfrc[v + 4] += h * qvel[v + 3]


carray: Any = None  # numba.carray, set by _use_numba() before _passive compiles (numba is imported only then)


def _use_numba() -> None:
    """Imports numba and gives ``_passive`` what it calls: the real intrinsics and ``numba.carray``."""
    global carray, _SIGNATURE
    if carray is None:
        import numba
        from numba import types

        from acnfc.kernels import jit as _jit

        _jit.compile_all()
        carray = numba.carray
        _SIGNATURE = types.void(types.voidptr, types.voidptr)


def __getattr__(name: str) -> Any:
    if name == "_SIGNATURE":  # numba's type of the callback, made with numba (imported on this first use)
        _use_numba()
        return _SIGNATURE
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


#: The C type of ``void (*)(const mjModel*, mjData*)``: how the ahead-of-time compiled callback is handed to MuJoCo.
_CALLBACK_TYPE = ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_void_p)


#: The name under which ``sims._compiled`` exports the C-callable ``_passive`` (sims.compile_kernels).
CALLBACK_SYMBOL = "acnfc_quadrotor_passive"


def _symbol_address(path: str, symbol: str) -> int:
    """The address of ``symbol`` in the shared library at ``path`` (loaded already: the same handle)."""
    return int(ctypes.cast(getattr(ctypes.CDLL(path), symbol), ctypes.c_void_p).value)


class CompiledCallback:
    """The callback of the ahead-of-time compiled module (``sims._compiled``, built from ``_passive`` by
    ``sims.compile_kernels``): ``ctypes`` is what ``mujoco.set_mjcb_passive`` is given, as for numba's ``CFunc``."""

    def __init__(self, address: int) -> None:
        self.address = address
        self.ctypes = _CALLBACK_TYPE(address)


def _compiled_layout(callback) -> tuple[int, ...]:
    report = np.zeros(_N_LAYOUT, dtype=np.int64)
    callback.ctypes(None, report.ctypes.data)
    return tuple(int(x) for x in report)


@functools.cache
def struct_layout() -> StructLayout:
    """The offsets of the fields the callback reads, found for the MuJoCo in this process (once)."""
    return _discover_layout()


def _layout_words() -> tuple[int, ...]:
    """The offsets of struct_layout() in words, in the order the callback reports them; sets the constants."""
    global _D_TIME, _D_QVEL, _D_CTRL, _D_QFRC_PASSIVE, _D_USERDATA, _M_NUSERDATA
    layout = struct_layout()
    _D_TIME = layout.data_time // _WORD
    _D_QVEL = layout.data_qvel // _WORD
    _D_CTRL = layout.data_ctrl // _WORD
    _D_QFRC_PASSIVE = layout.data_qfrc_passive // _WORD
    _D_USERDATA = layout.data_userdata // _WORD
    _M_NUSERDATA = layout.model_nuserdata // _WORD
    return (_D_TIME, _D_QVEL, _D_CTRL, _D_QFRC_PASSIVE, _D_USERDATA, _M_NUSERDATA)


@functools.cache
def passive_callback() -> Any:
    """The callback: the ahead-of-time compiled one (``sims._compiled``, a ``CompiledCallback``) where it was
    built from this source for this MuJoCo's struct layout, else numba's ``CFunc`` (found, compiled or loaded
    from numba's disk cache on first call, ~10 ms warm).

    ``passive_callback().ctypes`` is what ``mujoco.set_mjcb_passive`` is given. Deferred to the first
    plant, so that importing the package (a command's ``--help``) does not start numba's compiler.
    """
    expected = _layout_words()
    from acnfc.kernels import aot as _aot

    compiled = _aot.module("sims")
    if compiled is not None:
        callback = CompiledCallback(_symbol_address(compiled.__file__, CALLBACK_SYMBOL))
        if _compiled_layout(callback) == expected:
            return callback
        warnings.warn(f"{compiled.__file__} was compiled for another MuJoCo struct layout: the plant uses numba's "
                      f"callback (rebuild it: python -m sims.compile_kernels)", RuntimeWarning, stacklevel=2)
    _use_numba()
    from numba import cfunc

    callback = cfunc(_SIGNATURE, cache=True)(_passive)
    if _compiled_layout(callback) != expected:
        # numba's cache holds code compiled for another MuJoCo's struct layout: its constants are stale.
        warnings.warn("sims/plant/native.py: numba's cached passive callback was compiled for another MuJoCo "
                      "struct layout; recompiling it", RuntimeWarning, stacklevel=2)
        callback._cache.flush()  # numba's FunctionCache: drop the stale index so the new code is cached
        callback = cfunc(_SIGNATURE, cache=True)(_passive)
        if _compiled_layout(callback) != expected:
            raise RuntimeError("the recompiled passive callback still reports a stale layout: delete the "
                               "numba cache files (*.nbi, *.nbc) of sims/plant/native.py and retry")
    return callback


def install() -> None:
    """Installs the native callback as MuJoCo's process-wide ``mjcb_passive`` (once; idempotent).

    Raises:
      RuntimeError: if another passive callback is installed (the quadrotor plant cannot share the slot).
    """
    callback = passive_callback().ctypes
    current = mujoco.get_mjcb_passive()
    if current is None:
        mujoco.set_mjcb_passive(callback)
    elif current is not callback:
        raise RuntimeError("another mjcb_passive callback is installed; the quadrotor plant needs its own "
                           "(mujoco.set_mjcb_passive(None) removes it)")


def parameter_block(model: mujoco.MjModel, data: mujoco.MjData) -> memoryview:
    """The writable (BLOCK_SIZE,) view of ``data.userdata`` the callback reads for this data.

    Raises:
      ValueError: if the model reserved too little userdata (load it with ``reserve_userdata=BLOCK_SIZE``).
    """
    n = int(model.nuserdata)
    if n < BLOCK_SIZE:
        raise ValueError(f"the model has nuserdata = {n}; the quadrotor plant needs {BLOCK_SIZE} at its end: "
                         f"load it with models.loader.load_model(path, reserve_userdata={BLOCK_SIZE})")
    # (Typed as a plain memoryview: single-element writes through it cost ~0.1 us, a numpy scalar ~0.25 us.)
    return memoryview(data.userdata[n - BLOCK_SIZE:])
