"""tools/precision_dev.py: the ACNFC flight preset's precision, measured on the development set only.

    PYTHONPATH=$PWD nice -n 10 python tools/precision_dev.py diagnose
    PYTHONPATH=$PWD nice -n 10 python tools/precision_dev.py dev --out campaigns/precision/dev.jsonl
    PYTHONPATH=$PWD nice -n 10 python tools/precision_dev.py rotor-sweep
    python tools/precision_dev.py table campaigns/precision/dev.jsonl

``diagnose``: the nominal circle, figure-eight and minimum-snap flights of the benchmark (docs/benchmark.md) for the
tuned critics, with the precision switches (``exact_tilt``, ``drag_feedforward``, ``tilt_acceleration_feedforward``)
all off (the flight preset before them), one at a time, in pairs and all on, and with Eq. 18's learning frozen (every ``ACNFC.step`` with
``adapt=False``, on the interpreted path); 3-D RMSE in mm.

``dev``: each flyer on every (trajectory, cell) of the benchmark's development set (its default cells, plus
rotor-loss-30, payload-20g and delay-3, the delay-2 scenario with 3 periods), on the benchmark's own seeds
(``sims.experiments.runs.run_seed`` with campaign seed 0, 30 seed indices where a cell draws from the seed, one
flight where it does not), twice: "before" with the three switches off and "after" with them on. One flight row
per line (JSON), appended: an interrupted run resumes where it stopped. Never the test set (docs/testset.md).

``rotor-sweep``: the rotor-loss-30 cell's min-snap and figure-eight flights (seed 0) with 0.26-0.34 of rotor 1's
thrust lost at 2 s, the switches off and on; 3-D RMSE in m, "div" where the flight diverged.

``table``: the markdown tables of docs/robust.md's "Precision on the development set" from those rows.
"""

from __future__ import annotations

import argparse
import collections
import functools
import json
import math
import sys
import time
from dataclasses import replace
from pathlib import Path

SWITCHES = ("exact_tilt", "drag_feedforward", "tilt_acceleration_feedforward")
FLYERS = ("acnfc-fuzzy-flight", "acnfc-pd-flight", "acnfc-fuzzy-tuned", "acnfc-pd-tuned")
CELLS = ("nominal", "roll-moment", "delay-1", "delay-2", "delay-3", "noise", "noise-half", "lag-15ms", "lag-30ms",
         "gust-7.7", "gust-15", "mismatch+30", "mismatch-30", "all", "rotor-loss-30", "payload-20g")
TRAJECTORIES = ("spiral", "circle", "figure-eight", "min-snap")


def _with(config, **switches):
    """``config`` with the cascade's precision switches set (the flyer's preset otherwise)."""
    cascade = replace(config.controller.cascade, **switches)
    return replace(config, controller=replace(config.controller, cascade=cascade))


def _scenarios():
    from sims.experiments.benchmark import CELLS as REGISTRY, Benchmark

    bench = Benchmark(cells=tuple(REGISTRY[name] for name in CELLS if name != "delay-3"))
    scenarios = list(bench.scenarios())
    scenarios += [s.changed({"realism.control_delay": 3}, name=s.name.replace("delay-2", "delay-3"))
                  for s in bench.scenarios() if s.name.endswith("/delay-2")]
    return scenarios


def diagnose(args: argparse.Namespace) -> int:
    from sims.experiments.benchmark import CELLS as REGISTRY, BENCH_TRAJECTORIES, Benchmark
    from sims.flight.metrics import summary
    from sims.flight.run import run_flight

    off = dict.fromkeys(SWITCHES, False)  # the flight preset before the precision switches
    cases = [("none", off)] + [(name, off | {name: True}) for name in SWITCHES]
    cases += [(f"{a} + {b}", off | {a: True, b: True}) for i, a in enumerate(SWITCHES) for b in SWITCHES[i + 1:]]
    cases += [("all three", dict.fromkeys(SWITCHES, True))]
    trajectories = ("circle", "figure-eight", "min-snap")
    print("| flyer | switches on | learning | " + " | ".join(trajectories) + " |")
    print("|---|---|---|" + "---|" * len(trajectories))
    for flyer in args.flyers.split(","):
        for frozen in (False, True):
            for label, switches in cases if not frozen else (cases[0], cases[-1]):
                row = []
                for name in trajectories:
                    scenario = Benchmark().scenario(BENCH_TRAJECTORIES[name], REGISTRY["nominal"])
                    config = _with(scenario.config(flyer, 0), **switches)
                    with _frozen(frozen):
                        row.append(f"{summary(run_flight(config))['rmse_3d_m'] * 1000:.2f}")
                print(f"| {flyer} | {label} | {'frozen' if frozen else 'Eq. 18'} | " + " | ".join(row) + " |",
                      flush=True)
    return 0


