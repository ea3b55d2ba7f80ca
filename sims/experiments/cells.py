"""The cell registry: every named effect setting of every experiment, each defined once.

A *cell* is a named set of flat configuration settings (``sims.config.options`` keys such as
``"realism.control_delay": 1``) that an experiment adds to its base flight: the benchmark's cells, the campaign's
presets, the stress test's units, the tuning splits' effect cells, the RL randomisation's ranges, the
reproduction's stronger roll moment and the scripts of ``benchmarks/`` all read theirs from here by name, so that
a value changed here changes every experiment using that cell.
``python -m sims.experiments.cells --write`` regenerates docs/cells.md from it.

A cell is declared (``Entry``) in one of three ways, which may be combined:

* a *level* of a unit: ``UNITS[unit]`` scaled by ``magnitude`` (``delay-2`` is 2 x ``delay``; the stress test's
  magnitudes are levels of the same units, ``sims.experiments.stress``);
* *parts*: the settings of other cells together (``all`` is ``delay-1 + noise + lag-15ms + gust-7.7 +
  mismatch-spread-30``); two parts may not set one key to different values;
* literal ``settings``, applied last (alone, or overriding a level's keys: ``rotor-loss-30-at-5s``).

Where the experiments used to define a setting each for itself, some disagreed; each distinct setting has its
own name here, and the registry shows the difference rather than unifying it (every flight stayed bit for bit
what it was):

* sensor noise: ``noise`` (1 cm, 2 cm/s, 5 mrad, 0.05 rad/s: the benchmark's, reports.robust's, the tuning's
  validation noise and the RL ranges' maximum) and ``noise-mild`` (2 mm, 5 mm/s, 2 mrad, 10 mrad/s: the
  campaign's sensor-noise preset and the stress test's noise unit) are two units, not multiples of each other
  (the ratios are 5, 4, 2.5, 5); the tuning's "half noise" is exactly ``noise-half`` (0.5 x ``noise``);
  sims/experiments/reports/rl.py's noise is ``noise-rate-0.02`` (``noise`` with rate noise 0.02 rad/s, not 0.05);
* mismatch: ``mismatch+30`` / ``mismatch-30`` are fixed errors on every seed (the benchmark's single-effect
  cells); ``mismatch-spread-30`` draws them per run within +-30 % (the benchmark's ``all``, reports.robust's
  "mismatch"); ``mismatch-spread-10-20`` draws mass within 10 % and inertia within 20 % (the campaign's
  "mismatch"); the stress test's ``mass-error`` unit errs on the mass alone, and so does
  sims/experiments/reports/adaptive.py's ``vehicle-mass+30%`` (the controller assumes 1/1.3 of the mass: -23.1 %, not
  -30 %);
* everything together: ``all`` (the benchmark's: delay 1, noise, lag 15 ms, gusts W20 7.7, spread 30 %),
  ``all-max`` (reports.robust's "combined": delay 2, noise, lag 30 ms, gusts W20 15, spread 30 %) and
  ``all-mild`` (the campaign's "all": noise-mild, delay 1, lag 15 ms, 2 m/s wind with gusts W20 7.7,
  spreads 10/20 %);
* wind: the campaign's "wind" adds a 2 m/s steady wind to the gusts (``wind-2+gust-7.7``), the benchmark's
  ``gust-7.7`` has none; sims/experiments/reports/rl.py's gust is ``gust-dryden`` (``DrydenGust``'s defaults, not
  the MIL-F-8785C low-altitude form of every other gust cell);
* rotor fault: the benchmark's ``rotor-loss-30`` (and the stress test) fail rotor 1 at t = 2 s,
  sims/experiments/reports/faults.py's ``rotor-loss-30-at-5s`` at t = 5 s;
* an external push: only sims/experiments/reports/adaptive.py's ``push-20-20-40mN``, a constant force from the start;
* the base differs, not the cell: ``nominal`` adds nothing, and the campaign and the stress test fly it on
  Table 9's roll moment, the benchmark, the tuning splits, reports.robust and reports.rl without any (the
  benchmark flies the roll moment as its own cell, ``roll-moment``).
"""

