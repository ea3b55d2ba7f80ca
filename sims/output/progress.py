"""Progress for long work: tqdm on a terminal's stderr; for batches of runs, plain lines when it is piped."""

from __future__ import annotations

import sys
import time
from typing import Any, Callable, TextIO

__all__ = ["CountProgress", "Progress", "RunProgress"]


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


def _duration(seconds: float) -> str:
    """``41 s``, ``7 min`` or ``2 h 05 min``."""
    if seconds < 90:
        return f"{seconds:.0f} s"
    if seconds < 5400:
        return f"{seconds / 60:.0f} min"
    hours, minutes = divmod(round(seconds / 60), 60)
    return f"{hours} h {minutes:02d} min"


class RunProgress:
    """Progress over a batch of runs, as ``progress(row, done, total)`` of ``run_campaign``.

    On a terminal's stream a one-line bar (tqdm) with the diverged and error counts; on any other stream
    (a pipe, a log file) a plain line (flushed) each time another ``1/steps`` of the runs is done, and after
    ``interval_s`` seconds without one, e.g. ``benchmark: 1440/17160 flights (8 %), 41 s, about 7 min left``;
    nothing when ``quiet``.
    ``restart`` begins a new batch (the stress test's next round).
    """

    def __init__(self, description: str, *, quiet: bool = False, stream: TextIO | None = None,
                 unit: str = "runs", steps: int = 10, interval_s: float = 30.0,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self._stream = stream if stream is not None else sys.stderr
        self._quiet = quiet
        self._terminal = not quiet and self._stream.isatty()
        self._description, self._unit = description, unit
        self._steps, self._interval_s, self._clock = max(1, steps), interval_s, clock
        self._bar: Any = None
        self.restart()

    def restart(self) -> None:
        """Closes the bar and counts the next calls as a new batch, timed from now."""
        self.close()
        self._counts = {"diverged": 0, "error": 0}
        self._began = self._last_line = self._clock()
        self._first: int | None = None  # runs already done (resumed) when the first result of this batch came
        self._next_step = 1

    def __call__(self, row: dict, done: int, total: int) -> None:
        if row.get("status") in self._counts:
            self._counts[row["status"]] += 1
        if self._quiet:
            return
        if self._first is None:
            self._first = done - 1
            while self._next_step <= self._steps and self._first >= self._threshold(self._next_step, total):
                self._next_step += 1  # the steps a resumed batch had already passed
        if self._terminal:
            self._update_bar(done, total)
        else:
            self._maybe_line(done, total)

    def _update_bar(self, done: int, total: int) -> None:
        if self._bar is None:  # created after the first result: the pool forks before tqdm starts a thread
            from tqdm import tqdm

            self._bar = tqdm(total=total, initial=done - 1, desc=self._description,
                             unit=self._unit.rstrip("s") or "run", file=self._stream, leave=False)
        self._bar.set_postfix(self._counts, refresh=False)
        self._bar.update(1)

    def _maybe_line(self, done: int, total: int) -> None:
        now = self._clock()
        step_reached = self._next_step <= self._steps and done >= self._threshold(self._next_step, total)
        if not (step_reached or now - self._last_line >= self._interval_s):
            return
        while self._next_step <= self._steps and done >= self._threshold(self._next_step, total):
            self._next_step += 1
        self._last_line = now
        elapsed = now - self._began
        flown = done - (self._first or 0)
        remaining = elapsed / flown * (total - done) if flown > 0 else 0.0
        left = f", about {_duration(remaining)} left" if remaining >= 1 else ""
        counts = "".join(f", {n} {'errors' if status == 'error' and n > 1 else status}"
                         for status, n in self._counts.items() if n)
        percent = f" ({100 * done / total:.0f} %)" if total else ""
        print(f"{self._description}: {done}/{total} {self._unit}{percent}, {_duration(elapsed)}{left}{counts}",
              file=self._stream, flush=True)

    def _threshold(self, step: int, total: int) -> int:
        return -(-step * total // self._steps)  # ceil(step * total / steps) in integers: 100 % is exactly total

    def close(self) -> None:
        """Closes the terminal's bar (the plain lines need no closing)."""
        if self._bar is not None:
            self._bar.close()
            self._bar = None


class CountProgress:
    """Progress as a count towards a total with a few named figures (a study's trials: best value, pruned).

    On a terminal (``terminal``'s stream, by default stderr) a tqdm bar there; otherwise a plain line on
    ``lines`` (by default stdout, beside the command's other output in a log) each time another ``1/steps``
    of the total is done, and after ``interval_s`` seconds without one, e.g.
    ``tune: 12/200 trials (6 %), 3 min, about 50 min left, best 0.0412 m, pruned 3``; nothing when ``quiet``.
    ``update(done, total, figures)`` may repeat a count (a poll): a line is printed only when the count enters
    another step, or the interval passes.
    """

    def __init__(self, description: str, *, quiet: bool = False, terminal: TextIO | None = None,
                 lines: TextIO | None = None, unit: str = "trials", steps: int = 10, interval_s: float = 30.0,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self._terminal = terminal if terminal is not None else sys.stderr
        self._lines = lines if lines is not None else sys.stdout
        self._quiet = quiet
        self._on_terminal = not quiet and self._terminal.isatty()
        self._description, self._unit = description, unit
        self._steps, self._interval_s, self._clock = max(1, steps), interval_s, clock
        self._bar: Any = None
        self._began = self._last_line = clock()
        self._first: int | None = None  # the count when the first update came (a resumed study's)
        self._shown_step = -1  # the last step a line was printed for (the first update prints one)

    def update(self, done: int, total: int, figures: dict[str, str] | None = None) -> None:
        if self._quiet:
            return
        done = min(done, total)
        figures = figures or {}
        if self._first is None:
            self._first = done
        if self._on_terminal:
            if self._bar is None:
                from tqdm import tqdm

                self._bar = tqdm(total=total, initial=done, desc=self._description, unit=self._unit.rstrip("s"),
                                 file=self._terminal, dynamic_ncols=True)
            self._bar.update(done - self._bar.n)
            self._bar.set_postfix(figures, refresh=True)
            return
        now = self._clock()
        step = self._steps * done // total if total else self._steps  # the whole steps of the total done
        if step <= self._shown_step and now - self._last_line < self._interval_s:
            return
        self._shown_step, self._last_line = step, now
        elapsed = now - self._began
        counted = done - self._first
        remaining = elapsed / counted * (total - done) if counted > 0 else 0.0
        left = f", about {_duration(remaining)} left" if remaining >= 1 else ""
        percent = f" ({100 * done / total:.0f} %)" if total else ""
        extra = "".join(f", {name} {value}" for name, value in figures.items())
        print(f"{self._description}: {done}/{total} {self._unit}{percent}, {_duration(elapsed)}{left}{extra}",
              file=self._lines, flush=True)

    def close(self) -> None:
        """Closes the terminal's bar (the plain lines need no closing)."""
        if self._bar is not None:
            self._bar.close()
            self._bar = None
