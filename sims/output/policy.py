"""One output and resume policy for every command that writes a results folder.

The rules, the same for ``sims.campaign``, ``sims.benchmark``, ``sims.stress``, ``sims.reproduce``,
``sims.train_rl`` and ``sims.tune`` (each declares its files once, as a ``CommandOutputs``):

* A folder that holds this command's results is refused, before anything is written, unless ``--resume``
  continues it or ``--overwrite`` replaces it. A folder holding only other files (a user's, another
  command's) is written into: nothing of it is replaced.
* ``--overwrite`` removes only the files this command writes: those listed under its name in the folder's
  manifest ``.acnfc-outputs.json`` (kept by ``record``) and its fixed and numbered names (``fixed``,
  ``patterns``: what a folder written before the manifest was kept holds). Never the folder, never another
  file; a sub-folder goes only if removing the command's files emptied it.
* ``--resume`` on a folder that holds no run of this command is refused in one line (a typo in ``--out``
  would otherwise start the whole run afresh, unnoticed).
* A resumed run must be the run stored (``check_resumed``: the stored parameters against the requested, by
  name), and its budgets only grow: a smaller budget than the stored one is refused.

A command that writes single files (``sims.fly``, ``sims.spiral``, ``acnfc figures``, ``sims.train_rl
--export``) has the same rule for each (``check_file``): an existing file is replaced only with ``--overwrite``,
and then that file alone.

A command that generates pages and their data (the docs generators: ``acnfc config-docs``, the tuning and fit
reports, ``sims.experiments.reports.*``) regenerates files that are committed, so replacing its own earlier
output is its job, not a loss: ``check_generated`` lets it replace a file it wrote (listed under it in the
folder's manifest, or one of its declared names in its default folder, where the committed pages are), and
refuses any other existing file without ``--overwrite``; ``record_generated`` lists what it wrote (outside its
default folder: no manifest is added beside the committed pages).

Every refusal is an ``OutputRefused`` (a ``ValueError``) whose message is the one line the user sees; the
command line turns it into exit status 2 (``sims.cli.common.check_output_folder``, ``check_output_path``).
"""

from __future__ import annotations

import json
import os
import re
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable, Mapping

__all__ = ["MANIFEST", "CommandOutputs", "OutputRefused", "check_file", "check_folder", "check_generated",
           "check_resumed", "check_writable", "clear", "record", "record_generated", "recorded"]

#: The manifest's name inside a results folder: per command, the files it wrote there.
MANIFEST = ".acnfc-outputs.json"
#: The manifest of earlier releases was ``{"files": [...]}``, written by sims.reproduce alone.
_LEGACY_OWNER = "sims.reproduce"


class OutputRefused(ValueError):
    """A results folder a command must not write (or resume) as asked; the message is one line for the user."""


@dataclass(frozen=True)
class CommandOutputs:
    """What one command writes into its results folder, and how a run of it is recognised there.

    Attributes:
      command: the command's name (``sims.campaign``): its key in the manifest.
      noun: what a run of it is called in messages ("campaign", "training run").
      fixed: the fixed names it writes, relative to the folder ("runs.jsonl", "checkpoints/latest.zip").
      patterns: its numbered names, each a ``/``-separated path of regular expressions matched whole, one per
        folder level (``r"checkpoints/ppo-[0-9]+\\.zip"``): only the folders they name are listed.
      resumable: the files one of which a ``--resume`` needs (those a run writes first); () for a command
        without ``--resume``.
      budgets: the stored parameters that may grow on ``--resume`` but never shrink, each with its flag
        (``(("runs", "--runs"),)``); ``check_resumed`` compares every other parameter for equality.
      flag: the flag naming the folder, for messages.
      overwrite: whether the command has ``--overwrite`` (``sims.tune`` has not: a study is continued or a new
        one named).
    """

    command: str
    noun: str
    fixed: tuple[str, ...] = ()
    patterns: tuple[str, ...] = ()
    resumable: tuple[str, ...] = ()
    budgets: tuple[tuple[str, str], ...] = ()
    flag: str = "--out"
    overwrite: bool = True

    def found(self, folder: Path) -> list[str]:
        """This command's files in ``folder`` (relative, sorted): its manifest's, fixed and numbered names."""
        if not folder.is_dir():
            return []
        names = [name for name in (*recorded(self, folder), *self.fixed) if _inside(name)]
        for pattern in self.patterns:
            names += _matching(folder, pattern.split("/"))
        root = folder.resolve()
        # a file reached through a linked folder is not in this folder: what a link points at is not ours
        return sorted(name for name in set(names) if ((folder / name).is_file() or (folder / name).is_symlink())
                      and (folder / name).parent.resolve().is_relative_to(root))

    def holds(self, folder: Path) -> bool:
        """Whether ``folder`` holds results of this command."""
        return bool(self.found(folder))


