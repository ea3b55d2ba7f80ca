"""Plant speed: the cost of a 0.01 s control period against a bare ``mj_step`` of the same model, in one process.

Run:  python benchmarks/bench_plant.py [--seconds 40] [--repeat 5]

Prints, for the model's timestep and the 0.01 s control period, the median over ``--repeat`` rounds (each
round runs every variant once, in turn) of a ``--seconds`` hover flown by
  * bare ``mujoco.mj_step`` (no passive callback at all: the floor the plant cannot beat),
  * ``dm_control``'s ``Physics.step`` (the same step wrapped in dm_control's invalid-state check),
  * ``QuadrotorPlant.step`` with its native passive callback (``sims.plant.native``): drag and gyroscopic
    terms off; on; on with rotor lag,
  * the same plant with the former process-wide PYTHON passive callback (kept only here, for the
    comparison): drag and gyroscopic terms off; on; on with rotor lag,
each as microseconds per control period and as a ratio to the bare step: the median over the rounds of
the ratio within a round, and the ratio of the best (least disturbed) runs. It also checks that the two
callbacks give bit-identical flights.
"""

from __future__ import annotations

import argparse
import time
import weakref
from typing import Any

import mujoco
import numpy as np

from models import QuadrotorParams
from sims.plant import PlantOptions, QuadrotorPlant
from sims.plant import native


# ------------------------------------------------------- the former Python callback (for comparison only)
# The plant's in-stage forces as they were computed before sims.plant.native: a process-wide Python
# dispatcher that finds the plant owning the MjData, entered 4 times per RK4 step. It reads the plant's
# Python-side mirror of the state the native callback reads from data.userdata.
_HANDLERS: dict[int, weakref.ref] = {}


def _python_dispatch(model: mujoco.MjModel, data: mujoco.MjData) -> None:
    reference = _HANDLERS.get(id(data))
    plant = reference() if reference is not None else None
    if plant is not None:
        _python_passive(plant, data)


def _python_passive(plant: QuadrotorPlant, data: mujoco.MjData) -> None:
    v, qvel, qfrc = plant._dof_adr, plant._qvel, plant._py_qfrc_passive
    if plant._drag:
        wx, wy, wz = plant._wind
        vx, vy, vz = qvel[v] - wx, qvel[v + 1] - wy, qvel[v + 2] - wz
        qfrc[v] -= plant._kx * vx * abs(vx)
        qfrc[v + 1] -= plant._ky * vy * abs(vy)
        qfrc[v + 2] -= plant._kz * vz * abs(vz)
    if plant._lagging:
        _python_lagged_rotors(plant, data.time, qvel, qfrc)
    elif plant._gyroscopic:
        h = plant._jp * plant._rotor_sum
        qfrc[v + 3] -= h * qvel[v + 4]
        qfrc[v + 4] += h * qvel[v + 3]


def _python_lagged_rotors(plant: QuadrotorPlant, t: float, qvel: Any, qfrc: Any) -> None:
    w1, w2, w3, w4 = plant._lagged_speeds(t)
    b, ctrl = plant._b, plant._ctrl
    k1, k2, k3, k4 = plant._actuator_ids
    ctrl[k1], ctrl[k2], ctrl[k3], ctrl[k4] = b * w1 * w1, b * w2 * w2, b * w3 * w3, b * w4 * w4
    if plant._gyroscopic:
        s1, s2, s3, s4 = plant._signs
        c1, c2, c3, c4 = plant._lag_command
        v = plant._dof_adr
        h = plant._jp * (s1 * w1 + s2 * w2 + s3 * w3 + s4 * w4)
        rate = (s1 * (c1 - w1) + s2 * (c2 - w2) + s3 * (c3 - w3) + s4 * (c4 - w4)) / plant._lag
        qfrc[v + 3] -= h * qvel[v + 4]
        qfrc[v + 4] += h * qvel[v + 3]
        qfrc[v + 5] -= plant._jp * rate


class PythonCallback:
    """While entered, the Python dispatcher replaces the native callback for ``plant`` (the old path)."""

    def __init__(self, plant: QuadrotorPlant) -> None:
        plant._py_qfrc_passive = memoryview(plant.data.qfrc_passive)
        _HANDLERS[id(plant.data)] = weakref.ref(plant)

    def __enter__(self) -> None:
        mujoco.set_mjcb_passive(_python_dispatch)

    def __exit__(self, *exc) -> None:
        mujoco.set_mjcb_passive(None)
        native.install()


