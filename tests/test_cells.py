"""The cell registry: every experiment's effect settings resolve through it, docs/cells.md is current, and every
experiment flies exactly the flights it flew before the registry existed."""

import ast
import dataclasses
import enum
import hashlib
import importlib.util
import json
import re
import types
from pathlib import Path

import numpy as np
import pytest

from sims.config.options import flatten
from sims.experiments import benchmark as bm
from sims.experiments import cells
from sims.experiments import scenarios, stress
from sims.experiments.reproduce import sensitivity_rows
from sims.experiments.train_rl import BENCHMARK_SPAN, benchmark_effects
from sims.experiments.tuning import flights

ROOT = Path(__file__).resolve().parents[1]


def _script(name: str) -> types.ModuleType:
    """A report script of ``sims/experiments/reports/`` by its label (``reports.robust``)."""
    return importlib.import_module("sims.experiments." + name)


@pytest.fixture(scope="module")
def scripts() -> dict[str, types.ModuleType]:
    return {name: _script(name) for name in ("reports.robust", "reports.rl", "reports.faults", "reports.adaptive")}


@pytest.fixture
def changed_units(monkeypatch):
    """Two units changed in the registry: delay 3 periods per level (not 1), the mild noise 10 x its std."""
    delay, mild = cells.UNITS["delay"], cells.UNITS["noise-mild"]
    monkeypatch.setitem(cells.UNITS, "delay", dataclasses.replace(delay, settings={"realism.control_delay": 3}))
    monkeypatch.setitem(cells.UNITS, "noise-mild", dataclasses.replace(
        mild, settings={key: 10 * std for key, std in mild.settings.items()}))
    monkeypatch.setitem(cells.UNITS, "roll-moment", dataclasses.replace(
        cells.UNITS["roll-moment"], settings={"disturbance": "white-noise", "disturbance.std": 1e-3}))
    return 3


# ------------------------------------------------------------------------------------------ the registry
def test_every_cell_resolves_and_levels_scale_their_unit():
    for name in cells.REGISTRY:
        c = cells.cell(name)
        assert c.name == name and c.kind == cells.REGISTRY[name].kind
        cells.flight_of(name)  # every setting is a valid key with a valid value
    assert cells.cell("delay-2").settings == {"realism.control_delay": 2}
    assert cells.cell("noise-half").settings == {key: 0.5 * v for key, v in cells.UNITS["noise"].settings.items()}
    assert cells.cell("all").settings == cells.settings_of("delay-1", "noise", "lag-15ms", "gust-7.7",
                                                           "mismatch-spread-30")
    assert cells.level("com-shift", 0.02)["faults.payload.mass"] == cells.UNITS["com-shift"].settings[
        "faults.payload.mass"]  # a fixed key holds at every magnitude
    assert cells.level("delay", 2.4) == {"realism.control_delay": 2}  # whole periods


def test_bad_names_parts_and_settings_are_one_line_errors(monkeypatch):
    with pytest.raises(ValueError, match="unknown cell 'nope'; choose from nominal, "):
        cells.cell("nope")
    with pytest.raises(ValueError, match="unknown unit 'nope'"):
        cells.level("nope", 1.0)
    monkeypatch.setitem(cells.REGISTRY, "clash", cells.Entry("clash", "x", "", parts=("delay-1", "delay-2")))
    with pytest.raises(ValueError, match="'realism.control_delay' to 1 and 2"):
        cells.cell("clash")
    monkeypatch.setitem(cells.REGISTRY, "loop", cells.Entry("loop", "x", "", parts=("loop",)))
    with pytest.raises(ValueError, match="part of itself"):
        cells.cell("loop")
    with pytest.raises(ValueError, match="set by the benchmark's trajectory"):
        cells.Cell("c", {"seed": 3})
    with pytest.raises(ValueError, match="cell 'c'"):
        cells.Cell("c", {"realism.control_delay": -1})
    with pytest.raises(ValueError, match="name must be a non-empty word"):
        cells.Cell("a/b")
    # checked on the paper's disturbed case, the campaign's and stress test's base: a cell may change the roll
    # moment's std alone
    assert cells.Cell("stronger", {"disturbance.std": 2e-3}).kind == "stronger"


def test_the_docs_table_of_cells_is_current():
    """docs/cells.md is ``python -m sims.experiments.cells --write``'s output for the registry as it is."""
    assert cells.DOC_PATH.read_text() == cells.markdown(), "run: python -m sims.experiments.cells --write"
    text = cells.markdown()
    assert all(f"| `{name}` |" in text for name in [*cells.UNITS, *cells.REGISTRY])
    assert "(cells.md)" in (ROOT / "docs" / "index.md").read_text()


