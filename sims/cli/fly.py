"""Fly any trajectory with any controller: print tracking errors, save a Rerun recording.

    python -m sims.fly --trajectory figure-eight
    python -m sims.fly --trajectory circle --radius 3 --controller geometric --control-delay 2
    python -m sims.fly --waypoints path.csv --critic pd --metrics path.json
    python -m sims.fly --config flight.toml --seed 3

Every option of the flight configuration is a flag (``--help`` lists them, docs/configuration.md explains
each). Exit status: 0 the flight completed, 1 it diverged (recording and metrics are still written up to
that moment), 2 bad arguments (nothing is flown and nothing is written), 130 interrupted.
"""

from __future__ import annotations



from sims.cli.common import run_main
from sims.config.tree import FlightConfig
from sims.cli.flight import FlightCommand
from sims.cli.flight_outputs import Outputs
from sims.cli.flight_report import closing_lines, disturbance_text, error_table, settings_lines
from sims.flight.result import FlightResult, Outcome

__all__ = ["COMMAND", "main"]


def _name(config: FlightConfig) -> str:
    trajectory = config.trajectory_name if ":" not in config.trajectory_name else "user"
    controller = config.controller.name if ":" not in config.controller.name else "user"
    suffix = "-disturbed" if config.disturbance is not None else ""
    return f"{trajectory}-{controller}{suffix}"


def report(result: FlightResult, config: FlightConfig, outputs: Outputs) -> str:
    """The printed summary: what flew, how it ended, RMSE and largest error per axis, saturation time."""
    smooth = config.smooth_start_s
    lines = [f"{config.trajectory_name}, {config.controller.label}, {disturbance_text(config)}, "
             f"{config.duration:g} s" + (f", smooth start {smooth:g} s" if smooth else "")]
    lines += settings_lines(config)
    if result.outcome is Outcome.DIVERGED:
        lines.append(f"status: diverged at t = {result.diverged_at:.2f} s: {result.message}")
        if result.n_periods > 1:
            lines.append(f"  (errors below cover the {result.flown_duration:g} s flown before that)")
    else:
        lines.append("status: completed")
    lines += error_table(result)
    saturated = int((result.rotors_saturated > 0).sum())
    lines.append(f"rotor saturation: {saturated * result.control_period:g} s "
                 f"({saturated} of {result.n_periods} periods)")
    lines += closing_lines(result, outputs)
    return "\n".join(lines)


COMMAND = FlightCommand(
    "python -m sims.fly",
    "Fly a trajectory (spiral, hover, circle, helix, figure-eight, waypoints or your own) with the ACNFC or a "
    "baseline controller on the MuJoCo quadrotor; print RMSE (Eq. 19), largest error and rotor saturation time; "
    "save a Rerun recording.",
    "Exit status: 0 completed, 1 diverged (outputs written up to the divergence), 2 bad arguments, 130 interrupted. "
    "Every flag is a key of the flight configuration (docs/configuration.md); --config FILE.toml takes the same keys. "
    "View a recording with: rerun FILE.rrd (add --web-viewer --bind 127.0.0.1 without a display).",
    trajectory=None, default_name=_name, report=report)


def main(argv: list[str] | None = None) -> int:
    """Runs the command; returns the exit status."""
    return COMMAND.main(argv)



def run() -> None:
    """Console-script entry point (``acnfc-fly``): runs ``main`` and exits with its status."""
    run_main(main)


if __name__ == "__main__":
    run()
