"""Robustness goals: every controller on four trajectories through eleven effect cells.

Run:  python -m sims.experiments.reports.robust [--seeds 5] [--jobs 1] [--controllers flight-fuzzy,geometric,...]
                                       [--cells nominal,delay2,...] [--trajectories circle,...] [--ablation]
      python -m sims.experiments.reports.robust --margins   (every controller's loop phase margins at 0, 1, 2 periods)
      python -m sims.experiments.reports.robust --drift     (60 s noisy hover: parameter drift per learning switch)

Flies each (controller, trajectory, cell, seed) from rest at the trajectory's start and prints

  * divergences per controller and cell (summed over trajectories and seeds) and where they happened;
  * the median 3-D RMSE per controller and trajectory in the nominal cell, and its ratio to the geometric
    controller's (the goal: the fuzzy flight preset within 1.5x on every trajectory);
  * with ``--ablation``: the flight preset with one switch off at a time, on a few cells (docs/robust.md);
  * the fuzzy-minus-PD paired difference of the flight preset's 3-D RMSE over the seeds, per cell.

The trajectories are local stand-ins, TO BE REPLACED by the trajectory library's (sims.trajectory): Eq. 20's
spiral as the paper flies it, a horizontal circle (r 2 m, 0.2 Hz), a 1:2 Lissajous figure-eight and a
rest-to-rest minimum-snap path through waypoints. The circle and the figure-eight start
with a smooth phase ramp (``_RampedPhase``: the phase rate rises from 0 over 2 s with a quintic smoothstep),
so that the vehicle at rest is not handed a velocity step; the spiral keeps the paper's 5.1 m/s step.

The cells are the cell registry's (``sims.experiments.cells``, docs/cells.md) under this script's short labels
(``CELLS``: ``delay2`` is ``delay-2``, ``combined`` is ``all-max``); ``--cells`` takes either.

The realism draws are ``sims.effects.plan.EffectPlan.draw``'s (run_flight's) exactly: one stream per effect,
``SeedSequence(seed, spawn_key=(effect,))`` with sensor noise 1, wind 2, mismatch 3.

This is a measurement script, not a test: a full run (5 controllers x 4 trajectories x 11 cells x 10 seeds)
is ~2200 flights, tens of minutes on one core.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
from dataclasses import dataclass
from typing import Callable

import numpy as np

from acnfc.cascade import ACNFCCascade, CascadeOptions
from acnfc.critics import Critic
from models.params import QuadrotorParams
from models.state import State
from sims.effects.plan import MISMATCH_STREAM, EffectPlan, effect_stream
from sims.config.markdown import table
from sims.experiments.execution import execute_in_order
from sims.flight.loop import fly
from sims.plant import PlantOptions, QuadrotorPlant
from sims.effects.realism import ModelMismatch, Realism
from sims.experiments.cells import realism_and_plant
from sims.flight.result import Outcome
from sims.trajectory import Reference, Spiral


# ---------------------------------------------------------------------------------------------- trajectories
@dataclass(frozen=True)
class _RampedPhase:
    """phi(t) whose rate rises from 0 to ``rate`` over ``ramp`` s (quintic smoothstep), then stays constant.

    phi' = w s(u), s(u) = 10u^3 - 15u^4 + 6u^5, u = t / T: phi'' and phi''' are continuous, so the path's
    velocity, acceleration and jerk all start at zero. phi = w T (2.5u^4 - 3u^5 + u^6) and, after the ramp,
    w (t - T / 2).
    """

    rate: float  # w, rad/s
    ramp: float = 2.0  # T, s

    def __call__(self, t: float) -> tuple[float, float, float, float]:
        """(phi, phi', phi'', phi''') at t."""
        w, T = self.rate, self.ramp
        if t >= T:
            return w * (t - 0.5 * T), w, 0.0, 0.0
        u = max(t, 0.0) / T
        phase = w * T * (2.5 * u**4 - 3.0 * u**5 + u**6)
        return phase, w * (10 * u**3 - 15 * u**4 + 6 * u**5), w * (30 * u**2 - 60 * u**3 + 30 * u**4) / T, \
            w * (60 * u - 180 * u**2 + 120 * u**3) / (T * T)


def _chain(c: tuple, c1: tuple, c2: tuple, c3: tuple, phase: tuple[float, float, float, float]) -> Reference:
    """Position and derivatives of the curve c(phi(t)) from c and its phi-derivatives c1, c2, c3 (chain rule)."""
    _, d1, d2, d3 = phase
    v = tuple(a * d1 for a in c1)
    acc = tuple(b * d1 * d1 + a * d2 for a, b in zip(c1, c2))
    jerk = tuple(cc * d1**3 + 3.0 * b * d1 * d2 + a * d3 for a, b, cc in zip(c1, c2, c3))
    return Reference(tuple(c), v, acc, jerk=jerk)  # type: ignore[arg-type]


@dataclass(frozen=True)
class Circle:
    """Horizontal circle through the origin: (r (cos phi - 1), r sin phi, 0), 0.2 Hz after a 2 s ramp."""

    radius: float = 2.0  # m
    frequency: float = 0.2  # Hz

    def __call__(self, t: float) -> Reference:
        phase = _RampedPhase(2.0 * math.pi * self.frequency)(t)
        r, (c, s) = self.radius, (math.cos(phase[0]), math.sin(phase[0]))
        return _chain((r * (c - 1.0), r * s, 0.0), (-r * s, r * c, 0.0), (-r * c, -r * s, 0.0), (r * s, -r * c, 0.0),
                      phase)


@dataclass(frozen=True)
class FigureEight:
    """1:2 Lissajous figure-eight (a sin phi, b sin 2 phi, 0), 0.2 Hz along x after a 2 s ramp."""

    a: float = 2.0  # m
    b: float = 1.0  # m
    frequency: float = 0.2  # Hz

    def __call__(self, t: float) -> Reference:
        phase = _RampedPhase(2.0 * math.pi * self.frequency)(t)
        p, a, b = phase[0], self.a, self.b
        s1, c1, s2, c2 = math.sin(p), math.cos(p), math.sin(2 * p), math.cos(2 * p)
        return _chain((a * s1, b * s2, 0.0), (a * c1, 2 * b * c2, 0.0), (-a * s1, -4 * b * s2, 0.0),
                      (-a * c1, -8 * b * c2, 0.0), phase)


@dataclass(frozen=True)
class MinimumSnapPath:
    """Rest-to-rest segments through waypoints, each p0 + (p1 - p0) s7(u) (the minimum-snap rest-to-rest
    polynomial: zero velocity, acceleration and jerk at both ends), ``segment`` s each; holds the last."""

    waypoints: tuple[tuple[float, float, float], ...] = ((0, 0, 0), (2, 1, 0.5), (0, 2, 1.0), (-2, 1, 0.5), (0, 0, 0))
    segment: float = 2.5  # s

    def __call__(self, t: float) -> Reference:
        n = len(self.waypoints) - 1
        k = min(int(max(t, 0.0) // self.segment), n - 1)
        u = min(max(t - k * self.segment, 0.0) / self.segment, 1.0)
        T = self.segment
        s = 35 * u**4 - 84 * u**5 + 70 * u**6 - 20 * u**7
        s1 = (140 * u**3 - 420 * u**4 + 420 * u**5 - 140 * u**6) / T
        s2 = (420 * u**2 - 1680 * u**3 + 2100 * u**4 - 840 * u**5) / T**2
        s3 = (840 * u - 5040 * u**2 + 8400 * u**3 - 4200 * u**4) / T**3
        p0, p1 = self.waypoints[k], self.waypoints[k + 1]
        d = tuple(b - a for a, b in zip(p0, p1))
        return Reference(tuple(a + e * s for a, e in zip(p0, d)), tuple(e * s1 for e in d),  # type: ignore[arg-type]
                         tuple(e * s2 for e in d), jerk=tuple(e * s3 for e in d))


#: name -> (reference, duration in s).
TRAJECTORIES: dict[str, tuple[Callable[[float], Reference], float]] = {
    "spiral": (Spiral(), 20.0),  # its references carry Eq. 20's jerk
    "circle": (Circle(), 12.0),
    "figure8": (FigureEight(), 12.0),
    "minsnap": (MinimumSnapPath(), 11.0),
}


# ----------------------------------------------------------------------------------------------------- cells
#: This script's cell labels (docs/robust.md's tables and commands use them) -> the registry cell each one flies
#: (sims.experiments.cells, docs/cells.md). Its base is no disturbance at all: its "nominal" flies without the
#: benchmark's Table 9 roll moment.
CELLS: dict[str, str] = {
    "nominal": "nominal",
    "delay1": "delay-1",
    "delay2": "delay-2",
    "noise": "noise",
    "noise-half": "noise-half",
    "lag15": "lag-15ms",
    "lag30": "lag-30ms",
    "gust7.7": "gust-7.7",
    "gust15": "gust-15",
    "mismatch": "mismatch-spread-30",
    "combined": "all-max",
}


def cell_effects(label: str) -> tuple[Realism, PlantOptions]:
    """The realism and plant options of a cell (a label of ``CELLS`` or a registry name), from the registry.

    Raises ValueError for a cell setting anything else (a fault, a disturbance): this script flies neither.
    """
    return realism_and_plant(CELLS.get(label, label), "reports.robust")


# ----------------------------------------------------------------------------------------------- controllers
#: The flight preset's switches, in the order the ablation turns them off (one at a time).
ABLATION_SWITCHES: tuple[str, ...] = (
    "tilt_limit", "yaw_rotation", "reference_feedforward", "jerk_feedforward", "attitude_reference_filter", "gains", "leakage",
    "critic_dead_zone", "consequent_bound", "normalised_learning", "saturation_freeze",
)


def _flight_without(switch: str) -> CascadeOptions:
    return CascadeOptions.flight().without(switch)


def make_controller(name: str, params: QuadrotorParams, period: float):
    """A controller by benchmark name: ``flight-fuzzy``, ``flight-pd``, ``repro-fuzzy``, ``repro-pd``, a baseline,
    or ``flight-fuzzy-no-<switch>`` (the ablation)."""
    if name.startswith(("flight-", "repro-")):
        kind, critic_name, *rest = name.split("-", 2)
        critic = Critic.FUZZY if critic_name == "fuzzy" else Critic.PD
        if kind == "repro":
            options = CascadeOptions()
        elif rest:
            options = _flight_without(rest[0].removeprefix("no-").replace("-", "_"))
        else:
            options = CascadeOptions.flight()
        return ACNFCCascade(critic, options, params=params, control_period=period)
    from acnfc.baselines import make_baseline

    return make_baseline(name, params=params, control_period=period)


# ------------------------------------------------------------------------------------------------ one flight
def run_one(job: tuple[str, str, str, int]) -> dict:
    """Flies one (controller, trajectory, cell, seed) and returns its row."""
    controller_name, trajectory_name, cell_name, seed = job
    reference, duration = TRAJECTORIES[trajectory_name]
    realism, plant_options = cell_effects(cell_name)
    params = QuadrotorParams()
    plant = QuadrotorPlant(params=params, options=plant_options)
    n = int(round(duration / plant.control_period))
    controller_params = params
    if realism.mismatch.active:  # drawn as run_flight draws it
        mass_error, inertia_error = realism.mismatch.draw(effect_stream(seed, MISMATCH_STREAM))
        controller_params = ModelMismatch.assumed(params, mass_error, inertia_error)
    # the flight's sensor noise, delay and wind as run_flight's plan (no roll moment: this script's base case)
    plan = EffectPlan.draw(n, plant.control_period, seed=seed, disturbance=None, realism=realism)
    controller = make_controller(controller_name, controller_params, plant.control_period)
    began = time.perf_counter()
    result = fly(plant, controller, reference, duration=n * plant.control_period,
                 initial_state=State.hover(*reference(0.0).position), inputs=plan)
    error = result.position_error
    diverged = result.outcome is Outcome.DIVERGED
    return {"controller": controller_name, "trajectory": trajectory_name, "cell": cell_name, "seed": seed,
            "diverged": diverged, "message": result.message if diverged else "",
            "rmse_3d": math.nan if diverged else float(np.sqrt(np.mean(np.sum(error * error, axis=1)))),
            "saturated_periods": int(np.count_nonzero(result.rotors_saturated)),
            "wall_s": time.perf_counter() - began}


# ----------------------------------------------------------------------------------------------------- report
def _table(rows: list[dict], controllers: list[str], cells: list[str], trajectories: list[str], seeds: int) -> str:
    counts = ([c, *(sum(r["diverged"] for r in rows if r["controller"] == c and r["cell"] == cell) for cell in cells)]
              for c in controllers)
    return "\n".join([f"Divergences (of {seeds * len(trajectories)} flights per cell: {len(trajectories)} trajectories "
                      f"x {seeds} seeds)", "", *table(["controller", *cells], counts)])


def _rmse_table(rows: list[dict], controllers: list[str], trajectories: list[str], cell: str) -> str:
    def median(c: str, traj: str) -> float:
        values = [r["rmse_3d"] for r in rows if r["controller"] == c and r["trajectory"] == traj and r["cell"] == cell]
        values = [v for v in values if v == v]
        return float(np.median(values)) if values else math.nan

    reference = {traj: median("geometric", traj) for traj in trajectories}
    rows_out = []
    for c in controllers:
        cells = []
        for traj in trajectories:
            value = median(c, traj)
            ratio = value / reference[traj] if reference[traj] == reference[traj] else math.nan
            cells.append(f"{value:.4f} ({ratio:.2f}x)")
        rows_out.append([c, *cells])
    return "\n".join([f"Median 3-D RMSE in m, cell {cell} (ratio to the geometric controller's)", "",
                      *table(["controller", *trajectories], rows_out)])


def _paired(rows: list[dict], cells: list[str], trajectories: list[str], a: str, b: str) -> str:
    from sims.experiments.statistics import mean_interval

    rows_out = []
    for cell in cells:
        out = []
        for traj in trajectories:
            index = {(r["controller"], r["seed"]): r["rmse_3d"] for r in rows
                     if r["cell"] == cell and r["trajectory"] == traj}
            diffs = [index[(a, s)] - index[(b, s)] for (c, s) in index if c == a and (b, s) in index]
            diffs = [1e3 * d for d in diffs if d == d]
            if len(diffs) < 2:
                out.append("-")
                continue
            d = mean_interval(diffs)
            out.append(f"{d.value:+.2f} [{d.low:+.2f}, {d.high:+.2f}]")
        rows_out.append([cell, *out])
    return "\n".join([f"Paired difference {a} - {b} of the 3-D RMSE (mm), mean and 95 % t interval over seeds", "",
                      *table(["cell", *trajectories], rows_out)])


def margins_table() -> str:
    """Phase margins (deg) of every controller's linearised loops at 0, 1 and 2 periods of delay."""
    from acnfc.baselines.geometric import GeometricController
    from acnfc.baselines.linear_hover import CascadeAxisGains, cascade_axis_loop, double_integrator_loop, loop_margins
    from acnfc.baselines.pid import CascadedPID

    params, period = QuadrotorParams(), 0.01
    ix, iz, m = params.inertia_x, params.inertia_z, params.mass
    rows = []
    for name, options in (("flight preset", CascadeOptions.flight()), ("reproduction", CascadeOptions())):
        (wp, zp), (wa, za) = options.gains.position, options.gains.attitude
        tau = options.attitude_reference_filter
        alpha = 0.0 if tau is None else tau / (tau + period)
        cascade = CascadeAxisGains(wp * wp, 2 * zp * wp, wa * wa, 2 * za * wa, reference_rate_weight=1.0,
                                   reference_rate_filter=alpha)
        (wz, zz), (wy, zy) = options.gains.altitude, options.gains.yaw
        rows.append((f"ACNFC {name} seed", cascade, (wz * wz, 2 * zz * wz, 0.0), (wy * wy, 2 * zy * wy, 0.0)))
    pid = CascadedPID().gains
    rows.append(("PID (for_delay)", CascadeAxisGains(pid.x.kp, pid.x.kd, pid.phi.kp / ix, pid.phi.kd / ix,
                                                     outer_ki=pid.x.ki, inner_ki=pid.phi.ki / ix),
                 (pid.z.kp, pid.z.kd, pid.z.ki), (pid.psi.kp / iz, pid.psi.kd / iz, pid.psi.ki / iz)))
    geo = GeometricController().gains
    rows.append(("geometric (for_delay)", CascadeAxisGains(geo.position / m, geo.velocity / m, geo.attitude / ix,
                                                           geo.rate / ix),
                 (geo.position / m, geo.velocity / m, 0.0), (geo.attitude / iz, geo.rate / iz, 0.0)))
    margins = []
    for name, cascade, z, yaw in rows:
        cells = []
        for where in ("inner", "outer"):
            cells.append(" / ".join(f"{loop_margins(*cascade_axis_loop(cascade, period=period, delay=d, broken_at=where), period).phase_margin_deg:.1f}" for d in (0, 1, 2)))
        for kp, kd, ki in (z, yaw):
            cells.append(" / ".join(f"{loop_margins(*double_integrator_loop(kp, kd, ki, period=period, delay=d), period).phase_margin_deg:.1f}" for d in (0, 1, 2)))
        margins.append([name, *cells])
    return "\n".join(table(["loops of", "attitude (x/y cascade) d = 0 / 1 / 2", "position d = 0 / 1 / 2",
                            "z d = 0 / 1 / 2", "yaw d = 0 / 1 / 2"], margins))


