"""The Gymnasium environment: Gymnasium's contract, the plant's own dynamics, the observation and the reward."""

from __future__ import annotations

import math
import warnings

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from scipy.spatial.transform import Rotation

from acnfc.baselines.rl import ActionScale, RateLoop, observe
from models.params import QuadrotorParams
from models.state import State
from sims.effects.disturbance import WhiteNoiseRollMoment
from sims.config.limits import DivergenceLimits
from sims.envs.gym import (ENV_ID, EVALUATION_TASKS, Effects, EpisodeEffects, FigureEight, Hover, MinimumJerkPath,
                      QuadrotorTrackingEnv, RewardWeights, Rotated, Task, TrainingTasks, make_vector_env)
from sims.plant import PlantOptions, QuadrotorPlant
from sims.effects.realism import Realism, SensorNoise
from sims.trajectory import Reference, Spiral
from sims.effects.wind import Wind
from sims.experiments.train_rl import benchmark_effects

PARAMS = QuadrotorParams()


def _rollout(env: QuadrotorTrackingEnv, seed: int, actions: np.ndarray):
    obs, _ = env.reset(seed=seed)
    rows = [obs]
    rewards = []
    for action in actions:
        obs, reward, terminated, truncated, _ = env.step(action)
        rows.append(obs)
        rewards.append(reward)
        if terminated or truncated:
            break
    return np.array(rows), np.array(rewards)


def test_check_env_passes_and_the_id_is_registered():
    env = gymnasium.make(ENV_ID)
    with warnings.catch_warnings():
        # Rates and feed-forward accelerations have no natural bound: the observation box is infinite on
        # purpose, which check_env only warns about.
        warnings.filterwarnings("ignore", message=".*Box observation space (minimum|maximum) value.*")
        check_env(env.unwrapped, skip_render_check=True)
    assert env.observation_space.shape == (21,) and env.action_space.shape == (4,)
    obs, info = env.reset(seed=3)
    assert env.observation_space.contains(obs) and "task" in info


def test_same_seed_bit_identical_and_different_seed_different():
    env = QuadrotorTrackingEnv(realism=Realism(sensor_noise=SensorNoise(position_std=0.01), wind=Wind(steady=(1.0, 0, 0))),
                               roll_disturbance=WhiteNoiseRollMoment())
    actions = np.random.default_rng(0).uniform(-0.3, 0.3, (200, 4)).astype(np.float32)
    first, r1 = _rollout(env, 7, actions)
    again, r2 = _rollout(env, 7, actions)
    other, _ = _rollout(env, 8, actions)
    np.testing.assert_array_equal(first, again)
    np.testing.assert_array_equal(r1, r2)
    assert not np.array_equal(first[:5], other[:5])


def test_steps_are_exactly_the_plant_driven_by_the_rate_loop():
    """An episode equals QuadrotorPlant.step_controls fed by RateLoop, bit for bit (same plant, same forces)."""
    options = PlantOptions(rotor_time_constant=0.02, timestep=0.005)
    trajectory = Spiral(radius=3.0, angular_rate=0.8, climb_rate=0.5)
    env = QuadrotorTrackingEnv(trajectory=trajectory, plant_options=options, duration=1.0)
    env.reset(seed=0)
    plant = QuadrotorPlant(options=options)
    plant.reset(State.hover())
    loop = RateLoop(PARAMS, control_period=plant.control_period)
    rng = np.random.default_rng(1)
    for _ in range(100):
        action = rng.uniform(-0.5, 0.5, 4)
        env.step(action.astype(np.float32))
        plant.step_controls(loop.controls(action.astype(np.float32).astype(float), plant.state))
        np.testing.assert_array_equal(env.plant.state_vector(), plant.state_vector())


def test_control_delay_holds_hover_then_flies_the_commands_late_as_the_flight_loop_does():
    delay = 2
    env = QuadrotorTrackingEnv(trajectory=Hover(), realism=Realism(control_delay=delay), duration=1.0)
    env.reset(seed=0)
    plant = QuadrotorPlant()
    plant.reset(State.hover())
    loop = RateLoop(PARAMS, control_period=plant.control_period)
    actions = np.random.default_rng(2).uniform(-0.5, 0.5, (20, 4)).astype(np.float32)
    sent = []
    for k, action in enumerate(actions):
        sent.append(loop.controls(action.astype(float), plant.state))
        env.step(action)
        plant.step_controls((PARAMS.hover_thrust, 0.0, 0.0, 0.0) if k < delay else sent[k - delay])
        np.testing.assert_array_equal(env.plant.state_vector(), plant.state_vector())


