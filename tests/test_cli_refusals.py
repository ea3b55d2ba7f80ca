"""Inputs the long-running commands used to hang on, run away with or answer with a traceback: each is now
refused before anything is flown, in one line with exit status 2, and leaves nothing on disk."""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from sims.cli import benchmark, campaign, stress

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture
def in_tmp(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    return tmp_path


def _refused(main, argv, capsys, cwd) -> str:
    """The one-line error of ``main(argv)``, which must exit with status 2 and write nothing in ``cwd``."""
    before = sorted(os.listdir(cwd))
    with pytest.raises(SystemExit) as exit_info:
        main(argv)
    err = capsys.readouterr().err
    assert exit_info.value.code == 2, err
    assert err.count("\n") == 1 and ": error: " in err and "Traceback" not in err, err
    assert sorted(os.listdir(cwd)) == before, "a refused command wrote something"
    return err


def _command(args: list[str], cwd: Path, *, env: dict | None = None, timeout: float = 60.0):
    environment = os.environ | {"PYTHONPATH": str(ROOT)} | (env or {})
    return subprocess.run([sys.executable, "-m", *args], cwd=cwd, env=environment, capture_output=True, text=True,
                          timeout=timeout)


def _closed_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]  # closed again with the socket: nothing listens there


# ------------------------------------------------------------------------------------ --connect, no viewer
def test_connect_to_a_port_where_no_viewer_listens_is_refused_within_seconds(tmp_path):
    port = _closed_port()
    url = f"rerun+http://127.0.0.1:{port}/proxy"
    began = time.monotonic()
    done = _command(["sims.fly", "--trajectory", "hover", "--duration", "2", "--connect", url, "--no-recording"],
                    tmp_path, timeout=40.0)
    assert time.monotonic() - began < 40.0
    assert done.returncode == 2, done.stderr
    assert done.stderr.count("\n") == 1, done.stderr
    assert f"--connect {url}: no Rerun viewer answers at 127.0.0.1:{port} (connection refused)" in done.stderr
    assert done.stdout == "" and os.listdir(tmp_path) == []


def test_the_viewer_probe_gives_up_within_its_timeout():
    """A listening socket whose one-connection queue is full and that never accepts: the kernel drops further
    connection requests unanswered, as a host that is down would."""
    from sims.output.viewer import ViewerUnreachable, check_viewer

    with socket.socket() as server, socket.socket() as first:
        server.bind(("127.0.0.1", 0))
        server.listen(0)
        port = server.getsockname()[1]
        first.connect(("127.0.0.1", port))  # fills the queue
        began = time.monotonic()
        with pytest.raises(ViewerUnreachable, match=rf"^no Rerun viewer answers at 127\.0\.0\.1:{port} \(no answer "
                                                    r"within 1 s\)$"):
            check_viewer(f"rerun+http://127.0.0.1:{port}/proxy", timeout_s=1.0)
        assert time.monotonic() - began < 5.0


@pytest.mark.parametrize("url, endpoint", [
    ("rerun+http://127.0.0.1:9876/proxy", ("127.0.0.1", 9876)),
    ("rerun+https://viewer.example:443/proxy", ("viewer.example", 443)),
    ("rerun://localhost", ("localhost", 9876)),
    ("rerun+http://[::1]:9000/proxy", ("::1", 9000)),
])
def test_the_viewer_endpoint_of_a_rerun_url(url, endpoint):
    from sims.output.viewer import viewer_endpoint

    assert viewer_endpoint(url) == endpoint


# ------------------------------------------------------------------------------- stress: --resolution bound
def test_a_resolution_beyond_a_million_grid_steps_is_refused_naming_the_smallest(capsys, in_tmp):
    err = _refused(stress.main, ["--effect", "wind", "--controllers", "pid", "--seeds", "2", "--duration", "3",
                                 "--no-figures", "--resolution", "1e-12", "--out", "s1"], capsys, in_tmp)
    assert "resolution 1e-12 m/s is too fine for the wind range 0..64 m/s" in err, err
    assert "at most 1048576 grid steps: the smallest allowed is 6.11e-05 m/s" in err, err


def test_the_smallest_resolution_named_is_accepted_and_a_little_less_is_not():
    from sims.experiments.stress import EFFECTS, MAX_GRID_STEPS, Bisection

    wind = EFFECTS["wind"]
    wind.check_resolution(6.11e-05)
    assert Bisection(wind.low, wind.high, 64.0 / MAX_GRID_STEPS).steps == MAX_GRID_STEPS
    with pytest.raises(ValueError, match="too fine"):
        wind.check_resolution(6.1e-05)
    with pytest.raises(ValueError, match="at most 1048576 grid steps"):
        Bisection(0.0, 64.0, 6.1e-05)


def test_a_bisection_on_the_finest_grid_ends_in_its_rounds():
    from sims.experiments.stress import MAX_GRID_STEPS, bisect

    began = time.monotonic()
    point = bisect(lambda m: 1.0 if m < 20.0 else 0.0, 0.0, 64.0, 64.0 / MAX_GRID_STEPS)
    assert point.passed < 20.0 <= point.failed and point.failed - point.passed <= 64.0 / MAX_GRID_STEPS * 1.0001
    assert len(point.tested) <= 2 + 20 and time.monotonic() - began < 5.0


