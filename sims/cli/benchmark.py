"""The benchmark that ranks controllers: every controller x trajectories x effect cells x seeds, one leaderboard.

    python -m sims.benchmark --quick                       # a first look: 3 seeds of 5 s, one cell of each kind
    python -m sims.benchmark                               # the full default (>= 30 seeds per cell)
    python -m sims.benchmark --out docs/benchmark          # the committed run
    python -m sims.benchmark --controllers geometric-instant,acnfc-fuzzy --cells nominal,delay-2 --seeds 50
    python -m sims.benchmark --cells my-cells.toml --trajectories circle
    python -m sims.benchmark --resume                      # finish an interrupted benchmark
    python -m sims.benchmark --set test --out docs/benchmark-test   # the sealed test set: the headline run only

Scenario ``<trajectory>/<cell>`` is the plain flight on that trajectory (no disturbance: the paper's Table 9
roll-moment noise is the ``roll-moment`` cell), started at rest, with the cell's settings; every controller
flies it on the same seeds. The
flights run on the campaign engine (``sims.campaign``: local process pool or Ray, fsync'ed journal,
``--resume``, ``runs.parquet``). The output folder holds, besides the campaign's files:

* ``leaderboard.md``: per controller its divergence rate with the Wilson 95 % upper bound and its rank;
  the best controller of each (trajectory, cell) and every controller's RMSE ratio to it; who has reference
  feed-forward; median and 90th-percentile 3-D RMSE per trajectory and cell; the command that regenerates it;
* ``heatmap.png``: controller x cell, median RMSE ratio to the best controller and divergence rate;
* ``benchmark.json``: the benchmark's definition (cells' settings, durations, seeds).

All of them are computed from the stored rows alone, so a resumed benchmark writes the same leaderboard.
docs/benchmark.md: what is flown, the statistics, the ranking rule, timings.

``--set dev`` (the default) flies the development set, free for design and tuning; ``--set test`` the sealed
test set of ``sims/experiments/testset.toml`` (docs/testset.md): its digest checked first, its trajectories,
cells and seeds fixed (only ``--controllers`` and the engine's flags apply), the run recorded in the ledger
``docs/benchmark/test-runs.json`` before its first flight. A folder of one set is refused to the other.

Exit status: 0 every flight recorded, 1 some flights raised (recorded with their error), 2 bad input (nothing
written), 130 interrupted (finished flights kept; rerun with --resume).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from sims.cli.common import (ArgumentParser, add_engine_arguments, check_engine_arguments, check_output_folder,
                             engine_duration, engine_seed, engine_seeds, interrupted_line, run_main,
                             stop_if_interrupted)
from sims.experiments import interrupts
from sims.experiments.benchmark import (BENCH_TRAJECTORIES, BENCHMARK_OUTPUTS, CELLS, DEFAULT_CELLS,
                                       DEFAULT_CONTROLLERS, DEFAULT_TRAJECTORIES, LEADERBOARD, HEATMAP,
                                       QUICK_DURATION_S, QUICK_SEEDS,
                                       Benchmark, Cell, load_cells, run_benchmark)
from sims.experiments import benchsets
from sims.experiments.cells import REGISTRY, cells_named
from sims.experiments.scenarios import check_flyer
from sims.experiments.store import CampaignStore, journal_rows
from sims.output.progress import RunProgress
from sims.config.tree import FlightConfig

__all__ = ["DEFAULT_OUT", "QUICK_OUT", "build_parser", "main"]

DEFAULT_OUT, QUICK_OUT = Path("campaigns/benchmark"), Path("campaigns/benchmark-quick")
TEST_OUT = Path("campaigns/benchmark-test")
#: What the sealed test set fixes: these flags are refused with --set test.
_SEALED = ("trajectories", "cells", "seeds", "campaign_seed", "duration", "quick", "vehicle")


def _names(text: str) -> tuple[str, ...]:
    names = tuple(name.strip() for name in text.split(",") if name.strip())
    if not names:
        raise argparse.ArgumentTypeError("empty list")
    return names


def build_parser() -> ArgumentParser:
    """The ``sims.benchmark`` argument parser."""
    parser = ArgumentParser(
        prog="python -m sims.benchmark",
        description="Rank controllers: fly every controller on trajectories x effect cells (delay, sensor noise, "
                    "rotor lag, gusts, model mismatch, all combined) x seeds, and write a leaderboard (divergence "
                    "rates with Wilson bounds, median and 90th-percentile 3-D RMSE, rank), a heat map and the "
                    "Parquet table.",
        epilog="Exit status: 0 every flight recorded, 1 some flights raised, 2 bad input (nothing written), "
               "130 interrupted (rerun with --resume). Trajectories: " + ", ".join(BENCH_TRAJECTORIES)
               + ". Cells: " + ", ".join(CELLS) + " (see --list), or any other of docs/cells.md.")
    what = parser.add_argument_group("what to fly")
    what.add_argument("--set", choices=benchsets.SETS, default=benchsets.DEV, dest="bench_set",
                      help="dev: the development set, free for design and tuning (default); test: the sealed test "
                           "set (docs/testset.md), for the headline run only, recorded in "
                           "docs/benchmark/test-runs.json")
    what.add_argument("--controllers", type=_names, metavar="LIST",
                      help=f"comma-separated flyers (default: {','.join(DEFAULT_CONTROLLERS)}); also "
                           f"geometric (= geometric-delay), acnfc-<critic>-<variant>")
    what.add_argument("--trajectories", type=_names, metavar="LIST",
                      help=f"comma-separated, from {', '.join(BENCH_TRAJECTORIES)} (default "
                           f"{','.join(DEFAULT_TRAJECTORIES)})")
    what.add_argument("--cells", metavar="LIST|FILE.toml",
                      help="comma-separated cell names (default: the default matrix's cells; any cell of the registry, "
                           "docs/cells.md), or a TOML file of [[cell]] tables (docs/benchmark.md)")
    what.add_argument("--seeds", type=engine_seeds, metavar="N", help="seeds per controller, trajectory and cell "
                                                                      f"(default 30; {QUICK_SEEDS} with --quick)")
    what.add_argument("--campaign-seed", type=engine_seed, metavar="N",
                      help="seed every flight's seed is derived from (default 0)")
    what.add_argument("--duration", type=engine_duration, metavar="SECONDS",
                      help=f"flight time of every trajectory in s (default: each trajectory's; "
                           f"{QUICK_DURATION_S:g} with --quick)")
    what.add_argument("--quick", action="store_true",
                      help="a first look: every controller, trajectories circle and min-snap, the first cell of "
                           f"each kind, {QUICK_SEEDS} seeds of {QUICK_DURATION_S:g} s (default out {QUICK_OUT})")
    what.add_argument("--vehicle", metavar="NAME|FILE.toml",
                      help=FlightConfig.__dataclass_fields__["vehicle"].metadata["help"] + " (default paper)")
    what.add_argument("--list", action="store_true", help="print the trajectories and cells and exit")
    out = add_engine_arguments(parser, noun="benchmark", out_default=None,
                               out_help=f"benchmark folder (default {DEFAULT_OUT}, {QUICK_OUT} with --quick)")
    out.add_argument("--no-figure", action="store_true", help="skip the heat map (no matplotlib needed)")
    return parser


def _benchmark(args: argparse.Namespace) -> Benchmark:
    """The benchmark the arguments ask for; ValueError naming what is wrong."""
    base = Benchmark.quick() if args.quick else Benchmark()
    changes: dict = {"seed": args.campaign_seed if args.campaign_seed is not None else 0}
    if args.controllers is not None:
        for name in args.controllers:
            check_flyer(name)
        changes["controllers"] = args.controllers
    if args.trajectories is not None:
        unknown = [name for name in args.trajectories if name not in BENCH_TRAJECTORIES]
        if unknown:
            raise ValueError(f"unknown trajectory {', '.join(map(repr, unknown))}; choose from "
                             f"{', '.join(BENCH_TRAJECTORIES)}")
        changes["trajectories"] = tuple(BENCH_TRAJECTORIES[name] for name in args.trajectories)
    if args.cells is not None:
        changes["cells"], changes["cells_file"] = _cells(args.cells)
    if args.seeds is not None:
        changes["seeds"] = args.seeds
    if args.duration is not None:
        changes["duration"] = args.duration
    if args.vehicle is not None:
        changes["vehicle"] = args.vehicle
    values = {name: getattr(base, name) for name in ("controllers", "trajectories", "cells", "seeds", "seed",
                                                    "duration", "cells_file", "vehicle")}
    return Benchmark(**(values | changes))


def _test_benchmark(args: argparse.Namespace) -> tuple[benchsets.BenchSet, Benchmark]:
    """The sealed test set (its digest checked) and the benchmark flying it; ValueError naming what is wrong."""
    given = [f"--{name.replace('_', '-')}" for name in _SEALED
             if getattr(args, name) is not None and getattr(args, name) is not False]
    if given:
        raise ValueError(f"the test set is sealed: {', '.join(given)} cannot change it (only --controllers and "
                         f"the engine's flags apply with --set test)")
    test_set = benchsets.read_test_set()
    if args.controllers is not None:
        for name in args.controllers:
            check_flyer(name)
    return test_set, test_set.benchmark(args.controllers if args.controllers is not None else DEFAULT_CONTROLLERS)


def _test_command(benchmark: Benchmark, out: Path) -> str:
    """The command that flies the test set into ``out`` again."""
    words = ["python", "-m", "sims.benchmark", "--set", "test"]
    if benchmark.controllers != DEFAULT_CONTROLLERS:
        words += ["--controllers", ",".join(benchmark.controllers)]
    return " ".join(words + ["--out", str(out)])


def _cells(text: str) -> tuple[tuple[Cell, ...], str | None]:
    path = Path(text)
    if text.endswith(".toml") or path.is_file():
        return load_cells(path), text
    names = _names(text)
    unknown = [name for name in names if name not in REGISTRY]
    if unknown:
        raise ValueError(f"unknown cell {', '.join(map(repr, unknown))}; choose from {', '.join(CELLS)}, any other "
                         f"cell of docs/cells.md, or give a FILE.toml")
    return cells_named(names), None


def main(argv: list[str] | None = None) -> int:
    """Runs the command; returns the exit status."""
    from sims.plant import QuadrotorPlant

    parser = build_parser()
    argv = sys.argv[1:] if argv is None else list(argv)
    args = parser.parse_args(argv)
    if args.list and args.bench_set == benchsets.TEST:
        try:
            test_set = benchsets.read_test_set()
        except ValueError as error:
            parser.error(str(error))
        for t in test_set.trajectories:
            print(f"trajectory   {t.name:20s} {t.duration:4g} s  {t.description}")
        for c in test_set.cells:
            print(f"cell         {c.name:20s} {c.kind:11s} {c.description}")
        print(f"(the sealed test set, digest {test_set.digest[:12]}...; {benchsets.ledger_line()})")
        return 0
    if args.list:
        for t in BENCH_TRAJECTORIES.values():
            mark = "*" if t.name in DEFAULT_TRAJECTORIES else " "
            print(f"trajectory {mark} {t.name:14s} {t.duration:4g} s  {t.description}")
        for c in CELLS.values():
            mark = "*" if c.name in DEFAULT_CELLS else " "
            print(f"cell       {mark} {c.name:14s} {c.kind:9s} {c.description}")
        print("(* : in the default benchmark; --cells also takes any other cell of docs/cells.md)")
        return 0
    check_engine_arguments(parser, args, figures=not args.no_figure,
                           figures_hint="the heat map needs matplotlib: pip install -e '.[plots]', or pass --no-figure")
    stop_if_interrupted(parser.prog)
    test = args.bench_set == benchsets.TEST
    out = args.out if args.out is not None else (TEST_OUT if test else QUICK_OUT if args.quick else DEFAULT_OUT)
    try:
        # The test set's digest is checked before anything else is read or written.
        test_set, benchmark = _test_benchmark(args) if test else (benchsets.development_set(), _benchmark(args))
        if not test:
            benchsets.check_development(benchmark)
        campaign = benchmark.campaign()
        for scenario in campaign.scenarios:  # settings a plant refuses (a lag shorter than the timestep, ...)
            QuadrotorPlant(vehicle=scenario.flight.vehicle_spec, options=scenario.flight.plant)
        check_output_folder(parser, BENCHMARK_OUTPUTS, out, resume=args.resume, overwrite=args.overwrite)
        benchsets.check_folder(out, args.bench_set)
        # Opened once to check the folder before anything is flown: a --resume of a different benchmark, or of
        # fewer seeds, is refused here (and --overwrite removes the old results' files, only those).
        CampaignStore(out, campaign, resume=args.resume, overwrite=args.overwrite,
                      outputs=BENCHMARK_OUTPUTS).close()
    except (ValueError, OSError) as error:
        parser.error(str(error))

    # A resume is not counted again only where it continues test flights already in the folder: --resume on a
    # fresh folder is a new run of the test set.
    continued = args.resume and journal_rows(out) > 0
    benchsets.mark_folder(out, test_set)
    ledger = (benchsets.record_test_run(test_set, out=out, controllers=benchmark.controllers,
                                        flights=len(campaign.specs()), resume=continued) if test else None)
    bar = RunProgress("benchmark", quiet=args.quiet, unit="flights")
    with interrupts.guard():
        try:
            result = run_benchmark(benchmark, out, backend=args.backend, jobs=args.jobs,
                                   ray_address=args.ray_address, resume=True, retry_errors=args.retry_errors,
                                   figure=not args.no_figure, progress=bar,
                                   command=_test_command(benchmark, out) if test else None,
                                   preamble=(benchsets.ledger_line(),), held_out=test)
            interrupts.check()
        except KeyboardInterrupt as stop:
            bar.close()
            if ledger is not None:
                benchsets.finish_test_run(ledger, "interrupted", flown=journal_rows(out))
            print(interrupted_line(parser.prog, stop, f"{journal_rows(out)} of {len(campaign.specs())} flights are "
                                   f"saved in {out / CampaignStore.JOURNAL}", argv), file=sys.stderr)
            return interrupts.EXIT_STATUS
        finally:
            bar.close()
    if not args.quiet:
        width = max(len(s.controller) for s in result.board.controllers)
        print(f"{'rank':>4s}  {'controller':{width}s}  {'diverged':>12s}  {'Wilson 95% upper':>16s}  score")
        for s in result.board.controllers:
            print(f"{s.rank:4d}  {s.controller:{width}s}  {s.diverged:5d}/{s.runs - s.errors:<6d}  "
                  f"{100 * s.wilson_upper:15.1f}%  {s.score:.3g}")
        print(f"\n{result.flown} flights flown in {result.wall_s:.1f} s; {result.board.recorded} of "
              f"{result.board.expected} recorded")
        print(f"leaderboard: {out / LEADERBOARD}   table: {out / CampaignStore.TABLE}"
              + ("" if args.no_figure else f"   heat map: {out / HEATMAP}"))
    if ledger is not None:
        benchsets.finish_test_run(ledger, "errors" if result.errors else "completed", flown=result.flown)
    return 1 if result.errors else 0


if __name__ == "__main__":
    run_main(main)
