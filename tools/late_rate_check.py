"""Does a tuned critic's last x/y learning rate cause its drift after the training horizon?

    python tools/late_rate_check.py studies/pd-equal pd

Flies four of the study's 60 s validation flights (``equal-effort`` split, seeds 801-808: development flights,
never the test set) with the study's critic file as tuned, with its last x/y rate set to the middle one, and
with all three set to the first; prints each flight's RMSE ratio of seconds 40-60 over 10-30
(``sims.experiments.tuning.effort``'s window goal: <= 1.5).
"""

from __future__ import annotations

import re
import sys
import tempfile
from dataclasses import replace
from pathlib import Path

from acnfc.critics import Critic
from sims.config.tree import ACNFCController
from sims.experiments.tuning.effort import EARLY, LATE
from sims.experiments.tuning.report_facts import read_definition
from sims.experiments.tuning.study import preset
from sims.flight.metrics import window_rmse_3d
from sims.flight.run import run_flight

FLIGHTS = ("helix/rotor-lag-20ms+gust/seed808", "helix/rotor-lag-20ms+gust/seed801", "waypoints/delay-2+noise/seed801",
           "helix/mass-inertia-spread/seed801")


def main(folder: Path, critic: str) -> None:
    text = (folder / "critic.toml").read_text(encoding="utf-8")
    rates = re.search(r"learning_rates = \[([^,\]]+), ([^,\]]+), ([^,\]]+)\]", text)  # the x (then y) schedule
    first, middle, last = rates.groups()
    variants = {"as tuned": text, "last rate = middle": text.replace(f", {last}]", f", {middle}]"),
                "all rates = first": text.replace(rates.group(0), f"learning_rates = [{first}, {first}, {first}]")}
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
                cells.append(f"{flight.label}: {late / early:.2f} ({early * 1e3:.1f} -> {late * 1e3:.1f} mm)")
            print(f"{name}:\n  " + "\n  ".join(cells), flush=True)


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    main(Path(sys.argv[1]), sys.argv[2])
