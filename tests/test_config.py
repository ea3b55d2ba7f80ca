"""The flight configuration tree: round trips, every field reachable from the CLI and a scenario file, validation."""

import dataclasses
import enum
import json
import math
import typing
from pathlib import Path

import pytest

from acnfc.cascade import CascadeOptions, LoopGains, PositionOutput
from acnfc.critics import Critic, MamdaniOptions
from sims import config_docs
from sims.config import (ACNFCController, BaselineController, FlightConfig, Start, UserController, UserTrajectory,
                         tree_classes)
from sims.disturbance import WhiteNoiseRollMoment
from sims.fly import COMMAND as FLY
from sims.montecarlo.scenarios import load_scenarios
from sims.options import ConfigError, flatten, nest, schema, unflatten
from sims.plant import PlantOptions
from sims.realism import ModelMismatch, Realism, SensorNoise
from sims.trajectory import TRAJECTORIES, Circle, FigureEight, Waypoints
from sims.wind import DrydenGust, LowAltitudeGust, Wind
from acnfc.baselines import Baseline

OPTIONS = schema(FlightConfig)


def _varied_configs():
    yield FlightConfig()
    yield FlightConfig(trajectory=Circle(radius=3.0, height=2.0), controller=BaselineController(Baseline.MPC),
                       disturbance=WhiteNoiseRollMoment(std=2e-3), start=Start.ON_REFERENCE, duration=12.5, seed=7)
    yield FlightConfig(trajectory=FigureEight(period=10.0), smooth_start=1.5,
                       controller=ACNFCController(Critic.PD, CascadeOptions.literal()),
                       plant=PlantOptions(rotor_time_constant=0.02, gyroscopic=False),
                       realism=Realism(SensorNoise(0.01, 0.02, 0.005, 0.05), 2, ModelMismatch(0.1, -0.2, 0.05, 0.1),
                                       Wind((1.0, -2.0, 0.0), LowAltitudeGust(15.0, 20.0, 4.0))),
                       start_offset=(0.5, -0.5, 0.2))
    yield FlightConfig(trajectory=Waypoints(points=((0, 0, 1), (1, 2, 1), (3, 1, 2)), times=(0.0, 2.0, 5.0),
                                            yaws=(0.0, 0.5, 1.0)),
                       realism=Realism(wind=Wind(gust=DrydenGust((1.0, 2.0, 0.5), (50.0, 40.0, 10.0), 3.0))),
                       controller=ACNFCController(cascade=CascadeOptions(
                           gains=LoopGains(position=(1.5, 0.8)),
                           mamdani=MamdaniOptions(universe=__import__("acnfc.critics").critics.OutputUniverse(1.0, 201)))))
    yield FlightConfig(trajectory=UserTrajectory("mymodule:path"), controller=UserController("mymodule:Mine"))


@pytest.mark.parametrize("config", list(_varied_configs()), ids=lambda c: c.trajectory_name)
def test_config_flat_config_round_trip(config):
    flat = flatten(config)
    assert unflatten(flat, FlightConfig) == config
    # and through JSON (what the metrics files and campaign tables hold)
    assert unflatten(json.loads(json.dumps(flat)), FlightConfig) == config
    # and through the nested form a TOML file or the metrics' "config" holds
    from sims.flight_cli import flatten_table
    assert unflatten(flatten_table(nest(flat)), FlightConfig) == config


def test_every_field_declares_help_and_unit():
    for cls in tree_classes():
        for f in dataclasses.fields(cls):
            if f.metadata.get("implied"):
                continue
            assert f.metadata.get("help"), f"{cls.__name__}.{f.name} has no help text"
            hint = typing.get_type_hints(cls)[f.name]
            leaf = not (dataclasses.is_dataclass(hint) or "choice" in f.metadata)
            inner = [a for a in typing.get_args(hint) if a is not type(None)] or [hint]
            numeric = any(a in (float, int) or typing.get_origin(a) is tuple for a in inner)
            if leaf and numeric and not (isinstance(inner[0], type) and issubclass(inner[0], enum.Enum)):
                assert "unit" in f.metadata, f"{cls.__name__}.{f.name} declares no unit"


