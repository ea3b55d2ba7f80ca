"""Campaign scenarios: the flyers, ``ScenarioSpec`` (a name and a ``FlightConfig``), presets, scenario TOML files.

A scenario is everything of a flight but who flies it and the seed: its ``flight`` is a
``sims.config.tree.FlightConfig`` whose controller is replaced by each flyer's (an ACNFC flyer keeps the
scenario's cascade options). Scenario files use the configuration's keys (docs/configuration.md): nested
tables with ``kind`` for a choice (``trajectory = { kind = "circle", radius = 2.0 }``) or quoted dotted keys
(``"realism.control_delay" = 1``). The flat keys of earlier releases (``duration_s``, ``control_delay_periods``,
``disturbance_std_nm``, ...) are refused with the key to write instead (``RENAMED_KEYS``).
"""

from __future__ import annotations

import itertools
import json
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any

from acnfc.baselines import BASELINES, DESIGNS, NAMES, TUNED, Baseline
from acnfc.cascade import CascadeOptions
from acnfc.critics import Critic
from sims.config.tree import VARIANTS, ACNFCController, BaselineController, FlightConfig, UserController
from sims.effects.disturbance import WhiteNoiseRollMoment
from sims.experiments.cells import cell
from sims.config.options import ConfigError, flatten, schema, unflatten

__all__ = ["FLYERS", "FUZZY", "PD", "PRESETS", "PRESET_CELLS", "RENAMED_KEYS", "ScenarioSpec", "check_flyer",
           "controller_of", "load_scenarios", "parse_flyer", "parse_flyer_variant", "preset", "variant_options"]

#: Variants listed among the default flyers besides the reproduction: the practitioner's preset.
_LISTED_VARIANTS = ("flight",)

#: What can fly in a campaign: the ACNFC with either critic (the reproduction cascade, then each listed
#: variant as ``acnfc-<critic>-<variant>``), and the baseline controllers, one name per law. ``parse_flyer`` also
#: accepts ``acnfc-<critic>-<variant>`` for every other variant in ``sims.config.tree.VARIANTS``
#: (``acnfc-pd-robust``), a baseline's named design (``acnfc.baselines.DESIGNS``: ``geometric-instant``,
#: ``geometric-delay``), and a user's controller as ``package.module:attribute``.
FLYERS: tuple[str, ...] = (("acnfc-fuzzy", "acnfc-pd")
                           + tuple(f"acnfc-{c}-{v}" for v in _LISTED_VARIANTS for c in ("fuzzy", "pd"))
                           + BASELINES)
FUZZY, PD = "acnfc-fuzzy", "acnfc-pd"


#: ``acnfc-<critic>-<variant>~<field>``: the variant with one ``CascadeOptions`` field back at its
#: ``CascadeOptions()`` value (``CascadeOptions.without``), the ablation of one switch; several ``~field`` may
#: follow one another. ``python -m sims.benchmark --controllers acnfc-fuzzy-flight,acnfc-fuzzy-flight~leakage``.
ABLATION = "~"


#: ``acnfc-<critic>-tuned``: the shipped tuned critic (``critics/<critic>-tuned.toml``, ``--critic-params``) in the
#: preset it was tuned in (``sims.experiments.tuning.study.preset_name``: the flight preset).
TUNED_VARIANT, TUNED_PRESET = "tuned", "flight"


def variant_options(variant: str) -> CascadeOptions:
    """The cascade options of a flyer's variant: a ``sims.config.tree.VARIANTS`` name, then any ``~field`` ablations.

    ``tuned`` gives the flight preset's options (the tuned critic file adds its own, ``controller_of``).

    Raises:
      ValueError: an unknown variant or field, naming the choices.
    """
    name, *ablated = variant.split(ABLATION)
    if name == TUNED_VARIANT:
        name = TUNED_PRESET
    if name not in VARIANTS:
        raise ValueError(f"unknown ACNFC variant {name!r}; choose from {', '.join(VARIANTS)} (acnfc-<critic>-<variant>)")
    options = VARIANTS[name]()
    for field_name in ablated:
        if field_name not in {f.name for f in fields(CascadeOptions)}:
            raise ValueError(f"{variant!r}: CascadeOptions has no field {field_name!r} to switch off; fields: "
                             + ", ".join(f.name for f in fields(CascadeOptions)))
        options = options.without(field_name)
    return options


