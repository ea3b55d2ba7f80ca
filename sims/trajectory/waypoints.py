"""Waypoints: a minimum-snap piecewise polynomial through given points, from parameters or a CSV / TOML file."""

import csv
import functools
import math
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from sims.trajectory.base import Reference, as_vector3, param, require_finite, require_positive
from sims.trajectory.minsnap import PiecewisePolynomial, minimum_snap_coefficients

__all__ = ["Waypoints"]

_KIND = "waypoints"
_DEFAULT_POINTS = ((0.0, 0.0, 1.0), (2.0, 0.0, 1.0), (2.0, 2.0, 1.0), (0.0, 2.0, 1.0), (0.0, 0.0, 1.0))
_CSV_HEADERS = {("t", "x", "y", "z"), ("t", "x", "y", "z", "yaw"), ("x", "y", "z"), ("x", "y", "z", "yaw")}
_TOML_KEYS = ("points", "times", "yaws", "speed")


@dataclass(frozen=True)
class Waypoints:
    """A minimum-snap trajectory through ``points``: 7th order per axis per segment, rest to rest.

    The vehicle's reference passes point i exactly at arrival time t_i, with velocity, acceleration and jerk
    zero at the first and the last point and derivatives 1..6 continuous at every interior point (the
    minimum-snap conditions, see ``sims.trajectory.minsnap``). The arrival times are ``times`` when given
    (first 0, strictly increasing); when ``times`` is empty, segment i lasts |p_{i+1} - p_i| / ``speed``, so
    ``speed`` is the average along straight lines and the peak is higher (35/16 of it on a lone segment).
    Yaw: with ``yaws`` (one per point, rad, taken as given: no wrapping, so 0 -> 6 turns almost a full circle)
    the yaw follows its own minimum-snap polynomial over the same times (yaw rate zero at both ends); without,
    yaw is 0. Before t = 0 it holds the first point, from the last time on the last point (at rest).
    """

    kind: ClassVar[str] = _KIND

    points: tuple[tuple[float, float, float], ...] = param(
        _DEFAULT_POINTS, "m", "waypoints (x, y, z), at least 2")  # m
    times: tuple[float, ...] = param(
        (), "s", "arrival time at each point (first 0, increasing); empty: from speed")  # s
    speed: float = param(1.0, "m/s", "average speed over straight lines, used when times is empty")  # m/s
    yaws: tuple[float, ...] = param((), "rad", "yaw at each point (empty: yaw 0)")  # rad

    def __post_init__(self) -> None:
        try:
            raw_points = tuple(self.points)
        except TypeError:
            raise ValueError(f"{_KIND} points (m) must be a sequence of (x, y, z), got {self.points!r}") from None
        points = tuple(as_vector3(_KIND, f"points[{i}]", p, "m") for i, p in enumerate(raw_points))
        if len(points) < 2:
            raise ValueError(f"{_KIND} points (m) must hold at least 2 points, got {len(points)}")
        times = _floats(self.times, "times", "s")
        yaws = _floats(self.yaws, "yaws", "rad")
        require_positive(_KIND, "speed", self.speed, "m/s")
        for name, values in (("times", times), ("yaws", yaws)):
            if values and len(values) != len(points):
                raise ValueError(f"{_KIND} {name} must be empty or one per point ({len(points)}), got {len(values)}")
        if times:
            if times[0] != 0.0:
                raise ValueError(f"{_KIND} times (s) must start at 0, got times[0] = {times[0]!r}")
            for i in range(1, len(times)):
                if times[i] <= times[i - 1]:
                    raise ValueError(f"{_KIND} times (s) must be strictly increasing, got times[{i}] = "
                                     f"{times[i]!r} after times[{i - 1}] = {times[i - 1]!r}")
            arrival = times
        else:
            arrival = [0.0]
            for i in range(1, len(points)):
                distance = math.dist(points[i - 1], points[i])
                if distance == 0.0:
                    raise ValueError(f"{_KIND} points[{i - 1}] and points[{i}] coincide, so speed cannot give a "
                                     "segment time: give times")
                arrival.append(arrival[-1] + distance / self.speed)
            arrival = tuple(arrival)
        object.__setattr__(self, "points", points)
        object.__setattr__(self, "times", times)
        object.__setattr__(self, "yaws", yaws)
        values = np.column_stack([np.asarray(points), np.asarray(yaws) if yaws else np.zeros(len(points))])
        # Derived, not fields: equality, hashing, repr and the configuration see only the parameters.
        object.__setattr__(self, "_arrival", np.asarray(arrival))
        object.__setattr__(self, "_values", values)

    @functools.cached_property
    def _polynomial(self) -> PiecewisePolynomial:
        # Solved on first use, not in __post_init__ (which has checked everything the solve needs): the CLIs
        # build every trajectory kind's default to list its options, and the solve's scipy costs a --help ~0.2 s.
        return PiecewisePolynomial(self._arrival, self._values, minimum_snap_coefficients(self._arrival, self._values))

    @property
    def arrival_times(self) -> tuple[float, ...]:
        """(n_points,) the time (s) at which each point is reached: ``times``, or derived from ``speed``."""
        return tuple(float(t) for t in self._polynomial.times)

    @property
    def duration(self) -> float:
        """The arrival time (s) at the last point, after which the reference holds still."""
        return float(self._polynomial.times[-1])

    @property
    def polynomial(self) -> PiecewisePolynomial:
        """The piecewise polynomial (axes x, y, z, yaw) this trajectory evaluates."""
        return self._polynomial

    def __call__(self, t: float) -> Reference:
        p, v, a, j = self._polynomial.derivatives(t, 3)
        return Reference(position=p[:3], velocity=v[:3], acceleration=a[:3], yaw=p[3], yaw_rate=v[3], jerk=j[:3])

    def positions(self, times: np.ndarray) -> np.ndarray:
        """(n, 3) reference positions at the (n,) times, vectorised."""
        return self._polynomial.evaluate(times, 0)[:, :3]

    @classmethod
    def from_file(cls, path: str | Path, *, speed: float | None = None) -> "Waypoints":
        """Waypoints from a CSV or TOML file (by extension); any problem is a one-line ValueError naming the file.

        CSV: a header line decides the columns: ``t,x,y,z`` or ``t,x,y,z,yaw`` (arrival times given) or
        ``x,y,z`` / ``x,y,z,yaw`` (times from ``speed``); then one point per line. Blank lines and lines
        starting with ``#`` are skipped. TOML: ``points = [[x, y, z], ...]`` and optional ``times``, ``yaws``,
        ``speed``. ``speed`` given here overrides the file's (default 1 m/s).
        """
        path = Path(path)
        if not path.is_file():
            raise ValueError(f"waypoint file {str(path)!r} not found")
        suffix = path.suffix.lower()
        if suffix == ".csv":
            fields = _read_csv(path)
        elif suffix == ".toml":
            fields = _read_toml(path)
        else:
            raise ValueError(f"waypoint file {str(path)!r}: expected a .csv or .toml file, got {path.suffix!r}")
        if speed is not None:
            fields["speed"] = speed
        try:
            return cls(**fields)
        except ValueError as error:
            raise ValueError(f"waypoint file {str(path)!r}: {error}") from None