def test_observation_is_the_body_frame_error_table():
    """observe() against scipy's rotation: R = Rz(psi) Ry(theta) Rx(phi) (Eq. 1), errors as R^T e."""
    state = State(1.0, -2.0, 0.5, 0.3, -0.1, 0.2, 0.2, -0.3, 1.1, 0.4, -0.5, 0.6)
    reference = Reference(position=(1.5, -1.0, 0.0), velocity=(1.0, 0.5, -0.2), acceleration=(0.3, -0.4, 0.1),
                          yaw=0.5)
    previous = np.array([0.1, -0.2, 0.3, -0.4])
    obs = observe(state, reference, previous)
    rotation = Rotation.from_euler("ZYX", [state.psi, state.theta, state.phi]).as_matrix()
    np.testing.assert_allclose(obs[0:3], rotation.T @ (np.array(reference.position) - state.position), atol=1e-12)
    np.testing.assert_allclose(obs[3:6], rotation.T @ (np.array(reference.velocity) - state.velocity), atol=1e-12)
    np.testing.assert_allclose(obs[6:9], rotation.T @ np.array(reference.acceleration), atol=1e-12)
    np.testing.assert_allclose(obs[9:12], rotation.T @ np.array([0.0, 0.0, 1.0]), atol=1e-12)
    np.testing.assert_allclose(obs[12:14], [math.sin(0.5 - 1.1), math.cos(0.5 - 1.1)], atol=1e-15)
    np.testing.assert_array_equal(obs[14:17], [0.4, -0.5, 0.6])
    np.testing.assert_array_equal(obs[17:21], previous)
    far = Reference(position=(100.0, 0.0, 0.0), velocity=(0.0, 0.0, 0.0), acceleration=(0.0, 0.0, 0.0))
    clipped = observe(State.hover(), far, np.zeros(4), ActionScale(max_position_error=2.0))
    np.testing.assert_allclose(clipped[0:3], [2.0, 0.0, 0.0], atol=1e-12)


def test_rate_loop_closes_a_rate_step_at_its_gain():
    """From hover, a roll-rate command w_c: after one 10 ms period p = k T w_c (constant moment J k w_c)."""
    plant = QuadrotorPlant(options=PlantOptions(drag=False))
    plant.reset(State.hover())
    loop = RateLoop(PARAMS, control_period=plant.control_period)
    scale = ActionScale()
    plant.step_controls(loop.controls((0.0, 0.5, 0.0, 0.0), plant.state))
    expected = scale.rate_gain * plant.control_period * 0.5 * scale.max_roll_pitch_rate  # 1.6 rad/s
    # The rotors' gyroscopic coupling (Jp Omega p on q) is second order in one period: 1e-9 covers it.
    assert plant.state.p == pytest.approx(expected, abs=1e-9)
    # U1 = m g at a_0 = 0: only the tilt (phi <= k T^2 w_c / 2 = 0.008 rad) costs lift, g (1 - cos phi) T < 3.2e-6.
    assert -3.2e-6 < plant.state.vz < 0.0
    u1, *_ = loop.controls((1.0, 0.0, 0.0, 0.0), State.hover())
    assert u1 == pytest.approx(2.0 * PARAMS.hover_thrust, rel=1e-15)


def test_hover_on_the_spot_is_truncated_at_the_time_limit_with_the_top_reward():
    env = QuadrotorTrackingEnv(task=Task(Hover((1.0, 2.0, 3.0)), State.hover(1.0, 2.0, 3.0)), duration=0.5)
    env.reset(seed=0)
    for k in range(50):
        obs, reward, terminated, truncated, _ = env.step(np.zeros(4, dtype=np.float32))
        assert not terminated and truncated == (k == 49)
        # At rest on the point with the same action: every exp(0) term, no penalties.
        weights = RewardWeights()
        assert reward == pytest.approx(1.0 + weights.position_fine + weights.velocity, abs=1e-12)


def test_divergence_terminates_through_the_shared_check():
    """A full roll-rate command tips the vehicle past 80 degrees: terminated, with DivergenceLimits' reason."""
    limits = DivergenceLimits()
    env = QuadrotorTrackingEnv(trajectory=Hover(), duration=5.0, limits=limits)
    env.reset(seed=0)
    for _ in range(100):
        _, reward, terminated, truncated, info = env.step(np.array([0.0, 1.0, 0.0, 0.0], dtype=np.float32))
        if terminated:
            break
    assert terminated and not truncated
    reason = limits.check(env.plant.state, (0.0, 0.0, 0.0))
    assert reason is not None and info["divergence"] == reason and reason.startswith("tilt beyond 80 deg")
    assert reward < RewardWeights().crash + 2.0  # the crash penalty is paid


