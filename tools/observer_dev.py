"""tools/observer_dev.py: the ACNFC flight preset's disturbance observers, measured on the development set only.

    PYTHONPATH=$PWD nice -n 10 python tools/observer_dev.py sweep
    PYTHONPATH=$PWD nice -n 10 python tools/observer_dev.py axes
    PYTHONPATH=$PWD nice -n 10 python tools/observer_dev.py undelayed --seeds 8
    PYTHONPATH=$PWD nice -n 10 python tools/observer_dev.py dev --out docs/precision/observer-rows.jsonl
    python tools/observer_dev.py table docs/precision/observer-rows.jsonl

``sweep``: the observers' time constants (``CascadeOptions.acceleration_observer``, ``.moment_observer``) on the
circle and minimum-snap flights of the dev cells where a disturbance or a delay acts (seed index 0), the tuned
fuzzy critic; 3-D RMSE in mm, "div" where the flight diverged.

``axes``: why a faster moment observer diverges, on the same flights (interpreted cascade; nothing shipped
changes): the roll/pitch time constant (``moment_observer``) apart from the yaw one, and the yaw model with this
plant's rotor-inertia reaction -Jp Omega' (``acnfc.baselines.linear_hover.yaw_reaction_ratio``: 1.56 times the
Eq. 7 yaw moment in the period after a change, which the project's INDI models and Eq. 5 does not). Both are
patches of ``ACNFCCascade._observe`` / ``_remember`` in this tool only (``_axes``), not ``CascadeOptions`` fields.

``undelayed``: the flight preset's faster observers where the controls act without delay
(``undelayed_moment_observer``, ``undelayed_acceleration_observer``; acnfc/delay_test.py): every dev scenario of
``dev`` (seed indices 0..``--seeds``-1 where a cell draws from the seed), ``--flyers`` (default the tuned fuzzy
critic), with the two fields off ("without") and as the preset has them ("with"); per scenario the median and
worst 3-D RMSE (mm) and the flights lost, and the share of flights that kept the fast constants after the test's
window. Prints a markdown table.

``dev``: the tuned fuzzy critic (``acnfc-fuzzy-tuned``) on every (trajectory, cell) of the benchmark's development
set (its default cells, plus rotor-loss-30, payload-20g, payload-10g-off-centre and delay-3, the delay-2 scenario
with 3 periods; tools/precision_dev.py's scenarios), on the benchmark's own seeds (campaign seed 0, ``--seeds``
seed indices where a cell draws from the seed, one flight where it does not), twice: "before" with both observers
off (the flight preset before them), "after" as the flight preset has them; and ``--references`` (default
indi-tuned, l1-tuned) on the cells the committed leaderboard does not fly (rotor-loss-30, payload-20g,
payload-10g-off-centre, delay-3), for the best controller's value there. One row per line (JSON), appended: an
interrupted run resumes where it stopped. Never the test set (docs/testset.md).

``table``: the markdown table of docs/robust.md's "Disturbance observers on the development set" from those rows,
next to the best controller of docs/benchmark/leaderboard.md (30 seeds) or of the reference rows.
"""

from __future__ import annotations

import argparse
import collections
import functools
import json
import math
import re
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import precision_dev  # noqa: E402  (the sibling tool: its scenarios and its config helper)

OBSERVERS = ("acceleration_observer", "moment_observer")
FLYER = "acnfc-fuzzy-tuned"
EXTRA_CELLS = ("payload-10g-off-centre",)
CELLS = precision_dev.CELLS[:4] + ("delay-3",) + tuple(c for c in precision_dev.CELLS[4:] if c != "delay-3") + EXTRA_CELLS
NOT_ON_THE_LEADERBOARD = ("delay-3", "rotor-loss-30", "payload-20g", "payload-10g-off-centre")
LEADERBOARD = Path(__file__).resolve().parents[1] / "docs" / "benchmark" / "leaderboard.md"
SWEEP = ((0.2, 0.05), (0.1, 0.05), (0.1, 0.03), (0.1, 0.02), (0.05, 0.05), (0.05, 0.01), (0.1, 0.1), (None, 0.05),
         (0.1, None))


