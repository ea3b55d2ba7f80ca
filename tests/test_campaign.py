"""Campaigns: seeding, backends that agree, resume after Ctrl-C and SIGKILL, failing runs, statistics, CLI."""

import json
import math
import os
import signal
import subprocess
import sys
import time
from dataclasses import replace

import numpy as np
import pyarrow.parquet as pq
import pytest
from scipy import stats

from sims.cli import campaign as cm
from sims.experiments import runs
from sims.experiments.driver import run_campaign
from sims.experiments.runs import RESULT_COLUMNS, Campaign, RunSpec, fly_run, run_seed
from sims.experiments.scenarios import PRESETS, RENAMED_KEYS, load_scenarios
from sims.experiments.summary import summarise, summary_markdown, summary_text
from sims.experiments.store import CampaignStore
from sims.output.policy import OutputRefused

SHORT = PRESETS["paper-disturbed"].changed({"duration": 1.0})


def small(runs=2, scenarios=(SHORT,), **kwargs):
    return Campaign(tuple(scenarios), runs=runs, **kwargs)


def results(rows):
    return [{key: row[key] for key in RESULT_COLUMNS} for row in rows]


# -------------------------------------------------------------------------------------------- seeding
def test_run_seeds_pair_the_critics_and_differ_by_index_and_scenario():
    campaign = small(runs=3, scenarios=(SHORT, replace(SHORT, name="other")))
    seeds = {(s.scenario.name, s.flyer, s.index): s.seed for s in campaign.specs()}
    for scenario in ("paper-disturbed", "other"):
        for index in range(3):
            assert seeds[(scenario, "acnfc-fuzzy", index)] == seeds[(scenario, "acnfc-pd", index)]
    assert len({seeds[("paper-disturbed", "acnfc-pd", i)] for i in range(3)}) == 3
    assert seeds[("paper-disturbed", "acnfc-pd", 0)] != seeds[("other", "acnfc-pd", 0)]
    assert run_seed(0, 5, "x") == run_seed(0, 5, "x") != run_seed(1, 5, "x")
    assert 0 <= run_seed(0, 5, "x") < 2**63


def test_same_seed_same_result_different_seed_different_noise():
    spec = RunSpec(SHORT, "acnfc-fuzzy", 0, 123)
    first, second = fly_run(spec), fly_run(spec)
    assert results([first]) == results([second])
    assert first["status"] == "completed" and first["worker"] and first["wall_s"] > 0
    other = fly_run(replace(spec, seed=124))
    assert other["rmse_y_m"] != first["rmse_y_m"]  # the roll noise moves y


def test_every_backend_writes_the_same_results(tmp_path):
    campaign = small(runs=2)
    serial = run_campaign(campaign, tmp_path / "serial", jobs=1, figures=False)
    pooled = run_campaign(campaign, tmp_path / "pooled", jobs=2, figures=False)
    assert results(serial.rows) == results(pooled.rows)
    assert [row["run_id"] for row in serial.rows] == ["paper-disturbed|acnfc-fuzzy|0", "paper-disturbed|acnfc-fuzzy|1",
                                                      "paper-disturbed|acnfc-pd|0", "paper-disturbed|acnfc-pd|1"]
    table = pq.read_table(tmp_path / "pooled" / "runs.parquet").to_pylist()
    assert results(table) == results(serial.rows)


@pytest.mark.long
def test_the_ray_backend_gives_the_same_results_on_a_local_instance(tmp_path):
    pytest.importorskip("ray", reason="Ray is the optional cluster backend (pip install ray)")
    campaign = small(runs=2)
    local = run_campaign(campaign, tmp_path / "local", jobs=1, figures=False)
    remote = run_campaign(campaign, tmp_path / "ray", backend="ray", jobs=2, figures=False)
    assert results(remote.rows) == results(local.rows)
    assert {row["worker"] for row in remote.rows} != {row["worker"] for row in local.rows}