def parse_flyer(flyer: str) -> tuple[str, Critic | None]:
    """(controller, critic) of a flyer name: ``acnfc-<critic>[-<variant>]`` or a baseline's name."""
    controller, critic, _ = parse_flyer_variant(flyer)
    return controller, critic


def parse_flyer_variant(flyer: str) -> tuple[str, Critic | None, str | None]:
    """(controller, critic, variant) of a flyer name; the variant is None for ``acnfc-fuzzy``, ``acnfc-pd``
    (the scenario's own cascade), for the baselines and for a user's ``package.module:attribute`` (which
    is not loaded here: ``check_flyer`` loads it, ``sims.config.tree.UserController``).

    Raises:
      ValueError: naming the flyer and the choices.
    """
    if not isinstance(flyer, str):
        raise ValueError(f"a controller name is a string, got {flyer!r}")
    if ":" in flyer:  # a user's controller, package.module:attribute (sims.config.tree.UserController)
        if not all(part.strip() for part in flyer.split(":", 1)) or any(c in flyer for c in "|, \t\n"):
            raise ValueError(f"a user controller is named package.module:attribute, got {flyer!r}")
        return flyer, None, None
    if flyer.startswith("acnfc-"):
        critic, _, variant = flyer.removeprefix("acnfc-").partition("-")
        if critic in {c.value for c in Critic}:
            if not variant:
                return "acnfc", Critic(critic), None
            try:
                variant_options(variant)
            except ValueError as error:
                raise ValueError(f"controller {flyer!r}: {error}") from None
            return "acnfc", Critic(critic), variant
    elif flyer in NAMES:
        return flyer, None, None
    raise ValueError(f"unknown controller {flyer!r}; choose from {', '.join(FLYERS + DESIGNS)} or "
                     f"acnfc-<critic>-<variant> with a variant from {', '.join(VARIANTS)}, or a user's "
                     f"package.module:attribute")


def check_flyer(flyer: str) -> tuple[str, Critic | None, str | None]:
    """``parse_flyer_variant``, and a user's controller loaded and built once (``UserController.check``, as
    ``sims.fly`` does): what the commands call while parsing, so that a controller that cannot fly is refused
    before any flight.

    Raises:
      ValueError: naming the flyer and what is wrong (a ``ConfigError`` for a user's controller).
    """
    parsed = parse_flyer_variant(flyer)
    if ":" in flyer:
        UserController(flyer).check()
    elif parsed[0] in TUNED:
        try:
            BaselineController(Baseline(parsed[0])).check()
        except ValueError as error:
            raise ValueError(f"controller {flyer!r}: {error}") from None
    return parsed


def controller_of(flyer: str, scenario_controller: Any) -> Any:
    """The controller config of ``flyer`` in a scenario whose own controller is ``scenario_controller``.

    ``acnfc-fuzzy`` and ``acnfc-pd`` keep an ACNFC scenario's cascade options; ``acnfc-<critic>-<variant>``
    flies that variant's preset whatever the scenario says.
    """
    name, critic, variant = parse_flyer_variant(flyer)
    if name == "acnfc":
        if variant is not None and variant.split(ABLATION)[0] == TUNED_VARIANT:
            from acnfc.critic_file import tuned_critic_path

            return ACNFCController(critic, variant_options(variant), critic_params=str(tuned_critic_path(critic)))
        if variant is not None:
            return ACNFCController(critic, variant_options(variant))
        if isinstance(scenario_controller, ACNFCController):
            return replace(scenario_controller, critic=critic)
        return ACNFCController(critic)
    if ":" in name:
        return UserController(name)
    return BaselineController(Baseline(name))


#: The paper's disturbed spiral (Table 9): the base of every scenario unless it says otherwise.
PAPER_DISTURBED = FlightConfig(disturbance=WhiteNoiseRollMoment())