from __future__ import annotations

import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterator, Mapping, Sequence

from sims.config.docs import page_main
from sims.config.options import ConfigError, unflatten
from sims.config.tree import FlightConfig
from sims.effects.disturbance import WhiteNoiseRollMoment
from sims.effects.realism import Realism
from sims.plant import PlantOptions

__all__ = ["AXIS_KEYS", "Cell", "Entry", "REGISTRY", "Selection", "UNITS", "Unit", "cell", "cells_named",
           "check_name", "flight_of", "level", "markdown", "realism_and_plant", "settings_of"]

DOC_PATH = Path(__file__).resolve().parents[2] / "docs" / "cells.md"

#: Keys a cell may not set: the trajectory, the controller, the seed and the flight's length belong to the
#: experiments' other axes.
AXIS_KEYS = ("trajectory", "controller", "seed", "duration", "smooth_start")


def check_name(name: Any, what: str) -> None:
    """``ValueError`` unless ``name`` is a word usable in scenario names (``"<trajectory>/<cell>"``) and lists."""
    if not isinstance(name, str) or not name or any(c in name for c in "/|,\n\t ") or name != name.strip():
        raise ValueError(f"{what} name must be a non-empty word without '/', '|', ',' or spaces, got {name!r}")


#: The paper's disturbed case (Table 9's roll moment), on which a cell's settings are checked: the base of the
#: campaign and the stress test, so that a cell may set the roll moment's std alone (on the benchmark's
#: undisturbed base such a cell must name the disturbance too, as ``roll-moment`` does).
_CHECK_BASE = FlightConfig(disturbance=WhiteNoiseRollMoment())


def _check_settings(settings: Mapping[str, Any], what: str) -> FlightConfig:
    try:
        return unflatten(dict(settings), FlightConfig, base=_CHECK_BASE)
    except (ConfigError, ValueError) as error:
        raise ValueError(f"{what}: {error}") from None


# ---------------------------------------------------------------------------------------------- units
@dataclass(frozen=True)
class Unit:
    """One effect's unit: its flat settings at magnitude 1, from which every level of the effect derives.

    ``at(m)`` multiplies each number (each element of a vector) by m, except the keys in ``fixed``, which hold
    at every magnitude (a gust's kind, the com-shift payload's mass); an ``integer`` unit rounds to whole
    numbers (control periods).
    """

    name: str
    settings: Mapping[str, Any]  # flat keys at magnitude 1
    label: str  # the magnitude's unit in tables: "periods", "s", "m/s", "kg", "m", "x" (multiples), "" (fraction)
    description: str
    fixed: tuple[str, ...] = ()  # keys not scaled
    integer: bool = False

    def __post_init__(self) -> None:
        check_name(self.name, "unit")
        unknown = set(self.fixed) - set(self.settings)
        if unknown:
            raise ValueError(f"unit {self.name!r}: fixed keys {sorted(unknown)} are not among its settings")
        # keys and kinds checked at 0.1 units, a level every unit accepts (1 is not: a mass spread of 100 %)
        _check_settings(self.at(0.1), f"unit {self.name!r}")

    def at(self, magnitude: float) -> dict[str, Any]:
        """The flat settings at ``magnitude`` units, in the declared key order."""
        out: dict[str, Any] = {}
        for key, value in self.settings.items():
            if key in self.fixed:
                out[key] = value
            elif isinstance(value, (tuple, list)):
                out[key] = tuple(magnitude * v for v in value)
            elif self.integer:
                out[key] = int(round(magnitude * value))
            else:
                out[key] = magnitude * value
        return out



