"""The baselines' design spaces and design files (acnfc/baselines/designs.py), and the tuned flyers."""

from __future__ import annotations

import math
import subprocess
import sys
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from acnfc.baselines import TUNED, Baseline, law_of, make_baseline
from acnfc.baselines.designs import (LAWS, SPACES, DesignFile, build_design, read_design_file, shipped_point,
                                     tuned_path, write_design_file)
from acnfc.interface import Controller
from models.params import QuadrotorParams
from sims.config.tree import BaselineController, FlightConfig
from sims.flight.run import run_flight
from sims.trajectory import Circle

PARAMS = QuadrotorParams()
T = 0.01


def _points(law: str):
    def one(p):
        if p.integer:
            return st.integers(int(p.low), int(p.high))
        return st.floats(p.low, p.high, allow_nan=False, allow_infinity=False)

    return st.fixed_dictionaries({p.name: one(p) for p in SPACES[law]})


def _hover_command(controller: Controller) -> np.ndarray:
    from acnfc.interface import State
    from sims.trajectory import Hover

    controller.reset()
    reference = Hover(position=(0.0, 0.0, 1.0))(0.0)
    state = State(0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    return np.asarray(controller.step(0.0, state, reference).controls, dtype=float)


@pytest.mark.parametrize("law", LAWS)
def test_every_point_of_a_design_space_builds_a_controller_that_commands_finite_controls(law):
    @settings(max_examples=12 if law == "mpc" else 40, deadline=None, derandomize=True,
              suppress_health_check=[HealthCheck.too_slow])
    @given(_points(law))
    def check(point):
        try:
            controller = build_design(law, point, PARAMS, T)
        except ValueError as error:
            # The MPC's terminal cost solves a Riccati equation, which some corners of its Bryson space make
            # too ill-conditioned to solve: such a point is refused in one line (a study scores it as a
            # divergence at t = 0, tests below); every other law builds every point.
            assert law == "mpc" and "ill-conditioned" in str(error) and "\n" not in str(error)
            return
        assert isinstance(controller, Controller)
        command = _hover_command(controller)
        assert command.shape == (4,) and np.all(np.isfinite(command))

    check()


@pytest.mark.parametrize("law", LAWS)
def test_the_start_point_of_a_study_is_the_shipped_design_exactly(law):
    built, shipped = build_design(law, shipped_point(law), PARAMS, T), make_baseline(law, params=PARAMS, control_period=T)
    for attribute in ("gains", "weights", "options", "adaptation"):
        assert getattr(built, attribute, None) == getattr(shipped, attribute, None), attribute
    if law == "l1":
        assert built.baseline.gains == shipped.baseline.gains
    for p in SPACES[law]:
        assert p.low <= p.paper <= p.high


@pytest.mark.parametrize("law", LAWS)
def test_a_design_file_round_trips_exactly(law, tmp_path):
    point = {p.name: (int(p.high) if p.integer else p.low + (p.high - p.low) / 3.0) for p in SPACES[law]}
    path = write_design_file(DesignFile(law, point, {"study": "x", "finished_trials": 3, "training": ["a", "b"]}),
                             tmp_path / "d.toml")
    back = read_design_file(path, law)
    assert back.law == law and dict(back.point) == point
    assert back.provenance["study"] == "x" and back.provenance["training"] == ["a", "b"]


def test_a_design_changes_the_gains_with_the_vehicle():
    heavy = replace(PARAMS, mass=2 * PARAMS.mass)
    light, double = (build_design("geometric", shipped_point("geometric"), p, T) for p in (PARAMS, heavy))
    assert double.gains.position == pytest.approx(2 * light.gains.position)  # k_x = m a0 / a2
    assert double.gains.attitude == light.gains.attitude  # the inertia is unchanged


@pytest.mark.parametrize("text,message", [
    ("version = 1\nlaw = 'pid'\n[design]\nseparation = 5.0\nyaw_pole_ratio = 0.5\n", "missing attitude_pole"),
    ("version = 1\nlaw = 'pid'\n[design]\nattitude_pole_times_period = 0.1\nseparation = 5.0\nyaw_pole_ratio = "
     "0.5\ngain = 1\n", "unknown gain"),
    ("version = 2\nlaw = 'pid'\n", "version 2"),
    ("version = 1\nlaw = 'lqr'\n", "law 'lqr'"),
    ("version = 1\nlaw = 'geometric'\n[design]\nattitude_pole_times_period = 0.1\nseparation = 5.0\ndamping = 0.7\n",
     "designs the geometric controller, not pid"),
    ("version = 1\nlaw = 'pid'\n[design]\nattitude_pole_times_period = 'fast'\nseparation = 5.0\nyaw_pole_ratio = "
     "0.5\n", "must be a finite number"),
    ("not toml [", "not TOML"),
])
def test_a_bad_design_file_is_one_line_naming_the_problem(tmp_path, text, message):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ValueError, match=message) as error:
        read_design_file(path, "pid")
    assert "\n" not in str(error.value)