# ------------------------------------------------------------------------------------------ the table
def test_the_table_holds_every_run_with_metrics_and_scenario_settings(tmp_path):
    lag = SHORT.changed({"plant.rotor_time_constant": 0.02, "realism.mismatch.mass_spread": 0.1}, name="lag")
    out = run_campaign(small(runs=2, scenarios=(SHORT, lag)), tmp_path / "c", jobs=1)
    table = pq.read_table(tmp_path / "c" / "runs.parquet")
    assert table.num_rows == 8
    columns = pq.ParquetFile(tmp_path / "c" / "runs.parquet").metadata.row_group(0)
    assert {columns.column(i).compression for i in range(columns.num_columns)} == {"ZSTD"}
    assert str(table.schema.field("seed").type) == "int64" and str(table.schema.field("rmse_x_m").type) == "double"
    rows = table.to_pylist()
    assert [r["scenario"] for r in rows] == ["paper-disturbed"] * 4 + ["lag"] * 4
    assert all(r["status"] == "completed" and r["rmse_x_m"] > 0 for r in rows)
    assert {r["plant.rotor_time_constant"] for r in rows} == {None, 0.02}  # none: no rotor lag
    drawn = [r["mass_error_drawn"] for r in rows if r["scenario"] == "lag"]
    assert all(abs(d) <= 0.1 for d in drawn) and drawn[0] == drawn[2]  # same seed index, same draw for both critics
    summary = (tmp_path / "c" / "summary.md").read_text()
    assert "Fuzzy against PD critics" in summary and "| lag | acnfc-pd |" in summary
    assert {p.name for p in (tmp_path / "c" / "figures").iterdir()} == {
        "rmse-paper-disturbed.png", "paired-paper-disturbed.png", "rmse-lag.png", "paired-lag.png"}
    assert out.flown == 8


# ------------------------------------------------------------------------------- failures do not stop it
def test_a_diverging_run_is_recorded_and_the_campaign_goes_on(tmp_path):
    literal = SHORT.changed({"controller.cascade": "literal"}, name="literal")  # the literal reading diverges within a second
    out = run_campaign(small(runs=2, scenarios=(literal, SHORT)), tmp_path / "c", jobs=2, figures=False)
    by_scenario = {}
    for row in out.rows:
        by_scenario.setdefault(row["scenario"], set()).add(row["status"])
    assert by_scenario == {"literal": {"diverged"}, "paper-disturbed": {"completed"}}
    diverged = [r for r in out.rows if r["status"] == "diverged"]
    assert all(r["message"] and r["diverged_at_s"] < 1.0 for r in diverged)
    group = next(g for g in out.summary.groups if g.scenario == "literal")
    assert group.diverged == 2 and group.divergence_rate.value == 1.0 and math.isnan(group.rmse_mean["x"].value)


def test_a_run_that_raises_is_recorded_with_its_error(tmp_path, monkeypatch):
    real = runs.run_flight

    def flaky(config):
        if config.seed == run_seed(0, 1, "paper-disturbed"):
            raise RuntimeError("boom in the plant")
        return real(config)

    monkeypatch.setattr(runs, "run_flight", flaky)
    out = run_campaign(small(runs=3), tmp_path / "c", jobs=1, figures=False)
    errors = [r for r in out.rows if r["status"] == "error"]
    assert [r["index"] for r in errors] == [1, 1]
    assert errors[0]["message"] == "RuntimeError: boom in the plant" and "Traceback" in errors[0]["error"]
    assert sum(r["status"] == "completed" for r in out.rows) == 4
    assert out.summary.comparisons[0].pairs == 2


def _dies_on_index_1(spec):
    if spec.index == 1 and spec.flyer == "acnfc-pd":
        os.kill(os.getpid(), signal.SIGKILL)
    return fly_run(spec)


def test_a_killed_worker_loses_no_run_and_its_run_is_recorded_as_an_error(tmp_path):
    out = run_campaign(small(runs=4), tmp_path / "c", jobs=2, figures=False, fly=_dies_on_index_1)
    status = {row["run_id"]: row["status"] for row in out.rows}
    assert len(status) == 8
    assert status.pop("paper-disturbed|acnfc-pd|1") == "error"
    assert set(status.values()) == {"completed"}
    error = next(r for r in out.rows if r["status"] == "error")
    assert "worker process died" in error["message"]


# ------------------------------------------------------------------------------------------------ resume
def _journal_ids(folder):
    return [json.loads(line)["run_id"] for line in (folder / "runs.jsonl").read_text().splitlines()]


def _cli(*args):
    return [sys.executable, "-m", "sims.campaign", *args]


def _sigint_default():
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _wait_for_lines(folder, count, process, timeout=60.0):
    journal = folder / "runs.jsonl"
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and process.poll() is None:
        if journal.exists() and journal.read_bytes().count(b"\n") >= count:
            return
        time.sleep(0.01)
    raise AssertionError("the campaign finished or stalled before it could be interrupted")


