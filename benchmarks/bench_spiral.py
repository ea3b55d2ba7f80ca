"""Whole-loop speed of the paper's scenario.

Run:  python benchmarks/bench_spiral.py [--repeat 5] [--critic fuzzy]

Times, as the median of ``--repeat`` runs after one warm-up run (which also loads the compiled kernels):
  * the 40 s spiral with the ACNFC cascade, fuzzy critics, and the Rerun recording written to a temporary
    file: ``run_flight`` + ``write_recording``, the work ``python -m sims.spiral`` does after start-up;
  * the same flight without the recording;
  * bare ``mujoco.mj_step`` of the same model, timestep and duration (no Python callback, no controller):
    the floor any loop over this model pays.
and prints simulated seconds per wall second and the ratio of the loop to bare stepping.
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import mujoco

from acnfc.critics import Critic
from models import QuadrotorParams, load_model
from sims.config.tree import ACNFCController, FlightConfig
from sims.flight.run import run_flight
from sims.output.recording import write_recording
from sims.trajectory import Spiral

from timing import median_seconds  # benchmarks/timing.py, beside this script


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5, help="runs per variant; the median is shown")
    parser.add_argument("--critic", choices=[c.value for c in Critic], default="fuzzy")
    parser.add_argument("--duration", type=float, default=40.0, help="simulated seconds (default 40)")
    args = parser.parse_args(argv)

    config = FlightConfig(trajectory=Spiral(), controller=ACNFCController(Critic(args.critic)), duration=args.duration)
    reference = config.trajectory.positions
    folder = Path(tempfile.mkdtemp())

    def with_recording() -> None:
        result = run_flight(config)
        write_recording(result, folder / "bench.rrd", reference_path=reference(result.time))

    def without_recording() -> None:
        run_flight(config)

    model = load_model()
    n_steps = int(round(args.duration / model.opt.timestep))
    thrust = QuadrotorParams().hover_thrust / 4.0

    def bare() -> None:
        data = mujoco.MjData(model)
        data.ctrl[:] = thrust
        for _ in range(n_steps):
            mujoco.mj_step(model, data)

    with_recording()  # warm-up: numba kernels load (or compile on a fresh machine)
    print(f"{args.duration:g} s spiral, ACNFC with {args.critic} critics, timestep {model.opt.timestep} s, "
          f"median of {args.repeat}")
    base = median_seconds(bare, args.repeat)
    rows = [("loop + recording", median_seconds(with_recording, args.repeat)),
            ("loop, no recording", median_seconds(without_recording, args.repeat)),
            ("bare mujoco.mj_step", base)]
    for name, seconds in rows:
        print(f"  {name:22s} {seconds:7.3f} s   {args.duration / seconds:7.0f} x real time   "
              f"{seconds / base:5.1f} x bare stepping")


if __name__ == "__main__":
    main()
