"""The quadrotor as a ``dm_control.mujoco.Physics``: named access and semantic getters.

dm_control is the user's choice for addressing the model by name and, later, for a dm_env environment.
Its ``Physics.step`` wraps ``mujoco.mj_step`` in an invalid-state check; the plant's hot loop calls
``mujoco.mj_step`` on ``physics.model.ptr`` / ``physics.data.ptr`` directly (see docs/plant.md for the
measured difference) and uses this class for everything that is not per-step.
"""

from __future__ import annotations

import os
from pathlib import Path

import mujoco
import numpy as np

from models.loader import MODEL_PATH, ModelLoadError, load_model
from sims.plant.native import BLOCK_SIZE


def _import_dm_control():
    """dm_control's MuJoCo wrapper, imported with its OpenGL backend off whatever ``MUJOCO_GL`` says.

    dm_control loads (or, for a name it does not know, refuses) the backend ``MUJOCO_GL`` names as it is
    imported; nothing of it renders here (``sims.output.render`` makes its own context), so a flight that
    renders nothing must not depend on the user's choice of backend. ``MUJOCO_GL`` is restored afterwards,
    for the renderer to read.
    """
    requested = os.environ.get("MUJOCO_GL")
    os.environ["MUJOCO_GL"] = "disable"
    try:
        from dm_control import mujoco as dm_mujoco
        from dm_control.mujoco import wrapper
    finally:
        if requested is None:
            del os.environ["MUJOCO_GL"]
        else:
            os.environ["MUJOCO_GL"] = requested
    return dm_mujoco, wrapper


dm_mujoco, wrapper = _import_dm_control()

__all__ = ["ROTOR_NAMES", "QuadrotorPhysics"]

#: Actuator and site names of models/quadrotor.xml, in Eq. 7's order Omega_1..Omega_4.
from models.vehicle_model import ROTOR_NAMES  # noqa: E402 - one list of the rotor names, beside the model builder


class QuadrotorPhysics(dm_mujoco.Physics):
    """Physics with getters in the paper's terms (dm_control suite style)."""

    @classmethod
    def load(cls, path: str | Path = MODEL_PATH, *, payload_mass: float = 0.0,
             payload_position: tuple[float, float, float] = (0.0, 0.0, 0.0), vehicle=None,
             timestep: float | None = None) -> QuadrotorPhysics:
        """Compiles the MJCF at ``path`` (clear ``ModelLoadError`` naming the path if it fails).

        The model reserves the plant's parameter block at the end of its userdata (``sims.plant.native``).
        A positive ``payload_mass`` (kg) adds a point mass at ``payload_position`` (m, body frame) with
        ``mujoco.MjSpec`` (``models.loader.load_model``). ``vehicle`` (a ``QuadrotorParams``) builds the model of
        those parameters instead of reading ``path`` (``models.vehicle_model``), with MuJoCo step ``timestep``.
        """
        model = load_model(path, reserve_userdata=BLOCK_SIZE, payload_mass=payload_mass,
                           payload_position=payload_position, vehicle=vehicle, timestep=timestep)
        missing = [name for name in ROTOR_NAMES if _id_or_none(model, "actuator", name) is None]
        if _id_or_none(model, "body", "quadrotor") is None or missing:
            what = "body 'quadrotor'" if not missing else f"actuators {missing}"
            raise ModelLoadError(f"quadrotor model {path} lacks {what}")
        # dm_control wraps the compiled model; its .ptr is the very mujoco.MjModel we compiled.
        return cls.from_model(wrapper.MjModel(model))

    def position(self) -> np.ndarray:
        """Returns the (3,) inertial position of the centre of mass in m."""
        return self.named.data.xpos["quadrotor"].copy()

    def quat_wxyz(self) -> np.ndarray:
        """Returns the (4,) body orientation quaternion, MuJoCo's (w, x, y, z) order."""
        return self.named.data.xquat["quadrotor"].copy()

    def linear_velocity(self) -> np.ndarray:
        """Returns the (3,) inertial velocity in m/s (free joint qvel[0:3])."""
        return self.named.data.qvel["root"][0:3].copy()

    def body_rates(self) -> np.ndarray:
        """Returns the (3,) body angular rates (p, q, r) in rad/s (free joint qvel[3:6])."""
        return self.named.data.qvel["root"][3:6].copy()

    def rotor_thrusts(self) -> np.ndarray:
        """Returns the (4,) rotor thrusts in N (the actuators' ctrl)."""
        return self.named.data.ctrl[list(ROTOR_NAMES)].copy()

    def rotor_site_positions(self) -> np.ndarray:
        """Returns the (4, 3) world positions of the rotor sites in m."""
        return self.named.data.site_xpos[list(ROTOR_NAMES)].copy()


def _id_or_none(model: mujoco.MjModel, kind: str, name: str) -> int | None:
    obj = {"actuator": mujoco.mjtObj.mjOBJ_ACTUATOR, "body": mujoco.mjtObj.mjOBJ_BODY}[kind]
    index = mujoco.mj_name2id(model, obj, name)
    return None if index < 0 else index
