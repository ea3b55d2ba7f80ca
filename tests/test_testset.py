"""The sealed test set: disjoint from every set a design saw, sealed by its digest, counted when flown.

Every other set is read from the code that defines it (the tuning splits, the RL training and checkpoint tasks,
the registry's cells, the development set), never restated here. No test here flies the sealed test set: the
command-line tests fly a tiny synthetic set sealed in ``tmp_path``, or stop the sealed one before its flights.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

import sims.cli.benchmark as cli
from acnfc.baselines.rl import MlpPolicy
from sims.config.options import flatten, unflatten
from sims.config.tree import FlightConfig
from sims.envs.gym import EVALUATION_TASKS
from sims.experiments import benchsets
from sims.experiments.benchmark import BenchmarkResult
from sims.experiments.cells import REGISTRY, cell
from sims.experiments.runs import run_seed
from sims.experiments.scenarios import PRESETS
from sims.experiments.train_rl import BENCHMARK_SPAN, VALIDATION_SEED, VALIDATION_TRAJECTORY, PPOSettings
from sims.experiments.tuning.flights import SPLITS

TEST = benchsets.read_test_set()
DEV = benchsets.development_set()
EFFECT_KEYS = ("realism", "plant", "faults", "disturbance")
DEFAULTS = flatten(FlightConfig())


# ------------------------------------------------------------------------------------ what is flown
def _test_flights():
    bench = TEST.benchmark(("pid",))
    return [(t, c, bench.scenario(t, c).flight) for t in TEST.trajectories for c in TEST.cells]


def _plain(value):
    return json.loads(json.dumps(value))


def _effects(config: FlightConfig) -> dict:
    """A flight's effects: its non-default realism, plant, fault and disturbance settings."""
    return {k: _plain(v) for k, v in flatten(config).items()
            if k.split(".")[0] in EFFECT_KEYS and _plain(v) != _plain(DEFAULTS.get(k))}


def _used_effects() -> dict[str, dict]:
    """Every other set's effect cells, by where they come from, as their flights carry them."""
    used = {}
    dev = DEV.benchmark(("pid",))
    for c in DEV.cells:
        used[f"dev/{c.name}"] = _effects(dev.scenario(DEV.trajectories[0], c).flight)
    for name, split in SPLITS.items():
        for part in ("training", "validation"):
            for c in getattr(split, part).cells:
                used[f"{name}/{part}/{c.name}"] = _effects(FlightConfig(realism=c.realism, plant=c.plant))
    for name in REGISTRY:  # the campaign's, the stress test's units' and benchmarks/' cells among them
        used[f"registry/{name}"] = _effects(unflatten(dict(cell(name).settings), FlightConfig))
    for field, (name, key) in BENCHMARK_SPAN.items():  # the RL randomisation's range ends
        used[f"rl/{field}"] = {key: _plain(cell(name).settings[key])}
    return used


def _numeric(value) -> bool:
    if isinstance(value, bool):
        return False
    if isinstance(value, list):
        return all(_numeric(v) for v in value)
    return isinstance(value, (int, float))


# --------------------------------------------------------------------------------------- trajectories
def _used_trajectories() -> dict[str, tuple[object, float]]:
    """Every other set's fixed trajectories, by where they come from, with their flight time (s)."""
    used = {}
    dev = DEV.benchmark(("pid",))
    for t in DEV.trajectories:
        used[f"dev/{t.name}"] = (dev.scenario(t, DEV.cells[0]).flight.trajectory, t.duration)
    for name, split in SPLITS.items():
        for part in ("training", "validation"):
            flights = getattr(split, part)
            for label, trajectory in flights.trajectories:
                used[f"{name}/{part}/{label}"] = (trajectory, flights.duration)
    for label, trajectory, duration in EVALUATION_TASKS:
        used[f"rl-evaluation/{label}"] = (trajectory, duration)
    used["rl-validation"] = (VALIDATION_TRAJECTORY, 15.0)
    return used


def _path(trajectory, duration: float) -> np.ndarray:
    """(n, 3) positions every 0.1 s over ``duration``, relative to the start: a moved copy is the same path."""
    times = np.arange(0.0, duration + 1e-9, 0.1)
    positions = np.array([trajectory(float(t)).position for t in times])
    return positions - positions[0]


def _trajectory_conflicts(candidates: dict[str, tuple[object, float]]) -> list[str]:
    """Each candidate (trajectory, flight time) with another set's parameters, or following another set's path
    over its flight (moved to the same start; within 1 m throughout)."""
    conflicts = []
    for name, (mine, duration) in candidates.items():
        for where, (other, _) in _used_trajectories().items():
            if type(other) is type(mine) and dataclasses.astuple(other) == dataclasses.astuple(mine):
                conflicts.append(f"{name} has the parameters of {where}")
            gap = np.max(np.linalg.norm(_path(mine, duration) - _path(other, duration), axis=1))
            if gap <= 1.0:
                conflicts.append(f"{name} follows {where}'s path (largest gap {gap:.3f} m)")
    return conflicts