#: One unit per effect (two for sensor noise, whose two profiles are not multiples of each other).
UNITS: dict[str, Unit] = {u.name: u for u in (
    Unit("delay", {"realism.control_delay": 1}, "periods", "control delay of one 10 ms control period", integer=True),
    Unit("noise", {"realism.sensor_noise.position_std": 0.01, "realism.sensor_noise.velocity_std": 0.02,
                   "realism.sensor_noise.attitude_std": 0.005, "realism.sensor_noise.rate_std": 0.05}, "x",
         "sensor-noise std 1 cm, 2 cm/s, 5 mrad, 0.05 rad/s (the benchmark's)"),
    Unit("noise-mild", {"realism.sensor_noise.position_std": 0.002, "realism.sensor_noise.velocity_std": 0.005,
                        "realism.sensor_noise.attitude_std": 0.002, "realism.sensor_noise.rate_std": 0.01}, "x",
         "sensor-noise std 2 mm, 5 mm/s, 2 mrad, 10 mrad/s (the campaign's and the stress test's; not a multiple "
         "of noise)"),
    Unit("lag", {"plant.rotor_time_constant": 1.0}, "s", "first-order rotor lag, time constant in s"),
    Unit("gust", {"realism.wind.gust": "low-altitude", "realism.wind.gust.w20": 1.0}, "m/s",
         "Dryden gusts, MIL-F-8785C low altitude, by W20 (the mean wind at 20 ft)", fixed=("realism.wind.gust",)),
    Unit("wind", {"realism.wind.steady": (1.0, 0.0, 0.0)}, "m/s", "steady wind along +x"),
    Unit("mismatch", {"realism.mismatch.mass_error": 1.0, "realism.mismatch.inertia_error": 1.0}, "",
         "the controller assumes mass and inertia (1 + magnitude) times the vehicle's, on every seed"),
    Unit("mass-error", {"realism.mismatch.mass_error": 1.0}, "", "the controller assumes the mass (1 + magnitude) "
                                                                 "times the vehicle's"),
    Unit("mismatch-spread", {"realism.mismatch.mass_spread": 1.0, "realism.mismatch.inertia_spread": 1.0}, "",
         "mass and inertia errors drawn per run, uniform within +-magnitude"),
    Unit("payload", {"faults.payload.mass": 1.0}, "kg", "a point payload at the centre of mass, carried from the "
                                                        "start"),
    Unit("com-shift", {"faults.payload.mass": 0.010, "faults.payload.position": (1.0, 0.0, 0.0)}, "m",
         "a 10 g payload offset along body x", fixed=("faults.payload.mass",)),
    Unit("rotor-loss", {"faults.rotor.loss": (1.0, 0.0, 0.0, 0.0), "faults.rotor.time": 2.0}, "",
         "rotor 1 loses this fraction of its thrust and drag torque at t = 2 s", fixed=("faults.rotor.time",)),
    Unit("roll-moment", {"disturbance": "white-noise", "disturbance.std": WhiteNoiseRollMoment().std}, "x",
         "the paper's white-noise roll moment m_x, multiples of Table 9's std (1.1e-3 N m)", fixed=("disturbance",)),
)}


def level(unit: str, magnitude: float) -> dict[str, Any]:
    """The flat settings of ``magnitude`` units of ``unit`` (``UNITS``), as the registry holds it now."""
    if unit not in UNITS:
        raise ValueError(f"unknown unit {unit!r}; choose from {', '.join(UNITS)}")
    return UNITS[unit].at(magnitude)


# ---------------------------------------------------------------------------------------------- cells
@dataclass(frozen=True)
class Cell:
    """One effect cell as an experiment flies it: a name and the flat configuration settings it adds.

    ``kind`` groups cells of one effect at different levels (``delay`` for ``delay-1`` and ``delay-2``; the
    benchmark's ``--quick`` keeps the first cell of each kind); ``derivation`` says how a registry cell's
    settings were made (``2 x delay``; empty for literal settings and for a user's cells from a file).
    """

    name: str
    settings: Mapping[str, Any] = field(default_factory=dict)  # flat keys, e.g. realism.control_delay
    kind: str = ""  # default: the name up to its first '-'
    description: str = ""  # one line for tables
    derivation: str = ""

    def __post_init__(self) -> None:
        check_name(self.name, "cell")
        if not isinstance(self.settings, Mapping):
            raise ValueError(f"cell {self.name!r}: settings must be a table of configuration keys, got "
                             f"{self.settings!r}")
        for key in self.settings:
            if key.split(".")[0] in AXIS_KEYS:
                raise ValueError(f"cell {self.name!r}: {key!r} is set by the benchmark's trajectory, controller or "
                                 f"seed axis, not by a cell")
        _check_settings(self.settings, f"cell {self.name!r}")
        if not self.kind:
            object.__setattr__(self, "kind", self.name.split("-")[0])
        check_name(self.kind, f"cell {self.name!r}: kind")


