"""SIGINT and SIGTERM for the long commands: one way to stop, and no signal swallowed.

Python's own SIGINT handler raises ``KeyboardInterrupt`` wherever the main thread happens to be. Some places
cannot pass an exception on: a weak-reference callback of the import system (``_get_module_lock``), a
``__del__``, a ``finally`` of the standard library. There the interpreter prints "Exception ignored ..."
and goes on, and a campaign interrupted at such a moment ran to its end with exit status 0 (seen once in 9
tries of a Ctrl-C 10 s into a 60-run campaign). SIGTERM, by default, kills the process without a word.

Here both signals are handled alike (``guard``): the handler records the signal and raises ``Interrupted``
(a ``KeyboardInterrupt``) only inside an ``interruptible()`` block, the places that wait (for a worker's
result, a flight flown in this process), where an exception is wanted. Everywhere else it only records, and
the next ``check()`` raises. The record is never cleared, so a raise that something swallowed is raised again
at the end of its ``interruptible()`` block or at the next ``check()``; a journal line being written is never
cut by it. A command catches ``KeyboardInterrupt``, says what was saved and how to resume, and exits with
``EXIT_STATUS`` (130, as a shell reports a process ended by Ctrl-C).

Without a ``guard`` (library use), ``interruptible`` and ``check`` change nothing: Python's own handling.
"""

from __future__ import annotations

import shlex
import signal
import threading
from contextlib import contextmanager
from typing import Iterator, Sequence

__all__ = ["EXIT_STATUS", "SIGNALS", "Interrupted", "check", "guard", "install", "interruptible", "received",
           "resume_command", "signal_name", "uninstall"]

#: The exit status of an interrupted command (128 + SIGINT's number, as a shell reports Ctrl-C).
EXIT_STATUS = 130
#: The signals handled, alike.
SIGNALS = (signal.SIGINT, signal.SIGTERM)


class Interrupted(KeyboardInterrupt):
    """Raised when SIGINT or SIGTERM arrived: a ``KeyboardInterrupt``, so code that handles Ctrl-C handles both."""

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


class _State:
    """The process's handling (signals are per process): what arrived, and where a raise is wanted."""

    def __init__(self) -> None:
        self.signum: int | None = None  # the first signal received; kept until uninstall
        self.raising = 0  # depth of interruptible() blocks in progress
        self.previous: dict[int, object] | None = None  # the handlers replaced, while installed


_STATE = _State()


def _in_import(frame: object) -> bool:
    """Whether ``frame`` (or a caller) is the import system's: an exception raised there, e.g. in the module
    lock's weakref callback, is printed as "Exception ignored in ... _get_module_lock" and swallowed."""
    while frame is not None:
        if frame.f_code.co_filename.startswith("<frozen importlib"):  # type: ignore[attr-defined]
            return True
        frame = frame.f_back  # type: ignore[attr-defined]
    return False


def _handle(signum: int, frame: object) -> None:
    if _STATE.signum is None:
        _STATE.signum = signum
    # Inside an import the raise would be swallowed with a traceback on stderr (measured: 1 of 20 random-moment
    # signals under CI's load); kept instead, it is raised by the next check (at the latest, the block's exit).
    if _STATE.raising and not _in_import(frame):
        raise Interrupted(_STATE.signum)


def install() -> bool:
    """Handles SIGINT and SIGTERM as described above, from now on; True if this call installed the handlers.

    Only the main thread can install signal handlers: elsewhere (and when already installed) nothing changes.
    """
    if _STATE.previous is not None or threading.current_thread() is not threading.main_thread():
        return False
    _STATE.previous = {signum: signal.signal(signum, _handle) for signum in SIGNALS}
    return True


def uninstall() -> None:
    """Puts the handlers replaced by ``install`` back and forgets any signal received."""
    if _STATE.previous is None:
        return
    for signum, handler in _STATE.previous.items():
        signal.signal(signum, handler)  # type: ignore[arg-type]
    _STATE.previous, _STATE.signum, _STATE.raising = None, None, 0


@contextmanager
def guard() -> Iterator[None]:
    """``install`` for the duration of the block (nested guards share the outermost one's handlers)."""
    installed = install()
    try:
        yield
    finally:
        if installed:
            uninstall()


def received() -> int | None:
    """The signal received since ``install`` (SIGINT or SIGTERM's number), or None."""
    return _STATE.signum


def check() -> None:
    """Raises ``Interrupted`` if a signal arrived: the places between two steps that are safe to stop at."""
    if _STATE.signum is not None:
        raise Interrupted(_STATE.signum)


@contextmanager
def interruptible() -> Iterator[None]:
    """A block in which a signal raises at once (a wait, a flight in this process); checked on entry and exit.

    The check at the exit raises a signal whose ``Interrupted`` the block swallowed (or that arrived while the
    handler could not run).
    """
    check()
    _STATE.raising += 1
    try:
        yield
    finally:
        _STATE.raising -= 1
    check()


def signal_name(stop: KeyboardInterrupt) -> str:
    """SIGINT or SIGTERM: which signal ``stop`` came from (a plain KeyboardInterrupt is Python's SIGINT)."""
    return signal.Signals(getattr(stop, "signum", signal.SIGINT)).name


def resume_command(prog: str, argv: Sequence[str], *, drop: Sequence[str] = ("--overwrite",)) -> str:
    """The command line that continues an interrupted run: ``prog`` with ``argv``, ``--resume`` added, ``drop``
    (flags that exclude it) removed. ``argv`` as the command received it."""
    kept = [arg for arg in argv if arg not in drop]
    if "--resume" not in kept:
        kept.append("--resume")
    return " ".join([prog] + [shlex.quote(arg) for arg in kept])

