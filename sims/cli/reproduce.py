"""``acnfc reproduce``: the paper's four cases, Table 10 beside the paper's, and a Markdown report with figures.

    python -m sims.reproduce                      # writes docs/reproduction/ (refuses to replace it)
    python -m sims.reproduce --out /tmp/r --no-sensitivity --no-figures

The flights and the report are ``sims.experiments.reproduce``'s; this module parses and checks the arguments
before anything is flown or written.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

from sims.cli.common import ArgumentParser, check_output_folder, int_in, run_main, stop_if_interrupted

__all__ = ["main", "run"]


def main(argv: list[str] | None = None) -> int:
    """Runs the reproduction; returns the exit status (0 when every default case completed)."""
    parser = ArgumentParser(
        prog="python -m sims.reproduce",
        description="Fly the paper's four cases (PD and fuzzy critics, nominal and disturbed), print Table 10 "
                    "beside the paper's, and write a Markdown report with figures and a sensitivity table.")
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
