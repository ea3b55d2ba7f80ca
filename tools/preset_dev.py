"""tools/preset_dev.py: a change to the flight preset, measured on the development set only.

    PYTHONPATH=$PWD nice -n 10 python tools/preset_dev.py fly --variants before,rejoin,after --out campaigns/preset/rows.jsonl
    python tools/preset_dev.py table campaigns/preset/rows.jsonl
    PYTHONPATH=$PWD nice -n 10 python tools/preset_dev.py probe
    PYTHONPATH=$PWD python tools/preset_dev.py figure

``fly``: a flyer (default ``acnfc-fuzzy-tuned``) on every (trajectory, cell) of the benchmark's development set
(``sims.experiments.benchmark.Benchmark()``: its default trajectories and cells), on the benchmark's own seeds
(``sims.experiments.runs.run_seed`` with campaign seed 0; ``--seeds`` seed indices where a cell draws from the seed,
one flight where it does not), once per variant of the flyer's cascade options:

* ``after``: the preset as it is;
* ``before``: without the re-join model and the body-frame attitude feed-forward (``rejoin=None``,
  ``body_feedforward=False``: the preset before them);
* ``rejoin``: the re-join model alone (``body_feedforward=False``);
* ``body``: the body-frame feed-forward alone (``rejoin=None``).

One row per line (JSON), appended; an interrupted run resumes where it stopped. Two processes. Never the test set
(docs/testset.md).

``probe``: the four flight-preset rows (``FLYERS``) on the four dev trajectories, 60 s each, at effect levels no set
uses, for the margins: first-order rotor lags of 45, 50, 55, 60 ms, and 2 periods of delay with a 10, 15 or 20 ms
lag (``--levels``; also ``delay-3``, 3 periods, on request; ``--rejoin`` another re-join bound); one flight per (variant, flyer, trajectory, level), campaign seed 0, seed index 0; prints the
flights lost per (variant, level). (The first version of ``body_feedforward``, which docs/robust.md compares, is
the code of 49b9c18.)

``figure``: docs/images/preset-catch-up.png: the 3-D error of the dev spiral's catch-up from rest (nominal, first 5
s) and the y error of the dev circle (nominal), before and after, with the best controller of each there.

``table``: per cell, the geometric mean over the trajectories of each variant's median 3-D RMSE over the best
controller's in the committed dev leaderboard's runs (docs/benchmark/runs.parquet, the same seed indices; the best
is the lowest median among the controllers that completed every flight there), and the divergences.
"""

from __future__ import annotations

import argparse
import collections
import functools
import json
import math
import statistics
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import precision_dev  # noqa: E402  (the sibling tool: its config helper and its resume keys)

ROOT = Path(__file__).resolve().parents[1]
VARIANTS = {
    "before": {"rejoin": None, "body_feedforward": False},
    "rejoin": {"body_feedforward": False},
    "body": {"rejoin": None},
    "after": {},
}


@functools.lru_cache(maxsize=1)
def _dev_scenarios() -> dict:
    """The benchmark's development scenarios by name, built once per process (not once per flight)."""
    from sims.experiments.benchmark import Benchmark

    return {s.name: s for s in Benchmark().scenarios()}


def _fly(job: tuple[str, str, str, int]) -> dict:
    flyer, variant, scenario_name, index = job
    from sims.experiments.runs import run_seed
    from sims.flight.metrics import summary
    from sims.flight.run import run_flight

    seed = run_seed(0, index, scenario_name)
    config = precision_dev._with(_dev_scenarios()[scenario_name].config(flyer, seed), **VARIANTS[variant])
    result = run_flight(config)
    return dict(flyer=flyer, variant=variant, scenario=scenario_name, index=index, seed=seed,
                status=result.outcome.value, rmse=summary(result)["rmse_3d_m"])


def fly(args: argparse.Namespace) -> int:
    from sims.experiments.benchmark import Benchmark
    from sims.flight.run import draws_from_seed

    variants = args.variants.split(",")
    unknown = [v for v in variants if v not in VARIANTS]
    if unknown:
        print(f"preset_dev fly: unknown variant {unknown[0]!r}; variants: {', '.join(VARIANTS)}", file=sys.stderr)
        return 2
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    done = precision_dev.done_keys(out, ("flyer", "variant", "scenario", "index"))
    jobs = [(args.flyer, variant, scenario.name, index)
            for variant in variants for scenario in Benchmark().scenarios()
            for index in range(args.seeds if draws_from_seed(scenario.flight) else 1)
            if (args.flyer, variant, scenario.name, index) not in done]
    began = time.monotonic()
    with ProcessPoolExecutor(args.jobs) as pool, out.open("a") as sink:
        for k, row in enumerate(pool.map(_fly, jobs, chunksize=4), 1):
            sink.write(json.dumps(row) + "\n")
            sink.flush()
            if k % 200 == 0 or k == len(jobs):
                print(f"{k}/{len(jobs)} flights, {time.monotonic() - began:.0f} s", flush=True)
    return 0


