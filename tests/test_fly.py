"""Flying anything: every controller on every trajectory, ``python -m sims.fly``, the loop's divergence rules."""

import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest

from acnfc.baselines import Baseline
from acnfc.critics import Critic
from acnfc.interface import Command
from models.state import State
from sims.effects.disturbance import WhiteNoiseRollMoment
from sims.cli import fly as fly_cli
from sims.config.tree import ACNFCController, BaselineController, FlightConfig
from sims.effects.plan import EffectPlan
from sims.flight.loop import fly
from sims.config.limits import DivergenceLimits
from sims.flight.metrics import rmse
from sims.plant import PlantDivergedError, QuadrotorPlant
from sims.flight.result import Outcome
from sims.flight.run import run_flight
from sims.trajectory import TRAJECTORIES, Hover, Spiral

CONTROLLERS = [ACNFCController(Critic.FUZZY), ACNFCController(Critic.PD)] + [BaselineController(b) for b in Baseline]


@pytest.mark.parametrize("kind", list(TRAJECTORIES))
@pytest.mark.parametrize("controller", CONTROLLERS, ids=lambda c: c.name)
def test_every_controller_flies_every_trajectory_from_rest(controller, kind):
    """Done-criterion of "Fly anything": 20 s from rest with a 2 s smooth start, no divergence, tracking."""
    if isinstance(controller, BaselineController) and controller.baseline.value.endswith("-tuned"):
        from acnfc.baselines import law_of
        from acnfc.baselines.designs import tuned_path

        if not tuned_path(law_of(controller.baseline)).is_file():  # a study's output, not yet run for this law
            pytest.skip(f"no {tuned_path(law_of(controller.baseline)).name} "
                        f"(python -m sims.tune --controller {law_of(controller.baseline)} writes it)")
    config = FlightConfig(trajectory=TRAJECTORIES[kind](), controller=controller, smooth_start=2.0, duration=20.0)
    result = run_flight(config)
    assert result.outcome is Outcome.COMPLETED, result.message
    # Tracking, not merely staying up: a controller that stayed at the start would be off by about the paths'
    # size (the 2 m circle: 2.8 m RMSE, the spiral tens of metres). The worst measured here is the cascaded PID,
    # designed for 45 deg of phase margin at two periods of delay (docs/robust.md), at 0.62 m on the circle;
    # every other controller stays below 0.5 m.
    assert math.sqrt(float(np.sum(rmse(result) ** 2))) < 1.0


def test_the_same_config_flies_to_an_equal_result_and_timings_stay_apart():
    config = FlightConfig(trajectory=TRAJECTORIES["figure-eight"](), duration=3.0, seed=4)
    a, b = run_flight(config), run_flight(config)
    assert a == b and a.timing and "wall_time_s" not in a.info
    assert a != run_flight(config.replace(seed=5, disturbance=WhiteNoiseRollMoment()))


# -------------------------------------------------------------------------------------- divergence
@pytest.mark.parametrize("state, reason", [
    (State.hover(), None),
    (State(0, 0, 0, 0, 0, 0, 1.5, 0, 0, 0, 0, 0), "tilt beyond 80 deg"),
    (State(0, 0, 0, 0, 0, 0, -1.5, 0, 0, 0, 0, 0), "tilt beyond 80 deg"),
    (State(0, 0, 0, 0, 0, 0, 0, 1.5, 0, 0, 0, 0), "tilt beyond 80 deg"),
    (State(0, 0, 0, 0, 0, 0, 0, -1.5, 0, 0, 0, 0), "tilt beyond 80 deg"),
    (State(0, 0, 0, 0, 0, 0, 0, 0, 3.0, 0, 0, 0), None),  # any yaw is fine
    (State(0, 0, 0, 0, 0, 0, math.radians(79.9), math.radians(-79.9), 0, 0, 0, 0), None),
    (State(10.01, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0), "position error 10.0 m beyond 10 m"),
    (State(6, 6, 6, 0, 0, 0, 0, 0, 0, 0, 0, 0), "position error 10.4 m"),
    (State(9.99, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0), None),
    (State(0, 0, 0, math.nan, 0, 0, 0, 0, 0, 0, 0, 0), "non-finite state"),
    (State(0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, math.inf), "non-finite state"),
])
def test_divergence_limits_check_each_bound(state, reason):
    found = DivergenceLimits().check(state, (0.0, 0.0, 0.0))
    assert (found is None) if reason is None else (found is not None and found.startswith(reason)), found