# ------------------------------------------------------------------ every experiment resolves through it
def test_the_benchmark_cells_are_the_registrys_and_follow_a_changed_value(changed_units):
    delay = changed_units
    assert all(bm.CELLS[name] == cells.cell(name) for name in bm.CELLS)
    assert bm.CELLS["delay-2"].settings == {"realism.control_delay": 2 * delay}
    bench = bm.Benchmark()
    assert bench.cells == tuple(cells.cell(name) for name in bm.DEFAULT_CELLS)
    flown = {c.name: bench.scenario(bench.trajectories[0], c).flight for c in bench.cells}
    assert flown["delay-1"].realism.control_delay == flown["all"].realism.control_delay == delay
    assert flown["nominal"].realism.control_delay == 0
    assert flown["nominal"].disturbance is None and flown["roll-moment"].disturbance.std == 1e-3  # the changed unit


def test_the_campaign_presets_are_registry_cells_and_follow_a_changed_value(changed_units):
    assert list(scenarios.PRESET_CELLS) == list(scenarios.PRESETS)
    assert all(name in cells.REGISTRY for name in scenarios.PRESET_CELLS.values())
    assert scenarios.preset("delay").flight.realism.control_delay == changed_units
    assert scenarios.preset("all").flight.realism.sensor_noise.position_std == pytest.approx(0.02)
    assert scenarios.preset("paper-nominal").flight.disturbance is None


def test_the_import_time_presets_are_what_the_registry_resolves():
    assert scenarios.PRESETS == {name: scenarios.preset(name) for name in scenarios.PRESET_CELLS}


def test_the_stress_effects_are_levels_of_registry_units(changed_units):
    for name, effect in stress.EFFECTS.items():
        assert effect.scale in cells.UNITS and effect.unit == cells.UNITS[effect.scale].label
    spec = stress.StressSpec("delay")
    assert spec.scenario("acnfc-fuzzy", "circle", 2)[0].flight.realism.control_delay == 2 * changed_units
    noise = stress.StressSpec("noise").scenario("pid", "circle", 0.5)[0].flight.realism.sensor_noise
    assert noise.position_std == pytest.approx(0.5 * 0.02)
    heavier = stress.StressSpec("mass-error").scenario("pid", "circle", 0.2)[0].flight.realism.mismatch
    assert heavier.mass_error == -0.2 and heavier.inertia_error == 0.0


def test_the_tuning_splits_cells_are_registry_cells():
    for name, split in flights.SPLITS.items():
        for cells_of, names in ((split.training.cells, flights.TRAINING_CELLS),
                                (split.validation.cells, flights.VALIDATION_CELLS)):
            assert all(c.name in names and c == flights.EffectCell.named(c.name) for c in cells_of), name
    with pytest.raises(ValueError, match="sets faults.rotor.loss"):
        flights.EffectCell.named("rotor-loss-30")


def test_a_tuning_splits_cell_follows_a_changed_value(changed_units):
    assert flights.EffectCell.named("delay-2+noise").realism.control_delay == 2 * changed_units
    assert flights.EffectCell.named("nominal") == flights.EffectCell("nominal")


def test_the_rl_randomisation_spans_registry_cells_and_follows_a_changed_value(changed_units):
    effects = benchmark_effects()
    for name, (cell_name, key) in BENCHMARK_SPAN.items():
        assert getattr(effects, name) == cells.cell(cell_name).settings[key], name
    assert effects.max_control_delay == 2 * changed_units and effects.max_roll_moment_std == 2e-3


def test_the_reproduction_and_the_scripts_read_the_registry(changed_units, scripts):
    row = next(r for r in sensitivity_rows() if r.name == "disturbance")
    disturbed = [config.disturbance for config in row.configs if config.disturbance is not None]
    assert len(disturbed) == 2 and all(noise.std == pytest.approx(4e-3) for noise in disturbed)
    realism, plant = scripts["reports.robust"].cell_effects("combined")
    assert realism.control_delay == 2 * changed_units and plant.rotor_time_constant == 0.03
    assert scripts["reports.rl"].spiral_changes("delay-2")["realism"].control_delay == 2 * changed_units
    assert scripts["reports.rl"].spiral_changes("roll-moment")["disturbance"].std == 1e-3
    for label, name in scripts["reports.faults"].CASES.items():
        flown = [s for s in scripts["reports.faults"].scenarios(5.0) if s.name.endswith("/" + label)]
        wanted = json.loads(json.dumps(dict(cells.cell(name).settings)))
        assert flown and all(json.loads(json.dumps({k: flatten(s.flight)[k] for k in wanted})) == wanted
                             for s in flown)
    with pytest.raises(ValueError, match="reports.robust flies realism"):
        scripts["reports.robust"].cell_effects("payload-20g")
    assert scripts["reports.adaptive"].roll_moment_std() == 1e-3