FLYERS = ("acnfc-fuzzy-flight", "acnfc-pd-flight", "acnfc-fuzzy-tuned", "acnfc-pd-tuned")
PROBE_LEVELS = ("lag-45ms", "lag-50ms", "lag-55ms", "lag-60ms", "delay2+lag-10ms", "delay2+lag-15ms",
                "delay2+lag-20ms")
#: Levels ``probe`` flies on request only (``--levels delay-3``): 3 periods of delay, no lag (the dev trajectories'
#: counterpart of the test set's delay-3 cell, which no dev benchmark cell has).
EXTRA_LEVELS = ("delay-3",)


def _probe_scenario(trajectory: str, level: str):
    """A dev trajectory at a probe level: ``lag-<ms>`` (a rotor lag), ``delay2+lag-<ms>`` (2 periods and a lag) or
    ``delay-3`` (3 periods)."""
    from sims.experiments.benchmark import BENCH_TRAJECTORIES, CELLS, Benchmark

    if level == "delay-3":
        return Benchmark().scenario(BENCH_TRAJECTORIES[trajectory], CELLS["delay-2"]).changed(
            {"realism.control_delay": 3}, name=f"{trajectory}/{level}")
    delay, _, lag = level.rpartition("lag-")
    base = CELLS["delay-2" if delay == "delay2+" else "lag-30ms"]
    return Benchmark().scenario(BENCH_TRAJECTORIES[trajectory], base).changed(
        {"plant.rotor_time_constant": float(lag.removesuffix("ms")) / 1000.0}, name=f"{trajectory}/{level}")


def _probe_flight(job: tuple[str, str, str, str, float | None]) -> dict:
    flyer, variant, trajectory, level, rejoin = job
    from sims.experiments.runs import run_seed
    from sims.flight.run import run_flight

    scenario = _probe_scenario(trajectory, level)
    config = scenario.config(flyer, run_seed(0, 0, scenario.name)).replace(duration=60.0)
    switches = dict(VARIANTS[variant])
    if rejoin is not None and switches.get("rejoin", True) is not None:  # the variants that keep the re-join model
        switches["rejoin"] = rejoin
    result = run_flight(precision_dev._with(config, **switches))
    return dict(flyer=flyer, variant=variant, trajectory=trajectory, level=level, status=result.outcome.value,
                diverged_at=result.diverged_at,
                message=result.message)


def probe(args: argparse.Namespace) -> int:
    variants, levels = args.variants.split(","), args.levels.split(",")
    bad = [v for v in variants if v not in VARIANTS] + [lv for lv in levels if lv not in PROBE_LEVELS + EXTRA_LEVELS]
    if bad:
        print(f"preset_dev probe: unknown variant or level {bad[0]!r}; variants: {', '.join(VARIANTS)}; levels: "
              f"{', '.join(PROBE_LEVELS + EXTRA_LEVELS)}", file=sys.stderr)
        return 2
    if args.rejoin is not None and not (math.isfinite(args.rejoin) and args.rejoin > 0.0):
        print(f"preset_dev probe: --rejoin must be a positive acceleration in m/s^2, got {args.rejoin!r}", file=sys.stderr)
        return 2
    jobs = [(flyer, variant, trajectory, level, args.rejoin) for variant in variants for level in levels
            for flyer in FLYERS for trajectory in ("spiral", "circle", "figure-eight", "min-snap")]
    lost: dict[tuple[str, str], list[str]] = collections.defaultdict(list)
    with ProcessPoolExecutor(args.jobs) as pool:
        for k, row in enumerate(pool.map(_probe_flight, jobs), 1):
            if row["status"] != "completed":
                lost[(row["variant"], row["level"])].append(f"{row['flyer']} {row['trajectory']} "
                                                            f"(at {row['diverged_at']:.1f} s)")
            if k % 50 == 0 or k == len(jobs):
                print(f"{k}/{len(jobs)} flights", file=sys.stderr, flush=True)
    per = len(FLYERS) * 4
    print("| variant | " + " | ".join(levels) + " |")
    print("|---|" + "---|" * len(levels))
    for variant in variants:
        print(f"| {variant} | " + " | ".join(f"{len(lost[(variant, level)])}/{per}" for level in levels) + " |")
    print()
    for (variant, level), names in sorted(lost.items()):
        print(f"lost, {variant} at {level}: " + ", ".join(sorted(names)))
    return 0


