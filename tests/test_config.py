"""The flight configuration tree: round trips, every field reachable from the CLI and a scenario file, validation."""

import dataclasses
import enum
import json
import math
import typing
import tempfile
from pathlib import Path

import pytest

from acnfc.cascade import CascadeOptions, LoopGains, PositionOutput
from acnfc.critics import Critic, MamdaniOptions
from sims.config import docs as config_docs
from sims.config.tree import (ACNFCController, BaselineController, FlightConfig, Start, UserController, UserTrajectory,
                         tree_classes)
from sims.effects.disturbance import WhiteNoiseRollMoment
from sims.cli.fly import COMMAND as FLY
from sims.experiments.scenarios import load_scenarios
from sims.config.options import ConfigError, flatten, nest, schema, unflatten
from sims.plant import PlantOptions
from sims.effects.realism import ModelMismatch, Realism, SensorNoise
from sims.trajectory import TRAJECTORIES, Circle, FigureEight, Waypoints
from sims.effects.wind import DrydenGust, LowAltitudeGust, Wind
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
    from sims.config.files import flatten_table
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
    if info.key == "vehicle":  # a built-in's name (or a file's path): another built-in
        return ["crazyflie"]
    if info.key == "controller.critic_params":  # a path: the committed critic file of the paper's tables
        return [str(Path(__file__).resolve().parents[1] / "critics" / "paper-fuzzy.toml")]
    if info.key == "controller.design":  # a path: a design file of the law the tag sets (pid, the first)
        from acnfc.baselines.designs import DesignFile, shipped_point, write_design_file

        path = Path(tempfile.gettempdir()) / "test-config-pid-design.toml"
        write_design_file(DesignFile("pid", shipped_point("pid")), path)
        return [str(path)]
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


# ------------------------------------------------------------------ sims.config.options on a small tree of its own
# A toy tree with every kind of node sims.config.options knows (a choice with a user's objects, an implicit choice,
# a nested group with presets, an optional group, an implied field, a field declared without ``option``), so
# that each rule of the flat form, the schema and the flags is checked against what it is documented to do.
import argparse  # noqa: E402
from dataclasses import dataclass  # noqa: E402
from typing import Any  # noqa: E402

from sims.config import options as opts  # noqa: E402


class _Colour(enum.Enum):
    RED = "red"
    BLUE = "blue"


@dataclass(frozen=True)
class _Inner:
    gain: float = opts.option(1.0, help="A gain, 50% above the seed.")
    count: int = opts.option(3, help="How many")

    @classmethod
    def fast(cls):
        return cls(gain=2.0)


@dataclass(frozen=True)
class _Disc:
    radius: float = opts.option(1.0, unit="m", help="Radius.", flags=("--radius",))


@dataclass(frozen=True)
class _Bar:
    radius: float = opts.option(0.5, unit="m", help="Radius.", flags=("--radius",))
    length: float = opts.option(2.0, unit="m", help="Length.")
    inner: _Inner = opts.option(default_factory=_Inner, help="Inner settings.")


@dataclass(frozen=True)
class _Gust:
    w20: float = opts.option(5.0, unit="m/s", help="Wind at 20 ft.")
    inner: _Inner = opts.option(default_factory=_Inner, help="Inner settings.")


@dataclass(frozen=True)
class _Steady:
    speed: float = opts.option(1.0, unit="N m/s^2", help="Speed.")
    direction: tuple[float, float] = opts.option((1.0, 0.0), help="Direction.")
    inner: _Inner = opts.option(default_factory=_Inner, help="Inner settings.")


@dataclass(frozen=True)
class _UserShape:  # a user's object that happens to be a dataclass
    radius: float = 1.0
    tag: str = "mine:Shape"


class _UserThing:  # a user's object that is not a dataclass
    tag = "mine:thing"


def _shape_tag(value):
    if value is None:
        return "none"
    return {_Disc: "disc", _Bar: "bar"}.get(type(value)) or value.tag


