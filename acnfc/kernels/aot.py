"""The ahead-of-time compiled kernels: ``acnfc/_compiled*.so`` and ``sims/_compiled*.so``, where they are usable.

``sims.compile_kernels`` builds them at install (``pip install -e .`` runs it, ``setup.py``) with numba's
ahead-of-time compiler from the very functions numba otherwise compiles at run time: ``acnfc.kernels.fused
.packed_step`` (and the MPC's ``acnfc.kernels.mpc.step``) into ``acnfc._compiled``; ``sims.flight.compiled._fly_periods`` (with ``acnfc.kernels.baselines
.step`` in it) and ``sims.plant.native._passive`` (its C-callable wrapper, the MuJoCo callback) into
``sims._compiled``. Same source, same compiler (LLVM, no fast-math), so the same IEEE operations:
``tests/test_compiled_kernels.py`` flies both and compares the results bit for bit. What they save is numba itself: a command that finds them imports neither numba nor llvmlite
(~0.5 s of its start).

A module is used only if it was built from the sources in this checkout: it carries a digest of them
(``SOURCES``), compared with the files' own at its first use; a module built from other sources (a file edited
since the install) is passed over with a warning naming the rebuild command, and numba's JIT runs instead.
``ACNFC_JIT=1`` in the environment makes every command use numba's JIT (tests, debugging).
"""

from __future__ import annotations

import functools
import hashlib
import importlib
import os
import warnings
from pathlib import Path
from types import ModuleType
from typing import Any, Callable

__all__ = ["ENV_JIT", "PYTHON_CALLED", "SOURCES", "export", "module", "source_digest"]

#: Set to 1 to use numba's JIT even where the ahead-of-time compiled modules are built.
ENV_JIT = "ACNFC_JIT"

#: The source files compiled into each package's module (paths relative to the project's root).
SOURCES: dict[str, tuple[str, ...]] = {
    "acnfc": ("acnfc/kernels/fused.py", "acnfc/kernels/fastpath.py", "acnfc/learning.py", "acnfc/kernels/mpc.py",
              "acnfc/kernels/baselines.py", "acnfc/kernels/addresses.py", "models/analytic.py", "acnfc/rejoin.py", "acnfc/body_feedforward.py",
              "acnfc/delay_test.py"),
    "sims": ("sims/flight/compiled.py", "sims/plant/native.py", "acnfc/kernels/fused.py",
             "acnfc/kernels/fastpath.py", "acnfc/learning.py", "acnfc/kernels/baselines.py", "acnfc/kernels/mpc.py",
             "acnfc/kernels/addresses.py", "models/analytic.py", "acnfc/rejoin.py", "acnfc/body_feedforward.py",
              "acnfc/delay_test.py"),
}
#: The kernels that Python calls itself (not only from other kernels), each exported by its package's module
#: under its own name: their stand-ins (acnfc.kernels.jit) call the export, not numba. ``packed_step``, which
#: ``FusedCascade.step`` calls each period of the interpreted loop (and ``run_flight``'s warm-up step), the
#: fuzzy critic's r(e, e_dot), which the flight preset's dead zone samples when the cascade is built, and the linear
#: MPC's period ``acnfc.kernels.mpc.step``, which ``LinearMPC.step`` calls.
PYTHON_CALLED: dict[str, tuple[str, ...]] = {
    "acnfc": ("acnfc.kernels.fused.packed_step", "acnfc.kernels.fastpath.fuzzy_critic_signal",
              "acnfc.kernels.mpc.step"), "sims": ()}
_ROOT = Path(__file__).resolve().parents[2]


def source_digest(package: str) -> int:
    """A 62-bit digest of ``SOURCES[package]`` as they are on disk (what a module built from them carries)."""
    digest = hashlib.sha256()
    for name in SOURCES[package]:
        digest.update(name.encode())
        digest.update((_ROOT / name).read_bytes())
    return int.from_bytes(digest.digest()[:8], "little") >> 2


@functools.cache
def module(package: str) -> ModuleType | None:
    """``<package>._compiled`` if it is built from this checkout's sources and not switched off, else None."""
    if os.environ.get(ENV_JIT, "0") not in ("", "0"):
        return None
    try:
        compiled = importlib.import_module(f"{package}._compiled")
    except ImportError:  # not built (no C compiler at install, or a plain source tree): numba's JIT runs
        return None
    if compiled.source_digest() != source_digest(package):
        warnings.warn(f"{compiled.__file__} was built from other versions of {', '.join(SOURCES[package])}: numba "
                      f"compiles them instead (rebuild it: python -m sims.compile_kernels)", RuntimeWarning,
                      stacklevel=2)
        return None
    return compiled


def export(module_name: str, qualname: str) -> Callable[..., Any] | None:
    """The ahead-of-time compiled twin of the kernel ``module_name.qualname`` if it is one of ``PYTHON_CALLED``
    and its package's module is usable, else None."""
    package = module_name.split(".", 1)[0]
    if f"{module_name}.{qualname}" not in PYTHON_CALLED.get(package, ()):
        return None
    compiled = module(package)
    return getattr(compiled, qualname.rsplit(".", 1)[-1]) if compiled is not None else None