@dataclass(frozen=True)
class ScenarioSpec:
    """One scenario of a campaign: a name and the flight every flyer flies in it (its controller replaced)."""

    name: str = "paper-disturbed"
    flight: FlightConfig = field(default_factory=lambda: PAPER_DISTURBED)

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name or any(c in self.name for c in "\n\t|"):
            raise ValueError(f"scenario name must be a non-empty single line without '|', got {self.name!r}")
        if not isinstance(self.flight, FlightConfig):
            raise ValueError(f"scenario flight must be a FlightConfig, got {self.flight!r}")

    def config(self, flyer: str, seed: int) -> FlightConfig:
        """The ``FlightConfig`` that ``flyer`` flies in this scenario with ``seed``."""
        return replace(self.flight, controller=controller_of(flyer, self.flight.controller), seed=seed)

    def changed(self, settings: dict[str, Any], name: str | None = None) -> ScenarioSpec:
        """A copy with some flat settings changed (``{"duration": 8.0}``)."""
        return ScenarioSpec(name or self.name, unflatten(settings, FlightConfig, base=self.flight))

    def settings(self) -> dict:
        """The flat settings that differ from the paper's disturbed spiral (controller and seed aside)."""
        base, ours = _scenario_keys(PAPER_DISTURBED), _scenario_keys(self.flight)
        return {key: value for key, value in ours.items() if base.get(key) != value}

    def columns(self) -> dict[str, Any]:
        """Every flat setting of the scenario (controller and seed aside), for the campaign table."""
        return _scenario_keys(self.flight)


def _scenario_keys(config: FlightConfig) -> dict[str, Any]:
    return {k: v for k, v in flatten(config).items() if not k.startswith("controller") and k != "seed"}


#: The registry cell (``sims.experiments.cells``) each built-in scenario adds to the paper's disturbed spiral:
#: the paper's two cases, then one realism effect at a time, each at a level the ACNFC mostly survives
#: (docs/campaign.md), and all of them together (``all-mild``, not the benchmark's ``all``).
PRESET_CELLS: dict[str, str] = {"paper-nominal": "no-roll-moment", "paper-disturbed": "nominal",
                                "sensor-noise": "noise-mild", "delay": "delay-1", "rotor-lag": "lag-15ms",
                                "wind": "wind-2+gust-7.7", "mismatch": "mismatch-spread-10-20", "all": "all-mild"}


def preset(name: str) -> ScenarioSpec:
    """The built-in scenario ``name``: the paper's disturbed spiral with its registry cell's settings, read now."""
    if name not in PRESET_CELLS:
        raise ValueError(f"unknown scenario {name!r}; choose from {', '.join(PRESET_CELLS)}")
    settings = cell(PRESET_CELLS[name]).settings
    return ScenarioSpec(name).changed(dict(settings)) if settings else ScenarioSpec(name)


#: Built-in scenarios by name (``PRESET_CELLS``, resolved when this module is imported).
PRESETS: dict[str, ScenarioSpec] = {name: preset(name) for name in PRESET_CELLS}


# ------------------------------------------------------------------------------------------ renamed keys
#: The flat keys of earlier releases' scenario files -> what to write instead. They are refused, not translated:
#: one silent translation per old key was a second reading of every effect beside the configuration's own.
RENAMED_KEYS: dict[str, str] = {
    "duration_s": '"duration"',
    "disturbance_std_nm": '"disturbance.std" (and disturbance = "white-noise"; 0 was disturbance = "none")',
    "variant": '"controller.cascade"',
    "rotor_time_constant_s": '"plant.rotor_time_constant"',
    "position_noise_m": '"realism.sensor_noise.position_std"',
    "velocity_noise_m_s": '"realism.sensor_noise.velocity_std"',
    "attitude_noise_rad": '"realism.sensor_noise.attitude_std"',
    "rate_noise_rad_s": '"realism.sensor_noise.rate_std"',
    "control_delay_periods": '"realism.control_delay"',
    "wind_x_m_s": '"realism.wind.steady" = [x, y, z]',
    "wind_y_m_s": '"realism.wind.steady" = [x, y, z]',
    "wind_z_m_s": '"realism.wind.steady" = [x, y, z]',
    "gust_w20_m_s": '"realism.wind.gust.w20" (and "realism.wind.gust" = "low-altitude"; 0 was no gust)',
    "gust_altitude_m": '"realism.wind.gust.altitude"',
    "gust_airspeed_m_s": '"realism.wind.gust.airspeed"',
    "mass_error": '"realism.mismatch.mass_error"',
    "mass_spread": '"realism.mismatch.mass_spread"',
    "inertia_error": '"realism.mismatch.inertia_error"',
    "inertia_spread": '"realism.mismatch.inertia_spread"',
}


