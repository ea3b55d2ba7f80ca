"""The controller benchmark: matrix expansion, flyer names, resume, leaderboard statistics against scipy, CLI."""

import argparse
import json

from acnfc.baselines import TUNED
import math
import shlex

import numpy as np
import pyarrow.parquet as pq
import pytest
from scipy import stats

from acnfc.cascade import CascadeOptions
from acnfc.critics import Critic
from sims.cli import benchmark as cli
from sims.config.tree import VARIANTS, ACNFCController
from sims.experiments import benchmark as bm
from sims.experiments.runs import RESULT_COLUMNS, fly_run
from sims.experiments.scenarios import FLYERS, ScenarioSpec, controller_of, parse_flyer, parse_flyer_variant
from sims.config.options import flatten

# A benchmark that flies in about a second: two baselines, hover, two cells, two seeds of 0.3 s (the roll moment,
# so that hover is not exact: undisturbed, every controller holds it with an RMSE of 0).
TINY = bm.Benchmark(controllers=("pid", "geometric"), trajectories=(bm.BENCH_TRAJECTORIES["hover"],),
                    cells=(bm.CELLS["roll-moment"], bm.CELLS["delay-1"]), seeds=2, duration=0.3)
TINY_ARGS = ["--controllers", "pid,geometric", "--trajectories", "hover", "--cells", "roll-moment,delay-1", "--seeds",
             "2", "--duration", "0.3", "--jobs", "1", "--quiet"]


def _same(value, expected):
    """Flat values compare as JSON does (tuples and lists alike)."""
    return json.loads(json.dumps(value)) == json.loads(json.dumps(expected))


# --------------------------------------------------------------------------------------- the matrix
def test_the_default_matrix_names_counts_and_settings_reach_the_flight():
    bench = bm.Benchmark()
    assert bench.controllers == bm.DEFAULT_CONTROLLERS and bench.seeds >= 30
    # the geometric law as its two named designs, not under its short name, then its tuned design; every designed
    # law and both critics beside their tuned designs
    assert [f for f in bench.controllers if f.startswith("geometric")] == ["geometric-instant", "geometric-delay",
                                                                            "geometric-tuned"]
    assert set(bench.controllers) == (set(FLYERS) - {"geometric"} | {"geometric-instant", "geometric-delay"}
                                      | set(TUNED) | {"acnfc-fuzzy-tuned", "acnfc-pd-tuned"})
    assert [t.name for t in bench.trajectories] == ["spiral", "circle", "figure-eight", "min-snap"]
    assert [c.name for c in bench.cells] == ["nominal", "roll-moment", "delay-1", "delay-2", "noise", "noise-half",
                                             "lag-15ms", "lag-30ms", "gust-7.7", "gust-15", "mismatch+30",
                                             "mismatch-30", "all"]
    scenarios = bench.scenarios()
    assert [s.name for s in scenarios] == [f"{t.name}/{c.name}" for t in bench.trajectories for c in bench.cells]
    specs = bench.campaign().specs()
    # a cell that draws nothing from the seed is flown once (tests/test_single_runs.py)
    single = bench.campaign().single
    assert len(single) == 4 * 7  # nominal, delay-1, delay-2, lag-15ms, lag-30ms, mismatch+30, mismatch-30
    assert len(specs) == len(bench.controllers) * (4 * 13 - len(single)) * bench.seeds + len(bench.controllers) * len(single)
    kinds = {"spiral": "spiral", "circle": "circle", "figure-eight": "figure-eight", "min-snap": "waypoints"}
    for scenario in scenarios:
        trajectory, cell = scenario.name.split("/")
        config = scenario.config("pid", 7)
        flat = flatten(config)
        assert config.trajectory_name == kinds[trajectory] and config.seed == 7
        assert config.duration == bm.BENCH_TRAJECTORIES[trajectory].duration
        # nominal means undisturbed: only the roll-moment cell carries Table 9's roll moment
        assert (config.disturbance is None) == (cell != "roll-moment"), scenario.name
        for key, value in bm.CELLS[cell].settings.items():
            assert _same(flat[key], value), (scenario.name, key)
        others = {k for c in bm.CELLS.values() for k in c.settings} - set(bm.CELLS[cell].settings)
        nominal = flatten(bench.scenario(bench.trajectories[0], bm.CELLS["nominal"]).flight)
        assert all(_same(flat.get(k), nominal.get(k)) for k in others)  # a cell changes only its own settings
    # the physical meaning of a few keys, through the typed tree
    by_name = {s.name: s.flight for s in scenarios}
    assert by_name["circle/delay-2"].realism.control_delay == 2
    assert by_name["circle/lag-30ms"].plant.rotor_time_constant == 0.030
    assert by_name["circle/noise"].realism.sensor_noise.position_std == 0.01
    assert by_name["circle/noise-half"].realism.sensor_noise.rate_std == 0.025
    assert by_name["circle/gust-15"].realism.wind.gust.intensity[2] == pytest.approx(0.1 * 15.0)  # sigma_w = 0.1 W20
    assert by_name["circle/mismatch-30"].realism.mismatch.mass_error == -0.3
    assert by_name["spiral/nominal"].smooth_start_s == 0.0 and by_name["circle/nominal"].smooth_start_s == 2.0
    assert by_name["min-snap/all"].trajectory.points == bm.MIN_SNAP_POINTS
    assert by_name["circle/roll-moment"].disturbance.std == 1.1e-3  # Table 9
    plain, nominal = flatten(bm.BASE), flatten(by_name["circle/nominal"])
    assert {k for k in plain.keys() | nominal.keys() if plain.get(k) != nominal.get(k)} <= {
        "trajectory", "duration"} | {k for k in plain.keys() | nominal.keys() if k.startswith("trajectory.")}


