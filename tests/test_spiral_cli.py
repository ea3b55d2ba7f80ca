"""The user's entry point: ``python -m sims.spiral``, its outputs, its errors (all headless, in tmp_path)."""

import gc
import json
import subprocess
import sys

import numpy as np
import pytest
from rerun.chunk import RrdReader

from sims.cli import spiral
from sims.output.recording import ENTITY_PATHS

SHORT = ["--duration", "2"]


def rows_by_entity(path):
    rows = {}
    for chunk in RrdReader(str(path)).stream().to_chunks():
        if not chunk.is_static:
            rows[chunk.entity_path] = rows.get(chunk.entity_path, 0) + chunk.num_rows
    return rows


def test_short_flight_writes_recording_and_metrics(tmp_path, capsys):
    recording, metrics = tmp_path / "flight.rrd", tmp_path / "flight.json"
    gc.unfreeze()
    status = spiral.main(SHORT + ["--critic", "fuzzy", "--recording", str(recording), "--metrics", str(metrics)])
    assert status == 0
    assert gc.isenabled() and gc.get_freeze_count() == 0  # main paused and froze the collector for start-up only
    out = capsys.readouterr().out
    assert "paper Table 8" in out and "completed" in out and str(recording) in out
    data = json.loads(metrics.read_text())
    config = data["config"]  # the flight configuration's tree, nested (docs/configuration.md)
    assert data["status"] == "completed" and config["controller"] == {"kind": "acnfc", "critic": "fuzzy",
                                                                      "cascade": config["controller"]["cascade"],
                                                                      "critic_params": ""}
    assert config["disturbance"] == "none" and config["duration"] == 2.0 and config["seed"] == 0
    assert config["trajectory"] == {"kind": "spiral", "radius": 10.0, "angular_rate": 0.5, "climb_rate": 1.0,
                                    "yaw": 0.0}
    assert set(data["rmse_m"]) == {"x", "y", "z"} and all(v > 0 for v in data["rmse_m"].values())

    rows = rows_by_entity(recording)
    expected = {"/" + path for path in ENTITY_PATHS if path not in ("world/reference_path", "world/flown_path")}
    expected |= {f"/{group}/{axis}" for group in ("critic_signal", "consequent_norm", "learning_rate")
                 for axis in ("x", "y", "z", "phi", "theta", "psi")}
    assert expected <= set(rows), expected - set(rows)
    assert all(rows[entity] == 200 for entity in expected), {e: rows[e] for e in expected}


def test_disturbed_run_records_the_disturbance(tmp_path):
    recording = tmp_path / "d.rrd"
    assert spiral.main(SHORT + ["--disturbance", "white-noise", "--seed", "3", "--recording", str(recording),
                                "--quiet"]) == 0
    chunks = [c for c in RrdReader(str(recording)).stream().to_chunks()
              if c.entity_path == "/disturbance/m_x" and not c.is_static]
    assert sum(c.num_rows for c in chunks) == 200
    batch = chunks[0].to_record_batch()
    values = np.concatenate([np.asarray(v, dtype=float).ravel()
                             for v in batch.column("Scalars:scalars").to_pylist()])
    assert values.std() > 0.0, "the recorded m_x must be the noise, not zeros"


def test_same_seed_same_result_different_seed_different(tmp_path):
    def metrics(seed, name):
        path = tmp_path / name
        spiral.main(SHORT + ["--disturbance", "white-noise", "--disturbance-std", "3e-3", "--seed", str(seed),
                             "--no-recording", "--metrics", str(path), "--quiet"])
        return json.loads(path.read_text())
    a, b, c = metrics(1, "a.json"), metrics(1, "b.json"), metrics(2, "c.json")
    assert a["rmse_m"] == b["rmse_m"] and a["status"] == b["status"]
    assert a["rmse_m"] != c["rmse_m"]


def test_divergence_exits_1_and_still_writes(tmp_path, capsys):
    recording, metrics = tmp_path / "lit.rrd", tmp_path / "lit.json"
    status = spiral.main(["--variant", "literal", "--recording", str(recording), "--metrics", str(metrics)])
    assert status == 1
    data = json.loads(metrics.read_text())
    assert data["status"] == "diverged" and 0.0 < data["diverged_at_s"] < 1.0
    assert "diverged" in capsys.readouterr().out
    rows = rows_by_entity(recording)
    assert 0 < rows["/position/x"] < 100