def test_tighter_limits_are_honoured():
    limits = DivergenceLimits(max_tilt=0.1, max_position_error=1.0)
    assert limits.check(State(0, 0, 0, 0, 0, 0, 0.11, 0, 0, 0, 0, 0), (0, 0, 0)).startswith("tilt beyond 6 deg")
    assert limits.check(State(1.5, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0), (0, 0, 0)).startswith("position error 1.5 m")
    assert limits.check(State(1.5, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0), (1.0, 0, 0)) is None  # from the reference


class _Constant:
    """Commands a fixed U1..U4 (hover thrust plus a roll torque): a controller with no feedback at all."""

    name = "constant"

    def __init__(self, torque=0.0, fail_at=None, value=None):
        self.torque, self.fail_at, self.value = torque, fail_at, value

    def reset(self):
        pass

    def step(self, t, state, reference):
        if self.fail_at is not None and t >= self.fail_at:
            raise RuntimeError("a bug in the controller")
        u1 = 0.040 * 9.81
        return Command(self.value or (u1, self.torque, 0.0, 0.0), (0.0, 0.0, 0.0))


def test_an_open_loop_roll_torque_diverges_by_tilt_and_stops_there():
    result = fly(QuadrotorPlant(), _Constant(torque=2e-3), Hover(position=(0.0, 0.0, 0.0)), duration=5.0)
    assert result.outcome is Outcome.DIVERGED and result.message.startswith("tilt beyond 80 deg")
    assert 0.0 < result.diverged_at < 5.0 and result.n_periods == round(result.diverged_at / 0.01)


def test_a_controller_exception_propagates_with_its_traceback():
    with pytest.raises(RuntimeError, match="a bug in the controller"):
        fly(QuadrotorPlant(), _Constant(fail_at=0.5), Spiral(), duration=1.0)


def test_a_non_finite_command_is_the_controllers_divergence():
    result = fly(QuadrotorPlant(), _Constant(value=(math.nan, 0.0, 0.0, 0.0)), Spiral(), duration=1.0)
    assert result.outcome is Outcome.DIVERGED and "non-finite command at t = 0.00 s" in result.message
    assert result.n_periods == 0


def test_the_plants_bad_state_error_ends_the_flight_as_diverged(monkeypatch):
    plant = QuadrotorPlant()
    real = plant.step_controls
    calls = []

    def failing(controls, **kwargs):
        calls.append(1)
        if len(calls) == 30:
            raise PlantDivergedError("MuJoCo reported invalid accelerations at t = 0.300 s")
        return real(controls, **kwargs)

    monkeypatch.setattr(plant, "step_controls", failing)
    result = fly(plant, _Constant(), Hover(position=(0.0, 0.0, 0.0)), duration=1.0)
    assert result.outcome is Outcome.DIVERGED and "invalid accelerations" in result.message
    assert result.n_periods == 29


def test_fly_inputs_are_checked_and_loose_keywords_refused():
    plant, controller = QuadrotorPlant(), _Constant()
    with pytest.raises(ValueError, match=r"disturbance_torque must have shape \(10, 3\)"):
        fly(plant, controller, Spiral(), duration=0.1, inputs=EffectPlan(disturbance_torque=np.zeros((9, 3))))
    torques = np.zeros((10, 3))
    torques[:, 0] = 1e-4
    a = fly(plant, controller, Spiral(), duration=0.1, inputs=EffectPlan(disturbance_torque=torques))
    assert np.array_equal(a.disturbance_torque, torques)
    # The effects come in one EffectPlan: the keywords earlier releases took one by one are refused.
    for keyword in ("disturbance_torque", "torque"):
        with pytest.raises(TypeError, match="unexpected keyword"):
            fly(plant, controller, Spiral(), duration=0.1, **{keyword: torques})


class _Chunks:
    every = 7

    def __init__(self):
        self.chunks = []

    def log(self, chunk):
        self.chunks.append(chunk)