def test_seeds_are_shared_across_controllers_and_differ_across_seeds_and_scenarios():
    bench = bm.Benchmark(seeds=3)
    seeds: dict = {}
    for spec in bench.campaign().specs():
        seeds.setdefault((spec.scenario.name, spec.index), set()).add(spec.seed)
    assert all(len(s) == 1 for s in seeds.values())  # every controller flies the same seed
    values = [next(iter(s)) for s in seeds.values()]
    assert len(set(values)) == len(values)


def test_quick_keeps_every_controller_and_one_cell_of_each_kind():
    quick = bm.Benchmark.quick()
    assert quick.controllers == bm.DEFAULT_CONTROLLERS and quick.seeds <= 5 and quick.duration <= 5.0
    assert {c.kind for c in quick.cells} == {c.kind for c in bm.CELLS.values()}
    assert len(quick.cells) == len({c.kind for c in quick.cells})
    assert quick.command("campaigns/q") == "python -m sims.benchmark --quick --out campaigns/q"
    assert bm.Benchmark().command("docs/benchmark") == "python -m sims.benchmark --out docs/benchmark"


@pytest.mark.parametrize("bench", [
    bm.Benchmark(), bm.Benchmark.quick(), TINY, bm.Benchmark.quick(seeds=4, controllers=("pid",)),
    bm.Benchmark(seed=3, cells=(bm.CELLS["all"],), trajectories=(bm.BENCH_TRAJECTORIES["helix"],), duration=1 / 3)])
def test_the_regeneration_command_gives_back_the_same_benchmark(bench):
    argv = shlex.split(bench.command("out"))[3:]
    assert cli._benchmark(cli.build_parser().parse_args(argv)) == bench


def test_cells_from_a_toml_file_and_refused_cells(tmp_path):
    path = tmp_path / "cells.toml"
    path.write_text('[[cell]]\nname = "slow"\n"realism.control_delay" = 3\n\n'
                    '[[cell]]\nname = "windy"\nkind = "gust"\ndescription = "strong"\n'
                    '[cell.realism.wind.gust]\nkind = "low-altitude"\nw20 = 20.0\n')
    slow, windy = bm.load_cells(path)
    assert (slow.name, slow.kind, dict(slow.settings)) == ("slow", "slow", {"realism.control_delay": 3})
    assert windy.kind == "gust" and windy.description == "strong"
    assert dict(windy.settings) == {"realism.wind.gust": "low-altitude", "realism.wind.gust.w20": 20.0}
    spec = bm.Benchmark(cells=(windy,), trajectories=(bm.BENCH_TRAJECTORIES["circle"],)).scenarios()[0]
    assert spec.flight.realism.wind.gust.intensity[2] == pytest.approx(2.0)
    for text, message in [('[[cell]]\nname = "x"\n"realism.nope" = 1\n', "cell 'x'"),
                          ('[[cell]]\nname = "x"\n"controller" = "pid"\n', "benchmark's trajectory, controller"),
                          ('[[cell]]\nname = "a/b"\n', "without '/'"),
                          ('[[cell]]\nname = "x"\n[[cell]]\nname = "x"\n', "listed twice"),
                          ('[scenario]\n', "[[cell]] tables")]:
        path.write_text(text)
        with pytest.raises(ValueError, match=message.replace("[", r"\[").replace("]", r"\]")):
            bm.load_cells(path)


