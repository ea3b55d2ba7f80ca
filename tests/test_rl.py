"""The RL baseline: numpy inference equals Stable-Baselines3's, a short PPO run, the shipped policy."""

from __future__ import annotations

import dataclasses
import importlib.util
import json
import math

import numpy as np
import pytest

from acnfc.baselines import make_baseline
from acnfc.baselines.rl import DEFAULT_POLICY_PATH, OBSERVATION_SIZE, MlpPolicy, RLController
from acnfc.interface import Controller
from models.state import State
from sims.flight.loop import fly
from sims.envs.gym import Hover
from sims.plant import QuadrotorPlant
from sims.flight.result import Outcome
from sims.trajectory import Spiral

from sims.effects.randomisation import Effects
from sims.cli.train_rl import build_parser, main
from sims.experiments.train_rl import (PPOSettings, TrainingOptions, benchmark_effects, evaluate_policy, train,
                                      validate_policy)

#: Training needs the rl extra; flying the shipped policy (the tests at the end) needs only numpy.
needs_sb3 = pytest.mark.skipif(importlib.util.find_spec("stable_baselines3") is None,
                               reason="the rl extra (pip install -e .[rl]) is not installed")

#: A PPO run of a few thousand steps: 2 environments x 1024 steps per rollout, two rollouts.
SHORT = PPOSettings(n_envs=2, n_steps=1024, batch_size=512, n_epochs=2, episode_duration=2.0)
SHORT_STEPS = 4096
#: The short run trains under drawn effects (domain randomisation) and evaluates once, validation flights
#: included; without rotor lag, whose extra plants (0.3 s each to build) tests/test_gym.py covers.
SHORT_EFFECTS = dataclasses.replace(benchmark_effects(), max_rotor_time_constant=0.0)
SHORT_OPTIONS = dict(settings=SHORT, eval_every=SHORT_STEPS, checkpoint_every=10**9, progress=False, command="test",
                     effects=SHORT_EFFECTS, validation_flights=1)


@pytest.fixture(scope="module")
def short_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("rl")
    policy = train(out, steps=SHORT_STEPS, seed=3, figure=True, **SHORT_OPTIONS)
    return out, policy


def _torch_mean_action(out, observations: np.ndarray) -> np.ndarray:
    """SB3's own deterministic forward pass: VecNormalize's normalisation, then the policy's mean action."""
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    from sims.envs.gym import QuadrotorTrackingEnv

    model = PPO.load(str(out / "checkpoints" / "latest.zip"), device="cpu")
    venv = VecNormalize.load(str(out / "checkpoints" / "latest-vecnormalize.pkl"),
                             DummyVecEnv([lambda: QuadrotorTrackingEnv(duration=1.0)]))
    normalised = venv.normalize_obs(observations.astype(np.float32))
    with torch.no_grad():
        distribution = model.policy.get_distribution(torch.as_tensor(normalised, dtype=torch.float32))
        return distribution.distribution.mean.numpy().astype(np.float64)


@needs_sb3
def test_numpy_forward_pass_equals_stable_baselines3(short_run):
    out, policy = short_run
    observations = np.random.default_rng(0).normal(0.0, 2.0, (256, OBSERVATION_SIZE)).astype(np.float32)
    expected = _torch_mean_action(out, observations)
    # float32 (torch) against float64 (numpy) through two tanh layers: agreement is about 1e-7.
    np.testing.assert_allclose(policy.mean_action(observations.astype(np.float64)), expected, rtol=0, atol=1e-6)


@needs_sb3
def test_short_training_run_writes_everything_with_provenance(short_run):
    out, policy = short_run
    for name in ("policy.npz", "training-curve.png", "episodes.jsonl", "checkpoints/latest.zip",
                 "checkpoints/latest-vecnormalize.pkl"):
        assert (out / name).exists(), name
    loaded = MlpPolicy.load(out / "policy.npz")
    for mine, theirs in zip(loaded.weights + loaded.biases, policy.weights + policy.biases):
        np.testing.assert_array_equal(mine, theirs)
    np.testing.assert_array_equal(loaded.obs_mean, policy.obs_mean)
    provenance = loaded.provenance
    assert provenance["seed"] == 3 and provenance["steps"] == SHORT_STEPS and provenance["command"] == "test"
    assert provenance["control_period"] == 0.01 and provenance["code_version"]
    assert provenance["effects"] == dataclasses.asdict(SHORT_EFFECTS)
    evaluation = json.loads((out / "evaluations.jsonl").read_text().splitlines()[0])
    assert evaluation["validation"]["flights"] == 1 and "nominal_score" in evaluation
    # The observation statistics were learned: not VecNormalize's initial (0, 1).
    assert np.all(policy.obs_var != 1.0) and np.any(policy.obs_mean != 0.0)


@pytest.mark.long
@needs_sb3
def test_same_seed_trains_the_same_policy_and_resume_continues(short_run, tmp_path):
    out, policy = short_run
    again = train(tmp_path, steps=SHORT_STEPS, seed=3, figure=False, **SHORT_OPTIONS)
    for mine, theirs in zip(again.weights, policy.weights):
        np.testing.assert_array_equal(mine, theirs)
    resumed = train(tmp_path, steps=2 * SHORT_STEPS, seed=3, resume=True, figure=False, **SHORT_OPTIONS)
    assert resumed.provenance["steps"] == 2 * SHORT_STEPS
    assert [run["from_steps"] for run in resumed.provenance["runs"]] == [0, SHORT_STEPS]
    assert not np.array_equal(resumed.weights[0], policy.weights[0])


