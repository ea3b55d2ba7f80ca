"""A progress bar for long work: tqdm on a terminal's stderr, nothing when output is piped or ``quiet``."""

from __future__ import annotations

import sys
from typing import Callable, TextIO

__all__ = ["Progress"]


class Progress:
    """A progress bar on a terminal (tqdm on stderr), nothing when output is piped or ``quiet``."""

    def __init__(self, description: str, *, quiet: bool = False, stream: TextIO | None = None) -> None:
        stream = stream if stream is not None else sys.stderr
        self._bar = None
        if not quiet and stream.isatty():
            from tqdm import tqdm

            self._bar = tqdm(total=None, desc=description, unit="step", file=stream, leave=False)

    def __call__(self, done: int, total: int) -> None:
        if self._bar is not None:
            self._bar.total = total
            self._bar.n = done
            self._bar.refresh()

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()

    def callback(self) -> Callable[[int, int], None] | None:
        """The ``progress(done, total)`` callable for ``sims.flight.loop.fly``, or None without a bar."""
        return self if self._bar is not None else None