_SHAPES = opts.Choice({"none": None, "disc": _Disc, "bar": _Bar}, _shape_tag, user=lambda tag: _UserShape(tag=tag))
# a gust of w20 = 0 is still air: tagged "none" although it is a value
_GUSTS = opts.Choice({"none": None, "gust": _Gust, "steady": _Steady},
                     lambda v: "none" if v is None or getattr(v, "w20", 1.0) == 0.0 else
                     ("gust" if isinstance(v, _Gust) else "steady"), implicit=True)


@dataclass(frozen=True)
class _Toy:
    shape: Any = opts.option(default_factory=_Disc, help="The shape.", choice=_SHAPES)
    gust: Any = opts.option(None, help="A gust.", choice=_GUSTS)
    inner: _Inner = opts.option(default_factory=lambda: _Inner(gain=2.0), help="Inner settings.",
                                presets={"fast": _Inner.fast, "default": _Inner})
    spare: _Inner | None = opts.option(None, help="An optional group.")
    colour: _Colour | None = opts.option(_Colour.RED, help="Colour.")
    point: tuple[float, float, float] = opts.option((0.0, 0.0, 1.0), unit="m", help="A point.")
    flag: bool = opts.option(True, help="A switch.")
    tag: str = opts.option("x", implied=True, help="set by something else")
    count: int = 3  # declared without option: no unit, no help


_TOY_KEYS = ["shape", "shape.radius", "shape.length", "shape.inner.gain", "shape.inner.count", "gust", "gust.w20",
             "gust.inner.gain", "gust.inner.count", "gust.speed", "gust.direction", "inner", "inner.gain",
             "inner.count", "spare.gain", "spare.count", "colour", "point", "flag", "count"]


def test_option_declares_default_unit_help_flags_and_metadata_once():
    declared = opts.option(2.0, unit="m", help="h", flags=["--x"], zero_is_none=True)
    assert declared.default == 2.0 and declared.default_factory is dataclasses.MISSING
    assert dict(declared.metadata) == {"unit": "m", "help": "h", "flags": ("--x",), "zero_is_none": True}
    factory = opts.option(default_factory=list, help="h")
    assert factory.default_factory is list and factory.default is dataclasses.MISSING
    assert dict(factory.metadata) == {"unit": "", "help": "h", "flags": ()}


def test_a_toy_tree_flattens_every_leaf_and_skips_implied_fields():
    assert opts.flatten(_Toy()) == {
        "shape": "disc", "shape.radius": 1.0, "gust": "none", "inner.gain": 2.0, "inner.count": 3, "spare": "none",
        "colour": "red", "point": [0.0, 0.0, 1.0], "flag": True, "count": 3}
    # a user's object: its tag only, whether or not it is a dataclass
    assert opts.flatten(_Toy(shape=_UserShape()))["shape"] == "mine:Shape"
    assert "shape.radius" not in opts.flatten(_Toy(shape=_UserShape()))
    assert opts.flatten(_Toy(shape=_UserThing()))["shape"] == "mine:thing"
    assert opts.plain(Path("a/b")) == "a/b" and opts.plain(None) == "none"


def test_a_registered_choice_is_a_choice_in_every_surface():
    @dataclass(frozen=True)
    class Registered:
        shape: Any = dataclasses.field(default_factory=_Disc)

    opts.register_choice(Registered, "shape", _SHAPES)
    assert opts.flatten(Registered()) == {"shape": "disc", "shape.radius": 1.0}
    assert opts.unflatten({"shape": "bar", "shape.length": 3.0}, Registered).shape == _Bar(length=3.0)
    assert [i.key for i in opts.schema(Registered)][:2] == ["shape", "shape.radius"]


def test_nest_puts_dotted_keys_in_tables_and_a_tag_under_kind():
    assert opts.nest({"a.b": 1, "a.c.d": 2, "e": 3}) == {"a": {"b": 1, "c": {"d": 2}}, "e": 3}
    assert opts.nest({"a.b": 1, "a": "x"}) == {"a": {"kind": "x", "b": 1}}