def figure(args: argparse.Namespace) -> int:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    from sims.experiments.benchmark import BENCH_TRAJECTORIES, CELLS, Benchmark
    from sims.flight.run import run_flight

    def flight(trajectory: str, flyer: str, variant: str | None):
        config = Benchmark().scenario(BENCH_TRAJECTORIES[trajectory], CELLS["nominal"]).config(flyer, 0)
        return run_flight(config if variant is None else precision_dev._with(config, **VARIANTS[variant]))

    fig, (left, right) = plt.subplots(1, 2, figsize=(11, 4), constrained_layout=True)
    for flyer, variant, label, style in (("acnfc-fuzzy-tuned", "before", "acnfc-fuzzy-tuned, before", "C1--"),
                                         ("acnfc-fuzzy-tuned", "after", "acnfc-fuzzy-tuned, after", "C0-"),
                                         ("mpc-tuned", None, "mpc-tuned (best there)", "C7:")):
        r = flight("spiral", flyer, variant)
        error = np.linalg.norm(r.state[:, :3] - r.reference_position, axis=1)
        keep = r.time <= 5.0
        left.plot(r.time[keep], error[keep], style, label=label)
    left.set(xlabel="t (s)", ylabel="3-D error (m)", title="dev spiral from rest, 5 m/s behind (nominal)")
    left.legend()
    for flyer, variant, label, style in (("acnfc-fuzzy-tuned", "before", "acnfc-fuzzy-tuned, before", "C1--"),
                                         ("acnfc-fuzzy-tuned", "after", "acnfc-fuzzy-tuned, after", "C0-"),
                                         ("indi-tuned", None, "indi-tuned (best there)", "C7:")):
        r = flight("circle", flyer, variant)
        right.plot(r.time, 1000.0 * (r.state[:, 1] - r.reference_position[:, 1]), style, label=label)
    right.set(xlabel="t (s)", ylabel="y error (mm)", title="dev circle (nominal): the roll axis's error")
    right.legend()
    out = ROOT / "docs" / "images" / "preset-catch-up.png"
    fig.savefig(out, dpi=110)
    print(f"wrote {out.relative_to(ROOT)}")
    return 0


def table(args: argparse.Namespace) -> int:
    path = Path(args.rows)
    if not path.is_file():
        print(f"preset_dev table: no such file {path}", file=sys.stderr)
        return 2
    rows = [json.loads(line) for line in path.read_text().splitlines()]
    indices = {(r["scenario"], r["index"]) for r in rows}
    from sims.experiments.benchmark import read_rows

    by_flyer: dict[tuple[str, str], list[dict]] = collections.defaultdict(list)
    for r in read_rows(ROOT / "docs" / "benchmark"):
        if (r["scenario"], r["index"]) in indices:
            by_flyer[(r["scenario"], r["flyer"])].append(r)
    best: dict[str, tuple[str, float]] = {}
    for (scenario, flyer), runs in by_flyer.items():
        if all(r["status"] == "completed" for r in runs):
            m = statistics.median([r["rmse_3d_m"] for r in runs])
            if scenario not in best or m < best[scenario][1]:
                best[scenario] = (flyer, m)
    mine: dict[tuple[str, str], list[dict]] = collections.defaultdict(list)
    for r in rows:
        mine[(r["variant"], r["scenario"])].append(r)
    variants = [v for v in VARIANTS if any(k[0] == v for k in mine)]
    cells = sorted({s.split("/", 1)[1] for _, s in mine})
    print("| cell | " + " | ".join(variants) + " |")
    print("|---|" + "---|" * len(variants))
    for cell in cells:
        entries = []
        for variant in variants:
            logs, diverged, flights = [], 0, 0
            for (v, scenario), runs in mine.items():
                if v != variant or scenario.split("/", 1)[1] != cell:
                    continue
                flights += len(runs)
                completed = [r["rmse"] for r in runs if r["status"] == "completed"]
                diverged += len(runs) - len(completed)
                if completed and scenario in best:
                    logs.append(math.log(statistics.median(completed) / best[scenario][1]))
            text = f"{math.exp(sum(logs) / len(logs)):.2f}" if logs else "-"
            entries.append(text + (f" ({diverged}/{flights} div)" if diverged else ""))
        print(f"| {cell} | " + " | ".join(entries) + " |")
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python tools/preset_dev.py", description=__doc__.split("\n\n")[0])
    commands = parser.add_subparsers(dest="command", required=True)
    p = commands.add_parser("fly", help="fly the variants on the dev set")
    p.add_argument("--variants", default="before,rejoin,body,after", help="comma-separated: " + ", ".join(VARIANTS))
    p.add_argument("--flyer", default="acnfc-fuzzy-tuned")
    p.add_argument("--seeds", type=int, default=30)
    p.add_argument("--jobs", type=int, default=2)
    p.add_argument("--out", required=True)
    p.set_defaults(run=fly)
    p = commands.add_parser("probe", help="flights lost at margin levels no set uses (60 s, dev trajectories)")
    p.add_argument("--variants", default="before,rejoin,body,after", help="comma-separated: " + ", ".join(VARIANTS))
    p.add_argument("--levels", default=",".join(PROBE_LEVELS), help="comma-separated: " + ", ".join(PROBE_LEVELS + EXTRA_LEVELS))
    p.add_argument("--rejoin", type=float, default=None, metavar="M_S2",
                   help="the re-join model's acceleration bound in the variants that have it (default: the preset's)")
    p.add_argument("--jobs", type=int, default=2)
    p.set_defaults(run=probe)
    p = commands.add_parser("figure", help="docs/images/preset-catch-up.png")
    p.set_defaults(run=figure)
    p = commands.add_parser("table", help="the per-cell ratios to the dev leaderboard's best")
    p.add_argument("rows")
    p.set_defaults(run=table)
    args = parser.parse_args(argv)
    return args.run(args)


if __name__ == "__main__":
    sys.exit(main())
