"""Where the MJCF model lives and how to load it with a clear error when it is missing or malformed."""

from __future__ import annotations

from pathlib import Path

import mujoco

__all__ = ["MODEL_PATH", "ModelLoadError", "load_model"]

#: The quadrotor MJCF shipped with the package (the single source of mass and geometry), models/quadrotor.xml.
MODEL_PATH: Path = Path(__file__).resolve().parents[2] / "models" / "quadrotor.xml"


class ModelLoadError(ValueError):
    """The MJCF file is missing, unreadable or rejected by MuJoCo's compiler."""


def load_model(path: str | Path = MODEL_PATH, *, reserve_userdata: int = 0) -> mujoco.MjModel:
    """Compiles an MJCF file into a ``mujoco.MjModel``.

    Args:
      path: the MJCF file.
      reserve_userdata: doubles appended to the model's ``nuserdata`` (the MJCF's own userdata, if any,
        stays first). The plant reserves ``sims.plant.native.BLOCK_SIZE`` for its native passive callback;
        0 compiles the file exactly as written.

    Raises:
      ModelLoadError: naming the path, if the file does not exist or MuJoCo cannot compile it.
    """
    path = Path(path)
    if not path.is_file():
        raise ModelLoadError(f"quadrotor model not found: {path}")
    if reserve_userdata < 0:
        raise ValueError(f"reserve_userdata must be >= 0 doubles, got {reserve_userdata}")
    try:
        if reserve_userdata == 0:
            return mujoco.MjModel.from_xml_path(str(path))
        # MjSpec compiles to the same model as from_xml_path (every array equal, checked), with the sizes editable.
        spec = mujoco.MjSpec.from_file(str(path))
        spec.nuserdata += reserve_userdata
        return spec.compile()
    except ValueError as error:  # MuJoCo reports XML and compile errors as ValueError
        message = " ".join(str(error).split())
        raise ModelLoadError(f"cannot load quadrotor model {path}: {message}") from None