def test_unflatten_a_toy_tree():
    toy = _Toy(count=5, shape=_Disc(3.0))
    assert opts.unflatten({}, _Toy, base=toy) is toy
    assert opts.unflatten({"count": "4"}, _Toy).count == 4  # the field after the implied one
    assert opts.unflatten({"shape": "disc"}, _Toy, base=toy).shape == _Disc(3.0)  # the same tag keeps the value
    assert opts.unflatten({"shape": "none"}, _Toy).shape is None
    assert opts.unflatten({"shape": "mine:Other"}, _Toy).shape == _UserShape(tag="mine:Other")
    # the implicit choice: a key of one kind switches to it, from that kind's defaults when the value was off
    assert opts.unflatten({"gust.w20": 3.0}, _Toy).gust == _Gust(3.0)
    assert opts.unflatten({"gust.w20": 3.0, "gust.inner.gain": 4.0}, _Toy).gust == _Gust(3.0, _Inner(4.0))
    calm = _Toy(gust=_Gust(0.0, _Inner(9.0)))
    assert opts.unflatten({"gust.w20": 3.0}, _Toy, base=calm).gust == _Gust(3.0)
    assert opts.unflatten({"gust.w20": 3.0}, _Toy, base=_Toy(gust=_Gust(4.0, _Inner(9.0)))).gust == \
        _Gust(3.0, _Inner(9.0))
    assert opts.unflatten({"inner": "default"}, _Toy).inner == _Inner()
    assert opts.unflatten({"spare.gain": 4.0}, _Toy, base=_Toy(spare=_Inner())).spare == _Inner(4.0)


@pytest.mark.parametrize("flat, base, message", [
    ({"zzzzzzzz": 1}, None, "unknown setting 'zzzzzzzz'"),
    ({"tag": "y"}, None, "unknown setting 'tag'"),  # an implied field is not a key
    ({"shape": 3}, None, "shape must be a name, got 3"),
    ({"shape": "square"}, None,
     "shape: unknown choice 'square'; choose from none, disc, bar or package.module:attribute"),
    ({"gust": "storm"}, None, "gust: unknown choice 'storm'; choose from none, gust, steady"),
    ({"gust.zzz": 1}, None, "gust.zzz needs gust to be set (one of none, gust, steady)"),
    ({"gust.speed": 2.0}, _Toy(gust=_Gust(4.0)), "gust.speed does not apply to gust = 'gust' (it applies to steady)"),
    ({"shape.radius": 2.0}, _Toy(shape=_UserShape()),
     "shape.radius does not apply to shape = 'mine:Shape' (it applies to disc, bar)"),
    ({"shape.radius": 2.0}, _Toy(shape=_UserThing()),
     "shape.radius does not apply to shape = 'mine:thing' (it applies to disc, bar)"),
    ({"shape": "none", "shape.length": 1.0}, None, "shape.length does not apply to shape = 'none' (it applies to bar)"),
    ({"shape.inner.gain": 1.0}, None, "shape.inner.gain does not apply to shape = 'disc' (it applies to bar)"),
    ({"shape.nonsense": 1.0}, None, "unknown setting 'shape.nonsense' for shape = 'disc'"),
    ({"spare": "x"}, None, "spare is a group of settings, not a value; set its keys (spare.<name>)"),
    ({"inner": "slow"}, None, "inner: unknown preset 'slow'; choose from fast, default"),
    ({"inner.nonsense": 1.0}, None, "unknown setting 'inner.nonsense' for inner"),
])
def test_unflatten_refuses_with_the_whole_message(flat, base, message):
    with pytest.raises(opts.ConfigError) as error:
        opts.unflatten(flat, _Toy, base=base)
    assert str(error.value) == message


@pytest.mark.parametrize("value, hint, expected", [
    ("", tuple[float, ...], ()), ("  ", tuple[float, ...], ()), ("1, 2", tuple[float, ...], (1.0, 2.0)),
    ("a/b", Path, Path("a/b")), (Path("c"), Path, Path("c")), ("blue", _Colour | None, _Colour.BLUE),
    ("none", _Colour | None, None), ("text", str, "text"),
])
def test_coerce_converts(value, hint, expected):
    assert opts.coerce(value, hint, "k") == expected