def test_bench_adaptive_flies_its_cases_from_the_registry(scripts, monkeypatch):
    adaptive = scripts["reports.adaptive"]
    assert all(name in cells.REGISTRY for name in adaptive.CASES.values())
    assert adaptive.case_effects("nominal") == (adaptive.PARAMS, cells.flight_of("nominal").faults)
    params, faults = adaptive.case_effects("mass+30%")
    assert params.mass == pytest.approx(adaptive.PARAMS.mass / 1.3) and params.inertia_x == adaptive.PARAMS.inertia_x
    assert not faults.active
    params, faults = adaptive.case_effects("push")
    assert params == adaptive.PARAMS and faults.wrench.force == (0.02, -0.02, -0.04)
    # a changed registry value is what the script flies
    push = adaptive.CASES["push"]
    monkeypatch.setitem(cells.REGISTRY, push, dataclasses.replace(cells.REGISTRY[push],
                                                                  settings={"faults.wrench.force": (0.0, 0.1, 0.0)}))
    assert adaptive.case_effects("push")[1].wrench.force == (0.0, 0.1, 0.0)
    monkeypatch.setitem(cells.UNITS, "mass-error", dataclasses.replace(
        cells.UNITS["mass-error"], settings={"realism.mismatch.mass_error": 2.0}))
    assert adaptive.case_effects("mass+30%")[0].mass == pytest.approx(adaptive.PARAMS.mass * (1 + 2 * (1 / 1.3 - 1)))
    monkeypatch.setitem(adaptive.CASES, "push", "delay-1")
    with pytest.raises(ValueError, match="reports.adaptive flies a fixed mass"):
        adaptive.case_effects("push")


# ------------------------------------------------------------------------- no value defined elsewhere
_EFFECT_KEY = re.compile(r"^(realism|plant|faults|disturbance)(\.|$)")
#: Constructors of effect objects: a number handed to one of them is an effect setting.
_EFFECT_TYPES = {"SensorNoise", "ModelMismatch", "Realism", "Wind", "DrydenGust", "LowAltitudeGust", "low_altitude",
                 "PlantOptions", "WhiteNoiseRollMoment", "Payload", "RotorFault", "ExternalWrench", "Faults",
                 "Effects", "EpisodeEffects"}
#: Modules that may hold effect values literally, and why.
_ALLOWED = {
    "sims/experiments/cells.py": "the registry itself",
    "benchmarks/bench_plant.py": "times the plant's step with and without a rotor lag: a speed figure, not an "
                                 "experiment's effect cell",
    "tools/precision_dev.py": "a one-off measurement of docs/robust.md beyond the registry's cells (delay-2's "
                              "scenario at 3 periods, rotor-loss-30's at other lost shares), not an experiment's cell",
    "tools/preset_dev.py": "docs/robust.md's margin probes: rotor lags at levels no set uses (45-60 ms, and with "
                           "delay-2's 2 periods), kept out of the registry so that no benchmark cell has them",
}


def _number(node: ast.AST) -> bool:
    """Whether ``node`` is, or directly combines, a numeric literal (``0.01``, ``-0.3``, ``4 * std``, ``(2, 0, 0)``)."""
    if isinstance(node, ast.Constant):
        return isinstance(node.value, (int, float)) and not isinstance(node.value, bool)
    if isinstance(node, ast.UnaryOp):
        return _number(node.operand)
    if isinstance(node, ast.BinOp):
        return _number(node.left) or _number(node.right)
    if isinstance(node, (ast.Tuple, ast.List)):
        return any(_number(e) for e in node.elts)
    return False