def check_folder(outputs: CommandOutputs, folder: Path, *, resume: bool = False, overwrite: bool = False) -> None:
    """Checks, before anything is written, that writing ``outputs`` into ``folder`` destroys nothing.

    The folder (and its parents) may be missing: the command creates them. Raises ``OutputRefused``:
    ``--resume`` with ``--overwrite``; the path is a file; nothing above it can be written; it holds this
    command's results without ``resume`` or ``overwrite``; ``resume`` and it holds nothing to resume.
    """
    flag, noun = outputs.flag, outputs.noun
    if resume and overwrite:
        raise OutputRefused("--resume and --overwrite exclude each other")
    check_writable(outputs, folder)
    if resume:
        if not any((folder / name).is_file() for name in outputs.resumable):
            raise OutputRefused(f"--resume: {folder} holds no {noun} to resume; drop --resume to start one")
        return
    found = outputs.found(folder)
    if found and not overwrite:
        shown = ", ".join(found[:3]) + (", ..." if len(found) > 3 else "")
        how = ", ".join([*(["--resume to continue it"] if outputs.resumable else []),
                         *(["--overwrite to replace it"] if outputs.overwrite else [])])
        raise OutputRefused(f"{flag} {folder} holds a {noun} ({shown}); pass {how}, or choose another {flag}")


def check_writable(outputs: CommandOutputs, folder: Path) -> None:
    """Raises ``OutputRefused`` if ``folder`` is a file or neither it nor the nearest existing folder above it
    can be written (a real write test); a missing folder and missing parents are fine: the command makes them."""
    flag = outputs.flag
    if folder.exists() and not folder.is_dir():
        raise OutputRefused(f"{flag} {folder} is a file, not a folder")
    existing = folder
    while not existing.exists():
        existing = existing.parent
    if not existing.is_dir():
        raise OutputRefused(f"{flag} {folder}: {existing} is a file, not a folder")
    try:  # a real write test: permission bits say little when running as root, /proc refuses only when asked
        with tempfile.TemporaryFile(dir=existing):
            pass
    except OSError as error:
        raise OutputRefused(f"{flag} {folder}: cannot write in {existing}: {error.strerror}") from None


def check_file(path: Path, *, overwrite: bool, what: str) -> Path:
    """The same policy for a command that writes one file (a recording, metrics, a video, a figure, an export):
    checks, before any work is done, that ``path`` can be written without replacing anything unasked.

    Raises ``OutputRefused``: ``path`` is a folder; its folder is missing (a file's folder is not created: a typo
    in it would scatter results); it exists and ``overwrite`` is off; it cannot be written (a real write test,
    which leaves nothing behind).
    """
    if path.is_dir():
        raise OutputRefused(f"{what} path {path} is a directory")
    if not path.parent.is_dir():
        raise OutputRefused(f"{what} folder {path.parent} does not exist")
    if path.exists() and not overwrite:
        raise OutputRefused(f"{what} {path} exists; pass --overwrite to replace it or choose another path")
    existed = path.exists()
    try:  # a real write test: permission bits say little when running as root
        with open(path, "ab"):
            pass
    except OSError as error:
        raise OutputRefused(f"cannot write {what} {path}: {error.strerror}") from None
    if not existed:
        path.unlink()  # leave nothing behind if the run fails before writing
    return path