def _scenarios():
    from sims.experiments.benchmark import CELLS as REGISTRY, Benchmark

    scenarios = precision_dev._scenarios()
    bench = Benchmark(cells=tuple(REGISTRY[name] for name in EXTRA_CELLS))
    return scenarios + list(bench.scenarios())


def _observers(config, values):
    """``config`` with the two observers' time constants (None: off); the flyer's preset otherwise."""
    return precision_dev._with(config, **dict(zip(OBSERVERS, values)))


#: ``axes``' variants: (roll/pitch time constant, yaw time constant, yaw model with the rotor reaction).
AXES = ((0.05, 0.05, False), (0.03, 0.03, False), (0.02, 0.02, False), (0.01, 0.01, False), (0.05, 0.05, True),
        (0.01, 0.01, True), (0.04, 0.05, False), (0.035, 0.05, False), (0.03, 0.05, False), (0.02, 0.05, False),
        (0.01, 0.05, False))


class _axes:
    """With it, every ACNFC flies the interpreted cascade whose moment observer has its own yaw time constant
    ``yaw`` (s) and, with ``reaction``, Eq. 5's yaw model plus the rotor-inertia reaction -Jp (Omega[k-1] -
    Omega[k-2]) / T of the realised rotor speeds (the plant's, sims/plant/plant.py). It wraps the two methods:
    the yaw residual is recovered from the shipped update (d1 = d0 + b (raw - d0)), so the observer is not
    written a second time."""

    def __init__(self, yaw: float, reaction: bool) -> None:
        self.yaw, self.reaction = yaw, reaction

    def __enter__(self) -> None:
        import math as _math

        from acnfc import cascade
        from acnfc.kernels import fused

        self._saved = cascade.ACNFCCascade._observe, cascade.ACNFCCascade._remember, fused.build
        observe, remember = self._saved[:2]
        yaw, reaction = self.yaw, self.reaction

        def _remember(c, state, u1, u2, u3, u4):
            first = c._observed is None
            remember(c, state, u1, u2, u3, u4)
            realised = c._observed[9:13]
            squares = [max(0.0, sum(k * u for k, u in zip(row, realised))) for row in c._inv_rows]
            spin = sum(sign * _math.sqrt(sq) for sign, sq in zip(c.params.rotor_spin_signs, squares))
            c._axes_spin = (spin, 0.0 if first else c._axes_spin[0])

        def _observe(c, state):
            b, before = c._moment_gain, c._angular_disturbance
            observe(c, state)
            if b is None or c._observed is None:
                return
            dt, dr = c.control_period, before[2]
            raw_r = dr + (c._angular_disturbance[2] - dr) / b
            if reaction:
                spin, spin0 = c._axes_spin
                raw_r += c.params.rotor_inertia * (spin - spin0) / dt / c.params.inertia_z
            gain = dt / (yaw + dt)
            c._angular_disturbance = (*c._angular_disturbance[:2], dr + gain * (raw_r - dr))

        cascade.ACNFCCascade._observe, cascade.ACNFCCascade._remember = _observe, _remember
        fused.build = lambda c: None

    def __exit__(self, *exc: object) -> None:
        from acnfc import cascade
        from acnfc.kernels import fused

        cascade.ACNFCCascade._observe, cascade.ACNFCCascade._remember, fused.build = self._saved


