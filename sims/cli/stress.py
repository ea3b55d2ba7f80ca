"""Breaking points: how much of an effect each controller takes before it fails, by bisection over seeds.

    python -m sims.stress --effect payload                          # every controller on the circle, 10 seeds
    python -m sims.stress --effect delay --controllers pid,l1,indi --trajectories circle,figure-eight --seeds 20
    python -m sims.stress --effect rotor-fault --out stress/rotor --resume      # finish an interrupted run

Per controller and trajectory: the largest magnitude of the effect at which the controller still completes
(does not diverge on) at least 95 % of N seeds, found by bisection on the magnitude with the seeds fixed;
the resolution (the grid step of the search) is the effect's default or ``--resolution``. Each bisection
step is a campaign round on the local pool or Ray, journaled, so ``--resume`` replays the finished rounds
to the same decisions and flies only what is missing. docs/stress.md states the effects and the method.

Writes into ``--out``: ``breaking_points.md`` (also printed: the breaking point of every controller side
by side and the success rate of every tested magnitude), ``breaking_points.json``, ``success_rate.png``
(magnitude against success rate per controller, and the breaking points as bars), ``stress.json`` (the
definition ``--resume`` checks) and ``rounds/NN/`` (each round a campaign folder: runs.jsonl, runs.parquet).

Exit status: 0 done, 1 some flights raised (recorded as errors, counted as failures), 2 bad arguments
(nothing written), 130 interrupted (finished flights kept: rerun with --resume).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from sims.cli.common import (ArgumentParser, add_engine_arguments, check_engine_arguments, engine_duration,
                             engine_seed, engine_seeds, interrupted_line, positive_float, run_main,
                             stop_if_interrupted)
from sims.experiments import interrupts
from sims.experiments.scenarios import check_flyer
from sims.experiments.stress import (EFFECTS, StressSpec, check_folder, default_flyers, run_stress,
                                    split_flyer)
from sims.output.progress import RunProgress
from sims.trajectory import TRAJECTORIES

__all__ = ["build_parser", "main"]

DEFAULT_OUT = Path("stress")
_TRAJECTORIES = tuple(t for t in TRAJECTORIES if t != "waypoints")


def _names(kind: str, check):
    def parse(text: str) -> tuple[str, ...]:
        names = tuple(name.strip() for name in text.split(",") if name.strip())
        if not names:
            raise argparse.ArgumentTypeError(f"no {kind} given")
        for name in names:
            try:
                check(name)
            except ValueError as error:
                raise argparse.ArgumentTypeError(str(error)) from None
        return names
    return parse


def _flyer(name: str) -> None:
    split_flyer(name)
    if ":" in name:  # a user's controller: loaded and built now, as sims.fly does
        check_flyer(name)


def _trajectory(name: str) -> None:
    if name not in _TRAJECTORIES:
        raise ValueError(f"unknown trajectory {name!r}; choose from {', '.join(_TRAJECTORIES)}")


def build_parser() -> ArgumentParser:
    """The ``sims.stress`` argument parser."""
    effects = "; ".join(f"{e.name}: {e.meaning} ({e.low:g}..{e.high:g}"
                        + (f" {e.unit}" if e.unit else "") + f", resolution {e.resolution:g})"
                        for e in EFFECTS.values())
    parser = ArgumentParser(
        prog="python -m sims.stress",
        description="Breaking points: per controller and trajectory, the largest magnitude of an effect at which "
                    "the controller still completes >= 95 %% of N seeds (bisection, seeds fixed), on the campaign "
                    "engine (local pool or Ray, resumable).",
        epilog="Effects: " + effects.replace("%", "%%") + ". Exit status: 0 done, 1 some flights raised (counted as "
               "failures), 2 bad arguments (nothing written), 130 interrupted (rerun with --resume).")
    what = parser.add_argument_group("what to fly")
    what.add_argument("--effect", required=True, choices=list(EFFECTS), help="the effect whose magnitude is searched")
    what.add_argument("--controllers", type=_names("controller", _flyer), default=default_flyers(),
                      metavar="LIST", help="comma-separated (default: " + ",".join(default_flyers()) + ")")
    what.add_argument("--trajectories", type=_names("trajectory", _trajectory), default=("circle",), metavar="LIST",
                      help=f"comma-separated, from {', '.join(_TRAJECTORIES)} (default circle)")
    what.add_argument("--seeds", type=engine_seeds, default=10, metavar="N",
                      help="seeds per magnitude (default 10; 95 %% of 10 is all 10)")
    what.add_argument("--resolution", type=positive_float, metavar="STEP",
                      help="grid step of the bisection in the effect's unit (default: the effect's, see below)")
    what.add_argument("--duration", type=engine_duration, default=10.0, metavar="SECONDS",
                      help="flight time in s (default 10)")
    what.add_argument("--campaign-seed", type=engine_seed, default=0, metavar="N",
                      help="seed from which the seeds are derived (default 0)")
    # the stress test's rounds are bisection steps: no --retry-errors (a failed flight is a data point of the
    # search)
    out = add_engine_arguments(parser, noun="stress test", out_default=DEFAULT_OUT,
                               out_help=f"folder (default {DEFAULT_OUT}, created with its parents)",
                               retry_errors=False)
    out.add_argument("--no-figures", action="store_true", help="skip the figure")
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    argv = sys.argv[1:] if argv is None else list(argv)
    args = parser.parse_args(argv)
    check_engine_arguments(parser, args, figures=not args.no_figures,
                           figures_hint="the figure needs matplotlib: pip install -e '.[plots]', or pass --no-figures")
    stop_if_interrupted(parser.prog)
    try:
        spec = StressSpec(effect=args.effect, flyers=args.controllers, trajectories=args.trajectories,
                          seeds=args.seeds, resolution=args.resolution, duration=args.duration,
                          campaign_seed=args.campaign_seed)
        check_folder(args.out, spec, resume=args.resume, overwrite=args.overwrite)
    except ValueError as error:
        parser.error(str(error))
    bar = RunProgress("stress (this round)", quiet=args.quiet, unit="flights")

    def say(text: str) -> None:
        bar.restart()  # a round begins: its flights are counted from zero, and the bar must not cut its line
        if not args.quiet:
            print(text, file=sys.stderr, flush=True)

    with interrupts.guard():
        try:
            result = run_stress(spec, args.out, backend=args.backend, jobs=args.jobs, ray_address=args.ray_address,
                                resume=args.resume, overwrite=args.overwrite, figures=not args.no_figures,
                                progress=say, flight_progress=bar)
            interrupts.check()
        except KeyboardInterrupt as stop:
            bar.close()
            print(interrupted_line(parser.prog, stop, f"the finished flights are saved in {args.out / 'rounds'}",
                                   argv), file=sys.stderr)
            return interrupts.EXIT_STATUS
        except RuntimeError as error:  # Ray missing
            bar.close()
            print(f"{parser.prog}: error: {error}", file=sys.stderr)
            return 1
    bar.close()
    if not args.quiet:
        print((args.out / "breaking_points.md").read_text())
        print("wrote " + ", ".join(str(p) for p in result.files), file=sys.stderr)
    return 1 if any(row["status"] == "error" for row in result.rows) else 0


if __name__ == "__main__":
    run_main(main)