def drift_table(duration: float = 60.0, seed: int = 0) -> str:
    """Hover at the origin under the full sensor noise for ``duration`` s: how far each loop's consequents
    drift from the seed (|w - w_seed| / |w_seed|) and whether the flight survives, for the flight preset and
    with one learning switch off. The benchmark's flights (11-20 s) are too short to show parameter drift."""
    from sims.trajectory import Reference

    def hold(t: float) -> Reference:
        return Reference((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))

    plant = QuadrotorPlant()
    n = int(round(duration / plant.control_period))
    plan = EffectPlan.draw(n, plant.control_period, seed=seed, disturbance=None, realism=cell_effects("noise")[0])
    rows = []
    for switch in (None, "critic_dead_zone", "leakage", "consequent_bound", "normalised_learning"):
        options = CascadeOptions.flight() if switch is None else CascadeOptions.flight().without(switch)
        controller = ACNFCCascade(Critic.FUZZY, options)
        result = fly(plant, controller, hold, duration=duration, inputs=plan)
        drift = [float(np.linalg.norm(loop.consequents - loop.initial_consequents)
                       / np.linalg.norm(loop.initial_consequents)) for loop in controller.loops.values()]
        error = np.linalg.norm(result.position_error, axis=1)
        tail = error[-max(1, len(error) // 3):]
        outcome = result.outcome.value if result.outcome is Outcome.COMPLETED else result.message
        rows.append(["all on" if switch is None else "without " + switch, outcome, ", ".join(f"{d:.4f}" for d in drift),
                     f"{float(np.sqrt(np.mean(tail ** 2))):.4f}"])
    return "\n".join(table([f"fuzzy flight preset, {duration:g} s hover, full noise", "outcome",
                            "drift x, y, z, phi, theta, psi", "RMS error, last third (m)"], rows))


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="python -m sims.experiments.reports.robust", description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--jobs", type=int, default=1)
    parser.add_argument("--controllers", default="flight-fuzzy,flight-pd,pid,geometric,mpc")
    parser.add_argument("--cells", default=",".join(CELLS))
    parser.add_argument("--trajectories", default=",".join(TRAJECTORIES))
    parser.add_argument("--ablation", action="store_true",
                        help="the flight preset (fuzzy) with each switch off in turn, instead of --controllers")
    parser.add_argument("--verbose", action="store_true", help="print each diverged flight's message")
    parser.add_argument("--margins", action="store_true", help="print the loops' phase margins and exit")
    parser.add_argument("--drift", action="store_true",
                        help="print the 60 s noisy-hover parameter-drift table of the learning switches and exit")
    args = parser.parse_args(argv)
    if args.margins:
        print(margins_table())
        return
    if args.drift:
        print(drift_table())
        return
    controllers = args.controllers.split(",")
    if args.ablation:
        controllers = ["flight-fuzzy"] + [f"flight-fuzzy-no-{s.replace('_', '-')}" for s in ABLATION_SWITCHES] \
            + ["geometric"]
    cells, trajectories = args.cells.split(","), args.trajectories.split(",")
    jobs = [(c, traj, cell, seed) for c in controllers for traj in trajectories for cell in cells
            for seed in range(args.seeds)]
    began = time.perf_counter()
    rows = execute_in_order(jobs, run_one, jobs=args.jobs)
    wall = time.perf_counter() - began
    print(f"{len(rows)} flights in {wall:.0f} s ({args.jobs} jobs)\n")
    print(_table(rows, controllers, cells, trajectories, args.seeds), "\n")
    if "nominal" in cells:
        print(_rmse_table(rows, controllers, trajectories, "nominal"), "\n")
    for cell in cells:
        if cell != "nominal" and args.verbose:
            print(_rmse_table(rows, controllers, trajectories, cell), "\n")
    if "flight-fuzzy" in controllers and "flight-pd" in controllers:
        print(_paired(rows, cells, trajectories, "flight-fuzzy", "flight-pd"), "\n")
    if args.verbose:
        for r in rows:
            if r["diverged"]:
                print(f"{r['controller']} {r['trajectory']} {r['cell']} seed {r['seed']}: {r['message']}")
    print("command:", "python -m sims.experiments.reports.robust", " ".join(argv if argv is not None else sys.argv[1:]))


if __name__ == "__main__":
    os.environ.setdefault("MUJOCO_GL", "disable")
    main()