def axes(args: argparse.Namespace) -> int:
    from sims.experiments.runs import run_seed
    from sims.flight.metrics import summary
    from sims.flight.run import run_flight

    cells = ("nominal", "mismatch+30", "mismatch-30", "payload-20g", "roll-moment", "gust-15", "noise", "delay-2",
             "delay-3", "lag-30ms", "rotor-loss-30")
    wanted = {f"{trajectory}/{cell}" for cell in cells for trajectory in ("circle", "min-snap")}
    scenarios = [s for s in _scenarios() if s.name in wanted]
    scenarios.sort(key=lambda s: (cells.index(s.name.split("/")[1]), s.name))
    print("| cell / trajectory | " + " | ".join(f"{rp} s, yaw {y} s" + (" + reaction" if r else "")
                                             for rp, y, r in AXES) + " |")
    print("|---|" + "---|" * len(AXES))
    for scenario in scenarios:
        row = []
        for rp, y, reaction in AXES:
            with _axes(y, reaction):
                result = run_flight(_observers(scenario.config(FLYER, run_seed(0, 0, scenario.name)), (0.1, rp)))
            row.append(f"{summary(result)['rmse_3d_m'] * 1000:.2f}" + ("" if result.outcome.value == "completed"
                                                                        else " div"))
        print(f"| {scenario.name} | " + " | ".join(row) + " |", flush=True)
    return 0


def sweep(args: argparse.Namespace) -> int:
    from sims.experiments.runs import run_seed
    from sims.flight.metrics import summary
    from sims.flight.run import run_flight

    cells = ("nominal", "mismatch+30", "mismatch-30", "payload-20g", "roll-moment", "gust-15", "noise", "delay-3",
             "lag-30ms", "rotor-loss-30")
    wanted = {f"{trajectory}/{cell}" for cell in cells for trajectory in ("circle", "min-snap")}
    scenarios = [s for s in _scenarios() if s.name in wanted]
    scenarios.sort(key=lambda s: (cells.index(s.name.split("/")[1]), s.name))
    print("| cell / trajectory | " + " | ".join(f"{a} s, {m} s" for a, m in SWEEP) + " |")
    print("|---|" + "---|" * len(SWEEP))
    for scenario in scenarios:
        row = []
        for values in SWEEP:
            result = run_flight(_observers(scenario.config(FLYER, run_seed(0, 0, scenario.name)), values))
            row.append(f"{summary(result)['rmse_3d_m'] * 1000:.2f}" + ("" if result.outcome.value == "completed"
                                                                        else " div"))
        print(f"| {scenario.name} | " + " | ".join(row) + " |", flush=True)
    return 0


def dev(args: argparse.Namespace) -> int:
    from acnfc.options import CascadeOptions
    from sims.experiments.runs import run_seed
    from sims.flight.metrics import summary
    from sims.flight.run import draws_from_seed, run_flight

    preset = CascadeOptions.flight()
    after = tuple(getattr(preset, name) for name in OBSERVERS)
    if after == (None, None):
        print("observer_dev: the flight preset has no observer on; nothing to compare", file=sys.stderr)
        return 2
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    done = precision_dev.done_keys(out, ("tag", "flyer", "scenario", "index"))
    scenarios = _scenarios()
    jobs = [("before", FLYER, (None, None)), ("after", FLYER, after)]
    jobs += [("reference", name, None) for name in args.references.split(",") if name]
    began, flown = time.monotonic(), 0
    with out.open("a") as sink:
        for tag, flyer, values in jobs:
            for scenario in scenarios:
                if tag == "reference" and scenario.name.split("/")[1] not in NOT_ON_THE_LEADERBOARD:
                    continue
                for index in range(args.seeds if draws_from_seed(scenario.flight) else 1):
                    if (tag, flyer, scenario.name, index) in done:
                        continue
                    seed = run_seed(0, index, scenario.name)
                    config = scenario.config(flyer, seed)
                    result = run_flight(_observers(config, values) if values is not None else config)
                    row = dict(tag=tag, flyer=flyer, scenario=scenario.name, index=index, seed=seed,
                               observers=values, status=result.outcome.value, rmse=summary(result)["rmse_3d_m"])
                    sink.write(json.dumps(row) + "\n")
                    sink.flush()
                    flown += 1
            print(f"{tag} {flyer}: {flown} flights flown, {time.monotonic() - began:.0f} s", flush=True)
    return 0


