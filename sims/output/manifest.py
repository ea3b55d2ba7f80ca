"""The list of files a command wrote into a folder, so that ``--overwrite`` removes those and nothing else.

A folder a command writes into may hold a user's own files (``--out .``, a thesis folder); replacing the
command's results must never touch them. The command names what it wrote in ``.acnfc-outputs.json``
(``record_outputs``) and, before writing again, removes exactly those files and its known fixed names
(``remove_outputs``), never the folder itself.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Iterable

__all__ = ["MANIFEST", "recorded_outputs", "record_outputs", "remove_outputs"]

#: The manifest's name inside the folder.
MANIFEST = ".acnfc-outputs.json"


def recorded_outputs(folder: Path) -> list[str]:
    """The files (relative to ``folder``) its manifest lists; [] if there is none or it cannot be read.

    Names that would leave the folder (absolute, ``..``) are dropped: a manifest is data, not a command.
    """
    try:
        names = json.loads((folder / MANIFEST).read_text(encoding="utf-8"))["files"]
    except (OSError, ValueError, KeyError, TypeError):
        return []
    if not isinstance(names, list):
        return []
    return [name for name in names if isinstance(name, str) and _inside(name)]


def record_outputs(folder: Path, names: Iterable[str]) -> Path:
    """Writes the manifest of ``folder``: the files ``names`` (relative to it) that the command wrote."""
    path = folder / MANIFEST
    partial = path.with_name(path.name + ".partial")
    partial.write_text(json.dumps({"files": sorted(set(names))}, indent=1) + "\n", encoding="utf-8")
    os.replace(partial, path)
    return path


def remove_outputs(folder: Path, known: Iterable[str] = ()) -> list[str]:
    """Removes the files of ``folder``'s manifest and the command's ``known`` fixed names, and the manifest;
    returns what was removed. Folders and every other file stay, the user's included."""
    removed = []
    for name in dict.fromkeys([*recorded_outputs(folder), *(n for n in known if _inside(n)), MANIFEST]):
        path = folder / name
        if path.is_file() or path.is_symlink():
            path.unlink()
            removed.append(name)
    return removed


def _inside(name: str) -> bool:
    parts = Path(name).parts
    return bool(parts) and not Path(name).is_absolute() and ".." not in parts
