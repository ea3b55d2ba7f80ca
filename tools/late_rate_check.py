"""Does a tuned critic's last x/y learning rate cause its drift after the training horizon?

    python tools/late_rate_check.py studies/pd-equal pd

Flies six of the study's 60 s validation flights (``equal-effort`` split, seeds 801-808: development flights,
never the test set) with the study's critic file as tuned, with its last x/y rate set to the middle one, with
all three set to the first, and with x/y learning stopped at 25 s (a fourth rate of 0: the file's training
horizon is restamped to the flight's for this check alone); prints each flight's RMSE ratio of seconds 40-60 over
10-30 (``sims.experiments.tuning.effort``'s window goal: <= 1.5) and the strongest frequency of the late
window's horizontal error (a limit cycle shows as one sharp line).
"""

from __future__ import annotations

import re
import sys
import tempfile
from dataclasses import replace
from pathlib import Path

import numpy as np

from acnfc.critics import Critic
from sims.config.tree import ACNFCController
from sims.experiments.tuning.effort import EARLY, LATE
from sims.experiments.tuning.report_facts import read_definition
from sims.experiments.tuning.study import preset
from sims.flight.metrics import window_rmse_3d
from sims.flight.run import run_flight

FLIGHTS = ("helix/rotor-lag-20ms+gust/seed808", "helix/rotor-lag-20ms+gust/seed801", "waypoints/delay-2+noise/seed801",
           "helix/mass-inertia-spread/seed801", "waypoints/delay-2+noise/seed808", "waypoints/crosswind+moderate-gust/seed804")
STOP_S = 25.0  # when the "learning stopped" variant's x/y rate drops to 0: inside 10-30 s, well before 40-60 s


def _late_frequency(result) -> float:
    """The strongest frequency (Hz) of the horizontal error over seconds 40-60, its mean removed."""
    late = (result.time >= LATE[0]) & (result.time < LATE[1])
    error = result.position_error[late, :2] - result.position_error[late, :2].mean(axis=0)
    power = (np.abs(np.fft.rfft(error, axis=0)) ** 2).sum(axis=1)
    return float(np.fft.rfftfreq(len(error), result.control_period)[1:][np.argmax(power[1:])])


def _stopped(text: str, rates: str) -> str:
    """``text`` with a last x/y rate of 0 from ``STOP_S`` on, stamped with a 60 s horizon so that it flies 60 s."""
    breaks = re.search(r"learning_breakpoints_s = \[([^\]]+)\]", text).group(0)
    body = text.replace(rates, rates[:-1] + ", 0.0]").replace(breaks, breaks[:-1] + f", {STOP_S}]")
    return re.sub(r"training_horizon_s = [0-9.]+", "training_horizon_s = 60.0", body)


def main(folder: Path, critic: str) -> None:
    text = (folder / "critic.toml").read_text(encoding="utf-8")
    rates = re.search(r"learning_rates = \[([^,\]]+), ([^,\]]+), ([^,\]]+)\]", text)  # the x (then y) schedule
    first, middle, last = rates.groups()
    variants = {"as tuned": text, "last rate = middle": text.replace(f", {last}]", f", {middle}]"),
                "all rates = first": text.replace(rates.group(0), f"learning_rates = [{first}, {first}, {first}]"),
                f"x/y learning stopped at {STOP_S:g} s": _stopped(text, rates.group(0))}
    flights = [f for f in read_definition(folder).split.validation.flights() if f.label in FLIGHTS]
    with tempfile.TemporaryDirectory() as tmp:
        for name, body in variants.items():
            path = Path(tmp) / "critic.toml"
            path.write_text(body, encoding="utf-8")
            controller = ACNFCController(Critic(critic), preset(), critic_params=str(path))
            cells = []
            for flight in flights:
                result = run_flight(replace(flight.config, controller=controller))
                early, late = window_rmse_3d(result, *EARLY), window_rmse_3d(result, *LATE)
                cells.append(f"{flight.label}: {late / early:.2f} ({early * 1e3:.1f} -> {late * 1e3:.1f} mm; late "
                             f"error strongest at {_late_frequency(result):.2f} Hz)")
            print(f"{name}:\n  " + "\n  ".join(cells), flush=True)


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    main(Path(sys.argv[1]), sys.argv[2])