UNDELAYED = ("undelayed_moment_observer", "undelayed_acceleration_observer")


def _undelayed_flight(job: tuple) -> dict:
    flyer, name, index, variant = job
    from acnfc import cascade as cascade_module
    from sims.experiments.runs import run_seed
    from sims.flight.metrics import summary
    from sims.flight.run import run_flight

    scenario = _scenario_named(name)
    config = scenario.config(flyer, run_seed(0, index, scenario.name))
    if variant == "without":
        config = precision_dev._with(config, **dict.fromkeys(UNDELAYED))
    kept = []  # whether each cascade built for this flight kept the fast constants (read after the flight)
    built = cascade_module.ACNFCCascade.__init__

    def remember(self, *args, **kwargs):
        built(self, *args, **kwargs)
        kept.append(self)
    cascade_module.ACNFCCascade.__init__ = remember
    try:
        result = run_flight(config)
    finally:
        cascade_module.ACNFCCascade.__init__ = built
    fast = bool(kept) and all(c.observers_undelayed for c in kept)
    return dict(flyer=flyer, scenario=name, index=index, variant=variant, status=result.outcome.value,
                rmse_mm=summary(result)["rmse_3d_m"] * 1000.0, fast=fast)


@functools.lru_cache(maxsize=1)
def _scenarios_by_name() -> dict:
    return {s.name: s for s in _scenarios()}


def _scenario_named(name: str):
    return _scenarios_by_name()[name]


def undelayed(args: argparse.Namespace) -> int:
    from concurrent.futures import ProcessPoolExecutor
    import statistics

    from sims.flight.run import draws_from_seed

    flyers = [f for f in args.flyers.split(",") if f]
    jobs = [(flyer, s.name, index, variant) for flyer in flyers for s in _scenarios()
            for index in range(args.seeds if draws_from_seed(s.flight) else 1) for variant in ("without", "with")]
    rows: dict[tuple[str, str, str], list[dict]] = collections.defaultdict(list)
    with ProcessPoolExecutor(args.jobs) as pool:
        for k, row in enumerate(pool.map(_undelayed_flight, jobs, chunksize=8), 1):
            rows[(row["flyer"], row["scenario"], row["variant"])].append(row)
            if k % 200 == 0 or k == len(jobs):
                print(f"{k}/{len(jobs)} flights", file=sys.stderr, flush=True)

    def cell(group: list[dict]) -> str:
        done = [r["rmse_mm"] for r in group if r["status"] == "completed"]
        lost = len(group) - len(done)
        text = f"{statistics.median(done):.2f} / {max(done):.2f}" if done else "-"
        return text + (f" ({lost} lost)" if lost else "")
    print("| flyer | scenario | flights | without: median / worst (mm) | with | with / without (median) | kept fast |")
    print("|---|---|---|---|---|---|---|")
    for flyer in flyers:
        for s in _scenarios():
            a, b = rows[(flyer, s.name, "without")], rows[(flyer, s.name, "with")]
            da = [r["rmse_mm"] for r in a if r["status"] == "completed"]
            db = [r["rmse_mm"] for r in b if r["status"] == "completed"]
            ratio = f"{statistics.median(db) / statistics.median(da):.2f}" if da and db else "-"
            print(f"| {flyer} | {s.name} | {len(a)} | {cell(a)} | {cell(b)} | {ratio} | "
                  f"{sum(r['fast'] for r in b)}/{len(b)} |")
    return 0


def _leaderboard_best() -> dict[tuple[str, str], tuple[str, float]]:
    """(cell, trajectory) -> (best controller, its median 3-D RMSE in m) from the leaderboard's best table."""
    text = LEADERBOARD.read_text()
    section = text.split("## The best controller per trajectory and cell", 1)[1].split("\n## ", 1)[0]
    best = {}
    header = None
    for line in section.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if line.startswith("| cell |"):
            header = cells[1:]
        elif header and line.startswith("| ") and not line.startswith("|---"):
            for trajectory, entry in zip(header, cells[1:]):
                match = re.fullmatch(r"(\S+) ([0-9.]+)", entry)
                if match:
                    best[(cells[0], trajectory)] = (match.group(1), float(match.group(2)))
    return best


