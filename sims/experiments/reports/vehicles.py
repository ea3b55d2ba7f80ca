"""Every controller on every built-in vehicle: designed for its own vehicle, and designed for another (transfer).

Run:  python -m sims.experiments.reports.vehicles [--duration 10] [--transfer-trajectory figure-eight]

Two Markdown tables (docs/vehicles.md holds their output and the command):

* **own design**: each controller built from the parameters of the vehicle it flies (``--vehicle NAME``), from
  rest, on every built-in trajectory but waypoints (which needs a file): outcome and 3-D RMSE (Eq. 19) per flight;
* **transfer**: each controller built from vehicle A's parameters (what it is told) and flown on vehicle B's plant
  (its model, parameters and motor lag), for every pair A, B, on one trajectory: 3-D RMSE, or "div. at t s".

The flights are those of ``sims.flight.run.run_flight`` with no effects (the plant, the controller and the
reference meet in ``sims.flight.loop.fly``), one process, one flight at a time.
"""

from __future__ import annotations

import argparse
import math
import sys
import time

import numpy as np

from acnfc.critics import Critic
from models.vehicle import BUILTIN_VEHICLES, load_vehicle
from sims.config.markdown import header, row
from sims.config.options import unflatten
from sims.config.tree import ACNFCController, FlightConfig
from sims.flight.loop import fly
from sims.flight.result import Outcome
from sims.flight.run import initial_state, reference_of

#: Controllers, by the name their rows carry, and the flat controller keys that pick them.
CONTROLLERS: dict[str, dict] = {
    "acnfc-fuzzy": {"controller": "acnfc"},
    "acnfc-pd": {"controller": "acnfc", "controller.critic": Critic.PD.value},
    "pid": {"controller": "pid"},
    "geometric": {"controller": "geometric"},
    "mpc": {"controller": "mpc"},
    "l1": {"controller": "l1"},
    "indi": {"controller": "indi"},
    "rl": {"controller": "rl"},
}

#: The built-in vehicles, paper first (the reproduction's).
VEHICLES: tuple[str, ...] = ("paper", *(v for v in BUILTIN_VEHICLES if v != "paper"))

TRAJECTORIES: tuple[str, ...] = ("spiral", "hover", "circle", "helix", "figure-eight")


def flight(controller: str, trajectory: str, designed_for: str, flown_on: str, duration: float) -> tuple[str, float]:
    """(outcome text, 3-D RMSE in m, NaN if diverged) of one flight: the controller built from ``designed_for``'s
    parameters, the plant ``flown_on``'s."""
    from sims.plant import QuadrotorPlant

    flat = {**CONTROLLERS[controller], "trajectory": trajectory, "duration": duration, "vehicle": flown_on}
    config = unflatten(flat, FlightConfig)
    plant = QuadrotorPlant(vehicle=config.vehicle_spec, options=config.plant)
    controller_object = config.controller.build(load_vehicle(designed_for).params, plant.control_period)
    reference = reference_of(config)
    result = fly(plant, controller_object, reference, duration=config.duration,
                 initial_state=initial_state(config, reference), limits=config.limits)
    if result.outcome is not Outcome.COMPLETED:
        return f"div. {result.diverged_at:.1f} s", math.nan
    error = result.position_error
    return "ok", float(np.sqrt(np.mean(np.sum(error * error, axis=1))))


def _cell(outcome: str, value: float) -> str:
    return f"{value:.3f}" if outcome == "ok" else outcome


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m sims.experiments.reports.vehicles", description=__doc__.split("\n")[0])
    parser.add_argument("--duration", type=float, default=10.0, help="s per flight (default 10)")
    parser.add_argument("--transfer-trajectory", default="figure-eight", choices=TRAJECTORIES,
                        help="the trajectory of the transfer table (default figure-eight)")
    parser.add_argument("--controllers", nargs="+", default=list(CONTROLLERS), choices=list(CONTROLLERS),
                        metavar="NAME", help="controllers to fly (default all: " + ", ".join(CONTROLLERS) + ")")
    parser.add_argument("--skip-own", action="store_true", help="only the transfer table")
    args = parser.parse_args(argv)
    if not (math.isfinite(args.duration) and 0.0 < args.duration <= 120.0):
        parser.error(f"--duration must be in (0, 120] s, got {args.duration}")
    began = time.perf_counter()
    flown = 0

    def progress() -> None:
        if not sys.stdout.isatty():
            print(f"  [{flown} flights, {time.perf_counter() - began:.0f} s]", file=sys.stderr, flush=True)

    if not args.skip_own:
        print(f"### Own design: 3-D RMSE (m) over {args.duration:g} s from rest, each controller built for the "
              f"vehicle it flies\n")
        for vehicle in VEHICLES:
            print(f"**{vehicle}**\n")
            print("\n".join(header(["controller", *TRAJECTORIES])))
            for controller in args.controllers:
                cells = []
                for trajectory in TRAJECTORIES:
                    cells.append(_cell(*flight(controller, trajectory, vehicle, vehicle, args.duration)))
                    flown += 1
                print(row([controller, *cells]), flush=True)
            progress()
            print()
    print(f"### Transfer: 3-D RMSE (m) on the {args.transfer_trajectory}, {args.duration:g} s from rest; rows: "
          f"the vehicle the controller was designed for, columns: the vehicle flown\n")
    for controller in args.controllers:
        print(f"**{controller}**\n")
        print("\n".join(header(["designed for \\ flown on", *VEHICLES])))
        for designed in VEHICLES:
            cells = []
            for flown_on in VEHICLES:
                cells.append(_cell(*flight(controller, args.transfer_trajectory, designed, flown_on, args.duration)))
                flown += 1
            print(row([designed, *cells]), flush=True)
        progress()
        print()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
