"""The MuJoCo quadrotor plant in one package: model loader, dm_control Physics, native callback, plant.

* ``models.loader``: ``MODEL_PATH`` (models/quadrotor.xml), ``load_model``, ``ModelLoadError``;
* ``sims.plant.physics``: ``QuadrotorPhysics`` (named getters) and ``ROTOR_NAMES``;
* ``sims.plant.native``: the native ``mjcb_passive`` (Eq. 4 drag, Eq. 5 gyroscopic terms, rotor lag, wind)
  and the layout of the parameter block it reads from ``data.userdata``;
* ``sims.plant.plant``: ``QuadrotorPlant``, ``PlantDivergedError``;
* ``sims.plant.options``: ``PlantOptions`` (no MuJoCo: the configuration tree reads it).

The names below are imported on first use: ``models`` re-exports the loader, and importing it must not
pull in numba and dm_control.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING

__all__ = ["PlantDivergedError", "PlantOptions", "QuadrotorPlant"]

_HOMES = {"PlantDivergedError": "sims.plant.plant", "PlantOptions": "sims.plant.options",
          "QuadrotorPlant": "sims.plant.plant"}

if TYPE_CHECKING:
    from sims.plant.options import PlantOptions
    from sims.plant.plant import PlantDivergedError, QuadrotorPlant


def __getattr__(name: str):
    home = _HOMES.get(name)
    if home is None:
        raise AttributeError(f"module 'sims.plant' has no attribute {name!r}")
    value = getattr(importlib.import_module(home), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(list(globals()) + __all__)
