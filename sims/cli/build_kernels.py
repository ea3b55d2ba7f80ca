"""Compile the flight's numba kernels ahead of time into two extension modules (for start-up).

    python -m sims.compile_kernels            # rebuild acnfc/_compiled*.so and sims/_compiled*.so in place

``pip install -e .`` runs this (``setup.py``); run it by hand after editing one of the files in
``acnfc.kernels.aot.SOURCES`` (a command warns, and uses numba's JIT, until then). It needs numba and a C compiler;
the modules it writes need neither.

What each module holds, compiled by numba's ahead-of-time compiler (``numba.pycc``) from the functions numba
compiles at run time otherwise, with the argument types those get in a flight:

* ``acnfc._compiled``: ``packed_step`` (``acnfc.kernels.fused``: one control period of the six loops) and
  ``fuzzy_critic_signal`` (``acnfc.kernels.fastpath``: r(e, e_dot)) and ``step`` (``acnfc.kernels.mpc``: one
  period of the linear MPC, DAQP called by address), all called from Python (``acnfc.kernels.aot.PYTHON_CALLED``);
* ``sims._compiled``: ``fly_periods`` (``sims.flight.compiled._fly_periods``, the compiled flight loop) and the MuJoCo
  passive callback (``sims.plant.native._passive``; numba's C-callable wrapper of it, exported as
  ``sims.plant.native.CALLBACK_SYMBOL``), compiled with the struct layout of the MuJoCo present at the build
  (the plant checks it against the layout at run time, and uses numba's callback where it differs);
* in each, ``source_digest()``: ``acnfc.kernels.aot.source_digest`` of the sources at the build.

Exit status: 0 built, 1 the build failed (the message says why), 2 bad arguments.
"""

from __future__ import annotations

import argparse
import sys
import sysconfig
import time
import warnings
from pathlib import Path
from typing import Any, Callable

__all__ = ["build", "build_parser", "main", "output_path"]

_ROOT = Path(__file__).resolve().parents[2]


def output_path(package: str, directory: Path | None = None) -> Path:
    """Where ``<package>._compiled`` goes: in the package's folder under ``directory`` (default: this checkout)."""
    return (directory if directory is not None else _ROOT) / package / f"_compiled{sysconfig.get_config_var('EXT_SUFFIX')}"


def _constant(value: int) -> Callable[[], int]:
    def source_digest() -> int:
        return value  # numba freezes the closure's value into the compiled code
    return source_digest


def _exports(package: str) -> dict[str, tuple[Callable[..., Any], Any]]:
    """name -> (Python function, numba signature) for one module."""
    from numba import types

    from acnfc.kernels import aot as _aot
    from acnfc.kernels import fastpath as _fastpath
    from acnfc.kernels import fused as _fused
    from acnfc.kernels import jit as _numba

    _numba.compile_all()  # the kernels' callees as real dispatchers, as numba's JIT sees them
    f1, f2 = types.Array(types.float64, 1, "C"), types.Array(types.float64, 2, "C")
    i1 = types.Array(types.int64, 1, "C")
    buffers = types.UniTuple(f1, 12)
    exports: dict[str, tuple[Callable[..., Any], Any]] = {
        "source_digest": (_constant(_aot.source_digest(package)), types.int64()),
    }
    if package == "acnfc":
        # FusedCascade.step: packed_step(t, work, fdata, idata, rows, buffers)
        exports["packed_step"] = (_fused.packed_step.py_func, types.int64(types.float64, f1, f1, i1, f2, buffers))
        # critics.FuzzyCritic.__call__: fuzzy_critic_signal(e, e_dot, params, layout, scratch)
        exports["fuzzy_critic_signal"] = (_fastpath.fuzzy_critic_signal.py_func,
                                          types.float64(types.float64, types.float64, f1, i1, f1))
        # LinearMPC.step: acnfc.kernels.mpc.step(t, work, fdata, idata, rows, buffers)
        from acnfc.kernels import mpc as _mpc

        exports["step"] = (_mpc.step.py_func, types.int64(types.float64, f1, f1, i1, f2, buffers))
    else:
        from sims.flight import compiled as fastloop
        from sims.plant import native

        native._layout_words()  # the struct offsets compiled into the callback: this MuJoCo's
        native._use_numba()
        # fastloop._probe's argument types (the real call's)
        exports["fly_periods"] = (fastloop._fly_periods.py_func, types.int64(
            types.int64, types.int64, i1, f1, f1, f1, f1, f1, f1, f2, f2, f2, f2, f2, f1, f1, i1, f2, buffers, f2, f1,
            i1))
        exports["passive"] = (native._passive, types.void(types.voidptr, types.voidptr))
    # every kernel Python calls itself has its export here (acnfc.kernels.aot.PYTHON_CALLED)
    assert {name.rsplit(".", 1)[-1] for name in _aot.PYTHON_CALLED[package]} <= exports.keys()
    return exports