class _frozen:
    """With ``on``: every ACNFC acts without learning (``adapt=False``) on the interpreted path."""

    def __init__(self, on: bool) -> None:
        self.on = on

    def __enter__(self) -> None:
        if self.on:
            from acnfc import controller
            from acnfc.kernels import fused

            self._saved = controller.ACNFC.step, fused.build
            step = controller.ACNFC.step
            controller.ACNFC.step = lambda loop, t, e, e_dot, adapt=True: step(loop, t, e, e_dot, False)
            fused.build = lambda cascade: None

    def __exit__(self, *exc: object) -> None:
        if self.on:
            from acnfc import controller
            from acnfc.kernels import fused

            controller.ACNFC.step, fused.build = self._saved


def done_keys(path: Path, fields: tuple[str, ...]) -> set[tuple]:
    """The ``fields`` of every row already in the appended JSON-lines file ``path`` (none if it does not exist):
    what a resumed run skips."""
    if not path.exists():
        return set()
    return {tuple(json.loads(line)[f] for f in fields) for line in path.read_text().splitlines()}


def dev(args: argparse.Namespace) -> int:
    from sims.experiments.runs import run_seed
    from sims.flight.metrics import summary
    from sims.flight.run import draws_from_seed, run_flight

    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    done = done_keys(out, ("tag", "flyer", "scenario", "index"))
    scenarios = _scenarios()
    began, flown = time.monotonic(), 0
    with out.open("a") as sink:
        for tag, switches in (("before", dict.fromkeys(SWITCHES, False)), ("after", dict.fromkeys(SWITCHES, True))):
            for flyer in args.flyers.split(","):
                for scenario in scenarios:
                    for index in range(args.seeds if draws_from_seed(scenario.flight) else 1):
                        if (tag, flyer, scenario.name, index) in done:
                            continue
                        seed = run_seed(0, index, scenario.name)
                        result = run_flight(_with(scenario.config(flyer, seed), **switches))
                        row = dict(tag=tag, flyer=flyer, scenario=scenario.name, index=index, seed=seed,
                                   status=result.outcome.value, rmse=summary(result)["rmse_3d_m"])
                        sink.write(json.dumps(row) + "\n")
                        sink.flush()
                        flown += 1
                print(f"{tag} {flyer}: {flown} flights flown, {time.monotonic() - began:.0f} s", flush=True)
    return 0


def rotor_sweep(args: argparse.Namespace) -> int:
    from sims.experiments.benchmark import CELLS as REGISTRY, BENCH_TRAJECTORIES, Benchmark
    from sims.flight.metrics import summary
    from sims.flight.run import run_flight

    shares = (0.26, 0.28, 0.29, 0.30, 0.31, 0.32, 0.34)
    print("| flyer | trajectory | switches | " + " | ".join(f"{share:.2f} lost" for share in shares) + " |")
    print("|---|---|---|" + "---|" * len(shares))
    for flyer in args.flyers.split(","):
        for name in ("min-snap", "figure-eight"):
            for label, on in (("off", False), ("on", True)):
                row = []
                for share in shares:
                    scenario = Benchmark().scenario(BENCH_TRAJECTORIES[name], REGISTRY["rotor-loss-30"]).changed(
                        {"faults.rotor.loss": (share, 0.0, 0.0, 0.0)})
                    result = run_flight(_with(scenario.config(flyer, 0), **dict.fromkeys(SWITCHES, on)))
                    row.append(f"{summary(result)['rmse_3d_m']:.2f}" + ("" if result.outcome.value == "completed"
                                                                         else " div"))
                print(f"| {flyer} | {name} | {label} | " + " | ".join(row) + " |", flush=True)
    return 0


def read_groups(path: Path) -> dict[tuple[str, str, str], list[dict]]:
    """The rows of a ``dev --out`` file, by (tag, flyer, scenario)."""
    groups: dict[tuple[str, str, str], list[dict]] = collections.defaultdict(list)
    for line in path.read_text().splitlines():
        row = json.loads(line)
        groups[(row["tag"], row["flyer"], row["scenario"])].append(row)
    return groups


