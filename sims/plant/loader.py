"""Where the MJCF model lives and how to load it with a clear error when it is missing or malformed."""

from __future__ import annotations

from pathlib import Path

import mujoco

__all__ = ["MODEL_PATH", "ModelLoadError", "PAYLOAD_BODY", "load_model"]

#: The quadrotor MJCF shipped with the package (the single source of mass and geometry), models/quadrotor.xml.
MODEL_PATH: Path = Path(__file__).resolve().parents[2] / "models" / "quadrotor.xml"


class ModelLoadError(ValueError):
    """The MJCF file is missing, unreadable or rejected by MuJoCo's compiler."""


#: Name of the body a payload is built as (a child of "quadrotor"; sims.faults.Payload).
PAYLOAD_BODY = "payload"


def load_model(path: str | Path = MODEL_PATH, *, reserve_userdata: int = 0, payload_mass: float = 0.0,
               payload_position: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> mujoco.MjModel:
    """Compiles an MJCF file into a ``mujoco.MjModel``.

    Args:
      path: the MJCF file.
      reserve_userdata: doubles appended to the model's ``nuserdata`` (the MJCF's own userdata, if any,
        stays first). The plant reserves ``sims.plant.native.BLOCK_SIZE`` for its native passive callback;
        0 compiles the file exactly as written.
      payload_mass: kg; if positive, a point mass (body ``PAYLOAD_BODY``, zero inertia of its own) is added
        as a child of body "quadrotor" with ``mujoco.MjSpec`` (the MJCF text is not edited).
      payload_position: m, where the point mass sits in the quadrotor's body frame.

    Raises:
      ModelLoadError: naming the path, if the file does not exist or MuJoCo cannot compile it.
    """
    path = Path(path)
    if not path.is_file():
        raise ModelLoadError(f"quadrotor model not found: {path}")
    if reserve_userdata < 0:
        raise ValueError(f"reserve_userdata must be >= 0 doubles, got {reserve_userdata}")
    try:
        if reserve_userdata == 0 and payload_mass == 0.0:
            return mujoco.MjModel.from_xml_path(str(path))
        # MjSpec compiles to the same model as from_xml_path (every array equal, checked), with the sizes editable.
        spec = mujoco.MjSpec.from_file(str(path))
        spec.nuserdata += reserve_userdata
        if payload_mass > 0.0:
            # ipos must be given: left unset (NaN), the compiler puts the mass at pos again (twice as far).
            spec.body("quadrotor").add_body(name=PAYLOAD_BODY, pos=list(payload_position), ipos=[0.0, 0.0, 0.0],
                                            mass=float(payload_mass), inertia=[0.0, 0.0, 0.0])
        return spec.compile()
    except ValueError as error:  # MuJoCo reports XML and compile errors as ValueError
        message = " ".join(str(error).split())
        raise ModelLoadError(f"cannot load quadrotor model {path}: {message}") from None