class NoCallback:
    """While entered, no passive callback at all (the bare step)."""

    def __enter__(self) -> None:
        mujoco.set_mjcb_passive(None)

    def __exit__(self, *exc) -> None:
        native.install()


# ---------------------------------------------------------------------------------------- benchmark
def _identical_flights(options: PlantOptions) -> bool:
    """The same random flight under the native and under the Python callback: bit-identical states?"""
    def flight(plant: QuadrotorPlant) -> np.ndarray:
        rng = np.random.default_rng(0)
        plant.reset()
        rows = []
        for _ in range(300):
            plant.step(plant.params.hover_rotor_speed + rng.normal(0.0, 150.0, 4),
                       wind_velocity=rng.normal(0.0, 2.0, 3) if options.drag else None)
            rows.append(np.concatenate([plant.state_vector(), plant.rotor_speeds]))
        return np.array(rows)

    native_flight = flight(QuadrotorPlant(options=options))
    old = QuadrotorPlant(options=options)
    with PythonCallback(old):
        python_flight = flight(old)
    return bool(np.array_equal(native_flight, python_flight))


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=40.0, help="simulated hover per run (default 40)")
    parser.add_argument("--repeat", type=int, default=9, help="rounds (one run of each variant); medians are shown")
    parser.add_argument("--clock", choices=("cpu", "wall"), default="cpu",
                        help="cpu: this process's CPU time (default; robust to other jobs on a shared machine), "
                             "wall: perf_counter")
    args = parser.parse_args(argv)

    params = QuadrotorParams()
    hover = np.full(4, params.hover_rotor_speed)
    thrust = params.thrust_coefficient * params.hover_rotor_speed**2

    plant = QuadrotorPlant()
    n_periods = round(args.seconds / plant.control_period)
    n_steps = n_periods * plant.substeps
    print(f"MuJoCo {mujoco.__version__}, timestep {plant.timestep} s, control period {plant.control_period} s, "
          f"{args.seconds:g} s hover, median of {args.repeat} rounds, {args.clock} time")

    def bare() -> None:
        model, data = plant.model, mujoco.MjData(plant.model)
        data.ctrl[:] = thrust
        with NoCallback():
            for _ in range(n_steps):
                mujoco.mj_step(model, data)

    def dm_control_step() -> None:
        physics = plant.physics.copy(share_model=True)
        physics.data.ctrl[:] = thrust
        with NoCallback():
            for _ in range(n_periods):
                physics.step(plant.substeps)

    def plant_run(options: PlantOptions, *, python: bool):
        flown = QuadrotorPlant(options=options)
        context = PythonCallback(flown) if python else None

        def fly() -> None:
            flown.reset()
            for _ in range(n_periods):
                flown.step(hover)

        def run() -> None:
            if context is None:
                fly()
            else:
                with context:
                    fly()
        return run

    variants = [("no drag, no gyroscopic", PlantOptions(drag=False, gyroscopic=False)),
                ("drag + gyroscopic", PlantOptions()),
                ("drag + gyroscopic + rotor lag", PlantOptions(rotor_time_constant=0.02))]
    rows = [("bare mujoco.mj_step", bare), ("dm_control Physics.step", dm_control_step)]
    rows += [(f"plant (native), {name}", plant_run(options, python=False)) for name, options in variants]
    rows += [(f"plant (Python cb), {name}", plant_run(options, python=True)) for name, options in variants]
    # Round-robin: every round runs each variant once, and a ratio is taken within the round, so a load
    # change on this shared machine between variants moves the absolute times more than the ratios.
    clock = time.process_time if args.clock == "cpu" else time.perf_counter
    seconds: dict[str, list[float]] = {name: [] for name, _ in rows}
    for _ in range(args.repeat):
        for name, run in rows:
            began = clock()
            run()
            seconds[name].append(clock() - began)
    bare_times = np.array(seconds[rows[0][0]])
    print(f"  {'':48s} {'median':>7s}{'':16s}{'x bare':>7s}   {'best':>6s} {'x bare':>7s}")
    for name, _ in rows:
        times = np.array(seconds[name])
        print(f"  {name:48s} {np.median(times) / n_periods * 1e6:7.1f} us per period  {np.median(times / bare_times):7.2f}   "
              f"{times.min() / n_periods * 1e6:6.1f} {times.min() / bare_times.min():7.2f}")
    same = all(_identical_flights(options) for _, options in variants)
    print(f"native and Python callbacks give bit-identical flights (wind, random rotor commands): {same}")


if __name__ == "__main__":
    main()