# ----------------------------------------------------------------------------------------- flyer names
def test_the_flyer_grammar_accepts_acnfc_critic_variant_and_keeps_existing_names():
    assert parse_flyer("acnfc-fuzzy") == ("acnfc", Critic.FUZZY) and parse_flyer("pid") == ("pid", None)
    assert parse_flyer_variant("acnfc-pd-robust") == ("acnfc", Critic.PD, "robust")
    scenario = ScenarioSpec()
    custom = ACNFCController(Critic.FUZZY, CascadeOptions(reference_feedforward=True))
    assert controller_of("acnfc-pd", custom) == ACNFCController(Critic.PD, custom.cascade)  # keeps the scenario's
    assert controller_of("acnfc-pd-literal", custom) == ACNFCController(Critic.PD, CascadeOptions.literal())
    assert scenario.config("acnfc-fuzzy-robust", 0).controller.cascade == CascadeOptions.robust()
    assert ("acnfc-fuzzy-flight" in FLYERS) == ("flight" in VARIANTS)
    for bad, message in [("acnfc-pd-nope", "unknown ACNFC variant 'nope'"), ("acnfc-x", "unknown controller"),
                         ("lqr", "unknown controller 'lqr'")]:
        with pytest.raises(ValueError, match=message):
            parse_flyer(bad)
    feedforward, _ = bm.controller_notes("acnfc-fuzzy")
    assert feedforward.startswith("none")
    assert bm.controller_notes("geometric")[0].startswith("reference velocity, acceleration")


def test_the_geometric_designs_fly_as_named_flyers_and_the_short_name_is_the_delay_design():
    from acnfc.baselines import ALIASES, DESIGNS, make_baseline
    from acnfc.baselines.geometric import GeometricGains
    from models.params import QuadrotorParams
    from sims.config.tree import FlightConfig
    from sims.config.options import unflatten

    params = QuadrotorParams()
    assert DESIGNS == ("geometric-instant", "geometric-delay") and ALIASES == {"geometric": "geometric-delay"}
    assert "geometric" in FLYERS and not set(DESIGNS) & set(FLYERS)  # the campaign's and stress test's lists hold
    for name in DESIGNS:
        assert parse_flyer_variant(name) == (name, None, None)
        assert unflatten({"controller": name}, FlightConfig).controller.name == name
        assert make_baseline(name).name == name
    assert make_baseline("geometric-instant").gains == GeometricGains.pole_placement(params, 0.01)
    assert make_baseline("geometric-delay").gains == make_baseline("geometric").gains == GeometricGains.for_delay(
        params, 0.01)
    bench = bm.Benchmark(controllers=("geometric", "geometric-delay", "geometric-instant"),
                         trajectories=(bm.BENCH_TRAJECTORIES["circle"],), cells=(bm.CELLS["roll-moment"],), seeds=1,
                         duration=1.0)
    rows = {spec.flyer: fly_run(spec) for spec in bench.campaign().specs()}
    assert rows["geometric"]["rmse_3d_m"] == rows["geometric-delay"]["rmse_3d_m"]  # an alias, flight for flight
    assert rows["geometric-instant"]["rmse_3d_m"] < rows["geometric-delay"]["rmse_3d_m"]
    # a law without integral action says so, with its sag under an unknown +25 % mass, 0.25 m g / k_x
    for name, design in (("geometric-instant", GeometricGains.pole_placement), ("geometric-delay",
                                                                                GeometricGains.for_delay)):
        sag = 0.25 * params.mass * params.gravity / design(params, 0.01).position
        assert f"No integral action: under an unknown +25 % mass it hovers {sag:.2g} m low" in bm.controller_notes(
            name)[1]
    assert "No integral action" in bm.controller_notes("mpc")[1]
    assert "jerk" in bm.controller_notes("acnfc-fuzzy-flight")[0]


