"""acnfc.kernels.addresses: each call by address, compiled (numba's intrinsics, called from a jitted function) and
with numba off (ctypes), on C functions made here (ctypes callbacks record what they are called with) and on
libc's clock_gettime; the reads on values at known addresses. The MPC kernel and the compiled flight loop are
checked against their interpreted twins elsewhere (tests/test_mpc_kernel.py, tests/test_fastloop.py)."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

_PROBE = r"""
import ctypes, json, time
from acnfc.kernels import addresses as a, jit

seen = []
TWO = ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_void_p)(lambda p, q: seen.append(["two", p, q]))
THREE = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_int, ctypes.c_void_p, ctypes.c_void_p)(
    lambda n, p, q: seen.append(["three", n, p, q]) or 2 * n + 1)
address = lambda f: ctypes.cast(f, ctypes.c_void_p).value
clock = address(ctypes.CDLL(None).clock_gettime)
x, i = ctypes.c_double(-2.75), ctypes.c_int32(-123456)
px, pi = ctypes.addressof(x), ctypes.addressof(i)

def run(two, three, clock, px, pi):
    a.call_void_pp(two, px, pi)
    returned = a.call_int_pp(three, (1 << 32) + 21, pi, px)  # cut to 32 bits: 21
    return returned, a.read_double(px), a.read_int32(pi), a.monotonic_ns(clock)

if jit.ENABLED:
    import numba
    jit.compile_all()
    run = numba.njit(run)
    run(address(TWO), address(THREE), clock, px, pi)  # compiled (and called once) before the timing below
    seen.clear()
before = time.perf_counter_ns()
returned, value, integer, now = run(address(TWO), address(THREE), clock, px, pi)
after = time.perf_counter_ns()
print(json.dumps({"enabled": jit.ENABLED, "seen": seen, "returned": returned, "value": value, "integer": integer,
                  "clock_within": before <= now <= after, "px": px, "pi": pi}))
"""


@pytest.mark.parametrize("disabled", ["0", "1"])
def test_each_call_and_read_by_address_compiled_and_with_numba_off(disabled):
    env = {**os.environ, "NUMBA_DISABLE_JIT": disabled}
    done = subprocess.run([sys.executable, "-c", _PROBE], capture_output=True, text=True, env=env, timeout=300)
    assert done.returncode == 0, done.stderr
    out = json.loads(done.stdout)
    assert out["enabled"] is (disabled == "0")
    assert out["seen"] == [["two", out["px"], out["pi"]], ["three", 21, out["pi"], out["px"]]]
    assert out["returned"] == 43
    assert (out["value"], out["integer"]) == (-2.75, -123456)
    assert out["clock_within"]  # CLOCK_MONOTONIC: Python's perf_counter clock
