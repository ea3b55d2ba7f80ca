"""Baseline controllers flown on the same plant as the ACNFC: cascaded PID, geometric SE(3), linear MPC, RL (PPO).

Every baseline implements ``acnfc.interface.Controller``; ``make_baseline(name)`` builds one by name.
"""

from __future__ import annotations

import math

from acnfc.interface import Controller
from models.params import QuadrotorParams

__all__ = ["BASELINES", "make_baseline"]

#: Names accepted by ``make_baseline`` (and by ``python -m sims.spiral --controller``).
BASELINES: tuple[str, ...] = ("pid", "geometric", "mpc", "rl")


def make_baseline(name: str, *, params: QuadrotorParams | None = None, control_period: float = 0.01) -> Controller:
    """The baseline controller called ``name`` for the vehicle ``params``, stepped every ``control_period`` s.

    Raises:
      ValueError: for a name not in ``BASELINES`` or a non-positive control period.
      ModuleNotFoundError: for ``"mpc"`` when its QP solver (the ``daqp`` package) is not installed.
    """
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