@dataclass(frozen=True)
class Entry:
    """One registry cell as declared: a level of a unit, parts, literal settings, or a mix (applied in that order)."""

    name: str
    kind: str
    description: str
    unit: str = ""  # a level: UNITS[unit] at magnitude
    magnitude: float = 1.0
    parts: tuple[str, ...] = ()  # other registry cells whose settings it holds
    settings: Mapping[str, Any] = field(default_factory=dict)  # literal, applied last

    def __post_init__(self) -> None:
        check_name(self.name, "cell")
        check_name(self.kind, f"cell {self.name!r}: kind")
        if self.unit and self.unit not in UNITS:
            raise ValueError(f"cell {self.name!r}: unknown unit {self.unit!r}; choose from {', '.join(UNITS)}")

    def derivation(self) -> str:
        """How the settings derive: ``2 x delay``, ``delay-2 + noise``, ``... with rate_std``."""
        words = [f"{self.magnitude:g} x {self.unit}"] if self.unit else []
        words += list(self.parts)
        text = " + ".join(words)
        if text and self.settings:
            text += ", with " + ", ".join(f"`{key}`" for key in self.settings)
        return text


def _level(name: str, unit: str, magnitude: float, kind: str, description: str,
           settings: Mapping[str, Any] | None = None) -> Entry:
    return Entry(name, kind, description, unit=unit, magnitude=magnitude, settings=settings or {})


def _parts(name: str, kind: str, description: str, *parts: str) -> Entry:
    return Entry(name, kind, description, parts=parts)


def _literal(name: str, kind: str, description: str, settings: Mapping[str, Any]) -> Entry:
    return Entry(name, kind, description, settings=settings)