def _test_trajectories() -> dict[str, tuple[object, float]]:
    return {t.name: (f.trajectory, t.duration) for t, c, f in _test_flights() if c == TEST.cells[0]}


def test_the_test_set_has_new_trajectory_shapes_and_long_flights():
    assert len({type(trajectory) for trajectory, _ in _test_trajectories().values()}) >= 2
    # "at least 2x longer than training": a tuned parameter must keep working past its training horizon
    training_s = max(split.training.duration for split in SPLITS.values())
    assert max(t.duration for t in TEST.trajectories) >= 2 * training_s
    assert _trajectory_conflicts(_test_trajectories()) == []


def test_the_trajectory_check_sees_a_copy():
    """The check's own oracle: the benchmark's circle, and the same circle moved, are both caught."""
    circle = DEV.benchmark(("pid",)).scenario(DEV.trajectories[1], DEV.cells[0]).flight.trajectory
    moved = dataclasses.replace(circle, height=circle.height + 3.0)
    conflicts = _trajectory_conflicts({"circle": (circle, 20.0), "moved": (moved, 20.0)})
    assert any(c.startswith("circle has the parameters of dev/circle") for c in conflicts)
    assert any(c.startswith("moved follows dev/circle") for c in conflicts)


# ----------------------------------------------------------------------------------------------- cells
def _cell_conflicts(cells) -> tuple[list[str], list[str]]:
    """(conflicts, cells adding nothing): each cell whose flights carry another set's effects, or setting a
    level (a numeric setting) that another set's cell uses; and the cells without any effect."""
    used = _used_effects()
    levels = {(key, json.dumps(value)) for effects in used.values() for key, value in effects.items()
              if _numeric(value)}
    conflicts, empty = [], []
    bench = TEST.benchmark(("pid",))
    for c in cells:
        mine = _effects(bench.scenario(TEST.trajectories[0], c).flight)
        if not mine:
            empty.append(c.name)
            continue
        conflicts += [f"{c.name} has the effects of {where}" for where, effects in used.items() if effects == mine]
        for key, value in c.settings.items():
            value = _plain(value)
            if _numeric(value) and value != _plain(DEFAULTS.get(key)) and (key, json.dumps(value)) in levels:
                conflicts.append(f"{c.name}: {key} = {value} is used")
    return conflicts, empty


def test_the_test_set_shares_no_cell_and_no_effect_level_with_any_other_set():
    conflicts, empty = _cell_conflicts(TEST.cells)
    assert conflicts == []
    # only one way to add nothing: the nominal cell, whose flights are new by trajectory and seed
    assert empty == ["nominal"]


def test_the_cell_check_sees_a_used_cell_and_a_used_level():
    """The check's own oracle: a development cell, a tuning split's cell and one used level are caught."""
    from sims.experiments.benchmark import Cell

    probes = (Cell("dev-copy", {"disturbance": "none", **cell("mismatch+30").settings}),
              Cell("tuning-copy", {"disturbance": "none", **cell("delay-2+noise").settings}),
              Cell("one-level", {"disturbance": "none", "plant.rotor_time_constant": 0.01,
                                 "realism.wind.gust.w20": 11.0, "realism.wind.gust": "low-altitude"}))
    conflicts, _ = _cell_conflicts(probes)
    assert any(c.startswith("dev-copy has the effects of registry/mismatch+30") for c in conflicts)
    assert any(c.startswith("tuning-copy has the effects of smooth-starts/validation/delay-2+noise") for c in conflicts)
    assert conflicts[-1] == "one-level: plant.rotor_time_constant = 0.01 is used"


# ----------------------------------------------------------------------------------------------- seeds
def _used_seeds() -> dict[str, set]:
    used: dict[str, set] = {"tuning": set(), "dev": set(), "campaign-presets": set()}
    for split in SPLITS.values():
        used["tuning"] |= set(split.training.seeds) | set(split.validation.seeds)
    names = [DEV.benchmark(("pid",)).scenario(t, c).name for t in DEV.trajectories for c in DEV.cells]
    for campaign_seed in DEV.campaign_seeds:
        for name in names:
            used["dev"] |= {run_seed(campaign_seed, i, name) for i in range(benchsets.DEV_SEED_INDICES)}
    for name in PRESETS:  # python -m sims.campaign's, on its default campaign seed 0
        used["campaign-presets"] |= {run_seed(0, i, name) for i in range(benchsets.DEV_SEED_INDICES)}
    provenance = MlpPolicy.load().provenance
    # SB3 seeds environment k with seed + k; validation flight i draws from default_rng((VALIDATION_SEED, i))
    used["rl"] = set(range(provenance["seed"], provenance["seed"] + PPOSettings().n_envs)) | {VALIDATION_SEED}
    return used


