"""Campaign speed: the disturbed-spiral campaign of `python -m sims.campaign`, timed end to end.

Run:  python benchmarks/bench_campaign.py [--runs 100] [--jobs 2] [--backend local|ray] [--duration 40]
      [--no-figures-run]

Flies ``python -m sims.campaign --runs N`` (the paper's disturbed spiral, fuzzy and PD critics: 2 N flights)
into a temporary folder, through the same ``main`` the command runs, and prints
  * the wall time of the whole command (start-up, pool, flights, Parquet, summary and figures), and of
    the same command without figures, with its CPU time (command and workers);
  * the flights' own cost: the sum of each run's wall time inside its worker, per run and per core;
  * parallel efficiency: flight time summed over runs / (wall time x jobs).
Nothing is repeated: one campaign is the measurement (200 flights already average out the noise).
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def _campaign(folder: Path, args: argparse.Namespace, *extra: str) -> tuple[float, float]:
    """(wall s, CPU s) of the whole command; the CPU time sums the command and its worker processes."""
    command = [sys.executable, "-m", "sims.campaign", "--runs", str(args.runs), "--jobs", str(args.jobs),
               "--backend", args.backend, "--duration", str(args.duration), "--out", str(folder), "--quiet", *extra]
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    began = time.perf_counter()
    subprocess.run(command, check=True, env=dict(os.environ, MUJOCO_GL="disable"))
    wall = time.perf_counter() - began
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=100, help="seeds per critic (default 100: 200 flights)")
    parser.add_argument("--jobs", type=int, default=os.cpu_count() or 1, help="worker processes (default: all cores)")
    parser.add_argument("--backend", choices=("local", "ray"), default="local")
    parser.add_argument("--duration", type=float, default=40.0, help="simulated seconds per flight (default 40)")
    parser.add_argument("--no-figures-run", dest="figures", action="store_false",
                        help="skip the run with figures (time the --no-figures campaign only)")
    args = parser.parse_args(argv)

    root = Path(tempfile.mkdtemp(prefix="bench-campaign-"))
    with_figures, _ = _campaign(root / "figures", args) if args.figures else (float("nan"), 0.0)
    without_figures, cpu = _campaign(root / "plain", args, "--no-figures")
    rows = [json.loads(line) for line in (root / "plain" / "runs.jsonl").read_text().splitlines()]
    flight = sum(row["wall_s"] for row in rows)
    flights = len(rows)
    print(f"campaign: {args.runs} seeds x 2 critics = {flights} flights of {args.duration:g} s, paper's disturbed "
          f"spiral, backend {args.backend}, {args.jobs} jobs, {os.cpu_count()} cores")
    print(f"  whole command, with figures      {with_figures:7.1f} s")
    print(f"  whole command, --no-figures      {without_figures:7.1f} s")
    # On a machine shared with other work the wall time includes waiting for a core; the CPU time (the
    # command and its workers, Ray's excepted) divided by the jobs is the wall time the same campaign takes
    # alone on that many free cores, if the pool keeps them busy.
    print(f"  CPU time, --no-figures           {cpu:7.1f} s   {cpu / flights:.3f} s per flight   "
          f"{cpu / args.jobs:.1f} s on {args.jobs} free cores")
    print(f"  flights alone (sum over runs)    {flight:7.1f} s   {flight / flights:.3f} s per flight")
    print(f"  parallel efficiency              {flight / (without_figures * args.jobs):7.2f}   "
          f"(flight seconds / (wall seconds x jobs))")
    statuses = {}
    for row in rows:
        statuses[row["status"]] = statuses.get(row["status"], 0) + 1
    print(f"  outcomes: {statuses}   results in {root}")


if __name__ == "__main__":
    main()