@pytest.mark.long
def test_resume_after_ctrl_c_and_after_sigkill_flies_only_what_is_missing(tmp_path):
    folder = tmp_path / "c"
    args = ["--runs", "12", "--duration", "8", "--out", str(folder), "--jobs", "2", "--no-figures", "--quiet"]
    env = dict(os.environ, MUJOCO_GL="disable")

    # Ctrl-C as a user's terminal delivers it: the command starts with SIGINT at its default, whatever this test
    # process inherited (a shell's background job, `cmd &`, has SIGINT ignored, and so would the command).
    process = subprocess.Popen(_cli(*args), stderr=subprocess.PIPE, text=True, env=env, preexec_fn=_sigint_default)
    _wait_for_lines(folder, 3, process)
    process.send_signal(signal.SIGINT)
    _, err = process.communicate(timeout=60)
    assert process.returncode == 130, err
    assert "interrupted" in err and "--resume" in err and len(err.strip().splitlines()) == 1
    after_interrupt = _journal_ids(folder)
    assert 3 <= len(after_interrupt) < 24

    process = subprocess.Popen(_cli(*args, "--resume"), stderr=subprocess.PIPE, text=True, env=env)
    _wait_for_lines(folder, len(after_interrupt) + 2, process)
    process.kill()  # SIGKILL: no handler runs, no file is closed
    process.communicate(timeout=60)
    with open(folder / "runs.jsonl", "a") as journal:
        journal.write('{"run_id": "paper-disturbed|acnfc-pd|9", "sta')  # a line cut short by the kill

    finished = subprocess.run(_cli(*args, "--resume"), capture_output=True, text=True, env=env, timeout=120)
    assert finished.returncode == 0, finished.stderr
    ids = _journal_ids(folder)
    assert len(ids) == len(set(ids)) == 24  # nothing flown twice, the cut line dropped
    assert ids[:len(after_interrupt)] == after_interrupt  # finished runs kept as they were

    reference = run_campaign(small(runs=12, scenarios=(PRESETS["paper-disturbed"].changed({"duration": 8.0}),)),
                                tmp_path / "reference", jobs=1, figures=False)
    table = pq.read_table(folder / "runs.parquet").to_pylist()
    assert results(table) == results(reference.rows)


def test_the_journal_tolerates_a_cut_last_line_and_resume_checks_the_campaign(tmp_path):
    campaign = small(runs=2)
    run_campaign(campaign, tmp_path / "c", jobs=1, figures=False)
    journal = tmp_path / "c" / "runs.jsonl"
    lines = journal.read_text().splitlines(keepends=True)
    journal.write_text("".join(lines[:2]) + lines[2][:25])
    store = CampaignStore(tmp_path / "c", campaign, resume=True)
    assert len(store.rows) == 2 and len(store.pending(campaign.specs())) == 2
    store.close()
    assert journal.read_text() == "".join(lines[:2])  # the cut line is gone before anything is appended
    with pytest.raises(OutputRefused, match="--resume"):
        CampaignStore(tmp_path / "c", campaign)
    with pytest.raises(OutputRefused, match=r"different campaign \(campaign_seed: 0 there, 1 here\)"):
        CampaignStore(tmp_path / "c", small(runs=2, seed=1), resume=True)
    with pytest.raises(OutputRefused, match="runs = 2; --runs 1 cannot lower it"):  # budgets only grow
        CampaignStore(tmp_path / "c", small(runs=1), resume=True)
    grown = CampaignStore(tmp_path / "c", small(runs=3), resume=True)  # more seeds of the same campaign: fine
    assert len(grown.pending(small(runs=3).specs())) == 4
    grown.close()


def test_retry_errors_flies_recorded_errors_again(tmp_path, monkeypatch):
    real = runs.run_flight
    monkeypatch.setattr(runs, "run_flight", lambda config: (_ for _ in ()).throw(RuntimeError("transient")))
    first = run_campaign(small(runs=1), tmp_path / "c", jobs=1, figures=False)
    assert {r["status"] for r in first.rows} == {"error"}
    monkeypatch.setattr(runs, "run_flight", real)
    again = run_campaign(small(runs=1), tmp_path / "c", jobs=1, figures=False, resume=True)
    assert again.flown == 0
    fixed = run_campaign(small(runs=1), tmp_path / "c", jobs=1, figures=False, resume=True, retry_errors=True)
    assert fixed.flown == 2 and {r["status"] for r in fixed.rows} == {"completed"}


