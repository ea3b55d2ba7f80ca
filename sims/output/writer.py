"""A flight's Rerun recording written by a second process, which imports Rerun while the first one flies.

Importing the Rerun SDK takes about 0.45 s, a third of a single flight command (docs/speed.md); the flight
itself needs none of it. ``RecordingWriter()`` starts ``python -m sims.output.writer`` as soon as the command
knows it will write a recording after the flight; the child imports ``sims.output.recording`` (and Rerun) on the
second core while the parent imports MuJoCo and numba and flies, then receives the ``FlightResult`` (pickled, on
its standard input) and writes the file with the same ``sims.output.recording.write_recording`` the parent would call.
The command waits for it, so the recording is complete when the command returns, as before.

If the parent ends before sending anything (a refused argument, Ctrl-C, a failed flight), it closes the pipe:
the child reads end-of-file and exits without writing anything.
"""

from __future__ import annotations

import os
import pickle
import signal
import subprocess
import sys
from pathlib import Path
from typing import Any

__all__ = ["RecordingWriter", "RecordingWriteError", "start_early", "take_early"]

#: Flags after which a flight command writes no recording after the flight (or answers without flying).
_NO_WRITER_FLAGS = ("--help", "--no-recording", "--spawn", "--connect", "--render")
_early: list[RecordingWriter] = []


class RecordingWriteError(RuntimeError):
    """The writer process could not write the recording (its one-line reason in the message)."""


class RecordingWriter:
    """The child process that writes one recording; ``write`` it once, or ``cancel`` it."""

    def __init__(self) -> None:
        self._process: subprocess.Popen | None = subprocess.Popen(
            [sys.executable, "-m", "sims.output.writer"], stdin=subprocess.PIPE, stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE)

    def write(self, result: Any, path: Path, **options: Any) -> Path:
        """Writes ``result`` to ``path`` (``sims.output.recording.write_recording`` with ``options``) and waits for it.

        Raises:
            RecordingWriteError: if the child failed, with the last line it printed.
        """
        process = self._take()
        try:
            process.stdin.write(pickle.dumps((result, str(path), options), protocol=pickle.HIGHEST_PROTOCOL))
            process.stdin.close()
        except BrokenPipeError:  # the child is gone already; its stderr says why
            pass
        error = process.stderr.read().decode(errors="replace").strip()
        status = process.wait()
        if status != 0:
            reason = error.splitlines()[-1] if error else f"the writer process exited with status {status}"
            raise RecordingWriteError(f"could not write the recording {path}: {reason}")
        return Path(path)

    def cancel(self) -> None:
        """Ends the child without a recording (it reads end-of-file); does not wait for it."""
        process = self._take(missing_ok=True)
        if process is not None:
            try:
                process.stdin.close()
            except BrokenPipeError:
                pass

    def _take(self, missing_ok: bool = False) -> subprocess.Popen | None:
        process, self._process = self._process, None
        if process is None and not missing_ok:
            raise RuntimeError("RecordingWriter: write or cancel once")
        return process


def start_early(argv: list[str]) -> None:
    """Starts the writer before a flight command's own imports (``python -m sims.spiral``: ~0.25 s earlier than
    its parsed arguments could), unless ``argv`` holds a flag after which no recording is written after the
    flight (``_NO_WRITER_FLAGS``, or an abbreviation argparse would accept). The command takes it with
    ``take_early`` and cancels it if its parsed arguments want no recording or are refused: the writer then
    reads end-of-file and exits, having written nothing.
    """
    for argument in argv:
        if argument == "--":
            break
        flag = argument.split("=", 1)[0]
        if flag == "-h" or (flag.startswith("--") and len(flag) > 2 and any(f.startswith(flag) for f in _NO_WRITER_FLAGS)):
            return
    if not _early:
        _early.append(RecordingWriter())


def take_early() -> RecordingWriter | None:
    """The writer ``start_early`` started (once), or None."""
    return _early.pop() if _early else None


def _serve() -> int:
    """The child: import Rerun, wait for the flight, write it; nothing if the parent sends nothing."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's to handle: it closes the pipe
    from sims.output.recording import write_recording  # the point of this process: Rerun's import, off the flight's path

    data = sys.stdin.buffer.read()
    if not data:
        return 0
    result, path, options = pickle.loads(data)
    try:
        write_recording(result, path, **options)  # returns once the file is complete (its footer written)
    except Exception as error:  # noqa: BLE001 - reported to the parent in one line
        print(f"{type(error).__name__}: {error}", file=sys.stderr)
        return 1
    # Done: leave without the interpreter's teardown of Rerun and pyarrow (measured 0.15-0.2 s, all of it on
    # the command's path, since the parent waits for this exit), nothing of which the written file needs.
    sys.stderr.flush()
    os._exit(0)


if __name__ == "__main__":
    sys.exit(_serve())