def test_no_run_seed_of_the_test_set_is_a_seed_of_another_set():
    specs = TEST.benchmark(("pid",)).campaign().specs()
    mine = {spec.seed for spec in specs}
    assert len(mine) == len(specs)  # every test flight its own seed
    assert TEST.campaign_seeds[0] not in DEV.campaign_seeds
    for where, seeds in _used_seeds().items():
        assert not mine & seeds, f"test run seeds shared with {where}: {sorted(mine & seeds)[:5]}"
        assert TEST.campaign_seeds[0] not in seeds, where


# ---------------------------------------------------------------------------------------------- digest
def test_the_committed_file_matches_its_digest():
    definition, stored = benchsets._load(benchsets.TESTSET_PATH)
    assert stored == benchsets.canonical_digest(definition) == TEST.digest
    assert len(TEST.digest) == 64 and int(TEST.digest, 16) >= 0


def _edited(tmp_path: Path) -> Path:
    path = tmp_path / "testset.toml"
    text = benchsets.TESTSET_PATH.read_text()
    assert text.count("seeds = 16") == 1
    path.write_text(text.replace("seeds = 16", "seeds = 17"))
    return path


def test_an_edited_file_is_refused_in_one_line(tmp_path):
    with pytest.raises(benchsets.TestSetError, match="digest mismatch") as error:
        benchsets.read_test_set(_edited(tmp_path))
    assert "\n" not in str(error.value)
    # comments and layout are not part of the definition
    relaid = tmp_path / "relaid.toml"
    relaid.write_text("# a comment\n" + benchsets.TESTSET_PATH.read_text())
    assert benchsets.read_test_set(relaid).digest == TEST.digest


@pytest.fixture
def ledger(tmp_path, monkeypatch):
    """The ledger in ``tmp_path``: tests never count a run in the committed one."""
    path = tmp_path / "test-runs.json"
    monkeypatch.setattr(benchsets, "LEDGER_PATH", path)
    return path


def test_set_test_refuses_a_bad_digest_with_exit_2_before_writing(tmp_path, monkeypatch, capsys, ledger):
    monkeypatch.setattr(benchsets, "TESTSET_PATH", _edited(tmp_path))
    out = tmp_path / "out"
    with pytest.raises(SystemExit) as exit_info:
        cli.main(["--set", "test", "--out", str(out), "--jobs", "1", "--quiet", "--no-figure"])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert "digest mismatch" in err and len(err.strip().splitlines()) == 1
    assert not out.exists() and not ledger.exists()


def test_set_test_refuses_the_flags_that_would_change_it(tmp_path, capsys, ledger):
    for flags in (["--seeds", "2"], ["--campaign-seed", "0"], ["--quick"], ["--cells", "nominal"]):
        with pytest.raises(SystemExit) as exit_info:
            cli.main(["--set", "test", "--out", str(tmp_path / "out"), *flags])
        assert exit_info.value.code == 2 and "sealed" in capsys.readouterr().err
    assert not (tmp_path / "out").exists() and not ledger.exists()


def test_the_sealed_set_is_what_set_test_would_fly(tmp_path, monkeypatch, ledger):
    """Stopped before its flights (``run_benchmark`` replaced): the scenarios, seeds and ledger entry."""
    given = {}

    def not_flown(benchmark, folder, **options):
        given.update(benchmark=benchmark, options=options)
        return BenchmarkResult(board=None, flown=0, wall_s=0.0, files=[], errors=0)

    monkeypatch.setattr(cli, "run_benchmark", not_flown)
    out = tmp_path / "out"
    assert cli.main(["--set", "test", "--controllers", "pid", "--out", str(out), "--quiet", "--no-figure"]) == 0
    campaign = given["benchmark"].campaign()
    assert campaign.definition() == TEST.benchmark(("pid",)).campaign().definition()
    assert "--set test" in given["options"]["command"]
    assert given["options"]["preamble"] == ("Test set flown 1 time so far (docs/benchmark/test-runs.json; "
                                            "docs/testset.md).",)
    [run] = benchsets.read_ledger()
    assert run["digest"] == TEST.digest and run["flights"] == len(campaign.specs()) and run["status"] == "completed"
    assert json.loads((out / benchsets.SET_MARKER).read_text()) == {"set": "test", "digest": TEST.digest}