# -------------------------------------------------------------------------------------------- statistics
def _row(scenario, flyer, index, status="completed", x=0.0, y=0.0, z=0.0):
    return {"run_id": f"{scenario}|{flyer}|{index}", "scenario": scenario, "flyer": flyer, "index": index,
            "status": status, "rmse_x_m": x, "rmse_y_m": y, "rmse_z_m": z}


def test_summary_statistics_against_scipy():
    campaign = small(runs=6)
    rng = np.random.default_rng(0)
    pd_x = rng.uniform(0.05, 0.07, 6)
    fuzzy_x = pd_x - 0.02 + rng.normal(0, 0.002, 6)
    rows = [_row("paper-disturbed", "acnfc-pd", i, x=pd_x[i], y=0.1, z=0.01) for i in range(6)]
    rows += [_row("paper-disturbed", "acnfc-fuzzy", i, x=fuzzy_x[i], y=0.1, z=0.01) for i in range(5)]
    rows += [_row("paper-disturbed", "acnfc-fuzzy", 5, status="diverged", x=1.0)]
    summary = summarise(rows, campaign)
    fuzzy = next(g for g in summary.groups if g.flyer == "acnfc-fuzzy")
    assert (fuzzy.runs, fuzzy.completed, fuzzy.diverged, fuzzy.errors) == (6, 5, 1, 0)
    mean, half = fuzzy_x[:5].mean(), stats.t.ppf(0.975, 4) * fuzzy_x[:5].std(ddof=1) / math.sqrt(5)
    assert fuzzy.rmse_mean["x"].value == pytest.approx(mean)
    assert (fuzzy.rmse_mean["x"].low, fuzzy.rmse_mean["x"].high) == pytest.approx((mean - half, mean + half))
    wilson = stats.binomtest(1, 6).proportion_ci(method="wilson")
    assert (fuzzy.divergence_rate.low, fuzzy.divergence_rate.high) == pytest.approx((wilson.low, wilson.high))

    x = next(c for c in summary.comparisons if c.axis == "x")
    d = fuzzy_x[:5] - pd_x[:5]
    assert x.pairs == 5 and x.fuzzy_only_diverged == 1 and x.pd_only_diverged == 0 and x.fuzzy_better == 5
    ci = stats.ttest_rel(fuzzy_x[:5], pd_x[:5]).confidence_interval()
    assert (x.difference.value, x.difference.low, x.difference.high) == pytest.approx((d.mean(), ci.low, ci.high))
    assert x.change_percent.value == pytest.approx(100 * d.mean() / pd_x[:5].mean())
    assert x.change_percent.low < x.change_percent.value < x.change_percent.high < 0
    assert x.p_value == pytest.approx(stats.ttest_rel(fuzzy_x[:5], pd_x[:5]).pvalue)
    assert "the fuzzy critic is better" in summary_text(summary)
    y = next(c for c in summary.comparisons if c.axis == "y")
    assert y.difference.value == 0.0 and y.p_value == 1.0
    assert summarise(rows, campaign) == summary  # deterministic, bootstrap included


# ----------------------------------------------------------------------------------------------- scenarios
def test_a_single_run_has_no_interval_and_says_so():
    # One seed gives a mean but no t interval: the tables say why rather than print "[nan, nan]".
    campaign = small(runs=1)
    rows = [_row("paper-disturbed", "acnfc-pd", 0, x=0.05, y=0.1, z=0.01),
            _row("paper-disturbed", "acnfc-fuzzy", 0, x=0.04, y=0.1, z=0.01)]
    summary = summarise(rows, campaign)
    text, markdown = summary_text(summary), summary_markdown(summary, campaign, wall_s=None, figures=[])
    for shown in (text, markdown):
        assert "nan" not in shown
    assert "0.0500 [n/a (1 run)]" in text and "0.0400 [n/a (1 run)]" in text
    assert "0.0500 [n/a (1 run)]" in markdown and "-0.0100 [n/a (1 pair)]" in markdown


