"""numba's ``njit`` and ``intrinsic``, applied when a kernel is first needed rather than when its module is imported.

Why: importing numba and setting up its CPU target costs ~0.5 s of a command's start (numba itself, and
``scipy.linalg`` through numba's BLAS check). A command whose kernels come from the ahead-of-time compiled
modules (``acnfc._compiled``, ``sims._compiled``: ``acnfc.kernels.aot``) needs none of that, so the modules that
define kernels decorate them with ``njit`` / ``intrinsic`` from here, which record the function and return a
stand-in. The first call of any stand-in (or ``compile_all``) imports numba and replaces every stand-in, in
every loaded ``acnfc``, ``models`` and ``sims`` module, with the real dispatcher or intrinsic, before numba
compiles anything: a kernel that calls another finds a dispatcher in its module's globals, as with a plain
``numba.njit`` at import. The stand-in stays callable (it forwards to the dispatcher) for whoever kept a
reference to it, and carries ``py_func`` as a dispatcher does. A stand-in of a kernel that Python calls itself
(``acnfc.kernels.aot.PYTHON_CALLED``) calls its ahead-of-time compiled twin instead, where there is one, until numba
is imported for something else.

``ENABLED`` is False where numba is not installed or ``NUMBA_DISABLE_JIT`` is set (read as numba reads it):
then ``njit`` returns the function itself and the kernels run interpreted, as before.
"""

from __future__ import annotations

import importlib.util
import os
import sys
from typing import Any, Callable, TypeVar

__all__ = ["ENABLED", "compile_all", "intrinsic", "njit"]

_F = TypeVar("_F", bound=Callable[..., Any])

#: numba is installed and its JIT is not disabled (``NUMBA_DISABLE_JIT``, an integer, as numba.config reads it).
ENABLED: bool = importlib.util.find_spec("numba") is not None and not int(os.environ.get("NUMBA_DISABLE_JIT", "0") or 0)

_PACKAGES = ("acnfc", "models", "sims")
_pending: list[_Lazy] = []
_compiled = False


class _Lazy:
    """Stands for ``numba.njit(**options)(py_func)`` (or ``numba.extending.intrinsic(py_func)``) until
    ``compile_all`` makes it."""

    __slots__ = ("py_func", "options", "kind", "real", "aot", "__name__", "__qualname__", "__dict__")

    def __init__(self, function: Callable[..., Any], options: dict[str, Any], kind: str) -> None:
        self.py_func = function
        self.options = options
        self.kind = kind
        self.real: Any = None
        self.aot: Any = None  # the ahead-of-time twin, False where there is none (looked up at the first call)
        self.__name__ = function.__name__
        self.__qualname__ = function.__qualname__
        self.__doc__ = function.__doc__
        self.__module__ = function.__module__

    def __call__(self, *args: Any) -> Any:
        if self.real is None:
            if self.aot is None:
                from acnfc.kernels import aot as _aot

                self.aot = _aot.export(self.__module__, self.__qualname__) or False
            if self.aot:  # a kernel Python calls itself, compiled ahead of time: no numba (acnfc.kernels.aot)
                return self.aot(*args)
            compile_all()
        return self.real(*args)

    def __repr__(self) -> str:
        return f"<numba kernel {self.__module__}.{self.__qualname__}, not compiled yet>"


def njit(**options: Any) -> Callable[[_F], _F]:
    """``numba.njit(**options)``, deferred (module docstring); the function itself where numba is off."""
    def decorate(function: _F) -> _F:
        if not ENABLED:
            return function
        lazy = _Lazy(function, options, "njit")
        if _compiled:
            _make(lazy)
            return lazy.real  # type: ignore[no-any-return]
        _pending.append(lazy)
        return lazy  # type: ignore[return-value]
    return decorate


def intrinsic(function: _F) -> _F:
    """``numba.extending.intrinsic``, deferred: the typing function imports what it needs from numba itself."""
    lazy = _Lazy(function, {}, "intrinsic")
    if _compiled:
        _make(lazy)
        return lazy.real  # type: ignore[no-any-return]
    _pending.append(lazy)
    return lazy  # type: ignore[return-value]


_cache_set = False


def _use_source_keyed_cache(numba: Any) -> None:
    """Point numba's disk cache at a folder named by a digest of every kernel source (``acnfc.kernels.aot.SOURCES``),
    unless the user chose one (``NUMBA_CACHE_DIR``).

    Why: numba keys a kernel's cache to the kernel's own file, but a kernel compiles in what it calls from other
    files (a callee's code, another module's constants). An edit of ``fused.py`` left the baselines' cached kernel
    with fused's old work layout (measured: every fixed-gain flight of the compiled loop diverged on a machine
    that held that cache), and the ahead-of-time build, which compiles through the same dispatchers, took the stale
    code too. A changed source now means another folder, so nothing compiled from older sources is loaded.
    Where the folder cannot be made (a read-only install), numba's own cache locations apply.
    """
    global _cache_set
    if _cache_set:
        return
    _cache_set = True
    if os.environ.get("NUMBA_CACHE_DIR"):
        return
    from acnfc.kernels import aot as _aot

    digest = "".join(f"{_aot.source_digest(package):016x}" for package in sorted(_aot.SOURCES))
    folder = os.path.join(os.path.dirname(os.path.abspath(__file__)), "__pycache__", f"numba-{digest}")
    try:
        os.makedirs(folder, exist_ok=True)
    except OSError:
        return
    if os.access(folder, os.W_OK):
        numba.config.CACHE_DIR = folder


def _make(lazy: _Lazy) -> None:
    import numba
    from numba.extending import intrinsic as numba_intrinsic

    _use_source_keyed_cache(numba)

    lazy.real = numba.njit(**lazy.options)(lazy.py_func) if lazy.kind == "njit" else numba_intrinsic(lazy.py_func)


def compile_all() -> None:
    """Imports numba and puts the real dispatchers and intrinsics in place of every stand-in (idempotent).

    numba compiles each kernel at its first call (or loads it from its disk cache), as ``numba.njit`` does.
    """
    global _compiled
    if _compiled:
        return
    for lazy in _pending:
        _make(lazy)
    _compiled = True
    _pending.clear()
    # Every module-level name bound to a stand-in (the decorated name, and aliases such as
    # ``_dead_zone = njit()(learning.dead_zone)`` or ``from acnfc.kernels.fastpath import tsk_step``) now names the real
    # object: numba resolves a kernel's callees from its module's globals when it compiles it.
    for name, module in list(sys.modules.items()):
        if module is None or name.split(".", 1)[0] not in _PACKAGES:
            continue
        namespace = vars(module)
        for key, value in list(namespace.items()):
            if isinstance(value, _Lazy):
                namespace[key] = value.real