def test_a_monitor_sees_the_whole_flight_in_order_in_chunks():
    monitor = _Chunks()
    config = FlightConfig(duration=1.0)
    from sims.flight.run import run_flight as run

    result = run(config, monitor=monitor)
    assert [c.n_periods for c in monitor.chunks] == [7] * 14 + [2]
    for name in ("time", "state", "controls", "rotor_speeds", "critic_signal"):
        assert np.array_equal(np.concatenate([getattr(c, name) for c in monitor.chunks]), getattr(result, name))


# -------------------------------------------------------------------------------------------- the CLI
def test_fly_cli_figure_eight_writes_recording_and_metrics(tmp_path, capsys):
    recording, metrics = tmp_path / "f8.rrd", tmp_path / "f8.json"
    status = fly_cli.main(["--trajectory", "figure-eight", "--duration", "3", "--recording", str(recording),
                           "--metrics", str(metrics)])
    assert status == 0
    out = capsys.readouterr().out
    assert out.startswith("figure-eight, ACNFC, fuzzy critics, no disturbance, 3 s, smooth start 2 s")
    assert "paper" not in out and "3-D" in out and "rotor saturation:" in out
    data = json.loads(metrics.read_text())
    assert data["config"]["trajectory"]["kind"] == "figure-eight" and data["status"] == "completed"
    assert recording.stat().st_size > 10_000


def test_fly_cli_config_file_with_overrides_and_waypoint_file(tmp_path, capsys):
    (tmp_path / "path.csv").write_text("t,x,y,z\n0,0,0,1\n2,1,0,1\n4,1,1,1.5\n")
    config = tmp_path / "flight.toml"
    config.write_text('duration = 2.0\nseed = 3\n[trajectory]\nkind = "waypoints"\nfile = "path.csv"\n'
                      '[controller]\nkind = "acnfc"\ncritic = "pd"\n[realism]\ncontrol_delay = 1\n')
    metrics = tmp_path / "m.json"
    status = fly_cli.main(["--config", str(config), "--seed", "5", "--no-recording", "--metrics", str(metrics),
                           "--quiet"])
    assert status in (0, 1)
    data = json.loads(metrics.read_text())["config"]
    assert data["seed"] == 5 and data["duration"] == 2.0 and data["controller"]["critic"] == "pd"
    assert data["trajectory"]["points"] == [[0.0, 0.0, 1.0], [1.0, 0.0, 1.0], [1.0, 1.0, 1.5]]
    assert data["trajectory"]["times"] == [0.0, 2.0, 4.0] and data["realism"]["control_delay"] == 1
    assert capsys.readouterr().out == ""