def test_scenario_files_define_scenarios_and_grids(tmp_path):
    path = tmp_path / "grid.toml"
    path.write_text('[[scenario]]\nname = "slow-rotors"\n"plant.rotor_time_constant" = 0.03\n\n'
                    '[[grid]]\nname = "noise"\nbase = "paper-nominal"\nduration = 5\n'
                    '"realism.control_delay" = [0, 1]\n"realism.sensor_noise.position_std" = [0.0, 0.002]\n')
    scenarios = load_scenarios(path)
    assert [s.name for s in scenarios] == ["slow-rotors"] + [
        f"noise/realism.control_delay={d},realism.sensor_noise.position_std={p}"
        for d in (0, 1) for p in (0.0, 0.002)]
    assert scenarios[0].flight.plant.rotor_time_constant == 0.03 and scenarios[0].flight.disturbance is not None
    assert scenarios[4].flight.disturbance is None and scenarios[4].flight.duration == 5.0
    assert scenarios[4].config("acnfc-pd", 1).realism.control_delay == 1
    for text, match in (('[[scenario]]\nname = "a"\nwindy = 3\n', "unknown setting.*windy"),
                        ('[[scenario]]\n"plant.rotor_time_constant" = 0.1\n', "has no name"),
                        ('[[scenario]]\nname = "a"\n"realism.control_delay" = 0.5\n', "whole number"),
                        ('[[scenario]]\nname = "a"\n"realism.sensor_noise.position_std" = -1.0\n', "position_std"),
                        ('[[grid]]\nname = "g"\nduration = 3\n', "no list-valued"),
                        ("[[scenario]\n", "not valid TOML")):
        path.write_text(text)
        with pytest.raises(ValueError, match=match):
            load_scenarios(path)


@pytest.mark.parametrize("key", sorted(RENAMED_KEYS))
def test_a_key_of_earlier_releases_is_refused_with_its_replacement(tmp_path, key):
    path = tmp_path / "old.toml"
    path.write_text(f'[[scenario]]\nname = "old"\n{key} = 1\n')
    with pytest.raises(ValueError) as error:
        load_scenarios(path)
    message = str(error.value)
    assert "scenario 'old'" in message and f"{key!r} is a key of earlier releases; write " in message
    assert RENAMED_KEYS[key] in message and "\n" not in message


def test_the_cli_refuses_a_key_of_earlier_releases_in_one_line(tmp_path, capsys):
    path = tmp_path / "old.toml"
    path.write_text('[[grid]]\nname = "g"\ncontrol_delay_periods = [0, 1]\n')
    with pytest.raises(SystemExit) as exit_info:
        cm.main(["--scenarios", str(path), "--out", str(tmp_path / "c")])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "'control_delay_periods'" in err and '"realism.control_delay"' in err
    assert not (tmp_path / "c").exists()


def test_presets_cover_each_effect_and_are_valid():
    assert set(PRESETS) >= {"paper-nominal", "paper-disturbed", "sensor-noise", "delay", "rotor-lag", "wind",
                            "mismatch", "all"}
    assert PRESETS["paper-disturbed"].settings() == {}
    for spec in PRESETS.values():
        config = spec.config("acnfc-fuzzy", 0)
        assert config.duration == 40.0
    assert not PRESETS["paper-disturbed"].config("acnfc-pd", 0).realism.active


# -------------------------------------------------------------------------------------------------- CLI
def test_cli_runs_a_small_campaign_and_refuses_to_overwrite(tmp_path, capsys):
    out = tmp_path / "c"
    args = ["--runs", "2", "--duration", "1", "--out", str(out), "--jobs", "1", "--no-figures"]
    assert cm.main(args) == 0
    printed = capsys.readouterr().out
    assert "acnfc-fuzzy" in printed and "fuzzy against PD critics" in printed and "4 runs flown" in printed
    before = (out / "runs.jsonl").read_text()
    with pytest.raises(SystemExit) as exit_info:
        cm.main(args)
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert "--resume" in err and len(err.strip().splitlines()) == 1
    assert (out / "runs.jsonl").read_text() == before
    assert cm.main(args + ["--resume", "--quiet"]) == 0 and capsys.readouterr().out == ""
    assert (out / "runs.jsonl").read_text() == before  # nothing left to fly
    assert cm.main(args + ["--overwrite", "--quiet", "--runs", "1"]) == 0
    assert len((out / "runs.jsonl").read_text().splitlines()) == 2


