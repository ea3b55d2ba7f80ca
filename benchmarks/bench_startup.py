"""Whole-process cost of the flight commands (the start-up goals of docs/speed.md), as medians of repeated runs.

Run:  python benchmarks/bench_startup.py [--repeat 7]

Each command runs ``--repeat`` times as a fresh ``python`` process after one warm-up run (which fills
numba's on-disk cache if it is cold). For each it prints the median wall time and the median CPU time
(user + system of the child, ``resource.RUSAGE_CHILDREN``): on a machine shared with other work the wall
time includes waiting for a core, the CPU time does not, so the CPU time is the figure that compares.
  * ``python -m sims.spiral --help``: goal <= 0.3 s;
  * ``python -m sims.spiral --critic fuzzy`` with its Rerun recording (to a temporary file): goal <= 0.8 s;
  * the same without the recording, and ``python -c pass`` and ``import numpy`` as floors.
``python -X importtime -m sims.spiral --help`` shows what each import costs. The children run without
``PYTHONDONTWRITEBYTECODE`` (a user's default: Python reads its cached bytecode).
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
# The children's environment: this one's, except PYTHONDONTWRITEBYTECODE (some sandboxes set it; with it Python
# recompiles every module of the project from source at each start, ~0.12 s a user's default does not pay).
_ENV = {name: value for name, value in os.environ.items() if name != "PYTHONDONTWRITEBYTECODE"}
_ENV.update(PYTHONPATH=str(ROOT), MUJOCO_GL="disable")


def _run(command: list[str]) -> tuple[float, float]:
    """(wall s, CPU s) of one child process."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    began = time.perf_counter()
    subprocess.run(command, check=True, stdout=subprocess.DEVNULL, cwd=ROOT, env=_ENV)
    wall = time.perf_counter() - began
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=7, help="runs per command; the medians are shown")
    args = parser.parse_args(argv)
    folder = Path(tempfile.mkdtemp(prefix="bench-startup-"))
    python = sys.executable
    commands = {
        "python -c pass": [python, "-c", "pass"],
        "python -c 'import numpy'": [python, "-c", "import numpy"],
        "sims.spiral --help": [python, "-m", "sims.spiral", "--help"],
        "sims.spiral --critic fuzzy --no-recording": [python, "-m", "sims.spiral", "--critic", "fuzzy",
                                                      "--no-recording", "--quiet"],
        "sims.spiral --critic fuzzy (recording)": [python, "-m", "sims.spiral", "--critic", "fuzzy", "--quiet",
                                                   "--overwrite", "--recording", str(folder / "spiral.rrd")],
    }
    print(f"whole-process medians of {args.repeat} runs (after one warm-up run each)")
    for name, command in commands.items():
        _run(command)  # warm-up: numba's cache, the OS's file cache
        runs = [_run(command) for _ in range(args.repeat)]
        wall = statistics.median(w for w, _ in runs)
        cpu = statistics.median(c for _, c in runs)
        print(f"  {name:45s} wall {wall:6.3f} s   CPU {cpu:6.3f} s")


if __name__ == "__main__":
    main()