def _floats(values: Any, name: str, unit: str) -> tuple[float, ...]:
    try:
        items = tuple(values)
    except TypeError:
        raise ValueError(f"{_KIND} {name} ({unit}) must be a sequence of numbers, got {values!r}") from None
    for i, value in enumerate(items):
        require_finite(_KIND, f"{name}[{i}]", value, unit)
    return tuple(float(value) for value in items)


def _read_csv(path: Path) -> dict[str, Any]:
    where = f"waypoint file {str(path)!r}"
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as error:
        raise ValueError(f"{where}: cannot be read ({error})") from None
    header: tuple[str, ...] | None = None
    rows: list[tuple[int, list[float]]] = []
    for number, cells in enumerate(csv.reader(text.splitlines()), start=1):
        cells = [cell.strip() for cell in cells]
        if not any(cells) or cells[0].startswith("#"):
            continue
        if header is None:
            header = tuple(cell.lower() for cell in cells)
            if header not in _CSV_HEADERS:
                raise ValueError(f"{where} line {number}: header must be t,x,y,z[,yaw] or x,y,z[,yaw], "
                                 f"got {','.join(cells)!r}")
            continue
        if len(cells) != len(header):
            raise ValueError(f"{where} line {number}: expected {len(header)} values ({','.join(header)}), "
                             f"got {len(cells)}")
        row = []
        for column, cell in zip(header, cells):
            try:
                value = float(cell)
            except ValueError:
                value = math.nan
            if not math.isfinite(value):
                raise ValueError(f"{where} line {number}: {column} must be a finite number, got {cell!r}")
            row.append(value)
        rows.append((number, row))
    if header is None:
        raise ValueError(f"{where}: empty, expected a header line t,x,y,z[,yaw] or x,y,z[,yaw]")
    if len(rows) < 2:
        raise ValueError(f"{where}: needs at least 2 points, got {len(rows)}")
    columns = {name: [row[k] for _, row in rows] for k, name in enumerate(header)}
    if "t" in columns:  # checked here so that the message can name the line
        if columns["t"][0] != 0.0:
            raise ValueError(f"{where} line {rows[0][0]}: the first t must be 0, got {columns['t'][0]!r}")
        for k in range(1, len(rows)):
            if columns["t"][k] <= columns["t"][k - 1]:
                raise ValueError(f"{where} line {rows[k][0]}: t must be strictly increasing, got "
                                 f"{columns['t'][k]!r} after {columns['t'][k - 1]!r}")
    fields: dict[str, Any] = {"points": tuple(zip(columns["x"], columns["y"], columns["z"]))}
    if "t" in columns:
        fields["times"] = tuple(columns["t"])
    if "yaw" in columns:
        fields["yaws"] = tuple(columns["yaw"])
    return fields


