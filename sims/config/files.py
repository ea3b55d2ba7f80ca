"""Reading configuration files: TOML tables (flight, scenario and cell files) as flat dotted settings.

Every file reader of the toolkit goes through ``read_toml`` (so a bad file is one ``ConfigError`` naming it)
and ``flatten_table`` (so nested tables and quoted dotted keys mean the same everywhere).
"""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any

from sims.config.options import ConfigError, flatten

__all__ = ["expand_waypoint_file", "flatten_table", "read_settings", "read_toml"]


def read_toml(path: Path, what: str) -> dict[str, Any]:
    """The tables of the TOML file ``path`` (a ``what`` file: "config", "scenario", "cell").

    Raises:
      ConfigError: naming the file, if it cannot be read or is not TOML.
    """
    try:
        return tomllib.loads(path.read_text(encoding="utf-8"))
    except OSError as error:
        raise ConfigError(f"cannot read {what} file {path}: {error.strerror}") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as error:
        raise ConfigError(f"{what} file {path} is not valid TOML: {error}") from None


def read_settings(path: Path) -> dict[str, Any]:
    """The flat settings of a TOML file: nested tables with ``kind`` for a choice, or quoted dotted keys.

    Raises:
      ConfigError: naming the file, if it cannot be read or is not TOML.
    """
    return flatten_table(read_toml(path, "config"))


def flatten_table(data: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    """Nested tables (``[trajectory] kind = "circle" radius = 2``) as flat dotted keys."""
    out: dict[str, Any] = {}
    for key, value in data.items():
        if key in ("kind", "preset") and prefix:
            out[prefix[:-1]] = value
        elif isinstance(value, dict):
            out.update(flatten_table(value, prefix + key + "."))
        else:
            out[prefix + key] = value
    return out


def expand_waypoint_file(flat: dict[str, Any], base: Path | None = None) -> dict[str, Any]:
    """Replaces ``trajectory.file`` (a waypoint CSV or TOML file, relative to ``base``) by the points it holds."""
    if "trajectory.file" not in flat:
        return flat
    from sims.trajectory import Waypoints  # here: the trajectory library is needed only for a file

    flat = dict(flat)
    path = Path(flat.pop("trajectory.file"))
    if base is not None and not path.is_absolute():
        path = base / path
    if flat.setdefault("trajectory", "waypoints") != "waypoints":
        raise ConfigError(f"trajectory.file (--waypoints) is a waypoint file: it needs trajectory = waypoints, not "
                          f"{flat['trajectory']!r}")
    try:
        waypoints = Waypoints.from_file(path)
    except ValueError as error:
        raise ConfigError(str(error)) from None
    loaded = {k: v for k, v in flatten(waypoints, "trajectory.").items()}
    return loaded | flat  # keys given beside the file (speed, ...) win