def _is_default(folder: Path, default_folders: Iterable[Path]) -> bool:
    return any(folder.resolve() == default.resolve() for default in default_folders)


def check_generated(outputs: CommandOutputs, folder: Path, names: Iterable[str], *, overwrite: bool,
                    default_folders: Iterable[Path] = (), flag: str | None = None) -> None:
    """A generator's policy, before anything is computed: writing ``names`` (relative) into ``folder`` replaces
    nothing but this command's own earlier output.

    Its own: the files the folder's manifest lists under ``outputs.command`` (``record_generated``), and, when
    ``folder`` is one of ``default_folders`` (docs/, say), its declared names there (``outputs.found``: the committed
    pages it regenerates, which carry no manifest). ``overwrite`` lets it replace any file of ``names``.

    Raises ``OutputRefused`` in one line: ``folder`` is a file or cannot be written; one of ``names`` is a folder;
    one exists, is not its own, and ``overwrite`` is off. ``flag`` (default ``outputs.flag``) names the path.
    """
    flag = flag or outputs.flag
    check_writable(replace_flag(outputs, flag), folder)
    own = set(recorded(outputs, folder))
    if _is_default(folder, default_folders):
        own |= set(outputs.found(folder))
    for name in names:
        path = folder / name
        if path.is_dir() and not path.is_symlink():
            raise OutputRefused(f"{flag} {path} is a folder, not a file")
        if (path.exists() or path.is_symlink()) and not overwrite and name not in own:
            raise OutputRefused(f"{flag} {path} exists and was not written by {outputs.command} (its {MANIFEST} "
                                f"there does not list it); pass --overwrite to replace it, or choose another path")


def record_generated(outputs: CommandOutputs, folder: Path, names: Iterable[str], *,
                     default_folders: Iterable[Path] = ()) -> None:
    """After writing ``names`` into ``folder``: lists them under ``outputs.command`` in its manifest, so that the
    next run replaces them without ``--overwrite``. Not in ``default_folders``, whose declared names are the
    command's already (no manifest beside committed pages); only the names given, not every declared name found."""
    if _is_default(folder, default_folders):
        return
    entries = _manifest(folder)
    entries[outputs.command] = sorted({*entries.get(outputs.command, ()), *(n for n in names if _inside(n))})
    _write_manifest(folder, entries)


def replace_flag(outputs: CommandOutputs, flag: str) -> CommandOutputs:
    """``outputs`` with another flag in its messages (a generator writes through several: --out, --images)."""
    from dataclasses import replace

    return outputs if flag == outputs.flag else replace(outputs, flag=flag)


def check_resumed(outputs: CommandOutputs, folder: Path, stored: Mapping[str, Any],
                  requested: Mapping[str, Any]) -> dict[str, Any]:
    """The definition a ``--resume`` of ``folder`` continues with: ``requested``, once checked against ``stored``.

    A requested budget (``CommandOutputs.budgets``) below the stored one is refused first (budgets only grow), a
    larger one extends the run; a budget missing from ``stored`` (a folder of an earlier release) takes the
    requested value. Every other key must be equal (compared as JSON reads them back).

    Raises:
      OutputRefused: naming the first key that differs, with both values, or the budget that would shrink.
    """
    budgets = dict(outputs.budgets)
    stored = json.loads(json.dumps(stored))
    wanted = json.loads(json.dumps(requested))
    for key, flag in budgets.items():
        have, want = stored.get(key), wanted.get(key)
        if have is not None and want is not None and want < have:
            raise OutputRefused(f"--resume: {folder} holds a {outputs.noun} with {key} = {have}; {flag} {want} "
                                f"cannot lower it (budgets only grow: drop {flag}, or pass {have} or more)")
    for key in sorted(set(stored) | set(wanted)):
        if key in budgets:
            continue
        if stored.get(key) != wanted.get(key):
            instead = f"choose another {outputs.flag}" + (" or pass --overwrite" if outputs.overwrite else "")
            raise OutputRefused(f"--resume: {folder} holds a different {outputs.noun} ({key}: "
                                f"{_shown(stored.get(key))} there, {_shown(wanted.get(key))} here); resume it with "
                                f"the same settings, or {instead}")
    return dict(requested)