# ---------------------------------------------------------------------------------------- statistics
def _row(flyer, scenario, index, status, rmse):
    return {"flyer": flyer, "scenario": scenario, "index": index, "status": status,
            "rmse_3d_m": rmse if status == "completed" else None}


def test_leaderboard_statistics_and_rank_on_hand_made_rows():
    bench = bm.Benchmark(controllers=("geometric", "pid", "mpc"), trajectories=(bm.BENCH_TRAJECTORIES["circle"],),
                         cells=(bm.CELLS["nominal"], bm.CELLS["delay-2"]), seeds=5)
    rng = np.random.default_rng(4)
    values = {(f, c): rng.uniform(0.01, 0.1, 5) * scale
              for f, scale in (("geometric", 1.0), ("pid", 3.0), ("mpc", 2.0)) for c in ("nominal", "delay-2")}
    statuses = {("pid", "delay-2"): ["completed", "diverged", "diverged", "completed", "error"],
                ("mpc", "delay-2"): ["completed", "completed", "diverged", "completed", "completed"]}
    rows = [_row(f, f"circle/{c}", i, statuses.get((f, c), ["completed"] * 5)[i], float(v[i]))
            for (f, c), v in values.items() for i in range(5)]
    board = bm.leaderboard(rows, bench)
    for (f, c), v in values.items():
        group = board.groups[(f, "circle", c)]
        kept = [v[i] for i, s in enumerate(statuses.get((f, c), ["completed"] * 5)) if s == "completed"]
        assert group.median_m == float(np.median(kept))
        assert group.p90_m == pytest.approx(stats.scoreatpercentile(kept, 90), rel=1e-15)
        assert group.completed == len(kept)
    pid = next(s for s in board.controllers if s.controller == "pid")
    assert (pid.runs, pid.diverged, pid.errors) == (10, 2, 1)
    assert pid.divergence_rate == 2 / 9  # errors are not flights flown
    assert pid.wilson_upper == pytest.approx(stats.binomtest(2, 9).proportion_ci(method="wilson").high, abs=1e-12)
    # rank: divergences first (geometric 0, mpc 1, pid 2), whatever the RMSE
    assert [s.controller for s in board.controllers] == ["geometric", "mpc", "pid"]
    assert [s.rank for s in board.controllers] == [1, 2, 3]
    # score: median over cells of the median RMSE over the best median in the cell
    medians = {(f, c): board.groups[(f, "circle", c)].median_m
               for f in bench.controllers for c in ("nominal", "delay-2")}
    for s in board.controllers:
        ratios = [medians[(s.controller, "nominal")] / min(medians[(f, "nominal")] for f in bench.controllers),
                  medians[(s.controller, "delay-2")] / medians[("geometric", "delay-2")]]
        assert s.score == pytest.approx(np.median(ratios), rel=1e-15)
    best = {c: min(bench.controllers, key=lambda f: medians[(f, c)]) if c == "nominal" else "geometric"
            for c in ("nominal", "delay-2")}  # in delay-2 only geometric diverged on no seed
    assert board.best == {("circle", c): best[c] for c in ("nominal", "delay-2")}
    assert board.ratios[("pid", "circle", "nominal")] == medians[("pid", "nominal")] / medians[(best["nominal"],
                                                                                                "nominal")]
    # equal divergences: the score decides
    tied = [r | {"status": "completed", "rmse_3d_m": r["rmse_3d_m"] or 1.0} for r in rows]
    assert [s.controller for s in bm.leaderboard(tied, bench).controllers] == ["geometric", "mpc", "pid"]
    assert bm.percentile([], 90) != bm.percentile([], 90)  # nan for no completed flight


