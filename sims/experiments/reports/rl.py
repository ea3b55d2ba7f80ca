"""The RL policy beside every other controller: each built-in trajectory from rest, then robustness cells.

Run:  python -m sims.experiments.reports.rl [--controllers acnfc pid geometric mpc rl] [--seed 0] [--skip-robustness]

Part 1 flies every trajectory of ``sims.envs.gym.EVALUATION_TASKS`` (hover, circle r 2 m at 0.2 Hz, helix,
figure-eight, Eq. 20's spiral, a minimum-jerk path) from rest at the reference's start on the nominal plant
with ``sims.flight.loop.fly`` and prints the 3-D RMSE in m (``DIV@t`` when it diverged at t s).

Part 2 flies Eq. 20's 40 s spiral as a ``FlightConfig`` through ``sims.flight.run.run_flight`` (what
``python -m sims.spiral`` flies) in robustness cells of the registry (``CELLS``: ``sims.experiments.cells``,
docs/cells.md): the paper's white-noise roll moment, sensor noise (with 0.02 rad/s rate noise), a two-period
control delay, a Dryden gust at ``DrydenGust``'s defaults, a 20 ms rotor lag, and 10 % model mismatch (the
controller assumes 10 % more mass and inertia).
The ACNFC is the paper's fuzzy-critic cascade (``--controller acnfc``, reproduction variant).
"""

from __future__ import annotations

import argparse

import numpy as np

from acnfc.baselines import BASELINES, Baseline
from models import QuadrotorParams
from sims.config.markdown import header, row
from sims.config.tree import ACNFCController, BaselineController, FlightConfig
from sims.experiments.cells import cell, flight_of
from sims.flight.loop import fly
from sims.envs.gym import EVALUATION_TASKS
from sims.plant import QuadrotorPlant
from sims.flight.result import Outcome
from sims.flight.run import run_flight
from sims.trajectory import Spiral

#: Every controller ``--controllers`` accepts: the paper's ACNFC cascade and the baselines.
CONTROLLERS: tuple[str, ...] = ("acnfc", *BASELINES)

#: The robustness table's columns: its label -> the registry cell flown.
CELLS: tuple[tuple[str, str], ...] = (
    ("nominal", "nominal"),
    ("white-noise m_x", "roll-moment"),
    ("sensor noise", "noise-rate-0.02"),
    ("delay 2 periods", "delay-2"),
    ("Dryden gust", "gust-dryden"),
    ("rotor lag 20 ms", "lag-20ms"),
    ("mismatch +10 %", "mismatch+10"),
)


def spiral_changes(name: str) -> dict:
    """The ``FlightConfig`` fields of the registry cell ``name``: realism, plant and disturbance (the roll moment
    or None)."""
    others = [key for key in cell(name).settings if key.split(".")[0] not in ("realism", "plant", "disturbance")]
    if others:
        raise ValueError(f"cell {name!r} sets {', '.join(others)}: the spiral flies realism.*, plant.* and the "
                         f"roll moment only")
    config = flight_of(name)
    return {"realism": config.realism, "plant": config.plant, "disturbance": config.disturbance}


def _controller(name: str) -> ACNFCController | BaselineController:
    """``acnfc``: the paper's fuzzy-critic cascade (reproduction option set); otherwise the baseline ``name``."""
    return ACNFCController() if name == "acnfc" else BaselineController(Baseline(name))


def _rmse3(result) -> float:
    error = result.position_error
    return float(np.sqrt(np.mean(np.sum(error * error, axis=1))))


def _cell(result) -> str:
    if result.outcome is Outcome.COMPLETED:
        return f"{_rmse3(result):.4f}"
    return f"DIV@{result.diverged_at:.1f}"


def trajectories(controllers: list[str]) -> None:
    print(*header(["controller", *(name for name, _, _ in EVALUATION_TASKS)]), sep="\n")
    params = QuadrotorParams()
    for name in controllers:
        plant = QuadrotorPlant(params=params)
        controller = _controller(name).build(params, plant.control_period)
        cells = [_cell(fly(plant, controller, trajectory, duration=duration))
                 for _, trajectory, duration in EVALUATION_TASKS]
        print(row([name, *cells]))  # a row as soon as its controller has flown: the flights take minutes


def robustness(controllers: list[str], seed: int) -> None:
    print(*header(["controller", *(name for name, _ in CELLS)]), sep="\n")
    for name in controllers:
        cells = [_cell(run_flight(FlightConfig(trajectory=Spiral(), controller=_controller(name), seed=seed,
                                               **spiral_changes(cell_name))))
                 for _, cell_name in CELLS]
        print(row([name, *cells]))


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="python -m sims.experiments.reports.rl", description=__doc__.splitlines()[0])
    parser.add_argument("--controllers", nargs="+", choices=CONTROLLERS, default=list(CONTROLLERS))
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--skip-robustness", action="store_true")
    args = parser.parse_args(argv)
    print("3-D RMSE in m from rest, nominal plant (DIV@t: diverged at t s)\n")
    trajectories(args.controllers)
    if not args.skip_robustness:
        print(f"\nEq. 20 spiral, 40 s, 3-D RMSE in m, seed {args.seed}\n")
        robustness(args.controllers, args.seed)


if __name__ == "__main__":
    main()
