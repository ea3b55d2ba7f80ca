"""The adaptive baselines against the plain geometric controller: RMSE paired over seeds, three cases.

Run:  nice -n 10 python -m sims.experiments.reports.adaptive [--seeds 10] [--controllers geometric l1 l1-full indi]
                                                      [--json rows.json]

Trajectories:
* ``spiral``: Eq. 20 (``sims.trajectory.Spiral``), 40 s, from rest hovering at the origin;
* ``circle``: horizontal, r = 2 m, 0.2 Hz, z = 1 m, centred on (0, 0), 20 s (4 laps), from rest hovering at its
  start point (2, 0, 1) m (2.5 m/s behind the reference at t = 0). Defined here.

Cases, each a cell of the registry (``CASES``: ``sims.experiments.cells``, docs/cells.md):
* ``nominal``: the plant as the controllers assume it;
* ``mass+30%`` (``vehicle-mass+30%``): the vehicle 30 % heavier than the controller's model. The plant takes
  its mass from the MJCF only (``QuadrotorPlant(params=...)`` changes drag, gyroscopic terms and mixing, not
  the mass: checked, a plant built with 1.3 m still hovers at U1 = m g), so the controller is built with
  ``ModelMismatch.assumed(params, 1/1.3 - 1, 0)``: it believes the vehicle 1/1.3 as heavy as it is;
* ``push`` (``push-20-20-40mN``): a constant inertial external force (0.02, -0.02, -0.04) N (5 %, 5 % and
  10 % of the weight m g = 0.392 N) on every period: the plant's ``faults.wrench`` (``sims.plant.faults``).

Every flight also has the paper's white-noise roll moment (the registry's ``roll-moment``: Table 9's std,
1.1e-3 N m; ``--noise-std`` another), drawn from ``numpy.random.default_rng(seed)`` for seeds 0..N-1; every
controller flies the same draws.

Controllers: ``geometric`` (Lee et al., the plain baseline), ``l1`` (L1Quad: matched compensation),
``l1-full`` (L1 with the whole force estimate compensated, ``ForceCompensation.FULL``), ``indi``, and
``indi-jerk``: INDI flying the same trajectory with the reference's jerk given (Tal & Karaman's flatness
feed-forward of the thrust direction's rotation; ``sims.trajectory`` references carry no jerk, so every
other row flies without it).

Printed: per (trajectory, case, controller) the 3-D position RMSE sqrt(mean |e|^2) over the whole flight
and over the steady part (spiral t >= 10 s, circle t >= 5 s), mean and std over the seeds, and the paired
difference against the geometric controller on the same seed (mean, std, and on how many seeds it is
lower). The rows are kept as data (``--json``) and the tables are computed from them.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
import math
import time
from dataclasses import dataclass

import numpy as np

from acnfc.baselines.geometric import GeometricController
from acnfc.baselines.indi import INDIController
from acnfc.baselines.l1 import ForceCompensation, L1AdaptiveGeometric, L1Parameters
from models import QuadrotorParams
from sims.config.markdown import header, row
from sims.effects.disturbance import WhiteNoiseRollMoment
from sims.effects.realism import Realism
from sims.effects.plan import EffectPlan
from sims.experiments.cells import cell, flight_of
from sims.flight.loop import fly
from sims.plant import QuadrotorPlant
from sims.plant.faults import Faults
from sims.effects.realism import ModelMismatch
from sims.trajectory import Reference, Spiral
from sims.output.policy import CommandOutputs, OutputRefused, check_generated, record_generated

PARAMS = QuadrotorParams()
#: This script's case labels -> the registry cell each one flies.
CASES = {"nominal": "nominal", "mass+30%": "vehicle-mass+30%", "push": "push-20-20-40mN"}
#: The settings a case may hold: a fixed mass and inertia error, and the plant's faults (no spread, delay, noise...).
_CASE_KEYS = ("realism.mismatch.mass_error", "realism.mismatch.inertia_error", "faults.")


@dataclass(frozen=True)
class Circle:
    """Horizontal circle: p = (r cos w t, r sin w t, z), w = 2 pi f; starts at (r, 0, z) moving along +y.

    ``with_jerk``: the references also carry the jerk (only INDI reads it).
    """

    radius: float = 2.0  # m
    frequency: float = 0.2  # Hz
    height: float = 1.0  # m
    with_jerk: bool = False

    def __call__(self, t: float) -> Reference:
        w = 2.0 * math.pi * self.frequency
        c, s = math.cos(w * t), math.sin(w * t)
        r = self.radius
        position, velocity = (r * c, r * s, self.height), (-r * w * s, r * w * c, 0.0)
        acceleration = (-r * w * w * c, -r * w * w * s, 0.0)
        if self.with_jerk:
            return Reference(position, velocity, acceleration, jerk=(r * w**3 * s, -r * w**3 * c, 0.0))
        return Reference(position=position, velocity=velocity, acceleration=acceleration)


TRAJECTORIES = {"spiral": (Spiral(), 40.0, 10.0), "circle": (Circle(), 20.0, 5.0)}  # reference, duration, steady from


def roll_moment_std() -> float:
    """The std of every flight's white-noise roll moment by default, N m: the registry's ``roll-moment`` cell."""
    return flight_of("roll-moment").disturbance.std


def case_effects(case: str) -> tuple[QuadrotorParams, Faults]:
    """The parameters the controllers are built with and the plant's faults in ``case`` (a label of ``CASES``).

    Raises:
      ValueError: an unknown label, or a registry cell setting anything but a fixed mass or inertia error and
        faults, which this script would silently drop.
    """
    if case not in CASES:
        raise ValueError(f"unknown case {case!r}; choose from {', '.join(CASES)}")
    others = [key for key in cell(CASES[case]).settings if not key.startswith(_CASE_KEYS)]
    if others:
        raise ValueError(f"cell {CASES[case]!r} sets {', '.join(others)}: reports.adaptive flies a fixed mass and "
                         f"inertia error and faults only")
    config = flight_of(CASES[case])
    mismatch = config.realism.mismatch
    params = ModelMismatch.assumed(PARAMS, mismatch.mass_error, mismatch.inertia_error) if mismatch.active else PARAMS
    return params, config.faults


def make_controller(name: str, params: QuadrotorParams):
    if name == "geometric":
        return GeometricController(params)
    if name == "l1":
        return L1AdaptiveGeometric(params)
    if name == "l1-full":
        return L1AdaptiveGeometric(params, adaptation=L1Parameters(force_compensation=ForceCompensation.FULL))
    if name in ("indi", "indi-jerk"):
        return INDIController(params)
    raise ValueError(f"unknown controller {name!r}; choose from geometric, l1, l1-full, indi, indi-jerk")


def flight_row(trajectory: str, case: str, controller: str, seed: int, noise_std: float | None = None) -> dict:
    """One cell: fly it and return its RMSEs (m) and outcome as plain data (``noise_std`` None: the
    registry's roll moment)."""
    reference, duration, steady_from = TRAJECTORIES[trajectory]
    if controller == "indi-jerk" and trajectory != "spiral":  # the same circle, its references carrying the jerk
        reference = Circle(with_jerk=True)  # (Spiral's references always carry Eq. 20's jerk)
    noise_std = roll_moment_std() if noise_std is None else noise_std
    params, faults = case_effects(case)
    plant = QuadrotorPlant(faults=faults)
    n = int(round(duration / plant.control_period))
    # the roll moment drawn as run_flight draws it (EffectPlan.draw: numpy.random.default_rng(seed)); no realism
    plan = EffectPlan.draw(n, plant.control_period, seed=seed, disturbance=WhiteNoiseRollMoment(std=noise_std),
                           realism=Realism())
    result = fly(plant, make_controller(controller, params), reference, duration=duration, inputs=plan)
    error = result.position_error
    steady = error[result.time >= steady_from]
    return {"trajectory": trajectory, "case": case, "controller": controller, "seed": seed, "noise_std": noise_std,
            "outcome": result.outcome.value,
            "rmse": float(np.sqrt(np.mean(np.sum(error**2, axis=1)))),
            "rmse_steady": float(np.sqrt(np.mean(np.sum(steady**2, axis=1)))) if len(steady) else math.nan,
            "rmse_xyz": [float(v) for v in np.sqrt(np.mean(error**2, axis=0))]}


def tables(rows: list[dict], controllers: list[str]) -> str:
    """Markdown tables computed from the stored rows only."""
    out = []
    for trajectory in TRAJECTORIES:
        out.append(f"\n### {trajectory}\n")
        out += header(["case", "controller", "completed", "RMSE (m) mean +- std", "steady RMSE (m)",
                       "paired vs geometric: RMSE diff (m)", "steady diff (m)", "seeds better (steady)"])
        for case in CASES:
            cell = {c: sorted((r for r in rows if r["trajectory"] == trajectory and r["case"] == case
                               and r["controller"] == c), key=lambda r: r["seed"]) for c in controllers}
            base = cell.get("geometric", [])
            for c in controllers:
                rs = cell[c]
                if not rs:
                    continue
                whole = np.array([r["rmse"] for r in rs])
                steady = np.array([r["rmse_steady"] for r in rs])
                done = sum(r["outcome"] == "completed" for r in rs)
                cells = [case, c, f"{done}/{len(rs)}", f"{whole.mean():.4f} +- {whole.std():.4f}",
                         f"{steady.mean():.2e} +- {steady.std():.1e}"]
                if c != "geometric" and len(base) == len(rs):
                    d = whole - np.array([r["rmse"] for r in base])
                    ds = steady - np.array([r["rmse_steady"] for r in base])
                    cells += [f"{d.mean():+.4f} +- {d.std():.4f}", f"{ds.mean():+.2e} +- {ds.std():.1e}",
                              f"{int(np.sum(ds < 0))}/{len(ds)}"]
                else:
                    cells += ["-", "-", "-"]
                out.append(row(cells))
    return "\n".join(out)


#: The rows file ``--json`` names (no default: a file the command wrote is listed in the folder's manifest).
JSON_OUTPUTS = CommandOutputs("sims.experiments.reports.adaptive", "rows file", flag="--json")


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="python -m sims.experiments.reports.adaptive", description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=10, help="seeds 0..N-1 of the white-noise roll moment")
    parser.add_argument("--controllers", nargs="+", default=["geometric", "l1", "l1-full", "indi", "indi-jerk"])
    parser.add_argument("--noise-std", type=float, default=roll_moment_std(),
                        help="white-noise roll moment std, N m (0: none; default: Table 9's, the registry's "
                             "roll-moment cell)")
    parser.add_argument("--json", type=Path, help="also write the rows to this file")
    parser.add_argument("--overwrite", action="store_true",
                        help="replace an existing --json this command did not write (its own are replaced anyway)")
    args = parser.parse_args(argv)
    if args.json is not None:
        try:  # before the flights (sims.output.policy): its own earlier rows are replaced, nothing else
            check_generated(JSON_OUTPUTS, args.json.parent, [args.json.name], overwrite=args.overwrite)
        except OutputRefused as error:
            parser.exit(2, f"{parser.prog}: error: {error}\n")
        if not args.json.parent.is_dir():
            parser.exit(2, f"{parser.prog}: error: --json {args.json}: folder {args.json.parent} does not exist\n")
    began = time.perf_counter()
    rows = [flight_row(trajectory, case, controller, seed, args.noise_std)
            for trajectory in TRAJECTORIES for case in CASES for controller in args.controllers
            for seed in range(args.seeds)]
    if args.json:
        with open(args.json, "w") as handle:
            json.dump(rows, handle, indent=1)
        record_generated(JSON_OUTPUTS, args.json.parent, [args.json.name])
    print(tables(rows, args.controllers))
    print(f"\n{len(rows)} flights in {time.perf_counter() - began:.0f} s")


if __name__ == "__main__":
    main()
