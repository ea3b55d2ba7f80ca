"""What a single flight's command prints and writes as metrics: the settings, the errors (Eq. 19's RMSE per
axis, the largest errors), the outcome and where the outputs went."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from sims.cli.flight_outputs import Outputs
from acnfc.cascade import CascadeOptions
from sims.config.tree import VARIANTS, ACNFCController, FlightConfig
from sims.config.options import nest
from sims.flight.result import FlightResult

__all__ = ["closing_lines", "controller_line", "disturbance_text", "error_table", "metrics_document", "no_errors_line",
           "settings_line", "settings_lines", "trajectory_settings"]


def trajectory_settings(config: FlightConfig) -> str:
    """The trajectory's numeric settings as ``trajectory.radius = 1e+06`` pairs (flags added by ``_with_flags``)."""
    from sims.config.options import flatten

    pairs = [f"{k} = {_value(v)}" for k, v in flatten(config).items()
             if k.startswith("trajectory.") and isinstance(v, (int, float)) and not isinstance(v, bool)]
    return ", ".join(pairs) or f"trajectory {config.trajectory_name}"


def metrics_document(result: FlightResult) -> dict:
    """What ``--metrics`` writes: the summary of ``sims.flight.metrics`` and the configuration flown, nested."""
    from sims.flight.metrics import summary

    data = summary(result)
    data["config"] = nest({k: v for k, v in result.info.items() if not k.startswith("drawn.")})
    drawn = {k.split(".", 1)[1]: v for k, v in result.info.items() if k.startswith("drawn.")}
    if drawn:
        data["drawn"] = drawn
    data["timing"] = dict(result.timing)
    return data


def disturbance_text(config: FlightConfig) -> str:
    """The disturbance flown, for a report's first line."""
    if config.disturbance is None:
        return "no disturbance"
    return f"white-noise m_x (std {config.disturbance.std:g} N m, seed {config.seed})"


def settings_lines(config: FlightConfig) -> list[str]:
    """``group: key = value, ...`` for the ACNFC's variant and critic file and for each of realism, plant and
    faults, where they differ from the default."""
    lines = []
    controller = controller_line(config)
    if controller:
        lines.append(f"controller: {controller}")
    for group in ("realism", "plant", "faults"):
        changed = settings_line(config, group)
        if changed:
            lines.append(f"{group}: {changed}")
    return lines


def closing_lines(result: FlightResult, outputs: Outputs) -> list[str]:
    """A report's last lines: wall time (and the kernels' one-off compile), where the outputs went."""
    lines = []
    wall = result.timing.get("wall_time_s")
    if wall:
        line = f"wall time: {wall:.2f} s ({result.flown_duration / wall:.3g} x real time)"
        warm_up = result.timing.get("warm_up_s", 0.0)
        if warm_up > 0.5:  # a fresh machine: numba compiled the kernels (cached for later runs)
            line += f", after {warm_up:.1f} s compiling the controller kernels once"
        if outputs.render_s is not None:  # rendered after the flight: not in the flight's wall time
            line += f"; then {outputs.render_s:.2f} s rendering {outputs.frames_rendered} frames"
        lines.append(line)
    if outputs.recording is not None:
        lines.append(f"recording: {outputs.recording}   (view: rerun {outputs.recording})")
    if outputs.metrics is not None and str(outputs.metrics) != "-":
        lines.append(f"metrics: {outputs.metrics}")
    return lines


def controller_line(config: FlightConfig) -> str:
    """The ACNFC's ``--variant`` and ``--critic-params`` where not the defaults (empty for other controllers).

    The cascade's options are shown by their preset's name when they are one; otherwise (``cascade.*`` keys
    set one by one) as the keys that differ from the default preset's."""
    from sims.config.options import flatten

    controller = config.controller
    if not isinstance(controller, ACNFCController):
        return ""
    parts = []
    if controller.cascade != CascadeOptions():
        named = [name for name, make in VARIANTS.items() if make() == controller.cascade]
        if named:
            parts.append(f"variant = {named[0]}")
        else:
            default = flatten(FlightConfig(controller=ACNFCController(critic=controller.critic)))
            parts += [f"{k.split('.', 1)[1]} = {_value(v)}" for k, v in flatten(config).items()
                      if k.startswith("controller.cascade.") and default.get(k) != v]
    if controller.critic_params:
        parts.append(f"critic_params = {controller.critic_params}")
    return ", ".join(parts)


def settings_line(config: FlightConfig, keys_from: str) -> str:
    """The non-default settings under ``keys_from`` (``realism``, ``plant``), as ``key = value`` pairs."""
    from sims.config.options import flatten

    default = flatten(FlightConfig())
    ours = flatten(config)
    changed = [f"{k.split('.', 1)[1]} = {_value(v)}" for k, v in ours.items()
               if k.startswith(keys_from + ".") and default.get(k) != v]
    return ", ".join(changed)


def _value(value: Any) -> str:
    if isinstance(value, list):
        return "(" + ", ".join(_value(v) for v in value) + ")"
    if isinstance(value, float):
        return f"{value:g}"
    return str(value)


#: A diverged flight's errors are printed only if it flew at least this many periods: the error of one
#: sample (the start, where the vehicle sits on the reference) is no tracking result.
MIN_PERIODS_FOR_ERRORS = 2


def no_errors_line(result: FlightResult) -> str | None:
    """Why a flight has no tracking errors worth printing (diverged within its first period), or None."""
    if result.n_periods >= MIN_PERIODS_FOR_ERRORS:
        return None
    return (f"  no tracking errors: the flight diverged after {result.n_periods} control period"
            f"{'' if result.n_periods == 1 else 's'}")


def error_table(result: FlightResult) -> list[str]:
    """RMSE, largest error and the 3-D RMSE of a flight, one row per axis (one line if it flew too little)."""
    from sims.flight.metrics import max_abs_error, rmse

    short = no_errors_line(result)
    if short is not None:
        return [short]
    ours = rmse(result)
    largest = max_abs_error(result)
    lines = ["  axis   RMSE (m)   max |e| (m)"]
    for i, axis in enumerate("xyz"):
        lines.append(f"  {axis:4s} {ours[i]:10.4f}   {largest[i]:11.4f}")
    lines.append(f"  3-D  {math.sqrt(float(np.sum(ours**2))):10.4f}")
    return lines
