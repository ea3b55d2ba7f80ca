"""Fly Eq. 20's spiral, print the RMSE beside the paper's Tables 8-9, save a Rerun recording.

    python -m sims.spiral --critic fuzzy
    python -m sims.spiral --critic pd --disturbance white-noise --metrics pd-disturbed.json

Exit status: 0 the flight completed, 1 it diverged (recording and metrics are still written up to that
moment), 2 bad arguments (nothing is flown and nothing is written).
"""

from __future__ import annotations



from sims.cli.common import run_main
from sims.config.tree import FlightConfig
from sims.cli.flight import FlightCommand
from sims.cli.flight_outputs import Outputs
from sims.cli.flight_report import closing_lines, disturbance_text, no_errors_line, settings_lines
from sims.flight.result import FlightResult, Outcome

__all__ = ["COMMAND", "build_parser", "main"]

#: Tables 8-10 are for the paper's spiral: the comparison is printed only for Eq. 20's own parameters.
_PAPER_SPIRAL = {"radius": 10.0, "angular_rate": 0.5, "climb_rate": 1.0, "yaw": 0.0}


def _name(config: FlightConfig) -> str:
    controller = config.controller
    name = controller.critic.value if controller.name.startswith("acnfc") else controller.name
    if ":" in name:
        name = "user"
    return f"spiral-{name}" + ("-disturbed" if config.disturbance is not None else "")


def report(result: FlightResult, config: FlightConfig, outputs: Outputs) -> str:
    """The printed summary: RMSE beside Tables 8-9 (for the paper's spiral and controller)."""
    from sims.flight.metrics import PAPER_RMSE_M, rmse

    controller = config.controller
    acnfc = controller.name.startswith("acnfc-")
    label = controller.label if acnfc else controller.name
    disturbed = config.disturbance is not None
    lines = [f"spiral (Eq. 20), {label}, {disturbance_text(config)}, {config.duration:g} s"]
    lines += settings_lines(config)
    diverged = result.outcome is Outcome.DIVERGED
    lines.append("status: completed" if not diverged else
                 f"status: diverged at t = {result.diverged_at:.2f} s: {result.message}")
    ours = rmse(result)
    spiral = config.trajectory
    paper_case = all(getattr(spiral, k) == v for k, v in _PAPER_SPIRAL.items()) and config.smooth_start_s == 0.0
    table = "Table 9" if disturbed else "Table 8"
    paper = PAPER_RMSE_M.get((controller.critic.value, disturbed)) if acnfc and paper_case and not diverged else None
    short = no_errors_line(result)
    if short is not None:
        lines.append(short)
    elif diverged:
        lines.append(f"  (RMSE over the {result.flown_duration:g} s flown before the divergence; no comparison "
                     f"with the paper)")
    if short is None:
        lines.append("  axis   RMSE (m)" + (f"   paper {table} (m)   ratio" if paper else ""))
        for i, axis in enumerate("xyz"):
            row = f"  {axis:4s} {ours[i]:10.4f}"
            if paper:
                row += f"   {paper[i]:16.4f}   {ours[i] / paper[i]:5.2f}"
            lines.append(row)
    saturated = int((result.rotors_saturated > 0).sum())
    lines.append(f"rotor saturation: {saturated} of {result.n_periods} periods")
    lines += closing_lines(result, outputs)
    return "\n".join(lines)


COMMAND = FlightCommand(
    "python -m sims.spiral",
    "Fly the paper's spiral (Eq. 20) on the MuJoCo quadrotor, print x, y, z RMSE (Eq. 19) beside the paper's "
    "Tables 8-9 and save a Rerun recording. (python -m sims.fly flies any other trajectory.)",
    "Exit status: 0 completed, 1 diverged (outputs written up to the divergence), 2 bad arguments, 130 interrupted. "
    "View a recording with: rerun recordings/spiral-fuzzy.rrd (add --web-viewer --bind 127.0.0.1 without a display).",
    trajectory="spiral", default_name=_name, report=report)


def build_parser():
    """The ``sims.spiral`` argument parser."""
    return COMMAND.parser


def main(argv: list[str] | None = None) -> int:
    """Runs the command; returns the exit status."""
    return COMMAND.main(argv)



def run() -> None:
    """Console-script entry point (``acnfc-spiral``): runs ``main`` and exits with its status."""
    run_main(main)


if __name__ == "__main__":
    run()
