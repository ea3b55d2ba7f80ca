"""The fixed-gain baselines flown by the interpreted loop and by the compiled one, in one process.

Run:  python benchmarks/baseline_loop_speed.py [--duration 30] [--repeat 3] [--names pid,geometric-delay]

For each of the benchmark's fixed-gain rows (``pid``, ``geometric-instant``, ``geometric-delay``, ``indi``, ``l1``,
``mpc`` and the ``-tuned`` designs of each law, ``controllers/<law>-tuned.toml``) and each trajectory (the circle and
Eq. 20's spiral, each from a 1 s smooth start, and the circle again in the benchmark's ``all`` cell: a period of
delay, sensor noise, a 15 ms rotor lag, gusts and a model mismatch, ``sims.experiments.cells``), one
``run_flight`` of the whole flight
(plant construction, set-up, loop, result) is timed with CPU time (``time.process_time``: a loaded machine's
waiting does not count) with the interpreted loop (``SIMS_INTERPRETED_LOOP=1``) and with the compiled loop
(``sims.flight.compiled``), ``--repeat`` times each, alternating; the median is kept. The two results must be
equal (checked: every array ``==``). Printed: flight-seconds per CPU-second of each loop and their ratio, per
flight and over all of them. A warm-up flight of each pair first (numba's JIT or the ahead-of-time module, the
design files, the gains' lru caches) is not timed. The MPC's period is one compiled kernel on both loops
(``acnfc.kernels.mpc``): its ratio is what the compiled loop saves around it (the interpreted loop, the plant's
Python); what the kernel saves over the numpy ``step`` it replaced is measured against a checkout before it.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

from acnfc.baselines import Baseline
from sims.config.tree import BaselineController, FlightConfig
from sims.experiments.cells import flight_of
from sims.flight.compiled import ENV_INTERPRETED
from sims.flight.run import run_flight
from sims.trajectory import Circle, Spiral

NAMES = ("pid", "pid-tuned", "geometric-instant", "geometric-delay", "geometric-tuned", "indi", "indi-tuned", "l1",
         "l1-tuned", "mpc", "mpc-tuned")


def _cpu(config: FlightConfig, interpreted: bool) -> tuple[float, object]:
    if interpreted:
        os.environ[ENV_INTERPRETED] = "1"
    else:
        os.environ.pop(ENV_INTERPRETED, None)
    began = time.process_time()
    result = run_flight(config)
    return time.process_time() - began, result


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=30.0, help="simulated seconds per flight (default 30)")
    parser.add_argument("--repeat", type=int, default=3, help="timed flights per loop; the median is kept")
    parser.add_argument("--names", default=",".join(NAMES), help="comma-separated baseline names (default: all "
                                                                  "fixed-gain rows of the benchmark)")
    args = parser.parse_args(argv)
    names = [n for n in args.names.split(",") if n]
    unknown = [n for n in names if n not in {b.value for b in Baseline}]
    if unknown or args.duration <= 0.0 or args.repeat < 1:
        parser.error(f"unknown baseline {unknown[0]!r}" if unknown else "--duration and --repeat must be positive")
    effects = flight_of("all")
    trajectories = {"circle": dict(trajectory=Circle(), smooth_start=1.0),
                    "spiral": dict(trajectory=Spiral(), smooth_start=1.0),
                    "circle, all": dict(trajectory=Circle(), smooth_start=1.0, realism=effects.realism,
                                        plant=effects.plant, disturbance=effects.disturbance)}
    print(f"{'controller':<18} {'trajectory':<15} {'interpreted x':>13} {'compiled x':>11} {'ratio':>6}  loop")
    total_slow = total_fast = flown = 0.0
    for name in names:
        for label, fields in trajectories.items():
            config = FlightConfig(controller=BaselineController(Baseline(name)), duration=args.duration, seed=1,
                                  **fields)
            _cpu(config.replace(duration=0.5), True), _cpu(config.replace(duration=0.5), False)  # warm-up
            slow, fast = [], []
            for _ in range(args.repeat):
                seconds, slow_result = _cpu(config, True)
                slow.append(seconds)
                seconds, fast_result = _cpu(config, False)
                fast.append(seconds)
                if not fast_result == slow_result:
                    raise SystemExit(f"{name} on {label}: the compiled flight differs from the interpreted one")
            simulated = fast_result.n_periods * fast_result.control_period
            s, f = statistics.median(slow), statistics.median(fast)
            total_slow, total_fast, flown = total_slow + s, total_fast + f, flown + simulated
            print(f"{name:<18} {label:<15} {simulated / s:13.0f} {simulated / f:11.0f} {s / f:6.2f}  "
                  f"{fast_result.timing['loop']}", flush=True)
    os.environ.pop(ENV_INTERPRETED, None)
    print(f"{'all':<18} {'':<15} {flown / total_slow:13.0f} {flown / total_fast:11.0f} "
          f"{total_slow / total_fast:6.2f}  ({flown:.0f} flight-seconds each way; x = flight-seconds per CPU-second)")


if __name__ == "__main__":
    main()