@pytest.mark.parametrize("args, message", [
    (["--runs", "0"], "--runs"),
    (["--controllers", "acnfc-fuzzy,nope"], "unknown controller 'nope'"),
    (["--scenario", "nowhere"], "invalid choice"),
    (["--resume", "--overwrite"], "exclude"),
    (["--retry-errors"], "needs --resume"),
    (["--ray-address", "auto"], "needs --backend ray"),
    (["--duration", "-1"], "--duration"),
    (["--scenarios", "missing.toml"], "cannot read scenario file"),
    (["--controllers", "acnfc-pd,acnfc-pd"], "listed twice"),
])
def test_cli_bad_input_is_a_one_line_error(tmp_path, capsys, args, message):
    with pytest.raises(SystemExit) as exit_info:
        cm.main(args + ["--out", str(tmp_path / "c")])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "c").exists()


def test_cli_refuses_a_rotor_lag_the_plant_cannot_fly(tmp_path, capsys):
    path = tmp_path / "s.toml"
    path.write_text('[[scenario]]\nname = "too-fast"\n"plant.rotor_time_constant" = 0.001\n')
    with pytest.raises(SystemExit):
        cm.main(["--scenarios", str(path), "--out", str(tmp_path / "c")])
    assert "shorter than the MuJoCo timestep" in capsys.readouterr().err


def test_cli_help_lists_every_option(capsys):
    with pytest.raises(SystemExit) as exit_info:
        cm.main(["--help"])
    assert exit_info.value.code == 0
    text = capsys.readouterr().out
    for flag in ("--runs", "--scenario", "--scenarios", "--controllers", "--duration", "--campaign-seed", "--backend",
                 "--jobs", "--ray-address", "--out", "--resume", "--retry-errors", "--overwrite", "--no-figures",
                 "--quiet", "--list-scenarios"):
        assert flag in text
    assert cm.main(["--list-scenarios"]) == 0
    assert "rotor-lag" in capsys.readouterr().out


def test_sims_campaign_re_exports_the_library_it_fronts():
    from sims.experiments import driver, scenarios, store, summary

    assert all(hasattr(cm, name) for name in cm.__all__)
    assert (cm.PRESETS, cm.Campaign, cm.run_campaign, cm.CampaignStore, cm.summarise) == (
        scenarios.PRESETS, runs.Campaign, driver.run_campaign, store.CampaignStore, summary.summarise)


def test_scenario_files_take_trajectories_and_grids_over_them(tmp_path):
    (tmp_path / "route.csv").write_text("x,y,z\n0,0,1\n2,0,1\n2,2,1\n")
    path = tmp_path / "paths.toml"
    path.write_text('[[scenario]]\nname = "wide-circle"\nduration = 10.0\n'
                    '[scenario.trajectory]\nkind = "circle"\nradius = 3.0\n\n'
                    '[[scenario]]\nname = "route"\n"trajectory.file" = "route.csv"\n"trajectory.speed" = 0.5\n\n'
                    '[[grid]]\nname = "shapes"\nbase = "paper-nominal"\ntrajectory = ["circle", "figure-eight"]\n'
                    '"realism.control_delay" = [0, 2]\n\n'
                    '[[grid]]\nname = "winds"\n"realism.wind.steady" = [[1.0, 0.0, 0.0], [0.0, 2.0, 0.0]]\n')
    scenarios = load_scenarios(path)
    names = [s.name for s in scenarios]
    assert names[:2] == ["wide-circle", "route"] and len(names) == 8
    circle = scenarios[0].config("acnfc-pd", 3)
    assert circle.trajectory_name == "circle" and circle.trajectory.radius == 3.0 and circle.duration == 10.0
    assert circle.seed == 3 and circle.controller.name == "acnfc-pd" and circle.disturbance is not None
    route = scenarios[1].flight.trajectory
    assert route.points == ((0.0, 0.0, 1.0), (2.0, 0.0, 1.0), (2.0, 2.0, 1.0)) and route.speed == 0.5
    grid = {s.name: s.flight for s in scenarios[2:6]}
    assert grid["shapes/trajectory=figure-eight,realism.control_delay=2"].realism.control_delay == 2
    assert grid["shapes/trajectory=figure-eight,realism.control_delay=2"].trajectory_name == "figure-eight"
    assert [s.flight.realism.wind.steady for s in scenarios[6:]] == [(1.0, 0.0, 0.0), (0.0, 2.0, 0.0)]
    assert scenarios[6].name == "winds/realism.wind.steady=[1.0, 0.0, 0.0]"