# ------------------------------------------------------------------------------- train_rl: bounded sizes
@pytest.mark.parametrize("argv, message", [
    (["--n-envs", "100000"], "--n-envs: must be a whole number from 1 to 256 (each environment holds a MuJoCo "
                             "plant and 512 steps of rollout buffer in this one process)"),
    (["--steps", "1e12"], "--steps: must be a whole number from 1 to 1000000000"),
    (["--validation-flights", "1e6"], "--validation-flights: must be a whole number from 0 to 10000"),
    (["--eval-every", "1e12"], "--eval-every: must be a whole number from 1 to 1000000000"),
    (["--checkpoint-every", "1e12"], "--checkpoint-every: must be a whole number from 1 to 1000000000"),
])
def test_train_rl_sizes_are_bounded_with_what_the_bound_protects(argv, message, capsys, in_tmp):
    from sims.cli import train_rl

    # the parser, as train_rl.main begins: before this bound, main would go on and train with these sizes
    err = _refused(train_rl.build_parser().parse_args, argv + ["--out", "X"], capsys, in_tmp)
    assert message in err, err


# ------------------------------------------------------------------ user controllers resolved when parsed
BAD_CONTROLLERS = [
    ("os:system", "controller 'os:system' must accept params= and control_period="),
    ("nosuchmodule:Cls", "controller 'nosuchmodule:Cls': cannot import nosuchmodule"),
    ("math:nosuch", "controller 'math:nosuch': math has no attribute 'nosuch'"),
]


@pytest.mark.parametrize("name, message", BAD_CONTROLLERS)
def test_benchmark_resolves_user_controllers_before_flying(name, message, capsys, in_tmp):
    err = _refused(benchmark.main, ["--controllers", name, "--quick", "--seeds", "1", "--duration", "1", "--out", "b1",
                                    "--no-figure"], capsys, in_tmp)
    assert message in err, err


@pytest.mark.parametrize("name, message", BAD_CONTROLLERS)
def test_campaign_resolves_user_controllers_before_flying(name, message, capsys, in_tmp):
    err = _refused(campaign.main, ["--controllers", f"pid,{name}", "--runs", "1", "--duration", "1", "--out", "c1",
                                   "--no-figures"], capsys, in_tmp)
    assert message in err, err


@pytest.mark.parametrize("name, message", BAD_CONTROLLERS)
def test_stress_resolves_user_controllers_before_flying(name, message, capsys, in_tmp):
    err = _refused(stress.main, ["--effect", "delay", "--controllers", name, "--seeds", "1", "--duration", "3",
                                 "--out", "s1", "--no-figures"],
                   capsys, in_tmp)
    assert message in err, err


def test_the_same_check_as_sims_fly(capsys, in_tmp):
    from sims.cli import fly

    for name, message in BAD_CONTROLLERS:
        err = _refused(fly.main, ["--controller", name, "--no-recording"], capsys, in_tmp)
        assert message in err, err


def test_a_working_user_controller_is_accepted_by_the_engine_commands():
    name = "acnfc.baselines.pid:CascadedPID"  # a class taking params= and control_period=
    assert campaign.build_parser().parse_args(["--controllers", name]).controllers == (name,)
    assert stress.build_parser().parse_args(["--effect", "delay", "--controllers", name]).controllers == (name,)
    from sims.experiments.scenarios import check_flyer

    assert check_flyer(name) == (name, None, None)


# ------------------------------------------------------------------------- stress and tune: odd outputs
def test_stress_into_an_unwritable_folder_is_refused(capsys, in_tmp):
    err = _refused(stress.main, ["--effect", "delay", "--controllers", "pid", "--seeds", "1", "--duration", "3",
                                 "--no-figures", "--out", "/proc/x"], capsys, in_tmp)
    assert "--out /proc/x: cannot write in /proc" in err, err


def test_a_short_delay_stress_test_is_not_told_about_the_rotor_fault(capsys, in_tmp):
    from sims.experiments.stress import StressSpec

    StressSpec(effect="delay", flyers=("pid",), duration=2.0)  # the delay acts from the start
    StressSpec(effect="wind", flyers=("pid",), duration=0.5)
    err = _refused(stress.main, ["--effect", "rotor-fault", "--controllers", "pid", "--duration", "2", "--out", "s",
                                 "--no-figures"], capsys, in_tmp)
    assert "duration must be a number of seconds above 2 (the rotor-fault effect starts at t = 2 s)" in err, err


@pytest.mark.parametrize("storage, message", [
    ("sqlite:////proc/x/db.sqlite", "--storage sqlite:////proc/x/db.sqlite: folder /proc/x does not exist"),
    ("sqlite:////proc/db.sqlite", "--storage sqlite:////proc/db.sqlite: cannot write in /proc"),
    ("sqlite:///no/such/db.sqlite", "--storage sqlite:///no/such/db.sqlite: folder no/such does not exist"),
])
def test_tune_refuses_a_sqlite_file_it_cannot_create(storage, message, capsys, in_tmp):
    from sims.cli import tune

    err = _refused(tune.main, ["--quick", "--no-progress", "--storage", storage], capsys, in_tmp)
    assert message in err, err


# ------------------------------------------------------------------- MuJoCo's GL backend: only for rendering
@pytest.mark.parametrize("backend", ["glx", "egl", "osmesa"])
def test_a_flight_without_rendering_ignores_mujoco_gl(backend, tmp_path):
    done = _command(["sims.fly", "--duration", "1", "--no-recording", "--quiet"], tmp_path,
                    env={"MUJOCO_GL": backend})
    assert done.returncode == 0 and done.stderr == "", done.stderr
    assert os.listdir(tmp_path) == []


def test_rendering_with_an_unknown_gl_backend_is_refused_in_one_line(tmp_path):
    done = _command(["sims.fly", "--duration", "1", "--no-recording", "--video", "v.mp4"], tmp_path,
                    env={"MUJOCO_GL": "glx"})
    assert done.returncode == 2, done.stderr
    assert done.stderr.count("\n") == 1 and "MUJOCO_GL=glx is not an OpenGL backend MuJoCo renders with; " \
                                            "choose egl, osmesa or glfw" in done.stderr, done.stderr
    assert os.listdir(tmp_path) == []