def clear(outputs: CommandOutputs, folder: Path) -> list[str]:
    """Removes this command's files from ``folder`` (``CommandOutputs.found``) and its manifest entry; returns
    what was removed. A sub-folder that this leaves empty goes too; the folder and every other file stay."""
    removed = outputs.found(folder)
    for name in removed:
        (folder / name).unlink()
    emptied = sorted({parent for name in removed for parent in Path(name).parents if parent != Path(".")},
                     key=lambda p: len(p.parts), reverse=True)
    for sub in emptied:
        path = folder / sub
        if path.is_dir() and not path.is_symlink() and not any(path.iterdir()):
            path.rmdir()
    _write_manifest(folder, {command: files for command, files in _manifest(folder).items()
                             if command != outputs.command})
    return removed


def record(outputs: CommandOutputs, folder: Path, written: Iterable[str] = ()) -> Path:
    """Adds to ``folder``'s manifest, under this command, the files ``written`` (relative) and those of its
    names found there; the other commands' entries are kept. Atomic: the old manifest or the new one."""
    entries = _manifest(folder)
    entries[outputs.command] = sorted({*entries.get(outputs.command, ()), *(n for n in written if _inside(n)),
                                       *outputs.found(folder)})
    return _write_manifest(folder, entries)


def recorded(outputs: CommandOutputs, folder: Path) -> list[str]:
    """The files the manifest of ``folder`` lists under this command; [] if there is none or it cannot be read.

    Names that would leave the folder (absolute, ``..``) are dropped: a manifest is data, not a command.
    """
    return [name for name in _manifest(folder).get(outputs.command, []) if _inside(name)]


def _manifest(folder: Path) -> dict[str, list[str]]:
    try:
        data = json.loads((folder / MANIFEST).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return {}
    if not isinstance(data, dict):
        return {}
    if "files" in data and "commands" not in data:
        data = {"commands": {_LEGACY_OWNER: data["files"]}}
    commands = data.get("commands")
    if not isinstance(commands, dict):
        return {}
    return {command: [n for n in files if isinstance(n, str)] for command, files in commands.items()
            if isinstance(command, str) and isinstance(files, list)}


def _write_manifest(folder: Path, entries: Mapping[str, list[str]]) -> Path:
    path = folder / MANIFEST
    entries = {command: files for command, files in entries.items() if files}
    if not entries:
        path.unlink(missing_ok=True)
        return path
    folder.mkdir(parents=True, exist_ok=True)
    partial = path.with_name(path.name + ".partial")
    partial.write_text(json.dumps({"commands": dict(sorted(entries.items()))}, indent=1) + "\n", encoding="utf-8")
    os.replace(partial, path)
    return path


def _matching(folder: Path, parts: list[str]) -> list[str]:
    """The relative paths under ``folder`` whose components fully match ``parts``' regular expressions."""
    here = [Path()]
    for depth, part in enumerate(parts):
        last = depth == len(parts) - 1
        pattern = re.compile(part)
        next_level = []
        for relative in here:
            try:
                entries = list((folder / relative).iterdir())
            except OSError:
                continue
            next_level += [relative / entry.name for entry in entries if pattern.fullmatch(entry.name)
                           and (last or entry.is_dir())]
        here = next_level
    return [path.as_posix() for path in here]


def _inside(name: str) -> bool:
    parts = Path(name).parts
    return bool(parts) and not Path(name).is_absolute() and ".." not in parts


def _shown(value: Any) -> str:
    text = json.dumps(value)
    return text if len(text) <= 60 else text[:57] + "..."
