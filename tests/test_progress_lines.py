"""Progress of benchmark and stress runs on a stderr that is not a terminal: plain periodic lines, none with --quiet."""

from __future__ import annotations

import io
import re

from sims.cli import benchmark as bench_cli
from sims.cli import stress as stress_cli

_LINE = re.compile(r"^(?P<what>[^:]+): (?P<done>\d+)/(?P<total>\d+) flights \((?P<percent>\d+) %\), \d+ s"
                   r"(, about \S+ (s|min) left)?(, \d+ (diverged|errors?))*$")

BENCH_ARGS = ["--controllers", "pid,geometric", "--trajectories", "hover", "--cells", "roll-moment,delay-1",
              "--seeds", "2", "--duration", "0.3", "--jobs", "1", "--no-figure"]
STRESS_ARGS = ["--effect", "payload", "--controllers", "pid,acnfc-pd-robust", "--trajectories", "hover", "--seeds", "1",
               "--resolution", "0.02", "--duration", "2.5", "--jobs", "1", "--no-figures"]  # 4 rounds, about 2 s


def _progress_lines(err: str, what: str) -> list[re.Match]:
    return [m for m in map(_LINE.match, err.splitlines()) if m and m["what"] == what]


def test_benchmark_prints_progress_lines_when_stderr_is_not_a_terminal(tmp_path, capsys):
    assert bench_cli.main([*BENCH_ARGS, "--out", str(tmp_path / "b")]) == 0
    lines = _progress_lines(capsys.readouterr().err, "benchmark")
    assert len(lines) >= 2
    # 2 controllers x (roll-moment on 2 seeds + delay-1 once: it draws nothing from the seed)
    assert [int(m["total"]) for m in lines] == [6] * len(lines)
    done = [int(m["done"]) for m in lines]
    assert done == sorted(done) and done[-1] == 6 and lines[-1]["percent"] == "100"


def test_stress_prints_progress_lines_for_each_round(tmp_path, capsys):
    assert stress_cli.main([*STRESS_ARGS, "--out", str(tmp_path / "s")]) == 0
    err = capsys.readouterr().err
    lines = _progress_lines(err, "stress (this round)")
    rounds = [line for line in err.splitlines() if line.startswith("round ")]
    assert len(rounds) >= 2
    # every round ends with its 100 % line
    assert sum(m["done"] == m["total"] for m in lines) == len(rounds)


def test_quiet_prints_no_progress(tmp_path, capsys):
    assert bench_cli.main([*BENCH_ARGS, "--quiet", "--out", str(tmp_path / "b")]) == 0
    assert stress_cli.main([*STRESS_ARGS, "--quiet", "--out", str(tmp_path / "s")]) == 0
    captured = capsys.readouterr()
    assert captured.err == ""


def RunProgress(*args, **kwargs):
    from sims.output.progress import RunProgress  # here, so the command tests above fail on what they print

    return RunProgress(*args, **kwargs)


class _Clock:
    def __init__(self):
        self.now = 0.0

    def __call__(self):
        return self.now


def test_lines_every_tenth_and_after_the_interval():
    stream, clock = io.StringIO(), _Clock()
    progress = RunProgress("benchmark", stream=stream, unit="flights", interval_s=30.0, clock=clock)
    for done in range(1, 1001):
        clock.now = done * 0.05
        progress({"status": "completed"}, done, 1000)
    lines = stream.getvalue().splitlines()
    assert [int(_LINE.match(line)["percent"]) for line in lines] == list(range(10, 101, 10))
    assert lines[0] == "benchmark: 100/1000 flights (10 %), 5 s, about 45 s left"
    assert lines[-1] == "benchmark: 1000/1000 flights (100 %), 50 s"

    # slow flights: a line after 30 s without one, though the next tenth is far away
    stream, clock = io.StringIO(), _Clock()
    progress = RunProgress("benchmark", stream=stream, unit="flights", interval_s=30.0, clock=clock)
    for done in range(1, 31):
        clock.now = done * 3.0
        progress({"status": "diverged" if done == 2 else "completed"}, done, 17160)
    lines = stream.getvalue().splitlines()
    assert [line.split(",")[0] for line in lines] == [f"benchmark: {n}/17160 flights (0 %)" for n in (10, 20, 30)]
    assert all(", about 14 h 1" in line and line.endswith(" min left, 1 diverged") for line in lines)


def test_a_resumed_batch_counts_its_rate_from_the_flights_it_flies():
    stream, clock = io.StringIO(), _Clock()
    progress = RunProgress("campaign", stream=stream, unit="runs", clock=clock)
    for done in range(501, 601):  # 500 of 1000 were already in the journal
        clock.now = (done - 500) * 0.1
        progress({"status": "completed"}, done, 1000)
    assert stream.getvalue().splitlines() == ["campaign: 600/1000 runs (60 %), 10 s, about 40 s left"]


def test_quiet_helper_and_terminal_bar():
    stream = io.StringIO()
    progress = RunProgress("benchmark", stream=stream, quiet=True)
    for done in range(1, 11):
        progress({"status": "completed"}, done, 10)
    assert stream.getvalue() == ""

    class Terminal(io.StringIO):
        def isatty(self):
            return True

    terminal = Terminal()
    progress = RunProgress("benchmark", stream=terminal, unit="flights")
    for done in range(1, 11):
        progress({"status": "completed"}, done, 10)
    progress.close()
    assert "benchmark" in terminal.getvalue() and "flight" in terminal.getvalue()
    assert "(100 %)" not in terminal.getvalue()  # the bar, not the plain lines