def test_the_ranking_measures_each_controller_against_the_best_of_each_cell_on_a_hand_built_table():
    """Three controllers, two trajectories, two cells, three seeds; the best differs in each (trajectory, cell)."""
    bench = bm.Benchmark(controllers=("pid", "geometric-instant", "acnfc-fuzzy-flight"),
                         trajectories=(bm.BENCH_TRAJECTORIES["circle"], bm.BENCH_TRAJECTORIES["min-snap"]),
                         cells=(bm.CELLS["nominal"], bm.CELLS["delay-2"]), seeds=3)
    d = None  # a diverged seed
    table = {  # (trajectory, cell) -> controller -> 3-D RMSE per seed (m)
        ("circle", "nominal"): {"pid": [0.05, 0.04, 0.03], "geometric-instant": [0.01, 0.01, 0.01],
                                "acnfc-fuzzy-flight": [0.02, 0.01, 0.03]},
        # geometric-instant has the lowest median but diverged once: the best is the flight preset
        ("circle", "delay-2"): {"pid": [0.06, 0.06, 0.07], "geometric-instant": [0.005, d, 0.005],
                                "acnfc-fuzzy-flight": [0.03, 0.03, 0.03]},
        ("min-snap", "nominal"): {"pid": [0.01, 0.01, 0.01], "geometric-instant": [0.02, 0.02, 0.02],
                                  "acnfc-fuzzy-flight": [0.05, 0.05, 0.05]},
        # every controller diverged somewhere: the best is the one that diverged least (1 of 3)
        ("min-snap", "delay-2"): {"pid": [d, 0.1, d], "geometric-instant": [d, d, d],
                                  "acnfc-fuzzy-flight": [0.08, d, 0.08]},
    }
    rows = [_row(f, f"{t}/{c}", i, "diverged" if v is None else "completed", v)
            for (t, c), by in table.items() for f, values in by.items() for i, v in enumerate(values)]
    board = bm.leaderboard(rows, bench)
    assert board.best == {("circle", "nominal"): "geometric-instant", ("circle", "delay-2"): "acnfc-fuzzy-flight",
                          ("min-snap", "nominal"): "pid", ("min-snap", "delay-2"): "acnfc-fuzzy-flight"}
    expected = {  # controller -> ratios in the order of table
        "pid": [4.0, 2.0, 1.0, 1.25], "geometric-instant": [1.0, 1 / 6, 2.0, math.inf],
        "acnfc-fuzzy-flight": [2.0, 1.0, 5.0, 1.0]}
    for f, ratios in expected.items():
        got = [board.ratios[(f, t, c)] for t, c in table]
        assert got == pytest.approx(ratios, rel=1e-12), f
    score = {s.controller: s.score for s in board.controllers}
    assert score == pytest.approx({"pid": 1.625, "geometric-instant": 1.5, "acnfc-fuzzy-flight": 1.5}, rel=1e-12)
    # divergences first (flight 1 of 12, pid 2, geometric-instant 4), then the score
    assert [(s.rank, s.controller, s.diverged) for s in board.controllers] == [
        (1, "acnfc-fuzzy-flight", 1), (2, "pid", 2), (3, "geometric-instant", 4)]
    upper = stats.binomtest(4, 12).proportion_ci(method="wilson").high
    assert board.controllers[2].wilson_upper == pytest.approx(upper, abs=1e-12)
    # the heat map's number: the geometric mean over trajectories where it completed flights
    assert board.ratio_to_best("pid", "delay-2", ["circle", "min-snap"]) == (pytest.approx(math.sqrt(2.5)), 2)
    assert board.ratio_to_best("geometric-instant", "delay-2", ["circle", "min-snap"]) == (pytest.approx(1 / 6), 1)
    text = bm.leaderboard_markdown(board, bench, command="x", heatmap=None)
    assert "| delay-2 | acnfc-fuzzy-flight 0.0300 | acnfc-fuzzy-flight 0.0800 (1/3 d) |" in text
    assert "| nominal | geometric-instant 0.0100 | pid 0.0100 |" in text
    assert "| geometric-instant | 1.00 | 0.17 (1/3 d) |" in text  # circle: ratio below 1 beside its divergence
    assert "| geometric-instant | 2.00 | inf (3/3 d) |" in text  # min-snap


