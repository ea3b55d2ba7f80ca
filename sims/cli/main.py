"""``acnfc``: one command for the toolkit, a subcommand per job.

    acnfc spiral --critic fuzzy            # Eq. 20's spiral beside Tables 8-9, with a Rerun recording
    acnfc fly --trajectory figure-eight    # any trajectory, any controller
    acnfc campaign --runs 100              # Monte Carlo: seeds x scenarios x controllers, with intervals
    acnfc benchmark --quick                # every controller x trajectories x effect cells, a leaderboard
    acnfc figures --overwrite              # redraw the docs' figures (Figs. 5-13 and the guides') in docs/images
    acnfc <subcommand> --help              # each subcommand's own flags

``python -m sims.<name>`` (``sims.spiral``, ``sims.fly``, ...) runs the same code, and so do the older
``acnfc-<name>`` scripts. The table ``SUBCOMMANDS`` is the one list: the thin ``python -m`` entry points, the
console scripts and this command's help read it.
"""

from __future__ import annotations

import importlib
import sys
from typing import NamedTuple

__all__ = ["SUBCOMMANDS", "Subcommand", "main", "run", "run_command"]


class Subcommand(NamedTuple):
    """A subcommand: the module whose ``main(argv)`` runs it, and one line of help."""

    module: str
    help: str
    early_writer: bool = False  # the flight commands start their recording's writer before their imports
    #: a long command: SIGINT and SIGTERM are handled from before its imports (sims.experiments.interrupts)
    interrupts: bool = False
    entry: str = ""  # its ``python -m`` module when that is not sims.NAME (with '-' as '_')

    def entry_module(self, name: str) -> str:
        """The ``python -m`` module of subcommand ``name``."""
        return self.entry or "sims." + name.replace("-", "_")


#: Every subcommand, by the name ``acnfc NAME`` takes (``python -m sims.NAME`` with ``-`` read as ``_``).
SUBCOMMANDS: dict[str, Subcommand] = {
    "fly": Subcommand("sims.cli.fly", "fly any trajectory with any controller; print errors, save a recording",
                      early_writer=True),
    "spiral": Subcommand("sims.cli.spiral", "fly Eq. 20's spiral, print RMSE beside Tables 8-9, save a recording",
                         early_writer=True),
    "reproduce": Subcommand("sims.cli.reproduce", "the paper's four cases: Table 10 and a report with figures",
                            interrupts=True),
    "campaign": Subcommand("sims.cli.campaign", "Monte Carlo campaign: seeds x scenarios x controllers, resumable",
                           interrupts=True),
    "benchmark": Subcommand("sims.cli.benchmark", "rank every controller on trajectories x effect cells x seeds",
                            interrupts=True),
    "stress": Subcommand("sims.cli.stress", "breaking points: how much of an effect each controller takes",
                         interrupts=True),
    "tune": Subcommand("sims.cli.tune", "an Optuna study of the critic's parameters (resumable)",
                       interrupts=True),
    "tuning-report": Subcommand("sims.experiments.tuning.report",
                                "validate tuned critics against the hand-tuned ones and every baseline",
                                entry="sims.experiments.tuning.report"),
    "train-rl": Subcommand("sims.cli.train_rl", "train the RL tracking policy (PPO) and export it"),
    "figures": Subcommand("sims.cli.figures", "draw the docs' figures: Figs. 5-13, critic surfaces, flights, a frame"),
    "config-docs": Subcommand("sims.config.docs", "print or write docs/configuration.md from the configuration tree"),
    "build-kernels": Subcommand("sims.cli.build_kernels", "compile the flight's kernels ahead of time",
                                entry="sims.compile_kernels"),
}


def _version() -> str:
    from sims.version import package_version

    return package_version()


def _usage() -> str:
    width = max(map(len, SUBCOMMANDS))
    lines = [__doc__.split("\n\n")[0].replace("``", ""), "",
             "usage: acnfc [-h] [--version] SUBCOMMAND [ARGS ...]", "", "subcommands:"]
    lines += [f"  {name:<{width}}  {sub.help}" for name, sub in SUBCOMMANDS.items()]
    lines += ["", "options:", "  -h, --help  show this help message and exit", "  --version   show the version and exit",
              "", "Run 'acnfc SUBCOMMAND --help' for a subcommand's flags."]
    return "\n".join(lines)


def run_command(name: str, argv: list[str] | None = None) -> None:
    """Runs subcommand ``name`` with ``argv`` (default: the process's arguments) and exits with its status."""
    sub = SUBCOMMANDS[name]
    argv = sys.argv[1:] if argv is None else argv
    if sub.interrupts:
        # Before the imports: a signal during them is then kept and acted on (exit 130), not lost.
        from sims.experiments import interrupts

        interrupts.install()
    if sub.early_writer:
        from sims.output.writer import start_early

        start_early(argv)
    module = importlib.import_module(sub.module)
    from sims.cli.common import run_main

    run_main(lambda: _status(module.main(argv)), prog=f"python -m {sub.entry_module(name)}")


def _status(value: object) -> int:
    # Some commands' main returns what it made (a study's summary) rather than a status: success.
    return value if isinstance(value, int) and not isinstance(value, bool) else 0


def main(argv: list[str] | None = None) -> int:
    """``acnfc``'s entry: dispatches to a subcommand; returns 2 on a bad subcommand."""
    argv = sys.argv[1:] if argv is None else list(argv)
    if not argv or argv[0] in ("-h", "--help"):
        print(_usage())
        return 0 if argv else 2
    if argv[0] == "--version":
        print(f"acnfc {_version()}")
        return 0
    name = argv[0]
    if name not in SUBCOMMANDS:
        print(f"acnfc: error: unknown subcommand {name!r} (choose from {', '.join(SUBCOMMANDS)})", file=sys.stderr)
        return 2
    run_command(name, argv[1:])
    return 0  # not reached: run_command exits with the subcommand's status


def run() -> None:
    """Console-script entry point (``acnfc``)."""
    sys.exit(main())


if __name__ == "__main__":
    run()
