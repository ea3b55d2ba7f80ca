"""``PlantOptions``: which of the paper's effects the plant includes.

In a module of its own, without MuJoCo, dm_control or numba: the configuration tree and every command's
``--help`` read it, and importing ``sims.plant.plant`` costs them ~0.5 s. ``sims.plant.plant`` re-exports it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

__all__ = ["PlantOptions"]


#: s, the longest control period: the attitude dynamics of a 40 g quadrotor act within tenths of a second.
MAX_CONTROL_PERIOD = 1.0


@dataclass(frozen=True)
class PlantOptions:
    """Which of the paper's effects the plant includes (all on: Eqs. 3-5 as written)."""

    drag: bool = field(default=True, metadata={"help": "Eq. 4 air drag in f"})
    gyroscopic: bool = field(default=True, metadata={"help": "Jp Omega q, Jp Omega p and Jp Omega_dot of Eq. 5"})
    control_period: float = field(default=0.01, metadata={
        "unit": "s", "help": "zero-order-hold period of the rotor commands (the paper's step)"})
    timestep: float | None = field(default=None, metadata={
        "unit": "s", "help": "MuJoCo step; none keeps the MJCF's (0.01 s, the paper's step)"})
    # s, first-order rotor lag tau (Omega_dot = (Omega_cmd - Omega) / tau); None: the vehicle's motor time constant
    # (QuadrotorParams.motor_time_constant; 0, rotors that follow at once, for the paper's). Must be >= the MuJoCo timestep: RK4's four samples per step cannot resolve a faster
    # exponential (at tau = timestep the thrust impulse of a step is off by 4e-4 relative; at a tenth, 70 %).
    rotor_time_constant: float | None = field(default=None, metadata={
        "unit": "s", "help": "first-order rotor lag tau (0 or none: the vehicle's motor time constant, none for the "
                             "paper's; else at least the MuJoCo timestep)",
        "flags": ("--rotor-time-constant",), "zero_is_none": True})

    def __post_init__(self) -> None:
        if isinstance(self.control_period, (int, float)) and self.control_period > MAX_CONTROL_PERIOD:
            raise ValueError(f"control_period must be at most {MAX_CONTROL_PERIOD:g} s (a slower loop is no "
                             f"attitude control), got {self.control_period!r}")
        if not (math.isfinite(self.control_period) and self.control_period > 0.0):
            raise ValueError(f"control_period must be a positive number of seconds, got {self.control_period!r}")
        if self.timestep is not None and not (math.isfinite(self.timestep) and self.timestep > 0.0):
            raise ValueError(f"timestep must be a positive number of seconds, got {self.timestep!r}")
        tau = self.rotor_time_constant
        if tau is not None and not (math.isfinite(tau) and tau > 0.0):
            raise ValueError(f"rotor_time_constant must be a positive number of seconds or None, got {tau!r}")
