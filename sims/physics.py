"""The quadrotor as a ``dm_control.mujoco.Physics``: a re-export of ``sims.plant.physics``, its home."""

from sims.plant.physics import ROTOR_NAMES, QuadrotorPhysics

__all__ = ["ROTOR_NAMES", "QuadrotorPhysics"]
