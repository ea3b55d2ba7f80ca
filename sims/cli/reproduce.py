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

from sims.cli.common import ArgumentParser, int_in, run_main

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
                        help="report folder (default docs/reproduction)")
    parser.add_argument("--overwrite", action="store_true", help="replace the report and figures this command wrote in --out (the "
                             "folder's other files stay)")
    parser.add_argument("--no-sensitivity", action="store_true", help="skip the sensitivity table (4 flights only)")
    parser.add_argument("--no-controllers", action="store_true", help="skip the baseline-controller table")
    parser.add_argument("--no-figures", action="store_true", help="skip the figures (no matplotlib needed)")
    parser.add_argument("--jobs", type=int_in(1, 256, "each worker holds MuJoCo and the kernels"),
                        default=os.cpu_count() or 1,
                        help="parallel flights (default: all cores)")
    parser.add_argument("--quiet", action="store_true", help="print nothing but errors")
    args = parser.parse_args(argv)
    if args.out.exists() and not args.out.is_dir():
        parser.error(f"--out {args.out} is a file, not a folder")
    if args.out.exists() and any(args.out.iterdir()) and not args.overwrite:
        parser.error(f"report folder {args.out} exists; pass --overwrite to replace it or choose another --out")
    if not args.out.parent.is_dir():
        parser.error(f"folder {args.out.parent} does not exist")
    problem = _unwritable(args.out)
    if problem:
        parser.error(problem)
    if not args.no_figures:
        try:
            import matplotlib  # noqa: F401
        except ImportError:
            parser.error("figures need matplotlib: pip install -e '.[plots]', or pass --no-figures")

    from sims.experiments.reproduce import reproduce, table10  # after the checks: --help stays quick
    from sims.flight.result import Outcome

    try:
        main_results = reproduce(args.out, sensitivity=not args.no_sensitivity, controllers=not args.no_controllers,
                                 figures=not args.no_figures, jobs=args.jobs, quiet=args.quiet)
    except KeyboardInterrupt:
        print(f"{parser.prog}: interrupted; the report was not written", file=sys.stderr)
        return 130
    if not args.quiet:
        print("Table 10, reproduced (RMSE in m):")
        print(table10(main_results))
        print(f"report: {args.out / 'report.md'}")
    completed = all(r.outcome is Outcome.COMPLETED for r in main_results.values())
    return 0 if completed else 1


def _unwritable(out: Path) -> str | None:
    """Why the report folder ``out`` cannot be written (None if it can), found before anything is flown.

    A real write test: permission bits say little when running as root, and /proc or a read-only mount
    only refuse when asked. Leaves nothing behind.
    """
    import tempfile

    where = out if out.is_dir() else out.parent
    try:
        probe = tempfile.mkdtemp(prefix=".reproduce-probe-", dir=where)
    except OSError as error:
        return f"cannot write the report folder {out}: {error.strerror}"
    os.rmdir(probe)
    return None


def run() -> None:
    """Console-script entry point (``acnfc-reproduce``): runs ``main`` and exits with its status."""
    run_main(main)