def test_divergence_check_signature():
    limits = DivergenceLimits(max_position_error=1.0)
    assert limits.check(State.hover(), (0.0, 0.0, 0.5)) is None
    assert limits.check(State.hover(), (0.0, 0.0, 1.5)) == "position error 1.5 m beyond 1 m"
    nan = State(math.nan, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0)
    assert limits.check(nan, (0.0, 0.0, 0.0)) == "non-finite state"


def test_vector_env_matches_single_envs():
    vector = make_vector_env(3, duration=1.0)
    obs, _ = vector.reset(seed=5)
    for i in range(3):
        single, _ = QuadrotorTrackingEnv(duration=1.0).reset(seed=5 + i)
        np.testing.assert_array_equal(obs[i], single)
    actions = np.zeros((3, 4), dtype=np.float32)
    obs, rewards, terminated, truncated, _ = vector.step(actions)
    assert obs.shape == (3, 21) and rewards.shape == (3,)


def test_constructor_refuses_bad_arguments():
    with pytest.raises(ValueError, match="either task or trajectory"):
        QuadrotorTrackingEnv(task=Task(Hover(), State.hover()), trajectory=Hover())
    with pytest.raises(ValueError, match="does not render"):
        QuadrotorTrackingEnv(render_mode="human")
    with pytest.raises(ValueError, match="duration"):
        QuadrotorTrackingEnv(duration=0.0)
    with pytest.raises(ValueError, match="crash"):
        RewardWeights(crash=1.0)


# ---------------------------------------------------------------------------------- local trajectories
@pytest.mark.parametrize("trajectory", [FigureEight(1.5, 2.5, 0.7, 0.3), MinimumJerkPath(leg_duration=1.7),
                                        Rotated(Spiral(radius=2.0), 0.7, (1.0, 2.0, 3.0))])
def test_trajectory_derivatives_match_finite_differences(trajectory):
    h = 1e-5
    for t in np.linspace(0.1, 6.0, 13):
        before, now, after = trajectory(t - h), trajectory(t), trajectory(t + h)
        velocity = (np.array(after.position) - np.array(before.position)) / (2 * h)
        acceleration = (np.array(after.velocity) - np.array(before.velocity)) / (2 * h)
        np.testing.assert_allclose(now.velocity, velocity, atol=1e-6)  # central difference error O(h^2)
        np.testing.assert_allclose(now.acceleration, acceleration, atol=1e-5)


def test_minimum_jerk_path_rests_at_every_waypoint():
    path = MinimumJerkPath()
    for i, point in enumerate(path.waypoints):
        ref = path(i * path.leg_duration)
        np.testing.assert_allclose(ref.position, point, atol=1e-12)
        np.testing.assert_allclose(ref.velocity, 0.0, atol=1e-12)


def test_training_tasks_start_at_rest_on_their_reference_except_hover_recoveries():
    rng = np.random.default_rng(0)
    tasks = [TrainingTasks()(rng) for _ in range(200)]
    assert {task.name for task in tasks} == {"hover", "spiral", "figure-eight", "path"}
    with_catch_up = TrainingTasks(catch_up=0.5)
    tasks += [with_catch_up(rng) for _ in range(100)]
    for task in tasks:
        if task.name != "hover":
            np.testing.assert_array_equal(task.start.position, task.trajectory(0.0).position)
            np.testing.assert_array_equal(task.start.velocity, 0.0)
        speed = np.linalg.norm([task.trajectory(t).velocity for t in np.linspace(0, 10, 41)], axis=1).max()
        assert speed <= TrainingTasks().max_speed + 1e-9
    assert [name for name, _, _ in EVALUATION_TASKS][4] == "spiral Eq. 20"


def test_catch_up_spirals_start_fast_from_rest_and_a_zero_weight_leaves_the_other_draws_alone():
    rng = np.random.default_rng(1)
    sampler = TrainingTasks(hover=0.0, spiral=0.0, figure_eight=0.0, path=0.0, catch_up=1.0)
    for _ in range(50):
        task = sampler(rng)
        assert task.name == "catch-up"
        np.testing.assert_array_equal(task.start.velocity, 0.0)
        speed = np.linalg.norm(task.trajectory(0.0).velocity)
        # Eq. 20's spiral (5.1 m/s) is inside the drawn range; the radius stays within max_radius.
        assert sampler.catch_up_speed - 1e-9 <= speed <= sampler.max_speed + 1e-9
    # catch_up is the last weight: at 0 (the default) every other kind is drawn exactly as before it existed.
    first = [TrainingTasks()(np.random.default_rng(s)).start for s in range(30)]
    again = [TrainingTasks(catch_up=0.0)(np.random.default_rng(s)).start for s in range(30)]
    assert first == again
    with pytest.raises(ValueError, match="weights"):
        TrainingTasks(hover=0.0, spiral=0.0, figure_eight=0.0, path=0.0)