#: Every named cell, the benchmark's first (in its leaderboard order), then those of the other experiments.
REGISTRY: dict[str, Entry] = {e.name: e for e in (
    # the benchmark's (sims.experiments.benchmark.CELLS)
    _literal("nominal", "nominal", "nothing added: the experiment's base case alone", {}),
    _level("roll-moment", "roll-moment", 1, "roll-moment", "the paper's white-noise roll moment (Table 9, 1.1e-3 N m)"),
    _level("delay-1", "delay", 1, "delay", "1 control period (10 ms) of delay"),
    _level("delay-2", "delay", 2, "delay", "2 control periods (20 ms) of delay"),
    _level("noise", "noise", 1.0, "noise", "sensor noise 1 cm, 2 cm/s, 5 mrad, 0.05 rad/s (std)"),
    _level("noise-half", "noise", 0.5, "noise", "half of it: 5 mm, 1 cm/s, 2.5 mrad, 0.025 rad/s"),
    _level("lag-15ms", "lag", 0.015, "lag", "first-order rotor lag, 15 ms"),
    _level("lag-30ms", "lag", 0.030, "lag", "first-order rotor lag, 30 ms"),
    _level("gust-7.7", "gust", 7.7, "gust", "Dryden gusts, MIL-F-8785C low altitude, W20 7.7 m/s"),
    _level("gust-15", "gust", 15.0, "gust", "Dryden gusts, W20 15 m/s"),
    _level("mismatch+30", "mismatch", 0.3, "mismatch", "controller assumes mass and inertia 30 % high"),
    _level("mismatch-30", "mismatch", -0.3, "mismatch", "controller assumes mass and inertia 30 % low"),
    _parts("all", "all", "delay 1, noise, lag 15 ms, gusts W20 7.7, mass and inertia U(-30 %, +30 %) per run",
           "delay-1", "noise", "lag-15ms", "gust-7.7", "mismatch-spread-30"),
    _level("payload-20g", "payload", 0.02, "payload", "a 20 g point payload (half the vehicle's mass)"),
    _level("payload-10g-off-centre", "com-shift", 0.01, "payload", "a 10 g payload 1 cm off the centre of mass"),
    _level("rotor-loss-30", "rotor-loss", 0.3, "rotor", "rotor 1 loses 30 % of its thrust and drag torque at t = 2 s"),
    # sims/experiments/reports/robust.py's "mismatch" and "combined"
    _level("mismatch-spread-30", "mismatch-spread", 0.3, "mismatch",
           "mass and inertia errors drawn per run, uniform within +-30 %"),
    _parts("all-max", "all", "every effect at the benchmark's strongest level: delay 2, noise, lag 30 ms, gusts W20 "
                             "15, mass and inertia U(-30 %, +30 %) per run",
           "delay-2", "noise", "lag-30ms", "gust-15", "mismatch-spread-30"),
    # the campaign's presets (sims.experiments.scenarios.PRESETS)
    _literal("no-roll-moment", "roll-moment", "without the paper's white-noise roll moment (Table 8's case)",
             {"disturbance": "none"}),
    _level("noise-mild", "noise-mild", 1.0, "noise", "sensor noise 2 mm, 5 mm/s, 2 mrad, 10 mrad/s (std)"),
    _level("wind-2", "wind", 2.0, "wind", "steady wind 2 m/s along +x"),
    _parts("wind-2+gust-7.7", "wind", "steady wind 2 m/s along +x with Dryden gusts W20 7.7 m/s", "wind-2", "gust-7.7"),
    _literal("mismatch-spread-10-20", "mismatch", "mass error drawn per run within +-10 %, inertia within +-20 %",
             {"realism.mismatch.mass_spread": 0.1, "realism.mismatch.inertia_spread": 0.2}),
    _parts("all-mild", "all", "noise-mild, delay 1, lag 15 ms, wind 2 m/s with gusts W20 7.7, spreads 10 / 20 %",
           "noise-mild", "delay-1", "lag-15ms", "wind-2+gust-7.7", "mismatch-spread-10-20"),
    # the tuning splits' (sims.experiments.tuning.flights): their pieces, then their cells by the splits' names
    _level("lag-10ms", "lag", 0.01, "lag", "first-order rotor lag, 10 ms"),
    _level("lag-20ms", "lag", 0.02, "lag", "first-order rotor lag, 20 ms"),
    _level("mismatch+15", "mismatch", 0.15, "mismatch", "controller assumes mass and inertia 15 % high"),
    _level("gust-5", "gust", 5.0, "gust", "Dryden gusts, W20 5 m/s"),
    _level("gust-12", "gust", 12.0, "gust", "Dryden gusts, W20 12 m/s"),
    _literal("crosswind-1.5", "wind", "steady wind 1.5 m/s along -y", {"realism.wind.steady": (0.0, -1.5, 0.0)}),
    _literal("mass-5%+inertia+10%", "mismatch", "controller assumes the mass 5 % low and the inertia 10 % high",
             {"realism.mismatch.mass_error": -0.05, "realism.mismatch.inertia_error": 0.1}),
    _parts("mass+15%+lag-10ms", "combined", "tuning training: mismatch +15 %, rotor lag 10 ms",
           "mismatch+15", "lag-10ms"),
    _parts("wind+light-gust+delay-1+half-noise", "combined",
           "tuning training: wind 2 m/s with gusts W20 7.7, delay 1, half noise", "wind-2+gust-7.7", "delay-1",
           "noise-half"),
    _parts("mass-inertia-spread", "combined", "tuning validation: mass -5 %, inertia +10 %, spreads 10 / 20 %",
           "mass-5%+inertia+10%", "mismatch-spread-10-20"),
    _parts("crosswind+moderate-gust", "combined", "tuning validation: 1.5 m/s crosswind, gusts W20 12",
           "crosswind-1.5", "gust-12"),
    _parts("rotor-lag-20ms+gust", "combined", "tuning validation: gusts W20 5, rotor lag 20 ms", "gust-5", "lag-20ms"),
    _parts("delay-2+noise", "combined", "tuning validation: delay 2, noise", "delay-2", "noise"),
    # the roll moment's other levels (roll-moment, the benchmark's, is reports.rl's too): the RL randomisation's
    # maximum and the reproduction's stronger one
    _level("roll-moment-x2", "roll-moment", 2, "roll-moment", "twice Table 9's roll-moment std (2.2e-3 N m)"),
    _level("roll-moment-x4", "roll-moment", 4, "roll-moment", "four times Table 9's roll-moment std (4.4e-3 N m)"),
    # sims/experiments/reports/rl.py's and reports.faults.py's
    _level("mismatch+10", "mismatch", 0.1, "mismatch", "controller assumes mass and inertia 10 % high"),
    _level("noise-rate-0.02", "noise", 1.0, "noise", "the noise cell with rate noise 0.02 rad/s instead of 0.05",
           settings={"realism.sensor_noise.rate_std": 0.02}),
    _literal("gust-dryden", "gust", "Dryden gusts at DrydenGust's defaults (sigma 1, 1, 0.5 m/s; L 60, 60, 10 m), not "
                                    "the low-altitude form", {"realism.wind.gust": "dryden"}),
    _level("payload-20g-pick-5s", "payload", 0.02, "payload", "the 20 g payload picked up at t = 5 s",
           settings={"faults.payload.pick_time": 5.0}),
    _level("rotor-loss-30-at-5s", "rotor-loss", 0.3, "rotor", "rotor 1 loses 30 % of its thrust and drag torque at "
                                                              "t = 5 s", settings={"faults.rotor.time": 5.0}),
    # sims/experiments/reports/adaptive.py's "mass+30%" and "push"
    _level("vehicle-mass+30%", "mass-error", 1 / 1.3 - 1, "mismatch",
           "the vehicle 30 % heavier than the controller's model: it assumes the mass 1/1.3 times the vehicle's "
           "(the mass alone)"),
    _literal("push-20-20-40mN", "push", "a constant inertial force (0.02, -0.02, -0.04) N from t = 0 (5 %, 5 % and "
                                        "10 % of the weight)", {"faults.wrench.force": (0.02, -0.02, -0.04)}),
)}