def _refuse_renamed(table: dict[str, Any]) -> None:
    """``ConfigError`` naming the first key of an earlier release in ``table`` and its replacement."""
    for key in table:
        if key in RENAMED_KEYS:
            raise ConfigError(f"{key!r} is a key of earlier releases; write {RENAMED_KEYS[key]} instead "
                              f"(docs/configuration.md)")


# ---------------------------------------------------------------------------------------- scenario files
def load_scenarios(path: Path) -> list[ScenarioSpec]:
    """Scenarios from a TOML file: ``[[scenario]]`` tables and ``[[grid]]`` Cartesian products.

    ``[[scenario]]``: ``name``, optional ``base`` (a preset name, default paper-disturbed), and any
    configuration key (docs/configuration.md), nested or dotted. ``[[grid]]``: ``name``, optional ``base``, and
    keys whose values are lists of values (for a vector key, a list of vectors); it expands to one scenario per
    combination, named ``name/key=value,key=value``.

    Raises:
      ValueError: naming the file, the scenario and what is wrong in it.
    """
    from sims.config.files import expand_waypoint_file, flatten_table, read_toml

    data = read_toml(path, "scenario")
    unknown = set(data) - {"scenario", "grid"}
    if unknown:
        raise ValueError(f"scenario file {path}: unknown table(s) {', '.join(sorted(unknown))}; use [[scenario]] "
                         f"or [[grid]]")
    out: list[ScenarioSpec] = []
    vectors = {info.key for info in schema(FlightConfig) if _is_vector(info.type)}

    def build(table: dict, where: str) -> ScenarioSpec:
        table = dict(table)
        name = table.pop("name")
        base_name = table.pop("base", "paper-disturbed")
        if base_name not in PRESETS:
            raise ValueError(f"{where}: unknown base {base_name!r}; choose from {', '.join(PRESETS)}")
        base = PRESETS[base_name]
        try:
            _refuse_renamed(table)
            settings = expand_waypoint_file(table, path.parent)
            return base.changed(settings, name=name)
        except (ConfigError, ValueError) as error:
            raise ValueError(f"{where}: {error}") from None

    for i, table in enumerate(data.get("scenario", [])):
        if "name" not in table:
            raise ValueError(f"scenario file {path}: [[scenario]] number {i + 1} has no name")
        out.append(build(flatten_table(table), f"scenario file {path}, scenario {table['name']!r}"))
    for i, table in enumerate(data.get("grid", [])):
        if "name" not in table:
            raise ValueError(f"scenario file {path}: [[grid]] number {i + 1} has no name")
        flat = flatten_table(table)
        name = flat.pop("name")
        axes = {key: value for key, value in flat.items() if _is_axis(key, value, vectors)}
        fixed = {key: value for key, value in flat.items() if key not in axes}
        if not axes:
            raise ValueError(f"scenario file {path}, grid {name!r}: no list-valued setting to vary")
        for combination in itertools.product(*axes.values()):
            cell = dict(zip(axes, combination))
            label = ",".join(f"{key}={json.dumps(value) if isinstance(value, list) else value}"
                             for key, value in cell.items())
            out.append(build(fixed | cell | {"name": f"{name}/{label}"}, f"scenario file {path}, grid {name!r}"))
    if not out:
        raise ValueError(f"scenario file {path} defines no [[scenario]] or [[grid]]")
    return out


def _is_vector(hint: Any) -> bool:
    import typing

    return typing.get_origin(hint) is tuple or any(typing.get_origin(a) is tuple for a in typing.get_args(hint))


def _is_axis(key: str, value: Any, vectors: set[str]) -> bool:
    if not isinstance(value, list):
        return False
    if key in vectors:  # a vector's value is a list: a grid over vectors is a list of lists
        return bool(value) and all(isinstance(v, list) for v in value)
    return True