@pytest.mark.long
def test_the_command_line_refuses_a_bad_design_before_flying(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text("version = 1\nlaw = 'geometric'\n[design]\nattitude_pole_times_period = 0.1\nseparation = 5.0\n"
                    "damping = 0.7\n")
    recording = tmp_path / "r.rrd"
    result = subprocess.run([sys.executable, "-m", "sims.fly", "--controller", "pid", "--design", str(path),
                             "--duration", "1", "--recording", str(recording)], capture_output=True, text=True)
    assert result.returncode == 2 and "designs the geometric controller, not pid" in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1 and not recording.exists()
    # a pole the law cannot place: the design's own check, at parse time too
    path.write_text("version = 1\nlaw = 'pid'\n[design]\nattitude_pole_times_period = 2.5\nseparation = 5.0\n"
                    "yaw_pole_ratio = 0.5\n")
    result = subprocess.run([sys.executable, "-m", "sims.fly", "--controller", "pid", "--design", str(path),
                             "--duration", "1", "--no-recording"], capture_output=True, text=True)
    assert result.returncode == 2 and "attitude_pole_times_period" in result.stderr


def test_the_rl_policy_takes_no_design():
    with pytest.raises(ValueError, match="trained, not designed"):
        BaselineController(Baseline.RL, design="x.toml")


@pytest.mark.parametrize("name", TUNED)
def test_a_tuned_flyer_flies_what_its_file_says(name):
    law = law_of(name)
    if law == "mpc":
        pytest.importorskip("daqp")
    if not tuned_path(law).is_file():
        pytest.skip(f"no {tuned_path(law).name} yet (python -m sims.tune --controller {law} writes it)")
    file = read_design_file(tuned_path(law), law)
    assert file.provenance["controller"] == law and file.provenance["finished_trials"] >= 1
    base = FlightConfig(trajectory=Circle(), duration=1.0)
    tuned = run_flight(replace(base, controller=BaselineController(Baseline(name))))
    by_file = run_flight(replace(base, controller=BaselineController(Baseline(law), design=str(tuned_path(law)))))
    assert np.array_equal(tuned.state, by_file.state)
    shipped = run_flight(replace(base, controller=BaselineController(Baseline(law))))
    assert not np.array_equal(tuned.state, shipped.state) or dict(file.point) == shipped_point(law)
    assert math.isfinite(float(np.max(np.abs(tuned.state))))


def test_a_design_that_cannot_be_built_scores_as_divergences_and_the_study_goes_on():
    pytest.importorskip("daqp")
    from sims.experiments.tuning.flights import QUICK_SPLIT
    from sims.experiments.tuning.objective import divergence_penalty, fly_design

    # a corner of the MPC's Bryson space whose Riccati equation scipy cannot solve (found by the property test)
    point = {"position": 0.01, "thrust": 0.002, "velocity": 1.2533154056994416, "delay": 0,
             "rate": 0.674750921827741, "rotor_lag": 0.007, "horizon": 5, "angle": 0.05}
    with pytest.raises(ValueError):
        build_design("mpc", point, PARAMS, T)
    flights = QUICK_SPLIT.training.flights()
    seen = []
    scores = fly_design("mpc", point, flights, after_each=lambda i, s: seen.append((i, len(s))))
    limit = flights[0].config.limits.max_position_error
    assert [s.cost for s in scores] == [divergence_penalty(len(flights), limit, 0.0)] * len(flights)
    assert all(s.diverged and math.isnan(s.rmse_3d) for s in scores)
    assert seen == [(i, i + 1) for i in range(len(flights))]  # the pruner still sees every flight


def test_a_rotor_lag_too_short_to_resolve_is_an_instant_rotor_in_the_mpc_model():
    pytest.importorskip("daqp")
    point = dict(shipped_point("mpc"), rotor_lag=2.220446049250313e-16)
    tiny, none = (build_design("mpc", p, PARAMS, T) for p in (point, dict(point, rotor_lag=0.0)))
    assert np.array_equal(_hover_command(tiny), _hover_command(none))


def test_the_design_spaces_are_built_on_first_read_with_the_declared_laws_in_order():
    # Building them bisects the shipped delay designs' loop margins (about a second): importing the module
    # (sims.tune --help, a critic study's workers) must not, and the declared LAWS must be the spaces' keys.
    import subprocess
    import sys

    code = ("import acnfc.baselines.designs as d; assert d.SPACES._built is None, 'built at import'; "
            "assert list(d.SPACES) == list(d.LAWS) and len(d.SPACES) == 5 and 'pid' in d.SPACES; "
            "assert d.SPACES._built is None, 'built by listing the laws'; "
            "space = d.SPACES['geometric']; assert d.SPACES._built is not None; "
            "assert tuple(d._spaces()) == d.LAWS; print(space[0].name)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "attitude_pole_times_period"
    assert "nosuch" not in SPACES and dict(SPACES) == {law: SPACES[law] for law in LAWS}