@pytest.mark.parametrize("value, hint, message", [
    (True, float, "k must be a number, got True"),
    (None, float, "k must be a number, got None"),
    (5, tuple[float, ...], "k must be a list of numbers, got 5"),
    (5, tuple[float, float], "k must be a list of numbers, got 5"),
    (5, tuple[tuple[float, float, float], ...], "k must be a list of numbers, got 5"),
    ("green", _Colour | None, "k must be one of red, blue or none, got 'green'"),
    ("green", _Colour, "k must be one of red, blue, got 'green'"),
    (3, str, "k must be text, got 3"),
    (3, Path, "k must be a path, got 3"),
    (1, dict, "k: unsupported option type <class 'dict'>"),
])
def test_coerce_refuses_with_the_whole_message(value, hint, message):
    with pytest.raises(opts.ConfigError) as error:
        opts.coerce(value, hint, "k")
    assert str(error.value) == message


def test_optional_and_union_annotations():
    assert opts._strip_optional(int | None) == (int, True)
    assert opts._strip_optional(int | str | None) == (typing.Union[int, str], True)
    assert opts._strip_optional(int | str) == (int | str, False)
    assert opts._describe_type(dict) == str(dict)  # an annotation it has no words for: its repr


def test_the_schema_of_a_toy_tree():
    infos = {i.key: i for i in opts.schema(_Toy)}
    assert list(infos) == _TOY_KEYS  # tree order, a key shared by kinds once, no implied field
    assert infos["shape.radius"].defaults == (("disc", 1.0), ("bar", 0.5))
    assert infos["shape.radius"].applies_to == ("disc", "bar")
    assert infos["count"].defaults == (("", 3),) and infos["count"].unit == "" and infos["count"].help == ""
    assert infos["colour"].meta == _Toy.__dataclass_fields__["colour"].metadata
    assert infos["shape"].type is str and infos["inner"].type is str
    assert infos["shape"].choices == ("none", "disc", "bar", "package.module:attribute")
    assert infos["inner"].choices == ("fast", "default") and infos["inner"].defaults == (("", "fast"),)
    assert infos["inner.gain"].defaults == (("", 2.0),)  # the field's default, not _Inner()'s
    assert infos["spare.gain"].defaults == (("", 1.0),)  # an optional group that is None: its class's defaults
    custom = {i.key: i for i in opts.schema(_Toy, instance=_Toy(inner=_Inner(gain=7.0)))}
    assert custom["inner"].defaults == (("", "custom"),) and custom["inner.gain"].defaults == (("", 7.0),)


def test_flags_of_a_toy_tree():
    parser = argparse.ArgumentParser()
    dests = opts.add_arguments(parser, opts.schema(_Toy), group_titles={"shape": "geometry", "inner": "geometry"})
    assert dests == {"cfg__" + key.replace(".", "__"): key for key in _TOY_KEYS}
    actions = {a.dest: a for a in parser._actions}
    expected = {  # dest: (flags, metavar, help)
        "shape": (["--shape"], "{none,disc,bar}|module:attr", "The shape; default disc"),
        "shape__radius": (["--radius", "--shape.radius"], "M", "Radius; in m; default 1 (disc), 0.5 (bar); for disc, bar"),
        "gust__w20": (["--gust.w20"], "M_S", "Wind at 20 ft; in m/s; default 5; for gust"),
        "gust__speed": (["--gust.speed"], "N_M_S2", "Speed; in N m/s^2; default 1; for steady"),
        "gust__direction": (["--gust.direction"], "LIST", "Direction; default 1,0; for steady"),
        "gust__inner__gain": (["--gust.inner.gain"], "VALUE", "A gain, 50%% above the seed; default 1; for gust, steady"),
        "inner": (["--inner"], "{fast,default}", "Inner settings; default fast"),
        "inner__count": (["--inner.count"], "N", "How many; default 3"),
        "colour": (["--colour"], "{red,blue}", "Colour; default red"),
        "point": (["--point"], "X,Y,Z", "A point; in m; default 0,0,1"),
        "count": (["--count"], "N", "default 3"),
    }
    for dest, (flags, metavar, text) in expected.items():
        action = actions["cfg__" + dest]
        assert (action.option_strings, action.metavar, action.help) == (flags, metavar, text), dest
        assert action.default is argparse.SUPPRESS
    switch = actions["cfg__flag"]
    assert isinstance(switch, argparse.BooleanOptionalAction) and switch.option_strings == ["--flag", "--no-flag"]
    assert switch.help == "A switch; default true" and switch.default is argparse.SUPPRESS
    titles = [g.title for g in parser._action_groups]
    assert titles.count("geometry") == 1 and "gust" in titles and "shape" not in titles
    geometry = next(g for g in parser._action_groups if g.title == "geometry")
    assert {a.dest for a in geometry._group_actions} >= {"cfg__shape", "cfg__inner__gain"}
    assert "50% above" in parser.format_help()
    assert opts.overrides_from_args(parser.parse_args([]), dests) == {}
    assert opts.overrides_from_args(parser.parse_args(["--radius", "2", "--no-flag"]), dests) == \
        {"shape.radius": "2", "flag": False}


