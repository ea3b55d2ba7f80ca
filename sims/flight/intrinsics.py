"""numba intrinsics for the compiled flight loop's calls into C: ``mj_step`` and ``clock_gettime`` by address,
and reads of a double or an int32 at an address (MuJoCo's ``data.time`` and warning counter).

Why by address: numba cannot cache code that embeds a ctypes function object, and the loop is cached and
compiled ahead of time (``acnfc.kernels.aot``). Compiled into ``sims.flight.compiled._fly_periods``, so this
file is one of ``SOURCES["sims"]``.
"""

from __future__ import annotations

from acnfc.kernels.jit import intrinsic

__all__ = ["call_mj_step", "monotonic_ns", "read_double", "read_int32"]


@intrinsic
def call_mj_step(typingctx, function, model, data):
    """``((void (*)(const mjModel*, mjData*)) function)(model, data)``, all three integer addresses.

    An address argument rather than a ctypes function object: numba cannot cache code that embeds one."""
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


@intrinsic
def monotonic_ns(typingctx, function):
    """CLOCK_MONOTONIC (perf_counter's clock) in ns: ``clock_gettime`` at the address ``function`` called on a
    timespec of its own stack frame."""
    from llvmlite import ir
    from numba import types
    from numba.core import cgutils

    sig = types.int64(types.intp)

    def codegen(context, builder, signature, args):
        i64 = ir.IntType(64)
        timespec = cgutils.alloca_once(builder, ir.ArrayType(i64, 2))  # in the entry block: once per frame
        kind = ir.FunctionType(ir.IntType(32), [ir.IntType(32), ir.IntType(8).as_pointer()])
        target = builder.inttoptr(args[0], kind.as_pointer())
        builder.call(target, [ir.Constant(ir.IntType(32), 1), builder.bitcast(timespec, ir.IntType(8).as_pointer())])
        seconds = builder.load(builder.gep(timespec, [ir.Constant(ir.IntType(32), 0), ir.Constant(ir.IntType(32), 0)]))
        nanoseconds = builder.load(builder.gep(timespec, [ir.Constant(ir.IntType(32), 0), ir.Constant(ir.IntType(32), 1)]))
        return builder.add(builder.mul(seconds, ir.Constant(i64, 1000000000)), nanoseconds)
    return sig, codegen


@intrinsic
def read_double(typingctx, address):
    """The double at an integer address."""
    from llvmlite import ir
    from numba import types

    sig = types.float64(types.intp)

    def codegen(context, builder, signature, args):
        return builder.load(builder.inttoptr(args[0], ir.DoubleType().as_pointer()))
    return sig, codegen


@intrinsic
def read_int32(typingctx, address):
    """The int32 at an integer address."""
    from llvmlite import ir
    from numba import types

    sig = types.int32(types.intp)

    def codegen(context, builder, signature, args):
        return builder.load(builder.inttoptr(args[0], ir.IntType(32).as_pointer()))
    return sig, codegen
