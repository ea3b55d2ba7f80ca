"""The toolkit's version, from the installed package's metadata, and the ``--version`` flag every command has."""

from __future__ import annotations

import argparse
from typing import Any

__all__ = ["DISTRIBUTION", "add_version_argument", "package_version"]

#: The distribution name in pyproject.toml.
DISTRIBUTION = "acnfc-quadrotor"


def package_version() -> str:
    """The installed distribution's version, or a note saying the source tree was never installed."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version(DISTRIBUTION)
    except PackageNotFoundError:
        return "unknown (not installed: pip install -e .)"


class _VersionAction(argparse.Action):
    """``--version``: prints ``PROG VERSION`` and exits 0; the metadata is read only when asked."""

    def __init__(self, option_strings: list[str], dest: str = argparse.SUPPRESS, **kwargs: Any) -> None:
        super().__init__(option_strings, dest=dest, nargs=0, default=argparse.SUPPRESS,
                         help="show the version and exit")

    def __call__(self, parser: argparse.ArgumentParser, namespace: argparse.Namespace, values: Any,
                 option_string: str | None = None) -> None:
        print(f"{parser.prog} {package_version()}")
        parser.exit(0)


def add_version_argument(parser: argparse.ArgumentParser) -> None:
    """Adds ``--version`` to ``parser`` (once)."""
    if "--version" not in parser._option_string_actions:
        parser.add_argument("--version", action=_VersionAction)
