"""Calls into C from compiled kernels, by address: a function of two pointers, a function of an int and two
pointers, ``clock_gettime``, and reads of a double or an int32 at an address.

Why by address: numba cannot cache, nor compile ahead of time (``acnfc.kernels.aot``), code that embeds a ctypes
function object. The linear MPC's kernel calls DAQP's ``daqp_update_ldp`` and ``daqp_solve`` this way
(``acnfc.kernels.mpc``), the compiled flight loop MuJoCo's ``mj_step`` and the clock, and reads MuJoCo's
``data.time`` and warning counter (``sims.flight.compiled``). Each is a numba intrinsic; with numba off
(``NUMBA_DISABLE_JIT``) the same call through ctypes, so that a kernel runs as Python too.
"""

from __future__ import annotations

import ctypes
import time

from acnfc.kernels import jit as _numba

__all__ = ["call_int_pp", "call_void_pp", "monotonic_ns", "read_double", "read_int32"]

if _numba.ENABLED:
    @_numba.intrinsic
    def call_void_pp(typingctx, function, first, second):
        """``((void (*)(void*, void*)) function)(first, second)``, all three integer addresses: ``mj_step(model,
        data)``, ``daqp_solve(result, workspace)``."""
        from llvmlite import ir
        from numba import types

        sig = types.void(types.intp, types.intp, types.intp)

        def codegen(context, builder, signature, args):
            pointer = ir.IntType(8).as_pointer()
            kind = ir.FunctionType(ir.VoidType(), [pointer, pointer])
            target = builder.inttoptr(args[0], kind.as_pointer())
            builder.call(target, [builder.inttoptr(args[1], pointer), builder.inttoptr(args[2], pointer)])
            return context.get_dummy_value()
        return sig, codegen

    @_numba.intrinsic
    def call_int_pp(typingctx, function, number, first, second):
        """``((int (*)(int, void*, void*)) function)(number, first, second)`` (``number`` cut to 32 bits):
        ``daqp_update_ldp(mask, workspace, problem)``."""
        from llvmlite import ir
        from numba import types

        sig = types.int32(types.intp, types.intp, types.intp, types.intp)

        def codegen(context, builder, signature, args):
            pointer = ir.IntType(8).as_pointer()
            kind = ir.FunctionType(ir.IntType(32), [ir.IntType(32), pointer, pointer])
            target = builder.inttoptr(args[0], kind.as_pointer())
            return builder.call(target, [builder.trunc(args[1], ir.IntType(32)), builder.inttoptr(args[2], pointer),
                                         builder.inttoptr(args[3], pointer)])
        return sig, codegen

    @_numba.intrinsic
    def monotonic_ns(typingctx, function):
        """CLOCK_MONOTONIC (perf_counter's clock) in ns: ``clock_gettime`` at the address ``function`` called on
        a timespec of its own stack frame."""
        from llvmlite import ir
        from numba import types
        from numba.core import cgutils

        sig = types.int64(types.intp)

        def codegen(context, builder, signature, args):
            i64 = ir.IntType(64)
            timespec = cgutils.alloca_once(builder, ir.ArrayType(i64, 2))  # in the entry block: once per frame
            kind = ir.FunctionType(ir.IntType(32), [ir.IntType(32), ir.IntType(8).as_pointer()])
            target = builder.inttoptr(args[0], kind.as_pointer())
            builder.call(target, [ir.Constant(ir.IntType(32), 1),
                                  builder.bitcast(timespec, ir.IntType(8).as_pointer())])
            zero = ir.Constant(ir.IntType(32), 0)
            seconds = builder.load(builder.gep(timespec, [zero, zero]))
            nanoseconds = builder.load(builder.gep(timespec, [zero, ir.Constant(ir.IntType(32), 1)]))
            return builder.add(builder.mul(seconds, ir.Constant(i64, 1000000000)), nanoseconds)
        return sig, codegen

    @_numba.intrinsic
    def read_double(typingctx, address):
        """The double at an integer address."""
        from llvmlite import ir
        from numba import types

        sig = types.float64(types.intp)

        def codegen(context, builder, signature, args):
            return builder.load(builder.inttoptr(args[0], ir.DoubleType().as_pointer()))
        return sig, codegen

    @_numba.intrinsic
    def read_int32(typingctx, address):
        """The int32 at an integer address."""
        from llvmlite import ir
        from numba import types

        sig = types.int32(types.intp)

        def codegen(context, builder, signature, args):
            return builder.load(builder.inttoptr(args[0], ir.IntType(32).as_pointer()))
        return sig, codegen
else:  # numba off: the same calls through ctypes
    def call_void_pp(function: int, first: int, second: int) -> None:
        ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_void_p)(int(function))(int(first), int(second))

    def call_int_pp(function: int, number: int, first: int, second: int) -> int:
        kind = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_int, ctypes.c_void_p, ctypes.c_void_p)
        return int(kind(int(function))(int(number), int(first), int(second)))

    def monotonic_ns(function: int) -> int:
        """The same clock as Python's (``clock_gettime`` itself is not called: ctypes adds nothing here)."""
        return time.perf_counter_ns()

    def read_double(address: int) -> float:
        return ctypes.c_double.from_address(int(address)).value

    def read_int32(address: int) -> int:
        return ctypes.c_int32.from_address(int(address)).value