def group_stat(groups: dict, tag: str, flyer: str, scenario: str) -> tuple[float, int, int] | None:
    """(median 3-D RMSE of the completed flights in mm, flights not completed, flights) of one group, or None."""
    import numpy as np

    rows = groups.get((tag, flyer, scenario))
    if not rows:
        return None
    completed = [r["rmse"] for r in rows if r["status"] == "completed"]
    return (float(np.median(completed)) * 1000 if completed else math.nan,
            sum(r["status"] != "completed" for r in rows), len(rows))


def stat_text(s: tuple[float, int, int] | None) -> str:
    """A ``group_stat`` as a table cell: the median in mm, and the flights not completed if any."""
    if s is None:
        return "-"
    return f"{s[0]:.2f}" + (f" ({s[1]}/{s[2]} div)" if s[1] else "")


def table(args: argparse.Namespace) -> int:
    import numpy as np

    path = Path(args.rows)
    if not path.is_file():
        print(f"precision_dev table: no such file {path}", file=sys.stderr)
        return 2
    groups = read_groups(path)
    stat, text = functools.partial(group_stat, groups), stat_text

    flyers = [f for f in FLYERS if any(k[1] == f for k in groups)]
    ratios = collections.defaultdict(list)
    print("| cell | trajectory | flights | " + " | ".join(f"{f.removeprefix('acnfc-')} before | after"
                                                      for f in flyers) + " |")
    print("|---|---|---|" + "---|---|" * len(flyers))
    for cell in CELLS:
        for trajectory in TRAJECTORIES:
            scenario = f"{trajectory}/{cell}"
            first = stat("before", flyers[0], scenario)
            if first is None:
                continue
            cells = []
            for flyer in flyers:
                before, after = stat("before", flyer, scenario), stat("after", flyer, scenario)
                cells += [text(before), text(after)]
                if before and after and not (math.isnan(before[0]) or math.isnan(after[0])):
                    ratios[(flyer, cell)].append(after[0] / before[0])
            print(f"| {cell} | {trajectory} | {first[2]} | " + " | ".join(cells) + " |")
    print()
    print("| cell | " + " | ".join(f.removeprefix("acnfc-") for f in flyers) + " |")
    print("|---|" + "---|" * len(flyers))
    for cell in CELLS:
        values = [ratios[(f, cell)] for f in flyers]
        if any(values):
            print(f"| {cell} | " + " | ".join(f"{math.exp(np.mean(np.log(v))):.3f}" if v else "-" for v in values)
                  + " |")
    for tag in ("before", "after"):
        diverged = sum(r["status"] != "completed" for k, rows in groups.items() if k[0] == tag for r in rows)
        total = sum(len(rows) for k, rows in groups.items() if k[0] == tag)
        print(f"\n{tag}: {diverged} of {total} flights did not complete")
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="tools/precision_dev.py", description=__doc__.split("\n\n")[0])
    commands = parser.add_subparsers(dest="command", required=True)
    d = commands.add_parser("diagnose", help="the nominal flights with each precision switch and learning frozen")
    d.add_argument("--flyers", default="acnfc-fuzzy-tuned,acnfc-pd-tuned", help="comma-separated ACNFC flyers")
    v = commands.add_parser("dev", help="before/after on the development set (JSON lines, resumable)")
    v.add_argument("--out", required=True, help="the rows' file (appended)")
    v.add_argument("--flyers", default=",".join(FLYERS), help="comma-separated ACNFC flyers")
    v.add_argument("--seeds", type=int, default=30, help="seed indices where a cell draws from the seed")
    r = commands.add_parser("rotor-sweep", help="rotor-loss flights over the lost share, switches off and on (RMSE m)")
    r.add_argument("--flyers", default="acnfc-fuzzy-tuned,acnfc-pd-tuned", help="comma-separated ACNFC flyers")
    t = commands.add_parser("table", help="markdown tables from the rows of dev")
    t.add_argument("rows", help="the rows' file written by dev")
    args = parser.parse_args(argv)
    if getattr(args, "seeds", 1) < 1:
        parser.error("--seeds must be >= 1")
    flyers = getattr(args, "flyers", "")
    bad = [f for f in flyers.split(",") if flyers and not f.startswith("acnfc-")]
    if bad:
        parser.error(f"only ACNFC flyers have the precision switches, got {', '.join(bad)}")
    return {"diagnose": diagnose, "dev": dev, "rotor-sweep": rotor_sweep, "table": table}[args.command](args)


if __name__ == "__main__":
    sys.exit(main())
