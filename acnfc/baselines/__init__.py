"""Baseline controllers flown on the same plant as the ACNFC: PID, geometric SE(3), linear MPC, L1, INDI, RL (PPO).

Every baseline implements ``acnfc.interface.Controller``; ``make_baseline(name)`` builds one by name.
"""

from __future__ import annotations

import enum
import math

from acnfc.interface import Controller
from models.params import QuadrotorParams

__all__ = ["BASELINES", "Baseline", "make_baseline"]


class Baseline(enum.Enum):
    """The baseline controllers, by the name ``--controller`` takes."""

    PID = "pid"  # cascaded PID, discrete pole placement on the hover model
    GEOMETRIC = "geometric"  # Lee, Leok and McClamroch (2010), SE(3)
    MPC = "mpc"  # linear MPC about hover, rotor limits exact (DAQP)
    L1 = "l1"  # L1-adaptive augmentation of the geometric controller (L1Quad)
    INDI = "indi"  # incremental nonlinear dynamic inversion (Smeur et al.; Tal and Karaman)
    RL = "rl"  # a PPO policy (Stable-Baselines3) flown in plain numpy (docs/rl.md)


#: Names accepted by ``make_baseline`` (and by ``python -m sims.spiral --controller``).
BASELINES: tuple[str, ...] = tuple(b.value for b in Baseline)


def make_baseline(name: str | Baseline, *, params: QuadrotorParams | None = None, control_period: float = 0.01) -> Controller:
    """The baseline controller called ``name`` for the vehicle ``params``, stepped every ``control_period`` s.

    Raises:
      ValueError: for a name not in ``BASELINES`` or a non-positive control period.
      ModuleNotFoundError: for ``"mpc"`` when its QP solver (the ``daqp`` package) is not installed.
    """
    if isinstance(name, Baseline):
        name = name.value
    if name not in BASELINES:
        raise ValueError(f"unknown baseline controller {name!r}; choose one of {', '.join(BASELINES)}")
    if not (isinstance(control_period, (int, float)) and math.isfinite(control_period) and control_period > 0.0):
        raise ValueError(f"control_period must be a positive number of seconds, got {control_period!r}")
    params = params if params is not None else QuadrotorParams()
    # Imported on demand: the registry stays importable (and ``--help`` fast) without the MPC's solver.
    if name == "pid":
        from acnfc.baselines.pid import CascadedPID
        return CascadedPID(params, control_period=control_period)
    if name == "geometric":
        from acnfc.baselines.geometric import GeometricController
        return GeometricController(params, control_period=control_period)
    if name == "l1":
        from acnfc.baselines.l1 import L1AdaptiveGeometric
        return L1AdaptiveGeometric(params, control_period=control_period)
    if name == "indi":
        from acnfc.baselines.indi import INDIController
        return INDIController(params, control_period=control_period)
    if name == "rl":
        from acnfc.baselines.rl import RLController
        return RLController(params, control_period=control_period)
    try:
        from acnfc.baselines.mpc import LinearMPC
    except ModuleNotFoundError as error:
        if error.name != "daqp":
            raise
        raise ModuleNotFoundError("the mpc baseline needs the DAQP QP solver: pip install daqp", name="daqp") from None
    return LinearMPC(params, control_period=control_period)