def test_a_choice_of_more_than_eight_kinds_shows_name_as_its_metavar():
    def info(choices):
        return opts.OptionInfo("k", str, "", "", (("", choices[0]),), (), choices=choices)

    assert opts._metavar(info(tuple("abcdefgh"))) == "{a,b,c,d,e,f,g,h}"
    assert opts._metavar(info(tuple("abcdefghi"))) == "NAME"
    assert opts._metavar(info((*"abcdefgh", "package.module:attribute"))) == "{a,b,c,d,e,f,g,h}|module:attr"


@dataclass(frozen=True)
class _Timing:
    time: float = 1.0
    sample_time: float = 0.1
    max_speed: float = 2.0
    radius: float = 1.0


@pytest.mark.parametrize("message, prefix, expected", [
    ("sample time must be positive", "t.", "t.sample_time must be positive"),  # not "sample t.time"
    ("t.sample_time must be below max_speed", "t.", "t.sample_time must be below t.max_speed"),
    ("t.radius must be positive", "t.", "t.radius must be positive"),  # already the full key
    ("radius must be positive", "t.", "t.radius must be positive"),
    ("_Timing.radius must be positive", "t.", "t.radius must be positive"),
    ("radius, at 3 m, is too large", "t.", "t.radius, at 3 m, is too large"),  # opens the message
    ("too large for the radius of the turn", "t.", "t: too large for the radius of the turn"),  # prose
    ("something odd", "t.", "t: something odd"),
    ("something odd", "", "something odd"),
])
def test_keyed_names_fields_by_their_full_keys(message, prefix, expected):
    assert opts._keyed(message, _Timing, prefix) == expected


def test_nest_puts_a_tag_under_kind_whatever_order_the_keys_come_in():
    """The flat form's order is free (a TOML file, a JSON object): a choice's tag after its own keys still
    lands under "kind", and the keys of a table stay in the table."""
    assert opts.nest({"a.b": 1, "a.c.d": 2, "a": "x", "a.c": "y"}) == {"a": {"kind": "x", "b": 1,
                                                                           "c": {"kind": "y", "d": 2}}}


def test_help_text_drops_only_the_final_full_stop_and_shows_values_as_declared():
    """A help ending in "X." keeps its X; a text default keeps its capitals; booleans are true/false."""
    texts = {
        "U.S.": opts.OptionInfo("k", float, "", "Thrust along X.", (("", 1.5),), ()),
        "Name": opts.OptionInfo("k", str, "", "The shape.", (("", "Disc"),), ()),
        "switch": opts.OptionInfo("k", bool, "", "A switch.", (("", False),), ()),
    }
    assert opts._help_text(texts["U.S."]) == "Thrust along X; default 1.5"
    assert opts._help_text(texts["Name"]) == "The shape; default Disc"
    assert opts._help_text(texts["switch"]) == "A switch; default false"