def _read_toml(path: Path) -> dict[str, Any]:
    where = f"waypoint file {str(path)!r}"
    try:
        with path.open("rb") as stream:
            document = tomllib.load(stream)
    except tomllib.TOMLDecodeError as error:
        raise ValueError(f"{where}: not valid TOML ({error})") from None
    except OSError as error:
        raise ValueError(f"{where}: cannot be read ({error})") from None
    unknown = [key for key in document if key not in _TOML_KEYS]
    if unknown:
        raise ValueError(f"{where}: unknown field {unknown[0]!r} (expected {', '.join(_TOML_KEYS)})")
    if "points" not in document:
        raise ValueError(f"{where}: missing field 'points' (a list of [x, y, z])")

    def numbers(value: Any, field: str, count: int | None) -> tuple[float, ...]:
        if not isinstance(value, list) or (count is not None and len(value) != count) or not all(
                isinstance(x, (int, float)) and not isinstance(x, bool) for x in value):
            expected = f"a list of {count} numbers" if count is not None else "a list of numbers"
            raise ValueError(f"{where}: field {field} must be {expected}, got {value!r}")
        return tuple(float(x) for x in value)

    points = document["points"]
    if not isinstance(points, list):
        raise ValueError(f"{where}: field points must be a list of [x, y, z], got {points!r}")
    fields: dict[str, Any] = {"points": tuple(numbers(p, f"points[{i}]", 3) for i, p in enumerate(points))}
    for key in ("times", "yaws"):
        if key in document:
            fields[key] = numbers(document[key], key, None)
    if "speed" in document:
        speed = document["speed"]
        if isinstance(speed, bool) or not isinstance(speed, (int, float)):
            raise ValueError(f"{where}: field speed must be a number (m/s), got {speed!r}")
        fields["speed"] = float(speed)
    return fields