# ---------------------------------------------------------------------------------- domain randomisation
def test_effects_draw_within_their_ranges_with_a_nominal_share():
    effects = benchmark_effects()
    rng = np.random.default_rng(0)
    drawn = [effects.draw(rng, 0.01) for _ in range(400)]
    nominal = sum(d == EpisodeEffects() for d in drawn)
    assert 40 < nominal < 130  # a binomial(400, 0.2) share: mean 80, sd 8
    assert {d.control_delay for d in drawn} == {0, 1, 2}
    taus = {d.rotor_time_constant for d in drawn}
    assert taus == {None, 0.01, 0.015, 0.02, 0.025, 0.03}  # the 5 ms grid; below the 10 ms timestep: none
    for d in drawn:
        assert abs(d.mass_error) <= 0.3 and abs(d.inertia_error) <= 0.3
        assert 0.0 <= d.gust_w20 <= 15.0 and 0.0 <= d.roll_moment_std <= 2.2e-3
        n = d.sensor_noise
        assert n.position_std <= 0.01 and n.velocity_std <= 0.02 and n.attitude_std <= 0.005 and n.rate_std <= 0.05
    assert min(d.mass_error for d in drawn) < -0.25 and max(d.mass_error for d in drawn) > 0.25
    assert not Effects().active and benchmark_effects().active and not Effects(nominal=1.0, max_gust_w20=5.0).active
    with pytest.raises(ValueError, match="max_mass_error"):
        Effects(max_mass_error=1.0)
    with pytest.raises(ValueError, match="max_control_delay"):
        Effects(max_control_delay=-1)


def test_episodes_under_drawn_effects_are_bit_identical_for_a_seed_and_differ_between_seeds():
    env = QuadrotorTrackingEnv(effects=benchmark_effects(), duration=1.0)
    actions = np.random.default_rng(0).uniform(-0.2, 0.2, (100, 4)).astype(np.float32)
    first, r1 = _rollout(env, 11, actions)
    drawn = env.episode_effects
    again, r2 = _rollout(env, 11, actions)
    np.testing.assert_array_equal(first, again)
    np.testing.assert_array_equal(r1, r2)
    assert env.episode_effects == drawn
    _, info = env.reset(seed=12)
    assert info["effects"] != drawn.describe() and set(info["effects"]) == set(drawn.describe())


def test_drawn_effects_reach_the_plant_and_the_rate_loop_as_a_flown_controller_gets_them():
    """The mismatch is the rate loop's assumed mass and inertia (sims.flight.run.run_flight builds the rl controller
    with ModelMismatch.assumed); the rotor lag is the plant's; the delay is the queue of commands in transit."""
    effects = Effects(max_control_delay=2, max_rotor_time_constant=0.03, max_mass_error=0.3, max_inertia_error=0.3)
    env = QuadrotorTrackingEnv(trajectory=Hover(), effects=effects, duration=1.0)
    for seed in range(12):
        env.reset(seed=seed)
        d = env.episode_effects
        assert env.plant.options.rotor_time_constant == d.rotor_time_constant
        assert env.rate_loop.params.mass == pytest.approx(PARAMS.mass * (1.0 + d.mass_error), rel=1e-15)
        assert env.rate_loop.params.inertia_x == pytest.approx(PARAMS.inertia_x * (1.0 + d.inertia_error), rel=1e-15)
        assert env._stages.plan.control_delay == d.control_delay
    # One plant per drawn rotor time constant, kept between episodes.
    assert len(env._plants) <= 6


def test_effects_refuse_fixed_effects_beside_them():
    with pytest.raises(ValueError, match="either fixed effects"):
        QuadrotorTrackingEnv(effects=benchmark_effects(), roll_disturbance=WhiteNoiseRollMoment())
    with pytest.raises(ValueError, match="either fixed effects"):
        QuadrotorTrackingEnv(effects=benchmark_effects(), realism=Realism(control_delay=1))
    with pytest.raises(ValueError, match="rotor time constant"):
        QuadrotorTrackingEnv(effects=benchmark_effects(), plant_options=PlantOptions(rotor_time_constant=0.02))
