"""Flies a ``FlightConfig``: builds the plant and the controller, draws the random inputs, calls ``fly``.

This is where the plant, the controller and the trajectory meet; ``python -m sims.fly``, ``sims.spiral``,
campaigns, the benchmark and the tests all fly through ``run_flight``.

Seeding: one ``numpy.random.Generator`` per flight seeded by the flight's own seed draws the disturbance;
each realism effect draws from its own stream of the same seed (``numpy.random.SeedSequence`` spawn keys),
so switching one effect on changes neither the disturbance nor the other effects' draws, and nothing
depends on what else runs in the process.
"""

from __future__ import annotations

import time
from typing import Any, Callable


from acnfc.interface import Controller
from models.params import QuadrotorParams
from models.state import State
from sims.config.tree import FlightConfig, Start, UserTrajectory
from sims.effects.plan import MISMATCH_STREAM, EffectPlan, effect_stream
from sims.flight.loop import fly
from sims.flight.monitor import Monitor
from sims.config.options import flatten
from sims.plant import QuadrotorPlant
from sims.effects.realism import ModelMismatch
from sims.flight.result import FlightResult
from sims.trajectory import smooth_start

__all__ = ["PlantCache", "draws_from_seed", "initial_state", "make_controller", "reference_of", "run_flight"]


def draws_from_seed(config: FlightConfig) -> bool:
    """Whether the flight ``config`` draws anything from its seed: the disturbance, sensor noise, gusts, or a
    per-run spread of the model error (``run_flight``'s draws, the only ones; the plant, the controllers and
    the faults draw nothing). A flight that draws nothing is the same flight under every seed, so a campaign
    flies it once (``sims.experiments.runs.Campaign.single``); tests/test_campaign.py flies each registry cell
    under two seeds to check this function against the flights."""
    realism = config.realism
    mismatch = realism.mismatch
    gust = realism.wind.gust
    return (config.disturbance is not None or realism.sensor_noise.active
            or bool(mismatch.mass_spread or mismatch.inertia_spread)
            or (gust is not None and any(gust.intensity)))



def reference_of(config: FlightConfig) -> Any:
    """The trajectory the vehicle is asked to follow: the config's, loaded if a user's, with its smooth start."""
    trajectory = config.trajectory.load() if isinstance(config.trajectory, UserTrajectory) else config.trajectory
    return smooth_start(trajectory, config.smooth_start_s)


def initial_state(config: FlightConfig, reference: Callable[[float], Any]) -> State:
    """Where the flight starts: at the reference's start (plus ``start_offset``), at rest or on the reference."""
    start = reference(0.0)
    x, y, z = (p + o for p, o in zip(start.position, config.start_offset))
    if config.start is Start.ON_REFERENCE:
        return State(x, y, z, *start.velocity, 0.0, 0.0, start.yaw, 0.0, 0.0, 0.0)
    if config.start_offset == (0.0, 0.0, 0.0):
        return State.hover(*start.position)
    return State.hover(x, y, z)


def make_controller(config: FlightConfig, params: QuadrotorParams, control_period: float) -> Controller:
    """The controller ``config`` asks for, built for the vehicle ``params`` (what it assumes)."""
    return config.controller.build(params, control_period)


class PlantCache:
    """Plants kept between the flights of one process (a campaign worker), one per (vehicle, plant options).

    Building a plant compiles the MJCF, about a tenth of a 40 s flight's cost; ``fly`` resets the plant
    (``QuadrotorPlant.reset``: MuJoCo's data, the parameter block, rotor and wind state), so a flight on a
    reused plant is the flight on a fresh one, bit for bit (tests/test_campaign_batch.py).
    """

    def __init__(self, *, size: int = 8) -> None:
        self._plants: dict[tuple[QuadrotorParams, Any], QuadrotorPlant] = {}
        self._size = size  # bounds the memory when every run draws another vehicle

    def plant(self, params: QuadrotorParams, options: Any, *, vehicle: Any = None) -> QuadrotorPlant:
        """The cached plant of ``params`` and ``options`` (a ``PlantOptions``), built on first use; with a
        ``vehicle`` (a ``models.vehicle.VehicleSpec`` whose parameters are ``params``) that vehicle's plant."""
        key = (params, options, vehicle is not None)
        plant = self._plants.get(key)
        if plant is None:
            if len(self._plants) >= self._size:
                self._plants.clear()
            plant = self._plants[key] = (QuadrotorPlant(vehicle=vehicle, options=options) if vehicle is not None
                                         else QuadrotorPlant(params=params, options=options))
        return plant


def run_flight(
    config: FlightConfig,
    *,
    params: QuadrotorParams | None = None,
    progress: Callable[[int, int], None] | None = None,
    monitor: Monitor | None = None,
    plants: PlantCache | None = None,
) -> FlightResult:
    """Flies ``config`` on a fresh MuJoCo plant, or on one of ``plants`` (reset first: the same flight).

    The result's ``info`` is the config's flat form (``sims.config.options.flatten``) plus, when the model error
    is drawn per run, the drawn values (``drawn.mass_error``, ``drawn.inertia_error``); ``timing`` holds the
    wall time of the flight and of the controller's one-off warm-up (numba kernels).
    """
    # The vehicle: the config's (its model and parameters), unless ``params`` are given (then the paper's model
    # with those parameters, as QuadrotorPlant(params=...) flies).
    vehicle = config.vehicle_spec if params is None else None
    params = params if params is not None else vehicle.params
    # faults: the plant's alone. A plant with faults is built fresh for each flight: only fault-free plants
    # are reused (their reset is what tests/test_campaign_batch.py checks).
    if plants is not None and not config.faults.active:
        plant = plants.plant(params, config.plant, vehicle=vehicle)
    else:
        plant = QuadrotorPlant(params=None if vehicle is not None else params, options=config.plant,
                               faults=config.faults, vehicle=vehicle)
    n = int(round(config.duration / plant.control_period))
    realism = config.realism
    info = flatten(config)
    controller_params = params
    if realism.mismatch.active:
        mass_error, inertia_error = realism.mismatch.draw(effect_stream(config.seed, MISMATCH_STREAM))
        controller_params = ModelMismatch.assumed(params, mass_error, inertia_error)
        info |= {"drawn.mass_error": mass_error, "drawn.inertia_error": inertia_error}
    reference = reference_of(config)
    initial = initial_state(config, reference)
    controller = make_controller(config, controller_params, plant.control_period)
    # One throw-away step first: it loads (on a fresh machine, compiles) the controller's numba kernels,
    # so that the wall time below is the flight's. fly() resets the controller before flying.
    began = time.perf_counter()
    controller.step(0.0, initial, reference(0.0))
    warm_up = time.perf_counter() - began
    inputs = EffectPlan.draw(n, plant.control_period, seed=config.seed, disturbance=config.disturbance,
                             realism=realism)
    began = time.perf_counter()
    result = fly(plant, controller, reference, duration=n * plant.control_period, inputs=inputs,
                 initial_state=initial, limits=config.limits, progress=progress, monitor=monitor, info=info)
    result.timing.update(wall_time_s=time.perf_counter() - began, warm_up_s=warm_up)
    return result
