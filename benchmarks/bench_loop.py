"""The closed loop against a bare ``mj_step`` of the same model and step count, in one process.

Run:  python benchmarks/bench_loop.py [--repeat 7] [--critic fuzzy] [--variant reproduction] [--duration 40]
      python benchmarks/bench_loop.py --flights 20 [--variant flight] [--critic fuzzy] [--duration 40]

Each round times, in turn, with CPU time (``time.process_time``: a loaded machine's waiting does not count):
  * bare ``mujoco.mj_step`` of the quadrotor model for the flight's step count (no callback, no controller);
  * the whole flight without recording (``sims.flight.run.run_flight`` of the spiral's ``FlightConfig``: plant
    construction, set-up, loop, result), which flies the compiled loop (``sims.flight.compiled``);
  * the same flight with the interpreted loop (``SIMS_INTERPRETED_LOOP=1``: ``sims.flight.loop.fly``'s Python);
  * parts of the compiled flight: building the plant (``QuadrotorPlant()``: dm_control's Physics and a copy
    of the compiled MJCF), the flight on a kept plant (``run_flight`` with a ``PlantCache``), and the
    plant's own ``mj_step`` (its model with the native passive callback's drag and gyroscopic terms, hover
    thrusts); the compiled kernel alone is below;
  * parts of the interpreted flight, replayed from the flight's recorded states, references and commands:
      - the controller alone (``ACNFCCascade.step`` on the flight's states: the fused kernel when it applies),
      - the same with the interpreted reference path (``cascade._fused = None``),
      - the compiled kernel alone (``acnfc.kernels.fused.packed_step``, the state already packed),
      - the plant alone (``QuadrotorPlant.step_controls`` with the flight's commands and disturbance),
      - the reference trajectory alone (``Spiral.__call__`` every period);
    the remainder of the interpreted flight is ``fly``'s own bookkeeping (states, lists, the divergence
    check, the result arrays).
Printed: the median over the rounds of each as microseconds per period and as a ratio to the bare step of
the same round (the goal: the flight <= 3x).

With ``--flights N``: N flights (seeds 0..N-1, the Table 9 roll-moment noise) of ``run_flight`` on the circle
and on Eq. 20's spiral with the ``--variant`` preset (default: ``flight``), each flown three ways in one
process: the compiled loop; the interpreted loop (``SIMS_INTERPRETED_LOOP=1``: ``fly``'s Python, the fused
kernel per period); and the interpreted loop with the interpreted cascade (``acnfc.kernels.fused.build`` disabled:
how the flight preset flew before the kernel implemented its switches). The results must be equal (checked);
printed: total CPU seconds of each way and the ratios.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import statistics
import time
from typing import Callable

import mujoco

from acnfc.kernels import fused as _fused
from acnfc.cascade import ACNFCCascade
from acnfc.critics import Critic
from models import QuadrotorParams, load_model
from models.state import State
from sims.config.tree import VARIANTS, ACNFCController, FlightConfig
from sims.effects.disturbance import WhiteNoiseRollMoment
from sims.flight.compiled import ENV_INTERPRETED
from sims.plant import QuadrotorPlant
from sims.flight.run import PlantCache, run_flight
from sims.trajectory import Circle, Spiral


def _cpu(run: Callable[[], object]) -> float:
    began = time.process_time()
    run()
    return time.process_time() - began


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=7, help="rounds; the medians are shown")
    parser.add_argument("--critic", choices=[c.value for c in Critic], default="fuzzy")
    parser.add_argument("--variant", choices=list(VARIANTS), default=None,
                        help="the cascade's preset (default: reproduction; flight with --flights)")
    parser.add_argument("--duration", type=float, default=40.0, help="simulated seconds (default 40)")
    parser.add_argument("--flights", type=int, default=0,
                        help="N > 0: time N flights per trajectory three ways instead (module docstring)")
    args = parser.parse_args(argv)
    if args.flights > 0:
        flights(Critic(args.critic), args.variant or "flight", args.flights, args.duration)
        return

    variant = args.variant or "reproduction"
    cascade_options = VARIANTS[variant]()
    config = FlightConfig(trajectory=Spiral(), controller=ACNFCController(Critic(args.critic), cascade_options),
                          duration=args.duration)
    flown = run_flight(config)  # also the warm-up: numba's kernels load (or compile on a fresh machine)
    n = len(flown.time)
    states = [State(*row) for row in flown.state.tolist()]
    trajectory = config.trajectory
    references = [trajectory(t) for t in flown.time.tolist()]
    commands = [tuple(row) for row in flown.controls.tolist()]
    torques = flown.disturbance_torque.tolist()

    model = load_model()
    thrust = QuadrotorParams().hover_thrust / 4.0

    def bare() -> None:
        data = mujoco.MjData(model)
        data.ctrl[:] = thrust
        for _ in range(n):
            mujoco.mj_step(model, data)

    fused = ACNFCCascade(Critic(args.critic), cascade_options)
    interpreted = ACNFCCascade(Critic(args.critic), cascade_options)
    interpreted._fused = None  # the reference path

    def controller(cascade: ACNFCCascade) -> Callable[[], None]:
        def run() -> None:
            cascade.reset()
            step = cascade.step
            for k in range(n):
                step(k * 0.01, states[k], references[k])
        return run

    def kernel() -> None:
        from acnfc.kernels import fused as _fused

        fused.reset()
        f = fused._fused
        for k in range(n):
            _fused.packed_step(k * 0.01, f._work, f._fdata, f._idata, f._rows, f._buffers)

    plant = QuadrotorPlant()

    def plant_alone() -> None:
        plant.reset(states[0])
        step = plant.step_controls
        for k in range(n):
            step(commands[k], disturbance_torque=torques[k])

    def reference_alone() -> None:
        for k in range(n):
            trajectory(k * 0.01)

    def interpreted_flight() -> None:
        os.environ[ENV_INTERPRETED] = "1"
        try:
            run_flight(config)
        finally:
            del os.environ[ENV_INTERPRETED]

    def compiled_flight() -> None:
        result = run_flight(config)
        assert result.timing["loop"] == "compiled", "the flight did not run the compiled loop"

    stepped = QuadrotorPlant()

    def plant_mj_step() -> None:
        stepped.reset(states[0])
        model, data = stepped.model, stepped.data
        for _ in range(n):
            mujoco.mj_step(model, data, stepped.substeps)

    cache = PlantCache()

    variants: dict[str, Callable[[], None]] = {
        "bare mujoco.mj_step": bare,
        "flight, no recording": compiled_flight,
        "  plant construction": QuadrotorPlant,
        "  flight on a kept plant": lambda: run_flight(config, plants=cache),
        "  the plant's mj_step": plant_mj_step,
        "flight, interpreted loop": interpreted_flight,
        "  controller (fused)": controller(fused),
        "  controller (interpreted)": controller(interpreted),
        "  kernel call alone": kernel if fused._fused is not None else (lambda: None),
        "  plant step_controls": plant_alone,
        "  reference trajectory": reference_alone,
    }
    seconds: dict[str, list[float]] = {name: [] for name in variants}
    ratios: dict[str, list[float]] = {name: [] for name in variants}
    for _ in range(args.repeat):
        round_seconds = {name: _cpu(run) for name, run in variants.items()}
        for name, value in round_seconds.items():
            seconds[name].append(value)
            ratios[name].append(value / round_seconds["bare mujoco.mj_step"])
    print(f"{args.duration:g} s spiral ({n} periods of 0.01 s), ACNFC with {args.critic} critics "
          f"({variant} preset), CPU time, median of {args.repeat} rounds")

    def line(name: str, value: float, ratio: float | None = None) -> None:
        ratio_text = f"   {ratio:5.2f} x bare mj_step" if ratio is not None else ""
        print(f"  {name:32s} {value / n * 1e6:7.1f} us per period{ratio_text}")

    for name in variants:
        line(name, statistics.median(seconds[name]), statistics.median(ratios[name]))
    flight = statistics.median(seconds["flight, interpreted loop"])
    parts = sum(statistics.median(seconds[name]) for name in
                ("  controller (fused)", "  plant step_controls", "  reference trajectory"))
    line("  the rest (fly bookkeeping)", flight - parts)


@contextlib.contextmanager
def _interpreted(loop: bool, cascade: bool):
    """fly's interpreted loop (``loop``) and the cascade's interpreted path (``cascade``) while inside."""
    build = _fused.build
    if loop:
        os.environ[ENV_INTERPRETED] = "1"
    if cascade:
        _fused.build = lambda _cascade: None  # ACNFCCascade looks it up at construction
    try:
        yield
    finally:
        _fused.build = build
        os.environ.pop(ENV_INTERPRETED, None)


def flights(critic: Critic, variant: str, count: int, duration: float) -> None:
    """``--flights``: ``count`` flights per trajectory, compiled, interpreted loop, interpreted cascade."""
    ways = {"compiled loop": (False, False), "interpreted loop (fused kernel per period)": (True, False),
            "interpreted loop and cascade": (True, True)}
    expected_loop = {"compiled loop": "compiled"}
    print(f"{count} flights of {duration:g} s per trajectory, ACNFC with {critic.value} critics ({variant} preset), "
          f"Table 9 roll-moment noise, CPU time (time.process_time)")
    for trajectory in (Circle(), Spiral()):
        configs = [FlightConfig(trajectory=trajectory, controller=ACNFCController(critic, VARIANTS[variant]()),
                                disturbance=WhiteNoiseRollMoment(), duration=duration, seed=seed)
                   for seed in range(count)]
        cache = PlantCache()
        run_flight(configs[0], plants=cache)  # warm-up: numba's kernels load, the seed gains are designed
        seconds: dict[str, float] = {}
        results: dict[str, list] = {}
        for name, (loop, cascade) in ways.items():
            with _interpreted(loop, cascade):
                began = time.process_time()
                results[name] = [run_flight(config, plants=cache) for config in configs]
                seconds[name] = time.process_time() - began
            assert all(r.timing["loop"] == expected_loop.get(name, "interpreted") for r in results[name]), name
        first = results["compiled loop"]
        assert all(r == s for name in ways for r, s in zip(results[name], first)), "the three ways differ"
        periods = sum(r.n_periods for r in first)
        outcomes = sum(r.outcome.value == "completed" for r in first)
        print(f"  {trajectory.kind} ({outcomes}/{count} completed, {periods} periods, results equal):")
        for name in ways:
            print(f"    {name:44s} {seconds[name]:7.2f} CPU s  {seconds[name] / periods * 1e6:6.1f} us per period  "
                  f"{seconds[name] / seconds['compiled loop']:5.1f} x compiled")


if __name__ == "__main__":
    main()