# ------------------------------------------------------------------------------ every field is reachable
def _candidates(info):
    """Values a user might give for a key, as command-line strings, other than its default."""
    default = info.defaults[0][1]
    if info.choices:
        return [c for c in info.choices if c != default and c != "package.module:attribute"]
    hint, optional = info.type, False
    args = [a for a in typing.get_args(hint) if a is not type(None)]
    if args and len(args) < len(typing.get_args(hint)):
        hint, optional = args[0], True
    out = ["none"] if optional and default != "none" else []
    if isinstance(hint, type) and issubclass(hint, enum.Enum):
        return out + [m.value for m in hint if m.value != default]
    if hint is bool:
        return out + [str(not default).lower()]
    if info.key == "controller.critic_params":  # a path: the committed critic file of the paper's tables
        return [str(Path(__file__).resolve().parents[1] / "critics" / "paper-fuzzy.toml")]
    if hint is int:
        return out + [str(v) for v in (3, 1, 2) if v != default]
    if hint is float:
        base = default if isinstance(default, (int, float)) else 0.05
        return out + [repr(v) for v in (base * 0.5, base * 1.5, 0.05, 0.02, 0.9, 1.2) if v != base and v > 0]
    if typing.get_origin(hint) is tuple:
        inner = typing.get_args(hint)
        if len(inner) == 2 and inner[1] is Ellipsis:
            if typing.get_origin(inner[0]) is tuple:
                return out + ["0,0,1;1,1,1;2,0,1.5"]
            return out + ["0,2,5", "0,0.5,1"]
        values = [v if not isinstance(v, list) else 0.0 for v in (default or [0.0] * len(inner))]
        return out + [",".join(repr(v * 1.2 + 0.1) for v in values)]
    return out


def _tag_settings(info):
    """The choice tags a key needs set (``trajectory = circle`` for ``trajectory.radius``)."""
    needed = {}
    kinds = [k for k in info.applies_to if k]
    if kinds:
        parent = _choice_parent(info.key)
        if parent is not None:
            needed[parent] = kinds[0]
            needed.update(_tag_settings(next(i for i in OPTIONS if i.key == parent)))
    return needed


def _choice_parent(key):
    parts = key.split(".")
    for n in range(len(parts) - 1, 0, -1):
        parent = ".".join(parts[:n])
        info = next((i for i in OPTIONS if i.key == parent), None)
        if info is not None and info.choices and parent not in ("controller.cascade",):
            return parent
    return None


def _accepted_value(info):
    for value in _candidates(info):
        flat = _tag_settings(info) | {info.key: value}
        if info.key in ("trajectory.times", "trajectory.yaws"):  # one per point: a three-point path
            flat["trajectory.points"] = "0,0,1;1,1,1;2,0,1.5"
        try:
            config = unflatten(flat, FlightConfig)
        except ConfigError:
            continue
        return flat, config
    raise AssertionError(f"no candidate value of {info.key} is accepted: {_candidates(info)}")


@pytest.mark.parametrize("info", [i for i in OPTIONS], ids=lambda i: i.key)
def test_every_key_is_reachable_from_the_command_line(info):
    flat, expected = _accepted_value(info)
    argv = []
    for key, value in flat.items():
        option = next(i for i in OPTIONS if i.key == key)
        if option.type is bool:
            argv.append(option.flag if value == "true" else "--no-" + option.flag[2:])
        else:
            argv += [option.flag, value]
    args = FLY.parser.parse_args(argv)
    assert FLY.config(args) == expected
    assert expected != FlightConfig(), "the probe value changed nothing"


def _toml_value(value):
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, (int, float)):
        return repr(value)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    return json.dumps(value)


@pytest.mark.parametrize("info", [i for i in OPTIONS], ids=lambda i: i.key)
def test_every_key_is_reachable_from_a_scenario_file(info, tmp_path):
    flat, expected = _accepted_value(info)
    native = flatten(expected)  # the same settings as plain TOML values
    lines = ['[[scenario]]', 'name = "probe"', 'base = "paper-nominal"']
    lines += [f'"{key}" = {_toml_value(native.get(key, value))}' for key, value in flat.items()]
    path = tmp_path / "probe.toml"
    path.write_text("\n".join(lines) + "\n")
    (scenario,) = load_scenarios(path)
    assert scenario.flight == expected  # paper-nominal is the default flight


def test_the_configuration_page_is_generated_from_the_tree():
    assert config_docs.DOC_PATH.read_text() == config_docs.reference_markdown(), \
        "docs/configuration.md is stale: run python -m sims.config_docs --write"
    page = config_docs.DOC_PATH.read_text()
    for info in OPTIONS:
        assert f"| `{info.key}` |" in page