def _resolve(name: str, seen: tuple[str, ...] = ()) -> dict[str, Any]:
    if name not in REGISTRY:
        raise ValueError(f"unknown cell {name!r}; choose from {', '.join(REGISTRY)} (docs/cells.md)")
    if name in seen:
        raise ValueError(f"cell {name!r} is a part of itself: {' -> '.join(seen + (name,))}")
    entry = REGISTRY[name]
    out = level(entry.unit, entry.magnitude) if entry.unit else {}
    for part in entry.parts:
        for key, value in _resolve(part, seen + (name,)).items():
            if key in out and out[key] != value:
                raise ValueError(f"cell {name!r}: its parts set {key!r} to {out[key]!r} and {value!r}")
            out[key] = value
    return out | dict(entry.settings)


def cell(name: str) -> Cell:
    """The registry cell ``name`` with its settings derived now (a changed unit or part shows at once).

    Raises:
      ValueError: an unknown name, naming the choices.
    """
    settings = _resolve(name)
    entry = REGISTRY[name]
    return Cell(name, settings, kind=entry.kind, description=entry.description, derivation=entry.derivation())


def settings_of(*names: str) -> dict[str, Any]:
    """The flat settings of the named cells together, in order (``ValueError`` where two set one key apart)."""
    out: dict[str, Any] = {}
    for name in names:
        for key, value in cell(name).settings.items():
            if key in out and out[key] != value:
                raise ValueError(f"cells {', '.join(names)} set {key!r} to {out[key]!r} and {value!r}")
            out[key] = value
    return out


def cells_named(names: Sequence[str]) -> tuple[Cell, ...]:
    """The registry cells of ``names``, in order."""
    return tuple(cell(name) for name in names)


def flight_of(*names: str) -> FlightConfig:
    """``FlightConfig()`` with the named cells' settings: where an experiment reads a ``Realism``, a
    ``PlantOptions`` or a disturbance object (the tuning splits, the scripts of ``benchmarks/``)."""
    return unflatten(settings_of(*names), FlightConfig)


