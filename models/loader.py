"""Where the MJCF model lives and how to load it with a clear error when it is missing or malformed."""

from __future__ import annotations

import copy
from pathlib import Path

import mujoco

from models.params import QuadrotorParams

__all__ = ["MODEL_PATH", "ModelLoadError", "PAYLOAD_BODY", "load_model"]

#: The quadrotor MJCF shipped with the package (the single source of mass and geometry), models/quadrotor.xml.
MODEL_PATH: Path = Path(__file__).resolve().parent / "quadrotor.xml"


class ModelLoadError(ValueError):
    """The MJCF file is missing, unreadable or rejected by MuJoCo's compiler."""


#: Name of the body a payload is built as (a child of "quadrotor"; sims.plant.faults.Payload).
PAYLOAD_BODY = "payload"


def load_model(path: str | Path = MODEL_PATH, *, reserve_userdata: int = 0, payload_mass: float = 0.0,
               payload_position: tuple[float, float, float] = (0.0, 0.0, 0.0),
               vehicle: QuadrotorParams | None = None, timestep: float | None = None) -> mujoco.MjModel:
    """Compiles an MJCF file (or the model of a vehicle's parameters) into a ``mujoco.MjModel``.

    The packaged model is compiled once per process for each set of arguments; later loads return a copy of
    that compiled model (``mj_copyModel``: the same model, in memory of its own), until the file changes.

    Args:
      path: the MJCF file.
      reserve_userdata: doubles appended to the model's ``nuserdata`` (the MJCF's own userdata, if any,
        stays first). The plant reserves ``sims.plant.native.BLOCK_SIZE`` for its native passive callback;
        0 compiles the file exactly as written.
      payload_mass: kg; if positive, a point mass (body ``PAYLOAD_BODY``, zero inertia of its own) is added
        as a child of body "quadrotor" with ``mujoco.MjSpec`` (the MJCF text is not edited).
      payload_position: m, where the point mass sits in the quadrotor's body frame.
      vehicle: if given, the model is built from these parameters with ``mujoco.MjSpec``
        (``models.vehicle_model.vehicle_spec``) and ``path`` is not read.
      timestep: s, the MuJoCo step of a vehicle's model (default ``models.vehicle_model.TIMESTEP``).

    Raises:
      ModelLoadError: naming the path, if the file does not exist or MuJoCo cannot compile it.
    """
    if vehicle is not None:
        return _vehicle_model(vehicle, timestep, reserve_userdata, payload_mass, payload_position)
    path = Path(path)
    if not path.is_file():
        raise ModelLoadError(f"quadrotor model not found: {path}")
    if reserve_userdata < 0:
        raise ValueError(f"reserve_userdata must be >= 0 doubles, got {reserve_userdata}")
    key = _cache_key(path, reserve_userdata, payload_mass, payload_position)
    if key is not None and key in _COMPILED:
        return copy.copy(_COMPILED[key])  # mj_copyModel: every array, option and size equal, its own memory
    model = _compile(path, reserve_userdata, payload_mass, payload_position)
    if key is not None:
        if len(_COMPILED) >= _CACHE_SIZE:  # payloads drawn per run would otherwise grow it without bound
            _COMPILED.clear()
        _COMPILED[key] = copy.copy(model)  # a private copy: callers edit the model they get (timestep, faults)
    return model


#: Compiled copies of the packaged model, by ``_cache_key``: compiling it costs about 20 ms (a fifth of a
#: 40 s flight with the compiled loop, sims/flight/compiled.py), copying a compiled model about 1 ms.
_COMPILED: dict[tuple, mujoco.MjModel] = {}
_CACHE_SIZE = 8


def _cache_key(path: Path, reserve_userdata: int, payload_mass: float,
               payload_position: tuple[float, float, float]) -> tuple | None:
    """The cache key of a load of the packaged model (its file's modification time and size included, so an
    edited file compiles afresh); None for any other file, which may include others that change unseen."""
    if path.resolve() != MODEL_PATH:
        return None
    stat = path.stat()
    return (stat.st_mtime_ns, stat.st_size, int(reserve_userdata), float(payload_mass),
            tuple(float(p) for p in payload_position))


def _compile(path: Path, reserve_userdata: int, payload_mass: float,
             payload_position: tuple[float, float, float]) -> mujoco.MjModel:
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


def _vehicle_model(params: QuadrotorParams, timestep: float | None, reserve_userdata: int, payload_mass: float,
                   payload_position: tuple[float, float, float]) -> mujoco.MjModel:
    """The compiled MjSpec model of a vehicle, cached as the packaged file's is."""
    from models.vehicle_model import TIMESTEP, vehicle_spec

    if reserve_userdata < 0:
        raise ValueError(f"reserve_userdata must be >= 0 doubles, got {reserve_userdata}")
    step = TIMESTEP if timestep is None else float(timestep)
    key = ("vehicle", params, step, int(reserve_userdata), float(payload_mass),
           tuple(float(p) for p in payload_position))
    if key in _COMPILED:
        return copy.copy(_COMPILED[key])
    spec = vehicle_spec(params, timestep=step)
    spec.nuserdata += reserve_userdata
    if payload_mass > 0.0:
        spec.body("quadrotor").add_body(name=PAYLOAD_BODY, pos=list(payload_position), ipos=[0.0, 0.0, 0.0],
                                        mass=float(payload_mass), inertia=[0.0, 0.0, 0.0])
    try:
        model = spec.compile()
    except ValueError as error:
        message = " ".join(str(error).split())
        raise ModelLoadError(f"cannot build the model of vehicle parameters {params}: {message}") from None
    if len(_COMPILED) >= _CACHE_SIZE:
        _COMPILED.clear()
    _COMPILED[key] = copy.copy(model)
    return model