# ------------------------------------------------------------------------------------------ validation
@pytest.mark.parametrize("build, message", [
    (lambda: CascadeOptions(position_output="acceleration"), "CascadeOptions.position_output must be one of"),
    (lambda: MamdaniOptions(aggregation="max"), "MamdaniOptions.aggregation must be one of"),
    (lambda: FlightConfig(start="rest"), "FlightConfig.start must be one of"),
    (lambda: ACNFCController(critic="fuzzy"), "ACNFCController.critic must be one of"),
    (lambda: BaselineController("pid"), "BaselineController.baseline must be one of"),
    (lambda: FlightConfig(duration=0.0), "duration must be a positive number"),
    (lambda: FlightConfig(duration=7200.0), "longer than 3600 s"),
    (lambda: FlightConfig(seed=-1), "seed must be a whole number"),
    (lambda: FlightConfig(seed=True), "seed must be a whole number"),
    (lambda: FlightConfig(smooth_start=-1.0), "smooth_start must be a non-negative"),
    (lambda: FlightConfig(controller="pid"), "controller must be an ACNFCController"),
    (lambda: FlightConfig(trajectory=3.0), "trajectory must be callable"),
    (lambda: FlightConfig(realism=Realism(wind=Wind((1.0, 0.0, 0.0))), plant=PlantOptions(drag=False)),
     "wind acts through Eq. 4 drag"),
    (lambda: Realism(control_delay=10**6), "more than 1000"),
    (lambda: UserController("no-colon"), "package.module:attribute"),
])
def test_invalid_configurations_are_refused_with_an_actionable_message(build, message):
    with pytest.raises(ValueError, match=message):
        build()


@pytest.mark.parametrize("flat, message", [
    ({"trajectory": "circle", "trajectory.amplitude_x": 1.0},
     "trajectory.amplitude_x does not apply to trajectory = 'circle' \\(it applies to figure-eight\\)"),
    ({"controller": "pid", "controller.critic": "pd"}, "does not apply to controller = 'pid'"),
    ({"disturbance.std": 1e-3}, "disturbance.std does not apply to disturbance = 'none'"),
    ({"trajectory": "square"}, "unknown choice 'square'"),
    ({"trajectory.raduis": 2.0}, "unknown setting 'trajectory.raduis'"),
    ({"duraton": 2.0}, "unknown setting 'duraton'; did you mean 'duration'"),
    ({"realism.control_delay": 0.5}, "realism.control_delay must be a whole number, got 0.5"),
    ({"realism.control_delay": True}, "must be a whole number"),
    ({"duration": "nan"}, "duration must be finite"),
    ({"realism.wind.steady": [1, 2]}, "needs 3 comma-separated numbers"),
    ({"controller.cascade": "fastest"}, "unknown preset 'fastest'"),
    ({"controller.critic": "fuzzy-ish"}, "must be one of pd, fuzzy"),
    ({"plant.drag": "maybe"}, "must be true or false"),
])
def test_bad_flat_settings_name_the_key(flat, message):
    with pytest.raises(ConfigError, match=message):
        unflatten(flat, FlightConfig)


def test_presets_set_every_cascade_field_and_keys_below_change_single_fields():
    config = unflatten({"controller.cascade": "literal", "controller.cascade.tilt_limit": 0.5}, FlightConfig)
    assert config.controller.cascade == CascadeOptions.literal().replace(tilt_limit=0.5)
    assert unflatten({"controller.cascade.position_output": "acceleration"}, FlightConfig).controller.cascade \
        .position_output is PositionOutput.ACCELERATION


def test_gust_keys_switch_the_gust_on_and_zero_means_still_air():
    config = unflatten({"realism.wind.gust.w20": 7.7}, FlightConfig)
    assert config.realism.wind.gust == LowAltitudeGust(7.7)
    assert config.realism.wind.gust.dryden == DrydenGust.low_altitude(7.7)
    assert unflatten({"realism.wind.gust.w20": 0.0}, FlightConfig).realism.wind.calm


def test_zero_rotor_lag_means_none_as_the_spiral_flag_always_did():
    assert unflatten({"plant.rotor_time_constant": "0"}, FlightConfig).plant.rotor_time_constant is None
    assert unflatten({"plant.rotor_time_constant": "none"}, FlightConfig).plant.rotor_time_constant is None
    assert unflatten({"plant.rotor_time_constant": 0.02}, FlightConfig).plant.rotor_time_constant == 0.02


def test_every_builtin_trajectory_is_a_choice():
    tags = next(i for i in OPTIONS if i.key == "trajectory").choices
    assert set(TRAJECTORIES) <= set(tags) and "package.module:attribute" in tags
    assert math.isclose(FlightConfig(trajectory=Circle()).smooth_start_s, 2.0)
    assert FlightConfig().smooth_start_s == 0.0  # the paper's spiral starts without one


def test_spiral_config_refuses_options_that_do_not_apply_to_its_controller():
    from sims.scenario import SpiralConfig

    with pytest.raises(ValueError, match="apply to the acnfc controller only, not pid"):
        SpiralConfig(controller="pid", critic=Critic.PD)
    with pytest.raises(ValueError, match="apply to the acnfc controller only"):
        SpiralConfig(controller="geometric", variant="literal")
    assert SpiralConfig(controller="pid").flight_config().controller == BaselineController(Baseline.PID)