def realism_and_plant(name: str, flown_by: str) -> tuple[Realism, PlantOptions]:
    """The realism effects and plant options of the registry cell ``name``, for a flight that takes no more.

    Raises:
      ValueError: the cell sets anything else (a fault, a disturbance), which ``flown_by`` (the one-line name of
        the experiment, for the message) would silently drop.
    """
    others = [key for key in cell(name).settings if key.split(".")[0] not in ("realism", "plant")]
    if others:
        raise ValueError(f"cell {name!r} sets {', '.join(others)}: {flown_by} flies realism.* and plant.* "
                         f"settings only")
    config = flight_of(name)
    return config.realism, config.plant


@dataclass(frozen=True)
class Selection(Mapping[str, Cell]):
    """Some registry cells by name, an experiment's list of them: looked up in the registry when read."""

    names: tuple[str, ...]

    def __post_init__(self) -> None:
        for name in self.names:
            cell(name)  # an unknown or broken name fails at import, not at the first flight

    def __getitem__(self, name: str) -> Cell:
        if name not in self.names:
            raise KeyError(name)
        return cell(name)

    def __iter__(self) -> Iterator[str]:
        return iter(self.names)

    def __len__(self) -> int:
        return len(self.names)


# ----------------------------------------------------------------------------------------------- docs
def _value(value: Any) -> str:
    if isinstance(value, (tuple, list)):
        return "(" + ", ".join(_value(v) for v in value) + ")"
    if isinstance(value, float):
        return f"{value:.12g}"
    return str(value)


def _settings_text(settings: Mapping[str, Any]) -> str:
    return "<br>".join(f"`{key} = {_value(value)}`" for key, value in settings.items()) or "none"


def markdown() -> str:
    """docs/cells.md: every unit and every registry cell with its resolved settings."""
    lines = ["# Effect cells", "",
             "<!-- Generated by `python -m sims.experiments.cells --write` from sims/experiments/cells.py; do not "
             "edit by hand (tests/test_cells.py checks that this page is current). -->", "",
             "Every named effect setting of the experiments (the benchmark's cells, the campaign's presets, the "
             "stress test's units, the tuning splits' effect cells, the RL randomisation's ranges, the "
             "reproduction's stronger roll moment and the scripts of `benchmarks/`) is defined once, in `sims.experiments.cells`; each experiment reads its cells by "
             "name. Settings are flat configuration keys (docs/configuration.md), added to the experiment's base "
             "flight (the benchmark's: the plain flight, no disturbance; the campaign's and the stress test's: the "
             "paper's disturbed case, Table 9's roll moment). The module's docstring "
             "lists where the experiments' settings differ and what each distinct one is called.", "",
             "## Units", "",
             "One unit per effect: a cell at a level of a unit, and each magnitude of the stress test "
             "(docs/stress.md), is the unit's settings times the magnitude, but for the keys marked fixed.", "",
             "| unit | magnitude in | settings at 1 | fixed | what |", "|---|---|---|---|---|"]
    for u in UNITS.values():
        fixed = ", ".join(f"`{key}`" for key in u.fixed) or "-"
        label = u.label or "fraction"
        lines.append(f"| `{u.name}` | {label}{' (whole)' if u.integer else ''} | {_settings_text(u.settings)} | "
                     f"{fixed} | {u.description} |")
    lines += ["", "## Cells", "",
              "| cell | kind | settings | derived from | what |", "|---|---|---|---|---|"]
    for name in REGISTRY:
        c = cell(name)
        lines.append(f"| `{c.name}` | {c.kind} | {_settings_text(c.settings)} | {c.derivation or 'literal'} | "
                     f"{c.description} |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    """Prints docs/cells.md, or writes it with ``--write``."""
    return page_main(argv, prog="python -m sims.experiments.cells", path=DOC_PATH, render=markdown,
                     description="Print docs/cells.md, generated from the cell registry.")


if __name__ == "__main__":
    sys.exit(main())
