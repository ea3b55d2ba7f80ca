"""The packaged model is compiled once per process and copied afterwards: the same model, the same flights."""

from __future__ import annotations

import numpy as np

from sims.plant import QuadrotorPlant
from models import loader
from sims.plant.native import BLOCK_SIZE
from sims.flight.run import run_flight

from flights import spiral_config


def _arrays(model) -> dict[str, np.ndarray]:
    return {name: getattr(model, name) for name in dir(model)
            if not name.startswith("_") and isinstance(getattr(model, name, None), np.ndarray)}


def test_a_cached_load_is_the_compiled_model_in_memory_of_its_own(monkeypatch):
    monkeypatch.setattr(loader, "_COMPILED", {})
    compiled = loader.load_model(reserve_userdata=BLOCK_SIZE)
    copied = loader.load_model(reserve_userdata=BLOCK_SIZE)
    assert copied is not compiled and copied._address != compiled._address
    a, b = _arrays(compiled), _arrays(copied)
    assert a.keys() == b.keys() and len(a) > 50
    for name in a:
        assert a[name].shape == b[name].shape and np.array_equal(a[name], b[name], equal_nan=True), name
    assert copied.opt.timestep == compiled.opt.timestep and copied.opt.integrator == compiled.opt.integrator
    # what a plant edits in its model (timestep, payload mass, rotor gains) stays in that model
    copied.opt.timestep = 0.002
    copied.body_mass[1] *= 2.0
    again = loader.load_model(reserve_userdata=BLOCK_SIZE)
    assert again.opt.timestep == compiled.opt.timestep and again.body_mass[1] == compiled.body_mass[1]
    # other arguments, other models
    assert loader.load_model().nuserdata == compiled.nuserdata - BLOCK_SIZE
    assert loader.load_model(reserve_userdata=BLOCK_SIZE, payload_mass=0.1).nbody == compiled.nbody + 1


def test_a_plant_on_a_copied_model_flies_the_flight_of_a_freshly_compiled_one(monkeypatch):
    monkeypatch.setattr(loader, "_COMPILED", {})
    config = spiral_config(duration=2.0)
    fresh = run_flight(config)  # compiles the model
    assert len(loader._COMPILED) == 1
    assert run_flight(config) == fresh  # a copy of it
    plant = QuadrotorPlant()
    assert plant.model.nuserdata >= BLOCK_SIZE
