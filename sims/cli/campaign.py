"""Robustness campaigns: N seeds x scenarios x controllers, in parallel, resumable, summarised with intervals.

    python -m sims.campaign --runs 100                       # the paper's disturbed spiral, fuzzy vs PD critics
    python -m sims.campaign --runs 30 --scenario delay --scenario sensor-noise --controllers acnfc-fuzzy,pid
    python -m sims.campaign --scenarios grid.toml --backend ray --ray-address auto
    python -m sims.campaign --out campaigns/campaign --resume   # finish an interrupted campaign

One paper run says little; this command flies each (scenario, controller) on many seeds and reports
distributions: per-axis RMSE mean, standard deviation and 95 % confidence interval, divergence rates, and
the paired comparison of fuzzy against PD critics on the same seeds, which answers the question the paper
asked with one seed. docs/campaign.md has the measured answer and how long it takes.

The campaign folder (``--out``) holds:

* ``runs.jsonl``: the journal. One JSON line per finished run, with its CRC-32, appended and fsync'ed as each
  run ends, so a Ctrl-C, a SIGKILL or a dead worker loses no finished run; ``--resume`` skips what is in it
  (a damaged line is reported by its number and only its run flown again).
* ``runs.parquet``: every run's metrics and scenario settings as one table (rebuilt from the journal at
  the end of each invocation; rows sorted by scenario, controller, seed index).
* ``summary.md`` (also printed) and ``figures/*.png`` (RMSE distributions, paired differences).
* ``campaign.json``: the campaign's definition; ``--resume`` refuses a different one, or fewer ``--runs``.
* ``.acnfc-outputs.json``: the files this command wrote (``sims.output.policy``): all ``--overwrite`` removes.

Seeding: run i of scenario S flies seed ``run_seed(campaign_seed, i, S)``, the same for every controller
(so critics are compared on the same noise), derived with ``numpy.random.SeedSequence``; nothing depends
on which worker or backend flies it, so every backend writes the same metrics.

Exit status: 0 every run recorded, 1 some runs raised (recorded with their error), 2 bad arguments,
130 interrupted (finished runs are kept; rerun with --resume).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from sims.cli.common import (ArgumentParser, add_engine_arguments, check_engine_arguments, check_output_folder,
                             engine_duration, engine_seed, engine_seeds, interrupted_line, run_main,
                             stop_if_interrupted)
from sims.experiments import interrupts
from sims.experiments.driver import CampaignResult, run_campaign
from sims.experiments.execution import execute
from sims.experiments.figures import write_figures
from sims.experiments.runs import AXES, RESULT_COLUMNS, Campaign, RunSpec, error_row, fly_run, run_seed
from sims.experiments.scenarios import (FLYERS, FUZZY, PD, PRESETS, ScenarioSpec, check_flyer, load_scenarios,
                                       parse_flyer)
from sims.experiments.statistics import Interval
from sims.experiments.summary import ComparisonStats, GroupStats, Summary, summarise, summary_markdown, summary_text
from sims.experiments.store import CAMPAIGN_OUTPUTS, CampaignStore, journal_rows
from sims.plant import QuadrotorPlant
from sims.output.progress import RunProgress

#: The CLI, and the library names of sims.experiments that ``from sims.cli.campaign import ...`` has always given.
__all__ = [
    "AXES", "FLYERS", "FUZZY", "PD", "PRESETS", "RESULT_COLUMNS", "Campaign", "CampaignResult", "CampaignStore",
    "ComparisonStats", "GroupStats", "Interval", "RunSpec", "ScenarioSpec", "Summary", "build_parser", "error_row",
    "execute", "fly_run", "journal_rows", "load_scenarios", "main", "parse_flyer", "run_campaign", "run_seed",
    "summarise", "summary_markdown", "summary_text", "write_figures",
]


DEFAULT_OUT = Path("campaigns/campaign")

def build_parser() -> ArgumentParser:
    """The ``sims.campaign`` argument parser."""
    parser = ArgumentParser(
        prog="python -m sims.campaign",
        description="Monte Carlo robustness campaign: fly N seeds x scenarios x controllers on the spiral, in "
                    "parallel, and summarise RMSE distributions, divergence rates and the paired fuzzy-vs-PD "
                    "critic comparison with 95 % confidence intervals.",
        epilog="Exit status: 0 every run recorded, 1 some runs raised (recorded with their error), 2 bad arguments, "
               "130 interrupted (finished runs kept: rerun with --resume). Scenarios: "
               + ", ".join(PRESETS) + " (see --list-scenarios).")
    what = parser.add_argument_group("what to fly")
    what.add_argument("--runs", type=engine_seeds, default=100,
                      metavar="N",
                      help="seeds per scenario and controller (default 100)")
    what.add_argument("--scenario", action="append", choices=list(PRESETS), metavar="NAME",
                      help="a built-in scenario; repeat for several (default: paper-disturbed unless --scenarios "
                           "is given). Choices: " + ", ".join(PRESETS))
    what.add_argument("--scenarios", type=Path, metavar="FILE.toml",
                      help="more scenarios from a TOML file of [[scenario]] and [[grid]] tables (docs/campaign.md)")
    what.add_argument("--controllers", type=_flyers, default=(FUZZY, PD), metavar="LIST",
                      help=f"comma-separated, from {', '.join(FLYERS)} (default acnfc-fuzzy,acnfc-pd)")
    what.add_argument("--duration", type=engine_duration,
                      metavar="SECONDS",
                      help="flight time of every scenario in s (default: each scenario's, 40 for the presets)")
    what.add_argument("--campaign-seed", type=engine_seed, default=0,
                      metavar="N",
                      help="seed from which every run's seed is derived (default 0)")
    what.add_argument("--list-scenarios", action="store_true", help="print the built-in scenarios and exit")
    out = add_engine_arguments(parser, noun="campaign", out_default=DEFAULT_OUT,
                               out_help=f"campaign folder (default {DEFAULT_OUT}, created with its parent)")
    out.add_argument("--no-figures", action="store_true", help="skip the figures (no matplotlib needed)")
    return parser


def _flyers(text: str) -> tuple[str, ...]:
    names = tuple(name.strip() for name in text.split(",") if name.strip())
    if not names:
        raise argparse.ArgumentTypeError("no controller given")
    for name in names:
        try:
            check_flyer(name)
        except ValueError as error:
            raise argparse.ArgumentTypeError(str(error)) from None
    return names


def _campaign(args: argparse.Namespace) -> Campaign:
    scenarios = [PRESETS[name] for name in (args.scenario or ([] if args.scenarios else ["paper-disturbed"]))]
    if args.scenarios is not None:
        scenarios += load_scenarios(args.scenarios)
    if args.duration is not None:
        scenarios = [s.changed({"duration": args.duration}) for s in scenarios]
    campaign = Campaign(tuple(scenarios), args.controllers, runs=args.runs, seed=args.campaign_seed)
    for scenario in campaign.scenarios:  # settings a plant refuses (a lag shorter than the timestep, ...)
        flight = scenario.config(FUZZY, 0)
        QuadrotorPlant(vehicle=flight.vehicle_spec, options=flight.plant)
    return campaign


def main(argv: list[str] | None = None) -> int:
    """Runs the command; returns the exit status."""
    parser = build_parser()
    argv = sys.argv[1:] if argv is None else list(argv)
    args = parser.parse_args(argv)
    if args.list_scenarios:
        for name, spec in PRESETS.items():
            settings = ", ".join(f"{k}={v}" for k, v in spec.settings().items()) or "the paper's Table 9 case"
            print(f"{name:16s} {settings}")
        return 0
    check_engine_arguments(parser, args, figures=not args.no_figures,
                           figures_hint="figures need matplotlib: pip install -e '.[plots]', or pass --no-figures")
    stop_if_interrupted(parser.prog)
    try:
        campaign = _campaign(args)
        check_output_folder(parser, CAMPAIGN_OUTPUTS, args.out, resume=args.resume, overwrite=args.overwrite)
        # Opened once to check the folder before anything is flown: a --resume of a different campaign, or of
        # fewer runs, is refused here (and --overwrite removes the old results' files, only those).
        CampaignStore(args.out, campaign, resume=args.resume, overwrite=args.overwrite).close()
    except (ValueError, OSError) as error:
        parser.error(str(error))

    bar = RunProgress("campaign", quiet=args.quiet)
    with interrupts.guard():
        try:
            result = run_campaign(campaign, args.out, backend=args.backend, jobs=args.jobs,
                                  ray_address=args.ray_address, resume=True, retry_errors=args.retry_errors,
                                  figures=not args.no_figures, progress=bar)
            interrupts.check()
        except KeyboardInterrupt as stop:
            bar.close()
            print(interrupted_line(parser.prog, stop, f"{journal_rows(args.out)} of {len(campaign.specs())} runs are "
                                   f"saved in {args.out / CampaignStore.JOURNAL}", argv), file=sys.stderr)
            return interrupts.EXIT_STATUS
        finally:
            bar.close()
    if not args.quiet:
        print(summary_text(result.summary))
        where = f"{args.jobs} local processes" if args.backend == "local" else (
            f"Ray at {args.ray_address}" if args.ray_address else f"a local Ray instance of {args.jobs} CPUs")
        print(f"\n{result.flown} runs flown in {result.wall_s:.1f} s on {where}; {len(result.rows)} recorded")
        print(f"table: {args.out / CampaignStore.TABLE}   summary: {args.out / CampaignStore.SUMMARY}"
              + (f"   figures: {args.out / CampaignStore.FIGURES}/" if not args.no_figures else ""))
    return 1 if any(row["status"] == "error" for row in result.rows) else 0



def run() -> None:
    """Console-script entry point (``acnfc-campaign``): runs ``main`` and exits with its status."""
    run_main(main)


if __name__ == "__main__":
    run()
