"""Whole-process cost of the flight commands (the start-up goals of docs/speed.md), as medians of repeated runs.

Run:  python benchmarks/bench_startup.py [--repeat 7] [--other CHECKOUT]

Each command runs ``--repeat`` times as a fresh ``python`` process after one warm-up run (which fills
numba's on-disk cache if it is cold). For each it prints the median wall time and the median CPU time
(user + system of the child, ``resource.RUSAGE_CHILDREN``): on a machine shared with other work the wall
time includes waiting for a core, the CPU time does not, so the CPU time is the figure that compares.
  * ``python -m sims.spiral --help``: goal <= 0.3 s;
  * ``python -m sims.spiral --critic fuzzy`` with its Rerun recording (to a temporary file): goal <= 0.8 s;
  * the same without the recording, and ``python -c pass``, ``import numpy`` and ``import numpy, mujoco``
    as floors.
Each figure is also given as a ratio to the ``python -c "import numpy, mujoco"`` floor measured in the same
sitting, so a start-up goal can be checked on any machine (the absolute figures depend on it).

``--other CHECKOUT`` times a second checkout of the project (another commit, its kernels built with
``python -m sims.compile_kernels`` there) in the same sitting: each run of a command alternates between the
two (this one first on even runs, the other first on odd ones), so a machine's drift falls on both alike,
and the report adds the ratio of this checkout's median to the other's.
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


def _env(root: Path) -> dict[str, str]:
    return {**_ENV, "PYTHONPATH": str(root)}


def _run(command: list[str], root: Path = ROOT) -> tuple[float, float]:
    """(wall s, CPU s) of one child process run in checkout ``root``."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    began = time.perf_counter()
    subprocess.run(command, check=True, stdout=subprocess.DEVNULL, cwd=root, env=_env(root), timeout=300)
    wall = time.perf_counter() - began
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


FLOOR = "python -c 'import numpy, mujoco'"


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=7, help="runs per command; the medians are shown")
    parser.add_argument("--other", type=Path, metavar="CHECKOUT",
                        help="another checkout of the project to time alternately with this one")
    args = parser.parse_args(argv)
    if args.repeat < 1:
        parser.error(f"--repeat must be >= 1, got {args.repeat}")
    roots = {"this": ROOT}
    if args.other is not None:
        other = args.other.resolve()
        if not (other / "sims" / "spiral.py").is_file():
            parser.error(f"--other {args.other}: not a checkout of this project (no sims/spiral.py)")
        roots["other"] = other
    folder = Path(tempfile.mkdtemp(prefix="bench-startup-"))
    python = sys.executable
    commands = {
        "python -c pass": [python, "-c", "pass"],
        "python -c 'import numpy'": [python, "-c", "import numpy"],
        FLOOR: [python, "-c", "import numpy, mujoco"],
        "sims.spiral --help": [python, "-m", "sims.spiral", "--help"],
        "sims.spiral --critic fuzzy --no-recording": [python, "-m", "sims.spiral", "--critic", "fuzzy",
                                                      "--no-recording", "--quiet"],
        "sims.spiral --critic fuzzy (recording)": [python, "-m", "sims.spiral", "--critic", "fuzzy", "--quiet",
                                                   "--overwrite", "--recording", str(folder / "spiral.rrd")],
    }
    print(f"whole-process medians of {args.repeat} runs (after one warm-up run each)"
          + (f"; this checkout {ROOT} alternating with {roots['other']}" if len(roots) > 1 else ""), flush=True)
    medians: dict[tuple[str, str], tuple[float, float]] = {}
    for name, command in commands.items():
        for root in roots.values():
            _run(command, root)  # warm-up: numba's cache, the OS's file cache
        runs: dict[str, list[tuple[float, float]]] = {which: [] for which in roots}
        for k in range(args.repeat):
            order = list(roots) if k % 2 == 0 else list(reversed(roots))
            for which in order:
                runs[which].append(_run(command, roots[which]))
        for which, values in runs.items():
            medians[which, name] = (statistics.median(w for w, _ in values), statistics.median(c for _, c in values))
        print(f"  {name:45s} " + "   ".join(f"{which}: wall {medians[which, name][0]:6.3f} s CPU "
                                           f"{medians[which, name][1]:6.3f} s" for which in roots), flush=True)
    print()
    header = "| command | " + " | ".join(f"{w} wall s | {w} CPU s | {w} CPU / floor" for w in roots)
    header += " | this / other (CPU) |" if len(roots) > 1 else " |"
    print(header)
    print("|" + "---|" * (1 + 3 * len(roots) + (len(roots) > 1)))
    for name in commands:
        cells = []
        for which in roots:
            wall, cpu = medians[which, name]
            cells += [f"{wall:.3f}", f"{cpu:.3f}", f"{cpu / medians[which, FLOOR][1]:.2f}"]
        if len(roots) > 1:
            cells.append(f"{medians['this', name][1] / medians['other', name][1]:.3f}")
        print(f"| {name} | " + " | ".join(cells) + " |")
    print(f"\nfloor: {FLOOR}, measured in this sitting in each checkout's environment")


if __name__ == "__main__":
    main()