def test_fly_cli_header_names_the_variant_and_critic_file_when_not_the_defaults(capsys):
    critic_file = str(Path(__file__).resolve().parents[1] / "studies" / "fuzzy-flight" / "critic.toml")
    assert fly_cli.main(["--trajectory", "hover", "--duration", "0.5", "--no-recording", "--variant", "robust",
                         "--critic-params", critic_file]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[1] == f"controller: variant = robust, critic_params = {critic_file}"
    assert fly_cli.main(["--trajectory", "hover", "--duration", "0.5", "--no-recording"]) == 0
    assert "controller:" not in capsys.readouterr().out  # the defaults: nothing to say


def test_settings_lines_show_cascade_options_that_match_no_variant_one_by_one():
    from dataclasses import replace

    from acnfc.cascade import CascadeOptions
    from sims.cli.flight_report import settings_lines

    assert settings_lines(FlightConfig(controller=ACNFCController(cascade=CascadeOptions.literal()))) == [
        "controller: variant = literal"]
    # One key set on the default cascade: that key alone, by its name.
    options = replace(CascadeOptions(), leakage=0.01)
    assert settings_lines(FlightConfig(controller=ACNFCController(cascade=options))) == [
        "controller: cascade.leakage = 0.01"]
    assert settings_lines(FlightConfig(controller=BaselineController(Baseline.PID))) == []


def test_fly_cli_metrics_to_standard_output(capsys):
    assert fly_cli.main(["--trajectory", "hover", "--duration", "0.5", "--no-recording", "--quiet",
                         "--metrics", "-"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["status"] == "completed" and data["config"]["trajectory"]["kind"] == "hover"


@pytest.mark.parametrize("argv, message", [
    (["--trajectory", "square"], "trajectory (--trajectory): unknown choice 'square'"),
    (["--trajectory", "circle", "--amplitude-x", "2"], "does not apply to trajectory = 'circle'"),
    (["--radius", "-2", "--trajectory", "circle"], "circle trajectory.radius (--radius) (m) must be >= 0, got -2.0"),
    (["--waypoints", "/nonexistent/path.csv"], "waypoint file"),
    (["--trajectory", "nosuchmodule:thing"], "nosuchmodule"),
    (["--controller", "nosuchmodule:Thing", "--duration", "1"], "nosuchmodule"),
    (["--config", "/nonexistent/flight.toml"], "cannot read config file"),
    (["--no-recording", "--recording", "x.rrd"], "--no-recording and --recording contradict"),
    (["--disturbance-std", "1e-3"], "disturbance.std (--disturbance-std) does not apply to disturbance = 'none'"),
])
def test_fly_cli_bad_input_is_one_line_and_exit_2(argv, message, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SystemExit) as exit_info:
        fly_cli.main(argv)
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1, err
    assert list(tmp_path.iterdir()) == []  # nothing written, not even an empty recordings/ folder


def test_fly_cli_same_path_for_recording_and_metrics_is_refused(tmp_path, capsys):
    target = tmp_path / "same.out"
    with pytest.raises(SystemExit) as exit_info:
        fly_cli.main(["--duration", "1", "--recording", str(target), "--metrics", str(target)])
    assert exit_info.value.code == 2 and "same file" in capsys.readouterr().err and not target.exists()


def test_a_users_controller_and_trajectory_fly_from_the_cli(tmp_path, monkeypatch, capsys):
    (tmp_path / "my_flight.py").write_text(
        "from acnfc.baselines import make_baseline\n"
        "from sims.trajectory import Circle\n"
        "class Mine:\n"
        "    def __init__(self, params, control_period):\n"
        "        self._inner = make_baseline('geometric', params=params, control_period=control_period)\n"
        "        self.name = 'mine'\n"
        "    def reset(self):\n"
        "        self._inner.reset()\n"
        "    def step(self, t, state, reference):\n"
        "        return self._inner.step(t, state, reference)\n"
        "path = Circle(radius=1.5)\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    metrics = tmp_path / "m.json"
    status = fly_cli.main(["--controller", "my_flight:Mine", "--trajectory", "my_flight:path", "--duration", "4",
                           "--no-recording", "--metrics", str(metrics)])
    assert status == 0
    data = json.loads(metrics.read_text())
    assert data["config"]["controller"] == "my_flight:Mine" and data["config"]["trajectory"] == "my_flight:path"
    assert data["rmse_3d_m"] < 0.05  # the geometric controller inside tracks a 1.5 m circle to centimetres
    sys.modules.pop("my_flight", None)


def test_the_documented_example_controller_flies_from_the_cli(monkeypatch, tmp_path, capsys):
    """docs/examples/my_controller.py, the 30-line example of docs/extending.md, flown by name."""
    from pathlib import Path

    monkeypatch.syspath_prepend(str(Path(__file__).resolve().parent.parent / "docs" / "examples"))
    metrics = tmp_path / "mine.json"
    status = fly_cli.main(["--controller", "my_controller:CascadedPD", "--trajectory", "figure-eight",
                           "--duration", "12", "--no-recording", "--metrics", str(metrics), "--quiet"])
    assert status == 0
    data = json.loads(metrics.read_text())
    assert data["status"] == "completed" and data["rmse_3d_m"] < 0.1  # measured 0.043 m over 20 s
    sys.modules.pop("my_controller", None)


@pytest.mark.long
def test_console_scripts_are_installed_and_answer_help():
    """Every [project.scripts] entry of pyproject.toml is installed beside this Python and runs (--help)."""
    import subprocess
    import tomllib
    from pathlib import Path

    scripts = tomllib.loads((Path(__file__).resolve().parent.parent / "pyproject.toml").read_text())["project"][
        "scripts"]
    assert {"acnfc-fly", "acnfc-spiral", "acnfc-campaign", "acnfc-reproduce"} <= set(scripts)
    for name in scripts:
        path = Path(sys.executable).with_name(name)
        assert path.is_file(), f"{name} is not installed beside {sys.executable}: pip install -e ."
        done = subprocess.run([str(path), "--help"], capture_output=True, text=True, timeout=60)
        assert done.returncode == 0 and "usage" in (done.stdout + done.stderr).lower(), (name, done.stderr[-300:])