# ------------------------------------------------------------------------ a tiny synthetic sealed set
TINY = """digest = ""

[definition]
campaign_seed = 77
seeds = 2

[[definition.trajectory]]
name = "hover-a"
duration = 0.3
settings = { trajectory = "hover", "trajectory.position" = [0.0, 0.0, 1.5] }

[[definition.cell]]
name = "nominal"
settings = { disturbance = "none" }

[[definition.cell]]
name = "lag-12ms"
settings = { disturbance = "none", "plant.rotor_time_constant" = 0.012 }
"""


def test_the_ledger_counts_runs_and_folders_keep_to_their_set(tmp_path, monkeypatch, capsys, ledger):
    path = tmp_path / "tiny.toml"
    path.write_text(TINY)
    benchsets.seal(path)
    monkeypatch.setattr(benchsets, "TESTSET_PATH", path)
    out = tmp_path / "test-out"
    sealed, engine = ["--set", "test", "--controllers", "pid"], ["--jobs", "1", "--quiet", "--no-figure"]
    args = [*sealed, "--out", str(out), *engine]
    assert benchsets.test_runs() == 0
    assert cli.main(args) == 0
    assert benchsets.test_runs() == 1
    assert "Test set flown 1 time so far" in (out / "leaderboard.md").read_text()
    # a test-set board says it is held out, not "development-set flights"
    assert "These are test-set flights" in (out / "leaderboard.md").read_text()
    assert "development-set flights" not in (out / "leaderboard.md").read_text()
    assert "python -m sims.benchmark --set test --controllers pid --out" in (out / "leaderboard.md").read_text()
    assert cli.main(args + ["--resume"]) == 0  # continues the run: recorded, not counted again
    assert benchsets.test_runs() == 1 and len(benchsets.read_ledger()) == 2
    assert cli.main(args + ["--overwrite"]) == 0
    assert benchsets.test_runs() == 2
    fresh = tmp_path / "fresh"
    with pytest.raises(SystemExit) as exit_info:  # --resume of nothing is refused (nothing to resume), not counted
        cli.main([*sealed, "--out", str(fresh), "--resume", *engine])
    assert exit_info.value.code == 2 and "holds no benchmark to resume" in capsys.readouterr().err
    assert benchsets.test_runs() == 2 and not fresh.exists()
    runs = benchsets.read_ledger()
    # both cells draw nothing from the seed: each flown once (tests/test_single_runs.py)
    assert [r["status"] for r in runs] == ["completed"] * 3 and [r["flown"] for r in runs] == [2, 0, 2]
    assert all(r["digest"] == benchsets.read_test_set().digest and r["commit"] and r["date"] for r in runs)
    # a development run never writes into a test folder, nor a test run into a development one
    with pytest.raises(SystemExit) as exit_info:
        cli.main(["--out", str(out), "--overwrite", "--quiet", "--no-figure"])
    assert exit_info.value.code == 2 and "test-set benchmark" in capsys.readouterr().err
    dev = tmp_path / "dev-out"
    dev.mkdir()
    (dev / "runs.jsonl").write_text("")  # a development folder from before the sets had markers
    with pytest.raises(SystemExit) as exit_info:
        cli.main([*sealed, "--out", str(dev), "--overwrite", *engine])
    assert exit_info.value.code == 2 and "dev-set benchmark" in capsys.readouterr().err
    assert benchsets.test_runs() == 2


def test_the_committed_ledger_is_readable_and_every_run_names_a_digest():
    for run in benchsets.read_ledger():
        assert len(run["digest"]) == 64 and run["date"] and run["commit"]
        assert run["status"] in ("started", "completed", "errors", "interrupted")


def test_the_docs_page_is_current():
    assert benchsets.DOC_PATH.read_text() == benchsets.markdown()


def test_a_development_run_refuses_the_test_sets_campaign_seed_and_cells(tmp_path, capsys, ledger):
    seed = str(TEST.campaign_seeds[0])
    cells = tmp_path / "cells.toml"
    cells.write_text('[[cell]]\nname = "copy"\ndisturbance = "none"\n"plant.rotor_time_constant" = 0.025\n')
    for flags, words in ((["--campaign-seed", seed], "sealed test set's"), (["--cells", str(cells)], "lag-25ms")):
        with pytest.raises(SystemExit) as exit_info:
            cli.main(["--out", str(tmp_path / "dev"), "--quiet", "--no-figure", *flags])
        assert exit_info.value.code == 2 and words in capsys.readouterr().err
    assert not (tmp_path / "dev").exists() and not ledger.exists()
