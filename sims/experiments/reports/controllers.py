"""Every controller on the 40 s spiral, nominal and disturbed: accuracy, saturation and compute time per step.

Run:  python -m sims.experiments.reports.controllers [--repeat 5] [--controllers pid geometric mpc acnfc] [--seed 0]

For each controller and each case (no disturbance; white-noise m_x with ``WhiteNoiseRollMoment``'s
defaults, seed ``--seed``) it flies Eq. 20's spiral as a ``FlightConfig`` through ``sims.flight.run.run_flight``
(exactly what ``python -m sims.spiral --controller NAME [--disturbance white-noise]`` flies) and prints one Markdown
table row:

* RMSE x, y, z (Eq. 19) and the largest |error| per axis over the flight, m;
* rotor-saturation time: control periods in which the plant clipped a rotor, times 0.01 s;
* RMSE over t >= 10 s (steady tracking, after the start's catch-up), m;
* compute time per step, us: the flight's own (t, state, reference) sequence replayed through a fresh
  controller, timed with ``timeit`` (``--repeat`` runs, the fastest shown, as timeit advises; the
  controller is reset before each run, so every run computes the very commands of the flight). The plant
  is not in this figure. On a shared 2-core machine the figure varies by about +-30 % between runs.

``--qp-solvers`` also times the MPC's 100 quadratic programs of the spiral's first second (where its
constraints are active) with DAQP, which the MPC uses, and with OSQP at eps 1e-6, if OSQP is installed.
"""

from __future__ import annotations

import argparse
import statistics
import timeit

import numpy as np

from acnfc.baselines import BASELINES, Baseline
from models import QuadrotorParams
from models.state import State
from sims.config.markdown import header, row
from sims.config.tree import ACNFCController, BaselineController, FlightConfig
from sims.effects.disturbance import WhiteNoiseRollMoment
from sims.flight.metrics import rmse
from sims.flight.run import run_flight
from sims.trajectory import Spiral

#: Every controller ``--controllers`` accepts: the paper's ACNFC cascade and the baselines.
CONTROLLERS: tuple[str, ...] = ("acnfc", *BASELINES)

#: Start of the "steady tracking" window, s: every controller has made up the start's 5.1 m/s deficit by then.
STEADY_FROM_S = 10.0

CASES: tuple[tuple[str, WhiteNoiseRollMoment | None], ...] = (("nominal", None), ("disturbed", WhiteNoiseRollMoment()))


def _controller(name: str) -> ACNFCController | BaselineController:
    """``acnfc``: the paper's fuzzy-critic cascade (reproduction option set); otherwise the baseline ``name``."""
    return ACNFCController() if name == "acnfc" else BaselineController(Baseline(name))


def step_time_us(config: FlightConfig, result, repeat: int) -> float:
    """The controller's mean wall time per ``step`` call in us, over the fastest of ``repeat`` replays."""
    params = QuadrotorParams()
    controller = config.controller.build(params, result.control_period)
    spiral = config.trajectory
    inputs = [(float(t), State.from_array(x), spiral(float(t))) for t, x in zip(result.time, result.state)]

    def replay() -> None:
        controller.reset()
        for t, state, reference in inputs:
            controller.step(t, state, reference)

    replay()  # warm-up (compiled kernels, caches)
    runs = timeit.repeat(replay, number=1, repeat=repeat)
    return min(runs) / len(inputs) * 1e6


def result_cells(name: str, case: str, result, micros: float) -> list[str]:
    """One flight's cells of the printed table, in the header's column order."""
    error = np.abs(result.position_error)
    x, y, z = rmse(result)
    mx, my, mz = error.max(axis=0)
    saturation = np.count_nonzero(result.rotors_saturated) * result.control_period
    late = result.position_error[result.time >= STEADY_FROM_S]
    lx, ly, lz = np.sqrt(np.mean(late * late, axis=0)) if len(late) else (np.nan,) * 3
    status = "" if result.outcome.value == "completed" else f" ({result.outcome.value} at {result.diverged_at:.2f} s)"
    return [name, f"{case}{status}", f"{x:.4f}", f"{y:.4f}", f"{z:.4f}", f"{mx:.3f}", f"{my:.3f}", f"{mz:.3f}",
            f"{saturation:.2f}", f"{micros:.0f}", f"{lx:.1e}", f"{ly:.1e}", f"{lz:.1e}"]


