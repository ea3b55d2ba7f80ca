"""A vehicle is data: the keys of a vehicle file (TOML), declared once, and the ``QuadrotorParams`` built from one.

A vehicle file holds one quadrotor's physical parameters, flat keys with SI units (``VehicleSpec``'s fields
declare them, each with its unit and meaning), and a ``[sources]`` table that cites, key by key, where each
value comes from. The built-in vehicles live in ``models/vehicles/`` (``BUILTIN_VEHICLES``);
``load_vehicle("crazyflie")`` reads one by name, ``load_vehicle("my_quad.toml")`` a user's file.

Rotor layouts (Eq. 7's order Omega_1..Omega_4 and spin signs, sign +1 spinning about body +z):

* ``x``: the paper's X frame, arms of length ``arm_length`` at 45 degrees to the body axes: rotor 1 at
  (-l, -l), 2 at (+l, -l), 3 at (-l, +l), 4 at (+l, +l) with l = arm_length / sqrt(2), spins (+1, -1, -1, +1)
  (models/quadrotor.xml works the placement out from Eq. 7);
* ``+``: arms along the body axes: rotor 1 at (+L, 0) (front), 2 at (0, +L) (left), 3 at (-L, 0), 4 at (0, -L),
  spins (+1, -1, +1, -1);
* ``explicit``: ``rotor_positions`` (4 x 3, m, body frame) and ``rotor_spins`` (4 signs).

This module knows nothing of MuJoCo: the controllers and every command's ``--help`` read it.
``models.vehicle_model`` builds the MJCF of a vehicle with ``mujoco.MjSpec``.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from models.params import QuadrotorParams

__all__ = ["BUILTIN_VEHICLES", "DEFAULT_VEHICLE", "VEHICLES_DIR", "VehicleError", "VehicleSpec", "keys_markdown",
           "load_vehicle", "vehicle_keys"]

#: Where the built-in vehicle files live.
VEHICLES_DIR: Path = Path(__file__).resolve().parent / "vehicles"

#: The vehicle a flight flies unless told otherwise: the paper's (Table 1; models/quadrotor.xml).
DEFAULT_VEHICLE = "paper"

LAYOUTS = ("x", "+", "explicit")
_X_SPINS = (1, -1, -1, 1)  # Eq. 7 (models.mixing.ROTOR_SPIN_SIGNS)
_PLUS_SPINS = (1, -1, 1, -1)


class VehicleError(ValueError):
    """A vehicle file or name that cannot be flown; the message is one line naming the file and the key."""


def _key(default: Any = dataclasses.MISSING, *, unit: str = "", help: str, source: bool = True) -> Any:
    """A vehicle-file key declared once: its unit, meaning, and whether its value needs a cited source."""
    return field(default=default, metadata={"unit": unit, "help": help, "source": source})


@dataclass(frozen=True)
class VehicleSpec:
    """One vehicle file's keys (each field is one key, with its unit); validated on construction.

    Keys without a default are required in every file. ``sources`` is the file's ``[sources]`` table (key ->
    citation), kept as sorted pairs so that a spec is hashable.
    """

    name: str = _key(help="the vehicle's name (a built-in's file name without .toml)", source=False)
    mass: float = _key(unit="kg", help="total mass m")
    inertia: tuple[float, float, float] = _key(
        unit="kg m^2", help="principal moments of inertia (Ix, Iy, Iz) about the body axes at the centre of mass")
    layout: str = _key(help="rotor layout: x, + or explicit (docstring of models.vehicle)", source=False)
    thrust_coefficient: float = _key(unit="N s^2/rad^2", help="b of T_i = b Omega_i^2")
    drag_torque_coefficient: float = _key(unit="N m s^2/rad^2", help="d of tau_zi = -sign(Omega_i) d Omega_i^2")
    rotor_speed_max_rpm: float = _key(unit="rpm", help="largest rotor speed Omega_max")
    rotor_inertia: float = _key(unit="kg m^2", help="Jp, polar moment of inertia of one rotor (motor bell and "
                                                     "propeller) about its axis, for Eq. 5's gyroscopic terms")
    motor_time_constant: float = _key(unit="s", help="first-order rotor speed lag tau (0: the rotors follow their "
                                                     "command at once, the paper's model)")
    air_density: float = _key(unit="kg/m^3", help="rho of Eq. 4")
    drag_coefficient: float = _key(help="Cd of Eq. 4 (dimensionless)")
    drag_areas: tuple[float, float, float] = _key(unit="m^2", help="(Ax, Ay, Az) of Eq. 4, areas normal to the "
                                                                    "inertial axes")
    arm_length: float | None = _key(None, unit="m", help="centre to rotor axis (layouts x and +)")
    rotor_positions: tuple[tuple[float, float, float], ...] | None = _key(
        None, unit="m", help="4 rotor positions (x, y, z) in the body frame, Eq. 7's order (layout explicit)")
    rotor_spins: tuple[int, ...] | None = _key(None, help="4 spin signs, +1 about body +z (layout explicit)")
    description: str = _key("", help="one line saying what the vehicle is", source=False)
    sources: tuple[tuple[str, str], ...] = field(default=(), compare=False, metadata={
        "unit": "", "help": "[sources] table: key -> where its value comes from", "source": False})

    def __post_init__(self) -> None:
        check = _Checker(self.name or "vehicle")
        check.positive("mass", self.mass)
        check.inertia(self.inertia)
        if self.layout not in LAYOUTS:
            raise VehicleError(f"{self.name}: layout must be one of {', '.join(LAYOUTS)}, got {self.layout!r}")
        for key in ("thrust_coefficient", "drag_torque_coefficient", "rotor_speed_max_rpm", "air_density"):
            check.positive(key, getattr(self, key))
        for key in ("rotor_inertia", "motor_time_constant", "drag_coefficient"):
            check.non_negative(key, getattr(self, key))
        check.vector("drag_areas", self.drag_areas, 3, non_negative=True)
        if self.layout == "explicit":
            if self.rotor_positions is None or self.rotor_spins is None:
                raise VehicleError(f"{self.name}: layout explicit needs rotor_positions and rotor_spins")
            if self.arm_length is not None:
                raise VehicleError(f"{self.name}: arm_length is for layouts x and +; layout explicit gives "
                                   f"rotor_positions")
            if len(self.rotor_positions) != 4:
                raise VehicleError(f"{self.name}: rotor_positions needs 4 rotors, got {len(self.rotor_positions)}")
            for i, position in enumerate(self.rotor_positions):
                check.vector(f"rotor_positions[{i}]", position, 3)
            if len(self.rotor_spins) != 4 or any(s not in (1, -1) or isinstance(s, bool) for s in self.rotor_spins):
                raise VehicleError(f"{self.name}: rotor_spins needs 4 signs, each 1 or -1, got {list(self.rotor_spins)}")
        else:
            if self.rotor_positions is not None or self.rotor_spins is not None:
                raise VehicleError(f"{self.name}: rotor_positions and rotor_spins are for layout explicit; "
                                   f"layout {self.layout} places the rotors from arm_length")
            if self.arm_length is None:
                raise VehicleError(f"{self.name}: layout {self.layout} needs arm_length (m, centre to rotor axis)")
            check.positive("arm_length", self.arm_length)
        params = self.params  # builds (and so checks) the parameters
        weight = params.mass * params.gravity
        if 4.0 * params.thrust_max <= weight:
            raise VehicleError(f"{self.name}: the rotors cannot hover the vehicle: 4 b Omega_max^2 = "
                               f"{4.0 * params.thrust_max:.4g} N is not above its weight m g = {weight:.4g} N")
        from models.mixing import mixing_matrix

        matrix = mixing_matrix(params)
        # Scale each row to unit size before judging: the rows are in N and N m, many orders apart.
        scaled = matrix / np.linalg.norm(matrix, axis=1, keepdims=True)
        if np.linalg.cond(scaled) > 1e8:
            raise VehicleError(f"{self.name}: the rotor layout's mixer (Eq. 7) is singular: these rotor positions "
                               f"and spins cannot set thrust, roll, pitch and yaw torque independently")

    @property
    def params(self) -> QuadrotorParams:
        """The vehicle as ``QuadrotorParams`` (what the plant flies and a controller is designed from)."""
        ix, iy, iz = self.inertia
        ax, ay, az = self.drag_areas
        common = dict(
            thrust_coefficient=float(self.thrust_coefficient),
            drag_torque_coefficient=float(self.drag_torque_coefficient),
            mass=float(self.mass), inertia_x=float(ix), inertia_y=float(iy), inertia_z=float(iz),
            rotor_inertia=float(self.rotor_inertia), rotor_speed_max_rpm=float(self.rotor_speed_max_rpm),
            air_density=float(self.air_density), drag_coefficient=float(self.drag_coefficient),
            area_x=float(ax), area_y=float(ay), area_z=float(az),
            motor_time_constant=float(self.motor_time_constant))
        try:
            if self.layout == "x":
                # l = arm / sqrt(2), written arm * sqrt(0.5): for the paper's 4 cm arm this is Table 1's
                # 0.02 sqrt(2) m to the last bit, so the paper's file gives QuadrotorParams() exactly.
                return QuadrotorParams(arm_moment=float(self.arm_length) * math.sqrt(0.5), **common)
            if self.layout == "+":
                arm = float(self.arm_length)
                positions = ((arm, 0.0, 0.0), (0.0, arm, 0.0), (-arm, 0.0, 0.0), (0.0, -arm, 0.0))
                spins = _PLUS_SPINS
            else:
                positions = tuple(tuple(float(v) for v in p) for p in self.rotor_positions)
                spins = tuple(int(s) for s in self.rotor_spins)
            # arm_moment of an arbitrary layout: the X frame's l of the same mean reach (only drawings use it;
            # the mixer reads the positions).
            reach = sum(math.hypot(x, y) for x, y, _ in positions) / 4.0
            return QuadrotorParams(arm_moment=reach * math.sqrt(0.5), rotor_positions=positions,
                                   rotor_spin_signs=spins, **common)
        except ValueError as error:
            raise VehicleError(f"{self.name}: {error}") from None

    def source(self, key: str) -> str:
        """The citation the file gives for ``key`` ("" if none)."""
        return dict(self.sources).get(key, "")

    @classmethod
    def from_table(cls, table: dict[str, Any], *, where: str) -> VehicleSpec:
        """A spec from a parsed vehicle file (``where`` names it in errors).

        Raises:
          VehicleError: one line naming ``where`` and the key that is missing, unknown or of the wrong type.
        """
        table = dict(table)
        sources = table.pop("sources", {})
        if not isinstance(sources, dict) or not all(isinstance(v, str) for v in sources.values()):
            raise VehicleError(f"{where}: [sources] must be a table of key = \"citation\" strings")
        keys = {f.name: f for f in dataclasses.fields(cls) if f.name != "sources"}
        unknown = sorted(set(table) - set(keys))
        if unknown:
            close = difflib.get_close_matches(unknown[0], list(keys), n=1)
            hint = f" (did you mean {close[0]}?)" if close else ""
            raise VehicleError(f"{where}: unknown key {unknown[0]!r}{hint}")
        missing = [name for name, f in keys.items()
                   if f.default is dataclasses.MISSING and name not in table]
        if missing:
            f = keys[missing[0]]
            unit = f" ({f.metadata['unit']})" if f.metadata["unit"] else ""
            raise VehicleError(f"{where}: missing key {missing[0]}{unit}: {f.metadata['help']}")
        bad_sources = sorted(set(sources) - set(keys))
        if bad_sources:
            raise VehicleError(f"{where}: [sources] cites {bad_sources[0]!r}, which is not a vehicle key")
        values: dict[str, Any] = {}
        for name, value in table.items():
            values[name] = _typed(name, value, keys[name].type, where)
        if not isinstance(values["name"], str) or not values["name"]:
            raise VehicleError(f"{where}: name must be a non-empty string")
        try:
            return cls(**values, sources=tuple(sorted(sources.items())))
        except VehicleError as error:
            raise VehicleError(f"{where}: {str(error).partition(': ')[2]}") from None

    @classmethod
    def read(cls, path: str | Path) -> VehicleSpec:
        """The vehicle file at ``path``.

        Raises:
          VehicleError: one line naming the file, if it cannot be read, is not TOML or is not a vehicle.
        """
        path = Path(path)
        try:
            table = tomllib.loads(path.read_text(encoding="utf-8"))
        except FileNotFoundError:
            raise VehicleError(f"vehicle file not found: {path}") from None
        except OSError as error:
            raise VehicleError(f"cannot read vehicle file {path}: {error.strerror}") from None
        except (tomllib.TOMLDecodeError, UnicodeDecodeError) as error:
            raise VehicleError(f"vehicle file {path} is not valid TOML: {error}") from None
        return cls.from_table(table, where=str(path))


class _Checker:
    def __init__(self, name: str) -> None:
        self.name = name

    def _number(self, key: str, value: Any) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise VehicleError(f"{self.name}: {key} must be a finite number, got {value!r}")
        return float(value)

    def positive(self, key: str, value: Any) -> None:
        if self._number(key, value) <= 0.0:
            raise VehicleError(f"{self.name}: {key} must be positive, got {value!r}")

    def non_negative(self, key: str, value: Any) -> None:
        if self._number(key, value) < 0.0:
            raise VehicleError(f"{self.name}: {key} must be zero or positive, got {value!r}")

    def vector(self, key: str, values: Any, n: int, *, non_negative: bool = False) -> None:
        if not isinstance(values, tuple) or len(values) != n:
            raise VehicleError(f"{self.name}: {key} needs {n} numbers, got {values!r}")
        for v in values:
            (self.non_negative if non_negative else self._number)(key, v)

    def inertia(self, values: Any) -> None:
        self.vector("inertia", values, 3)
        ix, iy, iz = values
        if min(values) <= 0.0:
            raise VehicleError(f"{self.name}: inertia {list(values)} kg m^2 is not positive definite "
                               f"(every principal moment must be positive)")
        # A rigid body's principal moments obey the triangle inequality (Ix + Iy >= Iz, ...); MuJoCo's compiler
        # refuses a body that breaks it, with a message about the body, not the file.
        for a, b, c, axis in ((ix, iy, iz, "z"), (iy, iz, ix, "x"), (iz, ix, iy, "y")):
            if a + b < c * (1.0 - 1e-12):
                raise VehicleError(f"{self.name}: inertia {list(values)} kg m^2 is not a rigid body's: the moment "
                                   f"about {axis} exceeds the sum of the other two")


def _typed(name: str, value: Any, hint: Any, where: str) -> Any:
    """``value`` of key ``name`` converted to the field's type (TOML lists to tuples); refuses the wrong kind."""
    text = str(hint)
    if name in ("name", "layout", "description"):
        if not isinstance(value, str):
            raise VehicleError(f"{where}: {name} must be a string, got {value!r}")
        return value
    if name == "rotor_positions":
        if not isinstance(value, list) or not all(isinstance(row, list) for row in value):
            raise VehicleError(f"{where}: rotor_positions must be a list of [x, y, z] lists (m)")
        return tuple(tuple(row) for row in value)
    if name == "rotor_spins":
        if not isinstance(value, list):
            raise VehicleError(f"{where}: rotor_spins must be a list of 4 signs (1 or -1)")
        return tuple(value)
    if "tuple" in text:
        if not isinstance(value, list):
            raise VehicleError(f"{where}: {name} must be a list of numbers, got {value!r}")
        return tuple(value)
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise VehicleError(f"{where}: {name} must be a number, got {value!r}")
    return float(value)


