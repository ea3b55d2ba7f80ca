"""Imported by mutmut's fork server before it forks each mutant (tools/mutation.py, ``FORKSERVER`` modules).

A mutant forked from the fork server starts from what this import left loaded: the test modules and the
numba kernels a short flight compiles or loads from numba's cache (about 3 s a process otherwise). It opens
no Rerun recording: Rerun's threads are what makes a plain fork from mutmut's main process hang.
Not a test module (pytest collects ``test_*.py`` only).
"""

import pytest  # noqa: F401 - what every mutant's run imports first

from sims.config import FlightConfig
from sims.options import unflatten
from sims.run import run_flight
from sims.scenario import SpiralConfig, run_spiral

run_spiral(SpiralConfig(duration=0.05))
run_flight(unflatten({"duration": 0.05, "disturbance": "white-noise", "realism.sensor_noise.position_std": 0.01,
                      "realism.wind.steady": [1.0, 0.0, 0.0]}, FlightConfig))