@pytest.mark.parametrize("argv, message", [
    (["--duration", "-1"], "duration (--duration) must be a positive number of seconds, got -1.0"),
    (["--duration", "nan"], "must be finite"),
    (["--critic", "fuzzy-ish"], "controller.critic (--critic) must be one of pd, fuzzy, got 'fuzzy-ish'"),
    (["--controller", "pid", "--critic", "pd"],
     "controller.critic (--critic) does not apply to controller = 'pid' (it applies to acnfc)"),
    (["--recording", "/nonexistent-folder/x.rrd"], "does not exist"),
    (["--seed", "-3"], "seed (--seed) must be a whole number from 0 to 2^63 - 1, got -3"),
    (["--duration", "0.001"], "shorter than one control period"),
    (["--duration", "1e9"], "longer than 3600 s"),
])
def test_bad_arguments_exit_2_with_one_line(argv, message, capsys):
    with pytest.raises(SystemExit) as exit_info:
        spiral.main(argv)
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1, err


def test_existing_outputs_are_never_overwritten(tmp_path, capsys):
    recording, metrics = tmp_path / "mine.rrd", tmp_path / "mine.json"
    recording.write_bytes(b"precious")
    with pytest.raises(SystemExit) as exit_info:
        spiral.main(SHORT + ["--recording", str(recording)])
    assert exit_info.value.code == 2 and recording.read_bytes() == b"precious"
    metrics.write_text("keep")
    with pytest.raises(SystemExit):
        spiral.main(SHORT + ["--no-recording", "--metrics", str(metrics)])
    assert metrics.read_text() == "keep"
    assert "--overwrite" in capsys.readouterr().err


@pytest.mark.long
def test_default_recording_is_numbered_not_replaced(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert spiral.main(SHORT + ["--quiet"]) == 0
    assert spiral.main(SHORT + ["--quiet"]) == 0
    assert sorted(p.name for p in (tmp_path / "recordings").iterdir()) == ["spiral-fuzzy-2.rrd", "spiral-fuzzy.rrd"]


def test_module_entry_point_help_is_complete():
    done = subprocess.run([sys.executable, "-m", "sims.spiral", "--help"], capture_output=True, text=True,
                          check=True)
    for option in ("--critic", "--duration", "--disturbance", "--seed", "--radius", "--omega", "--climb-rate",
                   "--recording", "--no-recording", "--metrics", "--quiet", "--controller"):
        assert option in done.stdout


def test_realism_flags_reach_the_flight(tmp_path):
    plain, windy = tmp_path / "plain.json", tmp_path / "windy.json"
    assert spiral.main(SHORT + ["--no-recording", "--quiet", "--metrics", str(plain)]) == 0
    # (One period of control delay makes the ACNFC cascade diverge: docs/campaign.md; status 1 then.)
    assert spiral.main(SHORT + ["--no-recording", "--quiet", "--metrics", str(windy), "--wind", "3,0,0",
                                "--control-delay", "1", "--rotor-time-constant", "0.02"]) in (0, 1)
    a, b = json.loads(plain.read_text()), json.loads(windy.read_text())
    assert a["config"]["realism"]["wind"]["steady"] == [0.0, 0.0, 0.0] and a["config"]["realism"]["control_delay"] == 0
    assert b["config"]["realism"]["wind"]["steady"] == [3.0, 0.0, 0.0]
    assert b["config"]["realism"]["control_delay"] == 1 and b["config"]["plant"]["rotor_time_constant"] == 0.02
    assert a["rmse_m"] != b["rmse_m"]


@pytest.mark.parametrize("argv, message", [
    (["--rotor-time-constant", "0.001"], "shorter than the MuJoCo timestep"),
    (["--wind", "1,2"], "realism.wind.steady (--wind) needs 3 comma-separated numbers, got '1,2'"),
    (["--mass-error", "-1.5"], "mass_error"),
])
def test_bad_realism_flags_exit_2(argv, message, capsys):
    with pytest.raises(SystemExit) as exit_info:
        spiral.main(argv + ["--no-recording"])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1, err


def test_closed_pipe_ends_quietly():
    done = subprocess.run(f"{sys.executable} -m sims.spiral --no-recording --duration 1 | head -1", shell=True,
                          capture_output=True, text=True)
    assert done.stdout.startswith("spiral (Eq. 20)") and "Traceback" not in done.stderr


def test_recording_shows_sensor_noise_and_wind(tmp_path):
    recording = tmp_path / "real.rrd"
    assert spiral.main(SHORT + ["--quiet", "--recording", str(recording), "--position-noise", "0.001",
                                "--gust-w20", "2"]) in (0, 1)
    rows = rows_by_entity(recording)
    n = rows["/position/x"]
    assert rows["/measured/position"] == n and rows["/measured/attitude"] == n and rows["/wind"] == n
    plain = tmp_path / "plain.rrd"
    assert spiral.main(SHORT + ["--quiet", "--recording", str(plain)]) == 0
    assert "/wind" not in rows_by_entity(plain) and "/measured/position" not in rows_by_entity(plain)