def table(args: argparse.Namespace) -> int:
    path = Path(args.rows)
    if not path.is_file():
        print(f"observer_dev table: no such file {path}", file=sys.stderr)
        return 2
    groups = precision_dev.read_groups(path)
    stat, text = functools.partial(precision_dev.group_stat, groups), precision_dev.stat_text

    board = _leaderboard_best()
    references = sorted({k[1] for k in groups if k[0] == "reference"})
    print("| cell | trajectory | flights | before | after | after / before | best (source) | best, mm | "
          "after / best |")
    print("|---|---|---|---|---|---|---|---|---|")
    totals = collections.Counter()
    for cell in CELLS:
        for trajectory in precision_dev.TRAJECTORIES:
            scenario = f"{trajectory}/{cell}"
            before, after = stat("before", FLYER, scenario), stat("after", FLYER, scenario)
            if before is None or after is None:
                continue
            totals["before div"] += before[1]
            totals["after div"] += after[1]
            totals["flights"] += before[2]
            if (cell, trajectory) in board:
                name, value = board[(cell, trajectory)]
                source, best = f"{name} (leaderboard)", value * 1000
            else:
                candidates = [(stat("reference", r, scenario), r) for r in references]
                candidates = [(s[0], r) for s, r in candidates if s is not None and s[1] == 0]
                if candidates:
                    best, name = min(candidates)
                    source = f"{name} (flown here)"
                else:
                    source, best = "-", math.nan
            gain = after[0] / before[0] if before[0] == before[0] and after[0] == after[0] else math.nan
            ratio = after[0] / best if best == best else math.nan
            print(f"| {cell} | {trajectory} | {before[2]} | {text(before)} | {text(after)} | {gain:.3f} | {source} | "
                  f"{best:.2f} | {ratio:.2f} |")
    print(f"\n{totals['flights']} flights per column; did not complete: before {totals['before div']}, "
          f"after {totals['after div']}")
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="tools/observer_dev.py", description=__doc__.split("\n\n")[0])
    commands = parser.add_subparsers(dest="command", required=True)
    commands.add_parser("sweep", help="the observers' time constants on the disturbed and delayed dev cells")
    commands.add_parser("axes", help="the moment observer's roll/pitch and yaw time constants apart, and the yaw "
                                     "model with the rotor reaction, on the same cells")
    v = commands.add_parser("dev", help="before/after on the development set (JSON lines, resumable)")
    v.add_argument("--out", required=True, help="the rows' file (appended)")
    v.add_argument("--seeds", type=int, default=30, help="seed indices where a cell draws from the seed")
    v.add_argument("--references", default="indi-tuned,l1-tuned",
                   help="comma-separated flyers flown on the cells the leaderboard lacks (empty: none)")
    u = commands.add_parser("undelayed", help="the faster observers without delay, with and without, on every "
                                              "dev scenario")
    u.add_argument("--seeds", type=int, default=8, help="seed indices where a cell draws from the seed")
    u.add_argument("--flyers", default=FLYER, help="comma-separated flyers (default acnfc-fuzzy-tuned)")
    u.add_argument("--jobs", type=int, default=2, help="processes")
    t = commands.add_parser("table", help="the markdown table from the rows of dev")
    t.add_argument("rows", help="the rows' file written by dev")
    args = parser.parse_args(argv)
    if getattr(args, "seeds", 1) < 1:
        parser.error("--seeds must be >= 1")
    return {"sweep": sweep, "axes": axes, "undelayed": undelayed, "dev": dev, "table": table}[args.command](args)


if __name__ == "__main__":
    sys.exit(main())
