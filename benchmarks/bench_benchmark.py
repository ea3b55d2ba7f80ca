"""How long ``python -m sims.benchmark`` takes: ``--quick`` end to end, and the full default measured or estimated.

Run:  python benchmarks/bench_benchmark.py [--quick] [--estimate] [--full] [--jobs 2]

* ``--quick``: times ``python -m sims.benchmark --quick`` (a subprocess, start-up included) into a temporary
  folder and prints the flights' own cost (the sum of each flight's wall time inside its worker).
* ``--estimate``: flies one seed of every (controller, trajectory, cell) of the full default in this process
  and measures the CPU time (``time.process_time``) of each flight, which a loaded machine inflates far less
  than wall time; the full default's cost is then that sum x seeds, in core-seconds, printed per controller
  and per trajectory, with the wall time on ``--jobs`` cores at the parallel efficiency the campaign engine
  measured (docs/campaign.md: 0.94).
* ``--full``: times the full default end to end (15 minutes or more: for an idle machine).
Nothing is repeated: the measurements are sums over hundreds of flights.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

EFFICIENCY = 0.94  # flight seconds / (wall seconds x jobs), docs/campaign.md


def _command(folder: Path, jobs: int, *extra: str) -> float:
    command = [sys.executable, "-m", "sims.benchmark", "--jobs", str(jobs), "--out", str(folder), "--quiet", *extra]
    began = time.perf_counter()
    subprocess.run(command, check=True, env=dict(os.environ, MUJOCO_GL="disable"))
    return time.perf_counter() - began


def _flights(folder: Path) -> tuple[int, float]:
    rows = [json.loads(line) for line in (folder / "runs.jsonl").read_text().splitlines()]
    return len(rows), sum(row["wall_s"] for row in rows)


def estimate(jobs: int) -> None:
    from sims.experiments.benchmark import Benchmark
    from sims.experiments.runs import fly_run

    full = Benchmark()
    sample = Benchmark(seeds=1)
    for spec in sample.campaign().specs()[:len(full.controllers)]:  # load the kernels before timing
        fly_run(spec)
    by_controller: dict[str, float] = {}
    by_trajectory: dict[str, float] = {}
    statuses: dict[str, int] = {}
    for spec in sample.campaign().specs():
        began = time.process_time()
        row = fly_run(spec)
        cpu = time.process_time() - began
        by_controller[spec.flyer] = by_controller.get(spec.flyer, 0.0) + cpu
        trajectory = spec.scenario.name.split("/")[0]
        by_trajectory[trajectory] = by_trajectory.get(trajectory, 0.0) + cpu
        statuses[row["status"]] = statuses.get(row["status"], 0) + 1
    flights = len(sample.campaign().specs())
    total = sum(by_controller.values()) * full.seeds
    print(f"full default: {len(full.campaign().specs())} flights ({len(full.controllers)} controllers x "
          f"{len(full.trajectories)} trajectories x {len(full.cells)} cells x {full.seeds} seeds); measured on one "
          f"seed of each, {flights} flights, outcomes {statuses}")
    per_cell = len(full.trajectories) * len(full.cells)
    for flyer, cpu in by_controller.items():
        print(f"  {flyer:22s} {cpu / per_cell:6.3f} CPU s per flight  -> {cpu * full.seeds:7.0f} core-s in the full "
              f"run")
    for trajectory, cpu in by_trajectory.items():
        seconds = full.duration_of(next(t for t in full.trajectories if t.name == trajectory))
        per = cpu / (len(full.controllers) * len(full.cells))
        print(f"  {trajectory:22s} {seconds:4g} s flights, {per:6.3f} CPU s per flight (mean over controllers)")
    wall = total / (jobs * EFFICIENCY)
    print(f"  total {total:.0f} core-s; on {jobs} cores at efficiency {EFFICIENCY}: {wall:.0f} s = {wall / 60:.1f} min "
          f"(plus start-up and the leaderboard, a few s)")


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="time python -m sims.benchmark --quick")
    parser.add_argument("--estimate", action="store_true", help="estimate the full default from one seed per cell")
    parser.add_argument("--full", action="store_true", help="time the full default end to end")
    parser.add_argument("--jobs", type=int, default=os.cpu_count() or 1, help="worker processes (default: all cores)")
    args = parser.parse_args(argv)
    if not (args.quick or args.estimate or args.full):
        args.quick = args.estimate = True
    root = Path(tempfile.mkdtemp(prefix="bench-benchmark-"))
    print(f"{os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f} (1 min) before starting")
    if args.quick:
        wall = _command(root / "quick", args.jobs, "--quick")
        flights, flight_s = _flights(root / "quick")
        print(f"--quick: {flights} flights, whole command {wall:.1f} s on {args.jobs} jobs; flights alone "
              f"{flight_s:.1f} s summed, {flight_s / flights:.3f} s per flight")
    if args.estimate:
        estimate(args.jobs)
    if args.full:
        wall = _command(root / "full", args.jobs)
        flights, flight_s = _flights(root / "full")
        print(f"full default: {flights} flights, whole command {wall:.1f} s = {wall / 60:.1f} min on {args.jobs} jobs; "
              f"flights alone {flight_s:.0f} s summed")
    print(f"results in {root}")


if __name__ == "__main__":
    main()