def qp_solvers() -> None:
    """DAQP vs OSQP on the MPC's 100 QPs of the first second of the nominal spiral."""
    import time

    from acnfc.baselines.mpc import LinearMPC
    from sims.plant import QuadrotorPlant
    from sims.trajectory import Spiral

    mpc, plant, spiral = LinearMPC(), QuadrotorPlant(), Spiral()
    plant.reset()
    mpc.reset()
    captured = []
    solver = mpc._solver  # each period's QP data are in its f, bupper and blower after the step
    for k in range(100):
        t = k * plant.control_period
        plant.step_controls(mpc.step(t, plant.state, spiral(t)).controls)
        captured.append({"f": solver.f.copy(), "bupper": solver.bupper.copy(), "blower": solver.blower.copy()})
    hessian, constraints = mpc._objective.copy(), mpc._constraint_matrix.copy()  # (daqp.solve takes writable ones)
    n_simple = hessian.shape[0]

    import daqp
    began = time.perf_counter()
    daqp_solutions = [daqp.solve(hessian, qp["f"], constraints, qp["bupper"], qp["blower"])[0] for qp in captured]
    daqp_time = time.perf_counter() - began
    print(f"DAQP (cold start each QP): {len(captured)} QPs in {daqp_time * 1e3:.1f} ms")
    try:
        import osqp
        from scipy import sparse
    except ImportError:
        print("OSQP is not installed: pip install osqp to compare")
        return
    a = sparse.csc_matrix(np.vstack([np.eye(n_simple), constraints]))
    p = sparse.triu(sparse.csc_matrix(hessian), format="csc")
    solver = osqp.OSQP()
    first = captured[0]
    solver.setup(P=p, q=first["f"], A=a, l=np.maximum(first["blower"], -1e30), u=first["bupper"], eps_abs=1e-6,
                 eps_rel=1e-6, max_iter=100000, polishing=False, verbose=False)
    iterations, errors = [], []
    began = time.perf_counter()
    for qp, exact in zip(captured, daqp_solutions):
        solver.update(q=qp["f"], l=qp["blower"], u=qp["bupper"])
        result = solver.solve(raise_error=False)
        iterations.append(result.info.iter)
        errors.append(float(np.abs(result.x[:4] - exact[:4]).max()))
    osqp_time = time.perf_counter() - began
    print(f"OSQP {osqp.__version__} (eps 1e-6, warm): {len(captured)} QPs in {osqp_time * 1e3:.1f} ms, iterations "
          f"median {statistics.median(iterations):.0f}, range {min(iterations)}-{max(iterations)}, "
          f"largest first-input error vs DAQP {max(errors):.1e} N")


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="python -m sims.experiments.reports.controllers", description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5, help="timed replays per flight; the fastest is shown")
    parser.add_argument("--controllers", nargs="+", choices=CONTROLLERS, default=list(CONTROLLERS))
    parser.add_argument("--seed", type=int, default=0, help="seed of the disturbed case's m_x (default 0)")
    parser.add_argument("--qp-solvers", action="store_true", help="also compare DAQP and OSQP on the MPC's QPs")
    args = parser.parse_args(argv)

    print(*header(["controller", "case", "RMSE x (m)", "RMSE y (m)", "RMSE z (m)", "max x (m)", "max y (m)",
                   "max z (m)", "saturation (s)", "step (us)", "RMSE x, t>=10 s", "RMSE y, t>=10 s",
                   "RMSE z, t>=10 s"]), sep="\n")
    for name in args.controllers:
        for case, disturbance in CASES:
            config = FlightConfig(trajectory=Spiral(), controller=_controller(name), disturbance=disturbance,
                                  seed=args.seed)
            result = run_flight(config)
            print(row(result_cells(name, case, result, step_time_us(config, result, args.repeat))), flush=True)
    if args.qp_solvers:
        qp_solvers()


if __name__ == "__main__":
    main()