def build(package: str, path: Path) -> None:
    """Compiles ``<package>._compiled`` into the file ``path``."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # numba.pycc's pending deprecation: it is still numba's AOT compiler
        from numba.pycc import CC
        from numba.pycc import cc as pycc_cc
        from numba.pycc.compiler import ModuleCompiler

    from sims.plant.native import CALLBACK_SYMBOL

    class _Compiler(ModuleCompiler):
        # numba makes a C-callable wrapper ("cfunc.<mangled name>") of every function it exports and hides it
        # in the library; the passive callback's is what MuJoCo calls: visible, under a fixed name.
        def _cull_exports(self):  # type: ignore[no-untyped-def]
            library = super()._cull_exports()
            for function in library.get_defined_functions():
                if function.name.startswith("cfunc.") and "_passive" in function.name:
                    function.name = CALLBACK_SYMBOL
                    function.visibility = "default"
            return library

    class _CC(CC):
        def _compile_object_files(self, build_dir):  # type: ignore[no-untyped-def]
            original = pycc_cc.ModuleCompiler
            pycc_cc.ModuleCompiler = _Compiler
            try:
                return super()._compile_object_files(build_dir)
            finally:
                pycc_cc.ModuleCompiler = original

    cc = _CC("_compiled")
    cc.output_dir = str(path.parent)
    cc.output_file = path.name
    # This machine's CPU model (its vector units), as numba's JIT compiles for; the default is a generic x86-64
    # (measured: the 40 s flight 8 % slower). The modules are built at install, on the machine that runs them.
    cc.target_cpu = "host"
    for name, (function, signature) in _exports(package).items():
        cc.export(name, signature)(function)
    path.parent.mkdir(parents=True, exist_ok=True)
    cc.compile()


def build_parser() -> argparse.ArgumentParser:
    from sims.cli.common import ArgumentParser

    parser = ArgumentParser(
        prog="python -m sims.compile_kernels",
        description="Compile the flight's numba kernels ahead of time (acnfc/_compiled, sims/_compiled): commands "
                    "that find them start without importing numba.",
        epilog="Exit status: 0 built, 1 the build failed, 2 bad arguments.")
    parser.add_argument("--output-dir", type=Path, default=None, metavar="DIR",
                        help="write the modules under DIR/acnfc and DIR/sims (default: this checkout's packages)")
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.output_dir is not None:
        from sims.cli.common import check_writable_folder

        try:
            check_writable_folder(args.output_dir, what="--output-dir")
        except ValueError as error:
            parser.error(str(error))
    for package in ("acnfc", "sims"):
        path = output_path(package, args.output_dir)
        began = time.perf_counter()
        try:
            build(package, path)
        except Exception as error:  # noqa: BLE001  (a compiler's failure, said in one line)
            print(f"python -m sims.compile_kernels: building {path} failed: {type(error).__name__}: {error}",
                  file=sys.stderr)
            return 1
        print(f"{path}  ({time.perf_counter() - began:.1f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