# ----------------------------------------------------------------------------------- running, resume
def test_resume_after_an_interruption_flies_only_what_is_missing_and_writes_the_same_leaderboard(tmp_path):
    whole = bm.run_benchmark(TINY, tmp_path / "whole", jobs=1)
    # 2 controllers x (roll-moment on 2 seeds + delay-1 once: it draws nothing from the seed)
    assert whole.flown == 6 and whole.errors == 0
    flown = []

    def interrupted(spec):
        if len(flown) == 3:
            raise KeyboardInterrupt
        flown.append(spec.run_id)
        return fly_run(spec)

    with pytest.raises(KeyboardInterrupt):
        bm.run_benchmark(TINY, tmp_path / "cut", jobs=1, fly=interrupted)
    again = []

    def counting(spec):
        again.append(spec.run_id)
        return fly_run(spec)

    resumed = bm.run_benchmark(TINY, tmp_path / "cut", jobs=1, resume=True, fly=counting)
    assert resumed.flown == 3 and not set(again) & set(flown) and len(set(again) | set(flown)) == 6
    text = {name: (tmp_path / name / "leaderboard.md").read_text().replace(str(tmp_path / name), "OUT")
            for name in ("whole", "cut")}
    assert text["whole"] == text["cut"]
    tables = [pq.read_table(tmp_path / name / "runs.parquet").to_pylist() for name in ("whole", "cut")]
    assert [{k: r[k] for k in RESULT_COLUMNS} for r in tables[0]] == [{k: r[k] for k in RESULT_COLUMNS}
                                                                       for r in tables[1]]
    # the leaderboard is a function of the stored table: recomputed from it alone, it is the same
    assert bm.leaderboard(bm.read_rows(tmp_path / "cut"), TINY) == whole.board
    assert (tmp_path / "whole" / "heatmap.png").stat().st_size > 1000
    assert json.loads((tmp_path / "cut" / "benchmark.json").read_text()) == json.loads(json.dumps(TINY.definition()))


# ------------------------------------------------------------------------------------------------ CLI
def test_cli_flies_a_tiny_benchmark_refuses_to_overwrite_and_resumes(tmp_path, capsys):
    out = tmp_path / "b"
    assert cli.main(TINY_ARGS + ["--out", str(out)]) == 0
    text = (out / "leaderboard.md").read_text()
    assert TINY.command(out) in text and "| 1 | pid |" in text  # no divergence; pid holds hover closer
    before = (out / "runs.jsonl").read_text()
    with pytest.raises(SystemExit) as exit_info:
        cli.main(TINY_ARGS + ["--out", str(out)])
    assert exit_info.value.code == 2 and "--resume" in capsys.readouterr().err
    assert cli.main(TINY_ARGS + ["--out", str(out), "--resume"]) == 0
    assert (out / "runs.jsonl").read_text() == before and (out / "leaderboard.md").read_text() == text
    with pytest.raises(SystemExit):  # a different benchmark in the same folder
        cli.main(TINY_ARGS + ["--out", str(out), "--resume", "--seeds", "3", "--campaign-seed", "1"])
    assert "holds a different benchmark (campaign_seed: 0 there, 1 here)" in capsys.readouterr().err


@pytest.mark.parametrize("args, message", [
    (["--controllers", "pid,nope"], "unknown controller 'nope'"),
    (["--controllers", "acnfc-fuzzy-nope"], "unknown ACNFC variant"),
    (["--controllers", "pid,pid"], "listed twice"),
    (["--trajectories", "moon"], "unknown trajectory 'moon'"),
    (["--cells", "nominal,storm"], "unknown cell 'storm'"),
    (["--cells", "missing.toml"], "cannot read cell file"),
    (["--seeds", "-3"], "--seeds"),
    (["--seeds", "0"], "--seeds"),
    (["--campaign-seed", "-1"], "--campaign-seed"),
    (["--duration", "0"], "--duration"),
    (["--resume", "--overwrite"], "exclude"),
    (["--retry-errors"], "needs --resume"),
    (["--ray-address", "auto"], "needs --backend ray"),
])
def test_cli_bad_input_is_a_one_line_error_and_writes_nothing(tmp_path, capsys, args, message):
    with pytest.raises(SystemExit) as exit_info:
        cli.main(args + ["--out", str(tmp_path / "b")])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1
    assert list(tmp_path.iterdir()) == []