def _literal_effect_values(tree: ast.AST) -> list[str]:
    found = []
    classes = {id(n) for c in ast.walk(tree) if isinstance(c, ast.ClassDef) and c.name in _EFFECT_TYPES
               for n in ast.walk(c)}  # ``cls(...)`` inside an effect class constructs one too
    for node in ast.walk(tree):
        if isinstance(node, ast.Dict):
            found += [f"{node.lineno}: {k.value!r}: {ast.unparse(v)}" for k, v in zip(node.keys, node.values)
                      if isinstance(k, ast.Constant) and isinstance(k.value, str) and _EFFECT_KEY.match(k.value)
                      and _number(v)]
        elif isinstance(node, ast.Call):
            f = node.func
            name = f.id if isinstance(f, ast.Name) else f.attr if isinstance(f, ast.Attribute) else ""
            if (name in _EFFECT_TYPES or (name == "cls" and id(node) in classes)) and any(
                    _number(a) for a in [*node.args, *(k.value for k in node.keywords)]):
                found.append(f"{node.lineno}: {ast.unparse(node)[:100]}")
    return found


def test_no_module_but_the_registry_defines_an_effect_value():
    """No flat effect key with a number (``"realism.control_delay": 1``) and no effect object built from numbers
    (``SensorNoise(position_std=0.01, ...)``) outside ``sims/experiments/cells.py`` and ``_ALLOWED``."""
    found = []
    for path in sorted([*ROOT.glob("sims/**/*.py"), *ROOT.glob("benchmarks/*.py"), *ROOT.glob("tools/*.py")]):
        where = path.relative_to(ROOT).as_posix()
        if where not in _ALLOWED:
            found += [f"{where}:{hit}" for hit in _literal_effect_values(ast.parse(path.read_text()))]
    assert not found, "effect values outside the cell registry:\n" + "\n".join(found)


def test_the_literal_scan_finds_what_it_looks_for():
    found = _literal_effect_values(ast.parse(
        'a = {"realism.control_delay": 1, "plant.rotor_time_constant": -0.01, "trajectory.radius": 2.0}\n'
        'b = SensorNoise(position_std=0.01)\nc = Wind(steady=(2.0, 0.0, 0.0))\n'
        'd = WhiteNoiseRollMoment(std=4 * base.std)\ne = Realism(control_delay=delay)\n'
        'class Effects:\n    def benchmark(cls):\n        return cls(max_control_delay=2)\n'
        'class Circle:\n    def small(cls):\n        return cls(radius=1.0)\n'))
    assert [int(hit.split(":")[0]) for hit in found] == [1, 1, 2, 3, 4, 8]  # not the radius, nor ``delay``


# ------------------------------------------------------------------------------------------ bit identity
#: Fields added after the digests below were taken, at the defaults that fly what was flown before (the paper's
#: vehicle: its Eq. 7 rotor layout and instant rotors). Left out of the canonical form at those defaults, so the
#: digests still pin every other field; any other value of them is digested (and so changes the digest). The flat
#: form leaves FlightConfig.vehicle out at its default itself (``omit_default``, sims.config.options.flatten).
_LATER_DEFAULTS = {
    ("FlightConfig", "vehicle"): "paper",
    ("QuadrotorParams", "rotor_positions"): None,
    ("QuadrotorParams", "rotor_spin_signs"): (1, -1, -1, 1),
    ("QuadrotorParams", "motor_time_constant"): 0.0,
    ("CascadeOptions", "exact_tilt"): False,  # the precision switches (omit_default in the flat form too)
    ("CascadeOptions", "drag_feedforward"): False,
    ("CascadeOptions", "tilt_acceleration_feedforward"): False,
    ("CascadeOptions", "acceleration_observer"): None,  # the disturbance observers (omit_default too)
    ("CascadeOptions", "moment_observer"): None,
    ("CascadeOptions", "rejoin"): None,  # the re-join model and the body-frame feed-forward (omit_default too)
    ("CascadeOptions", "body_feedforward"): False,
    ("CascadeOptions", "undelayed_moment_observer"): None,  # the delay test's faster observers (omit_default too)
    ("CascadeOptions", "undelayed_acceleration_observer"): None,
}


