"""``acnfc reproduce``: the paper's four cases, Table 10 beside the paper's, and a Markdown report with figures.

    python -m sims.reproduce                      # writes docs/reproduction/ (refuses to replace it)
    python -m sims.reproduce --out /tmp/r --no-sensitivity --no-figures
    python -m sims.reproduce fit --trials 300     # search the readings of the paper (sims.cli.reproduce_fit)
    python -m sims.reproduce fit-report           # docs/reproduction-fit.md from the searches

The flights and the report are ``sims.experiments.reproduce``'s; this module parses and checks the arguments
before anything is flown or written.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

from sims.cli.common import ArgumentParser, check_output_folder, int_in, run_main, stop_if_interrupted

__all__ = ["main", "run"]

#: The subcommands taken as the first argument, and their function in ``sims.cli.reproduce_fit``.
_SUBCOMMANDS = {"fit": "main", "fit-report": "main_report"}


def main(argv: list[str] | None = None) -> int:
    """Runs the reproduction (or its ``fit`` / ``fit-report`` subcommand); returns the exit status (0 when every
    default case completed)."""
    argv = sys.argv[1:] if argv is None else list(argv)
    if argv and argv[0] in _SUBCOMMANDS:
        from sims.cli import reproduce_fit

        return getattr(reproduce_fit, _SUBCOMMANDS[argv[0]])(argv[1:])
    parser = ArgumentParser(
        prog="python -m sims.reproduce",
        description="Fly the paper's four cases (PD and fuzzy critics, nominal and disturbed), print Table 10 "
                    "beside the paper's, and write a Markdown report with figures and a sensitivity table.",
        epilog="Subcommands: 'fit' searches the readings of the paper for the one closest to Tables 8-10, "
               "'fit-report' writes docs/reproduction-fit.md from that search (each has its own --help).")
    parser.add_argument("--out", type=Path, default=Path("docs/reproduction"),
                        help="report folder, created with its parents (default docs/reproduction)")
    parser.add_argument("--overwrite", action="store_true",
                        help="replace the report and figures this command wrote in --out (the folder's other files "
                             "stay)")
    parser.add_argument("--no-sensitivity", action="store_true", help="skip the sensitivity table (4 flights only)")
    parser.add_argument("--no-controllers", action="store_true", help="skip the baseline-controller table")
    parser.add_argument("--no-figures", action="store_true", help="skip the figures (no matplotlib needed)")
    parser.add_argument("--jobs", type=int_in(1, 256, "each worker holds MuJoCo and the kernels"),
                        default=os.cpu_count() or 1,
                        help="parallel flights (default: all cores)")
    parser.add_argument("--quiet", action="store_true", help="print nothing but errors")
    args = parser.parse_args(argv)
    from sims.experiments.reproduce import REPRODUCE_OUTPUTS, reproduce, table10  # after parsing: --help stays quick

    check_output_folder(parser, REPRODUCE_OUTPUTS, args.out, overwrite=args.overwrite)
    if not args.no_figures:
        try:
            import matplotlib  # noqa: F401
        except ImportError:
            parser.error("figures need matplotlib: pip install -e '.[plots]', or pass --no-figures")

    from sims.flight.result import Outcome

    from sims.experiments import interrupts

    stop_if_interrupted(parser.prog)
    with interrupts.guard():
        try:
            main_results = reproduce(args.out, sensitivity=not args.no_sensitivity,
                                     controllers=not args.no_controllers, figures=not args.no_figures,
                                     jobs=args.jobs, quiet=args.quiet)
        except KeyboardInterrupt as stop:
            # The flights are kept in memory only until the report is written: nothing on disk changed.
            print(f"{parser.prog}: interrupted ({interrupts.signal_name(stop)}); nothing was written (the report "
                  f"needs all its flights); run the same command again", file=sys.stderr)
            return interrupts.EXIT_STATUS
    if not args.quiet:
        print("Table 10, reproduced (RMSE in m):")
        print(table10(main_results))
        print(f"report: {args.out / 'report.md'}")
    completed = all(r.outcome is Outcome.COMPLETED for r in main_results.values())
    return 0 if completed else 1


def run() -> None:
    """Console-script entry point (``acnfc-reproduce``): runs ``main`` and exits with its status."""
    run_main(main)