def test_cli_refuses_an_unwritable_out_before_writing(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    for out, message in [(blocker, "is a file"), (blocker / "sub", "is a file")]:
        with pytest.raises(SystemExit) as exit_info:
            cli.main(TINY_ARGS + ["--out", str(out)])
        assert exit_info.value.code == 2 and message in capsys.readouterr().err
    assert [p.name for p in tmp_path.iterdir()] == ["file"]


def test_cli_help_and_list(capsys):
    with pytest.raises(SystemExit) as exit_info:
        cli.main(["--help"])
    assert exit_info.value.code == 0
    text = capsys.readouterr().out
    for flag in ("--controllers", "--trajectories", "--cells", "--seeds", "--duration", "--quick", "--out", "--jobs",
                 "--backend", "--resume", "--overwrite", "--campaign-seed"):
        assert flag in text
    assert cli.main(["--list"]) == 0
    listed = capsys.readouterr().out
    assert all(name in listed for name in [*bm.CELLS, *bm.BENCH_TRAJECTORIES])
    assert isinstance(cli.build_parser(), argparse.ArgumentParser)


def test_fuzzy_against_pd_pairs_on_seeds_as_scipy_does():
    bench = bm.Benchmark(controllers=("acnfc-fuzzy", "acnfc-pd", "acnfc-fuzzy-robust", "pid"),
                         trajectories=(bm.BENCH_TRAJECTORIES["circle"],), cells=(bm.CELLS["nominal"],), seeds=8)
    assert bm.critic_pairs(bench.controllers) == [("acnfc-fuzzy", "acnfc-pd")]  # robust has no PD partner
    rng = np.random.default_rng(9)
    fuzzy, pd = rng.uniform(0.1, 0.2, 8), rng.uniform(0.1, 0.3, 8)
    status_f = ["completed"] * 6 + ["diverged", "completed"]
    status_p = ["completed"] * 5 + ["diverged", "completed", "diverged"]
    rows = ([_row("acnfc-fuzzy", "circle/nominal", i, status_f[i], float(fuzzy[i])) for i in range(8)]
            + [_row("acnfc-pd", "circle/nominal", i, status_p[i], float(pd[i])) for i in range(8)])
    (c,) = bm.leaderboard(rows, bench).comparisons
    both = [0, 1, 2, 3, 4]  # index 5: PD diverged, 6: fuzzy diverged, 7: PD diverged
    test = stats.ttest_rel(fuzzy[both], pd[both])
    interval = test.confidence_interval(0.95)
    assert c.pairs == 5 and (c.fuzzy_only_diverged, c.pd_only_diverged) == (1, 2)
    assert c.mean_difference_m == pytest.approx(np.mean(fuzzy[both] - pd[both]), rel=1e-14)
    assert (c.low_m, c.high_m) == (pytest.approx(interval.low, rel=1e-12), pytest.approx(interval.high, rel=1e-12))
    assert c.fuzzy_better == int(np.sum(fuzzy[both] < pd[both]))
    assert c.change == pytest.approx(np.mean(fuzzy[both] - pd[both]) / np.mean(pd[both]), rel=1e-14)


def test_a_user_controller_flies_as_a_flyer_and_matches_the_built_in_it_names():
    from sims.config.tree import UserController

    spec = "acnfc.baselines.pid:CascadedPID"
    assert parse_flyer_variant(spec) == (spec, None, None)
    assert controller_of(spec, None) == UserController(spec)
    bench = bm.Benchmark(controllers=("pid", spec), trajectories=(bm.BENCH_TRAJECTORIES["circle"],),
                         cells=(bm.CELLS["noise"],), seeds=1, duration=0.5)
    user, builtin = (fly_run(s) for s in sorted(bench.campaign().specs(), key=lambda s: s.flyer != spec))
    assert user["seed"] == builtin["seed"] and user["rmse_3d_m"] == builtin["rmse_3d_m"]  # same law, same noise
    assert user["status"] == "completed"
    with pytest.raises(ValueError, match="package.module:attribute"):
        parse_flyer(":nothing")


# ------------------------------------------------------------------------------- ablation flyers (~field)
def test_an_ablation_flyer_is_the_preset_with_that_field_back_at_the_default():
    assert controller_of("acnfc-pd-flight~leakage", None) == ACNFCController(
        Critic.PD, CascadeOptions.flight().without("leakage"))
    both = controller_of("acnfc-fuzzy-flight~leakage~thrust_tilt_floor", None).cascade
    assert both == CascadeOptions.flight().without("leakage").without("thrust_tilt_floor")
    assert both.leakage == 0.0 and both.thrust_tilt_floor == 0.2 and both.critic_dead_zone == 2.0
    assert parse_flyer_variant("acnfc-fuzzy-flight~leakage") == ("acnfc", Critic.FUZZY, "flight~leakage")
    assert "`leakage` back at the CascadeOptions() value" in bm.controller_notes("acnfc-fuzzy-flight~leakage")[1]
    for bad, message in (("acnfc-fuzzy-flight~nope", "CascadeOptions has no field 'nope'"),
                         ("acnfc-fuzzy-nope~leakage", "unknown ACNFC variant 'nope'")):
        with pytest.raises(ValueError, match=message):
            parse_flyer_variant(bad)