def _canon(x):
    """JSON-ready and exact: floats kept, tuples as lists, dataclasses with their type's name, arrays by digest."""
    if isinstance(x, enum.Enum):
        return f"{type(x).__name__}.{x.name}"
    if dataclasses.is_dataclass(x) and not isinstance(x, type):
        name = type(x).__name__
        return {"__type__": name, **{f.name: _canon(getattr(x, f.name)) for f in dataclasses.fields(x)
                                     if (name, f.name) not in _LATER_DEFAULTS
                                     or getattr(x, f.name) != _LATER_DEFAULTS[name, f.name]}}
    if isinstance(x, np.ndarray):
        return {"__array__": list(x.shape), "dtype": str(x.dtype),
                "sha256": hashlib.sha256(np.ascontiguousarray(x).tobytes()).hexdigest()}
    if isinstance(x, dict):
        return {str(k): _canon(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_canon(v) for v in x]
    if isinstance(x, np.floating):
        return float(x)
    if isinstance(x, np.integer):
        return int(x)
    if x is None or isinstance(x, (bool, int, float, str)):
        return x
    return repr(x)


class _Captured(Exception):
    pass


def _bench_robust_inputs(robust: types.ModuleType, monkeypatch) -> list:
    """What reports.robust's ``run_one`` hands the controller and ``fly`` in every cell (circle, seed 0)."""
    seen: dict = {}

    def controller(name, params, period):
        seen["controller_params"] = _canon(params)

    def fly(plant, controller, reference, *, inputs, **kwargs):
        kwargs.update(measurement_noise=inputs.measurement_noise, control_delay=inputs.control_delay,
                      wind_velocity=inputs.wind_velocity)
        seen["fly"] = _canon({k: kwargs.get(k) for k in ("duration", "initial_state", "measurement_noise",
                                                          "control_delay", "wind_velocity")})
        seen["plant_options"] = _canon(plant.options)
        raise _Captured

    monkeypatch.setattr(robust, "make_controller", controller)
    monkeypatch.setattr(robust, "fly", fly)
    rows = []
    for label in robust.CELLS:
        seen.clear()
        with pytest.raises(_Captured):
            robust.run_one(("flight-fuzzy", "circle", label, 0))
        rows.append([f"circle/{label}/seed0", dict(seen)])
    return rows


def _bench_adaptive_inputs(adaptive: types.ModuleType, monkeypatch) -> list:
    """What reports.adaptive's ``flight_row`` hands the controller, the plant and ``fly`` in every case (each
    trajectory, seed 0, the default roll moment)."""
    seen: dict = {}

    def controller(name, params):
        seen["controller_params"] = _canon(params)

    def fly(plant, controller, reference, *, duration, inputs):
        seen["plant"] = _canon({"params": plant.params, "options": plant.options, "faults": plant.faults})
        seen["fly"] = _canon({"duration": duration, "disturbance_torque": inputs.disturbance_torque,
                              "measurement_noise": inputs.measurement_noise, "control_delay": inputs.control_delay,
                              "wind_velocity": inputs.wind_velocity})
        raise _Captured

    monkeypatch.setattr(adaptive, "make_controller", controller)
    monkeypatch.setattr(adaptive, "fly", fly)
    rows = []
    for trajectory in adaptive.TRAJECTORIES:
        for case in adaptive.CASES:
            seen.clear()
            with pytest.raises(_Captured):
                adaptive.flight_row(trajectory, case, "l1", 0)
            rows.append([f"{trajectory}/{case}/seed0", dict(seen)])
    return rows


def _bench_rl_configs(rl: types.ModuleType, monkeypatch, capsys) -> list:
    configs = []

    def run_flight(config):
        configs.append(_canon(config))
        return types.SimpleNamespace(outcome=rl.Outcome.COMPLETED, position_error=np.zeros((2, 3)))

    monkeypatch.setattr(rl, "run_flight", run_flight)
    rl.robustness(["acnfc"], 0)
    capsys.readouterr()
    return configs


def _resolved(scripts, monkeypatch, capsys) -> dict:
    """Every experiment's resolved flights: (name, flat FlightConfig) lists and the objects the scripts fly."""
    every = bm.Benchmark(cells=tuple(bm.CELLS.values()), trajectories=tuple(bm.BENCH_TRAJECTORIES.values()))
    stressed = []
    for name, effect in stress.EFFECTS.items():
        spec = stress.StressSpec(name)
        grid = stress.Bisection(effect.low, effect.high, spec.step)
        for i in range(grid.steps + 1):
            for flyer in ("acnfc-fuzzy", "acnfc-pd-flight"):
                scenario, campaign_flyer = spec.scenario(flyer, "circle", grid.magnitude(i))
                stressed.append([scenario.name, campaign_flyer, flatten(scenario.flight)])
    return {
        "campaign": [[name, flatten(spec.flight)] for name, spec in scenarios.PRESETS.items()],
        "benchmark": [[s.name, flatten(s.flight)] for s in every.scenarios()],
        "benchmark-cells": {"cells": [[c.name, c.kind, dict(c.settings)] for c in bm.CELLS.values()],
                            "default": list(bm.DEFAULT_CELLS), "quick": list(bm.QUICK_CELLS)},
        "stress": stressed,
        "stress-effects": {name: [e.unit, e.meaning, e.low, e.high, e.resolution, e.integer,
                                  stress.StressSpec(name).definition()] for name, e in stress.EFFECTS.items()},
        # the splits that existed before the registry; later ones (equal-effort) are new flights, not changed ones
        "tuning": {name: split.describe() for name, split in flights.SPLITS.items() if name not in NEWER_SPLITS},
        "rl": benchmark_effects(),
        "reproduce": [[row.name, row.change, row.configs] for row in sensitivity_rows()],
        "reports.robust": _bench_robust_inputs(scripts["reports.robust"], monkeypatch),
        "reports.rl": _bench_rl_configs(scripts["reports.rl"], monkeypatch, capsys),
        "reports.faults": [[s.name, flatten(s.flight)] for s in scripts["reports.faults"].scenarios(20.0)],
        "reports.adaptive": _bench_adaptive_inputs(scripts["reports.adaptive"], monkeypatch),
    }


#: sha256 of the canonical JSON (``_canon``, sorted keys, no spaces) of each experiment's resolved flights, as the
#: code before the cell registry (commit b90a184: sims/montecarlo/, sims/tuning/, sims/randomisation.py,
#: benchmarks/ each with its own values) resolved them, with the same selections as ``_resolved``. The reproduction
#: and reports.rl flew ``SpiralConfig``s then; their digests here are of the ``FlightConfig`` each of those became
#: (``SpiralConfig.flight_config()``), taken at 252e5da, the last commit with sims/experiments/paper.py, where the
#: ``SpiralConfig`` digests of b90a184 still held. reports.adaptive read the registry later: its digest is of its flights
#: at fcaf05d (its own cases then: ``ModelMismatch.assumed(params, 1/1.3 - 1, 0)``, and a ``QuadrotorPlant`` subclass
#: adding the push to ``step_controls``, taken here as the ``Faults(wrench=ExternalWrench(force=...))`` it became).
#: The benchmark's two digests changed later, by design: its base became the plain flight (``nominal`` without
#: Table 9's roll moment, which every cell had carried) and the roll moment a cell of its own (``roll-moment``,
#: in the default and quick cells); they are of the benchmark after that change. Every other digest is unchanged.
NEWER_SPLITS = ("equal-effort",)
PRE_REGISTRY = {
    "reports.adaptive": "4545905af13232bcda2a2c95ac0eb89f9d5c064accac103a84450324bcdb533f",
    "reports.faults": "b0983a15b19e8294c9867e1af99b21e51086a5beb8c67b12b5e65e61ed68f908",
    "reports.rl": "2a0b33720ba2aeb68569452777ef5473bb89844e89f17d89da52cf7d74f39dd1",
    "reports.robust": "e85f45b61f4178c2e6f283fbc5c27928c4a7aceb15b2a7dd14ade48c1db6af3e",
    "benchmark": "088e67be86f39a045daad55db63100f1654fbdee26b79cf6ab8cc42fb994decc",
    "benchmark-cells": "d0c3db15aa592493700e6193a7e22e85416b9f3d34c5013dafd3265e750d0d04",
    "campaign": "80d400769b4da40f8f6c2d94729d3353ce58eacae832d2d1114d31cd5eba674e",
    "reproduce": "1bc6d5819c1821c13bcea3e4f29c0ad11f33a2c95fb28c163275a4c80dac3019",
    "rl": "9c08e1f1f9220d1d41f02d012bbefd4c306b728d1efef8aa4e2d0779fdcadd74",
    "stress": "4b02a2b68e7aa074b3b0394b428aad2e2e0f40844cc0f654d8bffd8a2e0b7312",
    "stress-effects": "9df837dbf5c8ebbeb838c31b3fb1212dad6b1f2d0997ed7f060b662f2f66a70a",
    "tuning": "2eff37b81d27fd5996938eb3957bd9814903b83a1d544de633542e3d064fe815",
}


def _digest(value) -> str:
    text = json.dumps(_canon(value), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


def test_every_experiment_flies_bit_for_bit_what_it_flew_before_the_registry(scripts, monkeypatch, capsys):
    resolved = _resolved(scripts, monkeypatch, capsys)
    assert {name: _digest(value) for name, value in resolved.items()} == PRE_REGISTRY
