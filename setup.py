"""The install's one build step: the flight's numba kernels compiled ahead of time (for start-up).

Everything else about the package is in ``pyproject.toml``. ``pip install -e .`` (or ``pip install .``) runs
``sims.compile_kernels.build`` for the two modules ``acnfc._compiled`` and ``sims._compiled`` (about 40 s);
a command that finds them starts without importing numba. If the build fails (no C compiler, say) the install
goes on without them, with a warning, and commands compile the same kernels with numba's JIT at run time.
"""

from __future__ import annotations

import sys
from pathlib import Path

from setuptools import Extension, setup
from setuptools.command.build_ext import build_ext

ROOT = Path(__file__).resolve().parent


class Kernels(Extension):
    """An extension module that numba's ahead-of-time compiler writes (no C sources of ours)."""

    def __init__(self, package: str) -> None:
        super().__init__(f"{package}._compiled", sources=[], optional=True)
        self.package = package


class BuildKernels(build_ext):
    def build_extension(self, ext: Extension) -> None:
        if not isinstance(ext, Kernels):
            super().build_extension(ext)
            return
        sys.path.insert(0, str(ROOT))  # the build imports the kernels' sources from this tree
        try:
            from sims.cli.build_kernels import build

            build(ext.package, Path(self.get_ext_fullpath(ext.name)))
        except Exception as error:  # noqa: BLE001  (optional: numba's JIT does the same work at run time)
            print(f"warning: {ext.name} was not built ({type(error).__name__}: {error}); commands compile its "
                  f"kernels with numba at run time (python -m sims.compile_kernels builds it later)",
                  file=sys.stderr)
        finally:
            sys.path.remove(str(ROOT))


setup(ext_modules=[Kernels("acnfc"), Kernels("sims")], cmdclass={"build_ext": BuildKernels})