def vehicle_keys() -> list[dataclasses.Field]:
    """The keys of a vehicle file, in declaration order (for docs and tests)."""
    return [f for f in dataclasses.fields(VehicleSpec) if f.name != "sources"]


def keys_markdown() -> str:
    """The Markdown table of a vehicle file's keys (docs/vehicles.md holds it; a test keeps the two equal)."""
    lines = ["| key | unit | | meaning |", "|---|---|---|---|"]
    for f in vehicle_keys():
        given = "required" if f.default is dataclasses.MISSING else "optional"
        lines.append(f"| `{f.name}` | {f.metadata['unit']} | {given} | {f.metadata['help']} |")
    return "\n".join(lines) + "\n"


def _builtin_names() -> tuple[str, ...]:
    return tuple(sorted(p.stem for p in VEHICLES_DIR.glob("*.toml")))


#: The built-in vehicles, by name (models/vehicles/NAME.toml).
BUILTIN_VEHICLES: tuple[str, ...] = _builtin_names()

_LOADED: dict[tuple, VehicleSpec] = {}


def load_vehicle(name_or_path: str | Path) -> VehicleSpec:
    """A built-in vehicle by name (``BUILTIN_VEHICLES``) or a vehicle file (a path ending in .toml).

    Files are read once per process while unchanged (their modification time and size are the key).

    Raises:
      VehicleError: one line: an unknown name (listing the built-ins), or what is wrong with the file.
    """
    text = str(name_or_path)
    if text in BUILTIN_VEHICLES and not text.endswith(".toml"):
        path = VEHICLES_DIR / f"{text}.toml"
    elif text.endswith(".toml") or "/" in text:
        path = Path(text)
    else:
        close = difflib.get_close_matches(text, BUILTIN_VEHICLES, n=1)
        hint = f" (did you mean {close[0]}?)" if close else ""
        raise VehicleError(f"unknown vehicle {text!r}{hint}: choose a built-in ({', '.join(BUILTIN_VEHICLES)}) "
                           f"or a vehicle file NAME.toml")
    try:
        stat = path.stat()
        key = (str(path.resolve()), stat.st_mtime_ns, stat.st_size)
    except OSError:
        key = None
    if key is not None and key in _LOADED:
        return _LOADED[key]
    spec = VehicleSpec.read(path)
    if key is not None:
        _LOADED[key] = spec
    return spec