@needs_sb3
def test_cli_refuses_bad_arguments(capsys):
    for argv in (["--steps", "0"], ["--effects", "strong"], ["--effects.max-mass-error", "1.5"]):
        with pytest.raises(SystemExit) as info:
            main(argv)
        assert info.value.code == 2
        assert "error" in capsys.readouterr().err


def test_effects_flags_come_from_the_declared_options():
    from sims.config.options import overrides_from_args, unflatten

    args = build_parser().parse_args(["--effects", "benchmark", "--effects.max-control-delay", "1"])
    options = unflatten(overrides_from_args(args, args.training_option_dests), TrainingOptions)
    assert options.effects == dataclasses.replace(benchmark_effects(), max_control_delay=1)
    args = build_parser().parse_args([])
    assert unflatten(overrides_from_args(args, args.training_option_dests), TrainingOptions).effects == Effects()


def test_validation_flies_the_spiral_under_drawn_effects_reproducibly():
    policy = MlpPolicy.load()
    effects = Effects(max_control_delay=1, max_position_noise=0.01, max_gust_w20=7.7, max_roll_moment_std=1.1e-3)
    first = validate_policy(policy, effects, flights=2, duration=2.0)
    assert first == validate_policy(policy, effects, flights=2, duration=2.0)
    assert first["flights"] == 2 and len(first["rmse_m"]) == 2 and math.isfinite(first["score"])
    assert first != validate_policy(policy, effects, flights=2, duration=2.0, seed=1)


# ------------------------------------------------------------------------------------ shipped policy
def test_shipped_policy_is_small_and_carries_its_provenance():
    assert DEFAULT_POLICY_PATH.stat().st_size < 200_000  # bytes
    provenance = MlpPolicy.load().provenance
    for key in ("command", "seed", "steps", "code_version", "date", "library"):
        assert key in provenance, key
    assert provenance["command"].startswith("python -m sims.train_rl")


def test_make_baseline_builds_the_rl_controller():
    controller = make_baseline("rl")
    assert isinstance(controller, RLController) and isinstance(controller, Controller)
    assert controller.name == "rl"
    with pytest.raises(ValueError, match="trained at a 0.01 s control period"):
        make_baseline("rl", control_period=0.02)


def test_shipped_policy_holds_hover_and_recovers_from_an_offset():
    """Tolerances are what a learned policy reaches, not the analytic baselines' 1e-9 (tests/test_baselines.py)."""
    plant = QuadrotorPlant()
    start = State(0.3, -0.2, 0.1, 0.0, 0.0, 0.0, 0.2, 0.0, 0.0, 0.0, 0.0, 0.0)
    result = fly(plant, make_baseline("rl"), Hover(), duration=5.0, initial_state=start)
    assert result.outcome is Outcome.COMPLETED
    error = np.linalg.norm(result.position_error, axis=1)
    assert error[300:].max() < 0.05  # m over the last 2 s


def test_shipped_policy_flies_a_short_spiral_and_is_deterministic():
    plant = QuadrotorPlant()
    controller = make_baseline("rl")
    first = fly(plant, controller, Spiral(), duration=5.0)
    again = fly(plant, controller, Spiral(), duration=5.0)  # fly() resets the controller
    np.testing.assert_array_equal(first.state, again.state)
    assert first.outcome is Outcome.COMPLETED
    error = np.linalg.norm(first.position_error, axis=1)
    assert error.max() < 2.0  # m, the catch-up from rest 5.1 m/s behind


def test_evaluate_policy_scores_every_task():
    result = evaluate_policy(MlpPolicy.load())
    assert len(result["tasks"]) == 6
    assert all(row["completed"] for row in result["tasks"].values())
    assert math.isfinite(result["score"])
    json.dumps(result)


@pytest.mark.parametrize("cell", ["nominal", "delay-2", "lag-30ms", "mismatch+30", "mismatch-30", "all"])
def test_shipped_policy_catches_up_on_the_benchmark_spiral_with_a_tilt_margin(cell):
    """The benchmark's spiral (15 s, from rest 5.1 m/s behind, Table 9's roll moment) in its harshest cells.

    The first policy tilted to 78 degrees in this catch-up and diverged at 80 on some seeds (19 of 30 with
    mismatch+30). The shipped one trained under drawn effects with a 70 degree training limit; over the 30
    judged seeds of these cells it reached at most 65.4 degrees (lag-30ms; docs/rl.md). 72 degrees leaves
    room for other seeds and still fails a policy that flies as close to the limit as the first one did.
    """
    from sims.config.tree import FlightConfig
    from sims.experiments.benchmark import BENCH_TRAJECTORIES, CELLS
    from sims.experiments.scenarios import ScenarioSpec
    from sims.config.options import unflatten
    from sims.flight.run import run_flight

    flat = {**BENCH_TRAJECTORIES["spiral"].settings, **CELLS[cell].settings, "controller": "rl",
            "duration": BENCH_TRAJECTORIES["spiral"].duration, "seed": 5}
    result = run_flight(unflatten(flat, FlightConfig, base=ScenarioSpec().flight))
    assert result.outcome is Outcome.COMPLETED
    assert np.degrees(np.abs(result.state[:, 6:8]).max()) < 72.0
