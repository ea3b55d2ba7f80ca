"""Campaign workers fly many runs on reused plants (sims.flight.run.PlantCache): the same flights, bit for bit."""

from __future__ import annotations

import dataclasses

import numpy as np

from models.params import QuadrotorParams
from sims.experiments.scenarios import FUZZY, PD, PRESETS
from sims.flight.run import PlantCache, run_flight

_ARRAYS = ("time", "state", "controls", "rotor_speeds", "rotors_saturated", "attitude_reference", "critic_signal",
           "consequent_norm")


def _short(preset: str, flyer: str, seed: int):
    return dataclasses.replace(PRESETS[preset].config(flyer, seed), duration=1.5)


def test_flights_on_reused_plants_are_the_flights_on_fresh_plants() -> None:
    # Alternating critics, seeds and scenarios on one cache: a plant reused after a windy, lagging flight
    # with another vehicle must carry nothing over (wind block, rotor lag state, rotor sum, saturation count).
    configs = [_short("all", FUZZY, 3), _short("paper-disturbed", PD, 1), _short("rotor-lag", FUZZY, 2),
               _short("all", PD, 4), _short("paper-disturbed", PD, 1)]
    cache = PlantCache()
    reused = [run_flight(config, plants=cache) for config in configs]
    assert len(cache._plants) < len(configs)  # some flights did share a plant
    for config, result in zip(configs, reused):
        fresh = run_flight(config)
        assert (result.outcome, result.message) == (fresh.outcome, fresh.message)
        for name in _ARRAYS:
            a, b = getattr(result, name), getattr(fresh, name)
            assert (a is None and b is None) or np.array_equal(a, b), name
        assert result.info == fresh.info


def test_the_cache_keeps_one_plant_per_vehicle_and_options_and_stays_bounded() -> None:
    cache = PlantCache(size=2)
    config = _short("paper-disturbed", PD, 0)
    params = QuadrotorParams()
    first = cache.plant(params, config.plant)
    assert cache.plant(params, config.plant) is first
    lagging = dataclasses.replace(config.plant, rotor_time_constant=0.015)
    assert cache.plant(params, lagging) is not first
    heavier = dataclasses.replace(params, mass=params.mass * 1.1)
    cache.plant(heavier, config.plant)  # a third key: the cache starts over rather than grow
    assert len(cache._plants) == 1
