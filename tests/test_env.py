"""The dm_env spiral-tracking environment: specs, a random-policy episode, and dynamics equal to the plant's."""

import dm_env
import numpy as np
import pytest
from dm_control.rl import control

from models import QuadrotorParams
from sims.effects.disturbance import WhiteNoiseRollMoment
from sims.envs.dm import OBSERVATION_NAMES, SpiralTrackingTask, make_spiral_environment
from sims.plant import PlantOptions, QuadrotorPlant
from sims.trajectory import Reference, Spiral

PARAMS = QuadrotorParams()
HOVER_THRUST = PARAMS.hover_thrust / 4.0


def test_specs():
    env = make_spiral_environment(time_limit=1.0)
    assert isinstance(env, control.Environment)
    action = env.action_spec()
    assert action.shape == (4,) and action.dtype == np.float64
    np.testing.assert_array_equal(action.minimum, 0.0)
    np.testing.assert_allclose(action.maximum, PARAMS.thrust_max)
    observation = env.observation_spec()
    assert tuple(observation) == OBSERVATION_NAMES
    for spec in observation.values():
        assert spec.shape == (3,) and spec.dtype == np.float64
    assert env.control_timestep() == pytest.approx(0.01)


def test_random_policy_episode_respects_the_specs():
    """Uniform random thrusts inside the bounds until the episode ends; every step conforms to the specs."""
    env = make_spiral_environment(disturbance=WhiteNoiseRollMoment(), seed=0, time_limit=2.0)
    rng = np.random.default_rng(0)
    spec = env.action_spec()
    timestep = env.reset()
    assert timestep.step_type is dm_env.StepType.FIRST and timestep.reward is None
    steps = 0
    while not timestep.last():
        for name, value in timestep.observation.items():
            env.observation_spec()[name].validate(value)
        timestep = env.step(rng.uniform(spec.minimum, spec.maximum))
        spec.validate(rng.uniform(spec.minimum, spec.maximum))
        assert isinstance(timestep.reward, float) and timestep.reward <= 0.0
        steps += 1
    assert steps <= 200
    # A random policy loses the vehicle (terminal, discount 0) long before the 2 s time limit (discount 1).
    assert timestep.discount == 0.0 and steps < 200
    assert env.step(spec.minimum).first()  # the next step starts a new episode


def test_time_limit_ends_with_discount_one():
    env = make_spiral_environment(time_limit=0.5, reference=lambda t: Spiral(radius=0.0, climb_rate=0.0)(t))
    env.reset()
    hover = np.full(4, HOVER_THRUST)
    types = [env.step(hover).step_type for _ in range(50)]
    assert types[:-1] == [dm_env.StepType.MID] * 49 and types[-1] is dm_env.StepType.LAST
    assert env.step(hover).first()


def test_hover_action_at_the_hover_reference_earns_zero_reward():
    env = make_spiral_environment(time_limit=1.0, reference=lambda t: Spiral(radius=0.0, climb_rate=0.0)(t))
    env.reset()
    timestep = env.step(np.full(4, HOVER_THRUST))
    assert timestep.reward == 0.0
    for value in timestep.observation.values():
        np.testing.assert_array_equal(value, 0.0)


@pytest.mark.parametrize("disturbed", [False, True])
def test_environment_dynamics_equal_the_plant_bit_for_bit(disturbed):
    """The same thrusts (and the same seeded m_x) through env.step and QuadrotorPlant.step: identical states.

    The actions include a yaw component, so the rotor sum Omega of Eq. 5 is non-zero and the in-stage
    gyroscopic terms and the Jp Omega_dot reaction both act; the vehicle moves at ~0.5 m/s, so drag acts.
    A plant without drag ends elsewhere (checked below), so the equality is not vacuous: the passive
    callback did act while dm_control stepped the Physics.
    """
    n, seed = 50, 3
    disturbance = WhiteNoiseRollMoment() if disturbed else None
    env = make_spiral_environment(disturbance=disturbance, seed=seed, time_limit=1.0)
    env.reset()
    rng = np.random.default_rng(1)
    actions = HOVER_THRUST * (1.0 + 0.05 * rng.standard_normal((n, 4)) + 0.05 * np.array([1, -1, -1, 1]))
    env_states = []
    for action in actions:
        timestep = env.step(action)
        assert timestep.mid()
        env_states.append(env.task.plant.state_vector())

    torques = disturbance.samples(100, np.random.default_rng(seed)) if disturbed else np.zeros((100, 3))
    speeds = np.sqrt(actions / PARAMS.thrust_coefficient)
    for options, equal in ((PlantOptions(), True), (PlantOptions(drag=False), False)):
        plant = QuadrotorPlant(options=options)
        plant.reset()
        states = []
        for k in range(n):
            plant.step(speeds[k], disturbance_torque=torques[k])
            states.append(plant.state_vector())
        if equal:
            np.testing.assert_array_equal(np.array(env_states), np.array(states))
        else:
            assert np.abs(np.array(env_states) - np.array(states)).max() > 1e-5  # measured 8e-4


def test_same_seed_same_episode_and_new_episodes_draw_new_noise():
    def episode(env):
        env.reset()
        return np.array([env.step(np.full(4, HOVER_THRUST)).observation["euler"] for _ in range(20)])

    a = make_spiral_environment(disturbance=WhiteNoiseRollMoment(), seed=5, time_limit=1.0)
    b = make_spiral_environment(disturbance=WhiteNoiseRollMoment(), seed=5, time_limit=1.0)
    first = episode(a)
    np.testing.assert_array_equal(first, episode(b))
    assert not np.array_equal(first, episode(a))  # the second episode draws fresh m_x from the Generator


def test_bad_actions_and_options_are_refused_or_clipped():
    env = make_spiral_environment(time_limit=1.0)
    env.reset()
    with pytest.raises(ValueError, match=r"shape \(4,\)"):
        env.step(np.zeros(3))
    with pytest.raises(ValueError, match="finite"):
        env.step(np.array([np.nan, 0.1, 0.1, 0.1]))
    env.step(np.array([-1.0, HOVER_THRUST, HOVER_THRUST, 10.0]))  # outside the bounds: clipped and counted
    assert env.task.plant.saturation_count == 2
    with pytest.raises(ValueError, match="time_limit"):
        SpiralTrackingTask(QuadrotorPlant(), time_limit=0.0)
    with pytest.raises(ValueError, match="Generator"):
        SpiralTrackingTask(QuadrotorPlant(), random="seed")


def test_the_environment_steps_mujoco_once_a_period_as_the_plant_does():
    """``legacy_step=False``: one ``mj_step`` a period, so every MjData field (not only qpos, qvel) equals the
    plant's after its own steps. dm_control's legacy step adds an ``mj_step1`` after each step, which brings
    the position-dependent fields (body positions) up to the new state: they would differ from the plant's."""
    env = make_spiral_environment(time_limit=1.0)
    env.reset()
    plant = QuadrotorPlant()
    plant.reset()
    thrusts = HOVER_THRUST * np.array([1.2, 0.9, 1.1, 0.95])  # climbs and turns: the bodies move each period
    for _ in range(5):
        env.step(thrusts)
        plant.step(np.sqrt(thrusts / PARAMS.thrust_coefficient))
    env_data, plant_data = env.physics.data, plant.physics.data
    np.testing.assert_array_equal(env_data.qpos, plant_data.qpos)
    np.testing.assert_array_equal(env_data.xpos, plant_data.xpos)
    np.testing.assert_array_equal(env_data.xquat, plant_data.xquat)
    assert not np.array_equal(env_data.xpos[1], env_data.qpos[0:3])  # positions lag the state by one step


def test_an_unseeded_task_draws_the_noise_of_seed_0():
    """``random=None`` (and ``seed=None``, the environment's default) is seed 0, not a fresh entropy draw."""
    def torques(env):
        env.reset()
        return env.task.disturbance_torque

    expected = WhiteNoiseRollMoment().samples(100, np.random.default_rng(0))
    np.testing.assert_array_equal(torques(make_spiral_environment(disturbance=WhiteNoiseRollMoment(),
                                                                  time_limit=1.0)), expected)
    task = SpiralTrackingTask(QuadrotorPlant(), disturbance=WhiteNoiseRollMoment(), time_limit=1.0)
    np.testing.assert_array_equal(torques(control.Environment(task.plant.physics, task, time_limit=1.0,
                                                              control_timestep=0.01, legacy_step=False)), expected)
    seeded = SpiralTrackingTask(QuadrotorPlant(), disturbance=WhiteNoiseRollMoment(), random=np.int64(7),
                                time_limit=1.0)
    np.testing.assert_array_equal(torques(control.Environment(seeded.plant.physics, seeded, time_limit=1.0,
                                                              control_timestep=0.01, legacy_step=False)),
                                  WhiteNoiseRollMoment().samples(100, np.random.default_rng(7)))


def test_episodes_last_40_s_by_default_and_the_noise_holds_its_last_sample_beyond():
    """Eq. 20's flight is 40 s: the default episode ends after 4000 periods. A task used past its own time
    limit holds the last drawn m_x sample (the disturbance is drawn for ``time_limit`` only)."""
    env = make_spiral_environment(reference=lambda t: Spiral(radius=0.0, climb_rate=0.0)(t))
    env.reset()
    hover = np.full(4, HOVER_THRUST)
    steps = 1
    while not env.step(hover).last():
        steps += 1
    assert steps == 4000
    task = SpiralTrackingTask(QuadrotorPlant(), lambda t: Spiral(radius=0.0, climb_rate=0.0)(t),
                              disturbance=WhiteNoiseRollMoment(), random=2, time_limit=0.05)
    longer = control.Environment(task.plant.physics, task, time_limit=0.1, control_timestep=0.01,
                                 legacy_step=False)
    longer.reset()
    applied = []
    set_inputs = task.plant.set_inputs
    task.plant.set_inputs = lambda speeds, **kw: (applied.append(np.array(kw["disturbance_torque"])),
                                                  set_inputs(speeds, **kw))[1]
    for _ in range(8):
        longer.step(hover)
    drawn = WhiteNoiseRollMoment().samples(5, np.random.default_rng(2))
    np.testing.assert_array_equal(np.array(applied), drawn[[0, 1, 2, 3, 4, 4, 4, 4]])  # period k: min(k, 4)


def test_a_task_draws_its_noise_for_40_s_by_default():
    """The task's own default time limit is Eq. 20's 40 s: in a longer episode, period 4000 on holds the last
    of the 4000 samples drawn at reset (a 41 s default would draw a fresh one)."""
    task = SpiralTrackingTask(QuadrotorPlant(), lambda t: Spiral(radius=0.0, climb_rate=0.0)(t),
                              disturbance=WhiteNoiseRollMoment(std=1e-9), random=3)  # weak: no divergence
    env = control.Environment(task.plant.physics, task, time_limit=40.02, control_timestep=0.01, legacy_step=False)
    env.reset()
    applied = []
    set_inputs = task.plant.set_inputs
    task.plant.set_inputs = lambda speeds, **kw: (applied.append(np.array(kw["disturbance_torque"])),
                                                  set_inputs(speeds, **kw))[1]
    hover = np.full(4, HOVER_THRUST)
    for _ in range(4002):
        env.step(hover)
    drawn = WhiteNoiseRollMoment(std=1e-9).samples(4000, np.random.default_rng(3))
    np.testing.assert_array_equal(np.array(applied), drawn[np.minimum(np.arange(4002), 3999)])


def test_a_generator_given_is_the_one_drawn_from_and_a_bad_seed_is_named():
    rng = np.random.default_rng(11)
    env = make_spiral_environment(disturbance=WhiteNoiseRollMoment(), seed=rng, time_limit=1.0)
    env.reset()
    np.testing.assert_array_equal(env.task.disturbance_torque,
                                  WhiteNoiseRollMoment().samples(100, np.random.default_rng(11)))
    with pytest.raises(ValueError, match=r"^random must be a numpy Generator, an int seed or None, got str$"):
        SpiralTrackingTask(QuadrotorPlant(), random="seed")


def test_spec_names_say_what_each_array_is():
    env = make_spiral_environment(time_limit=1.0)
    assert env.action_spec().name == "rotor_thrusts"
    assert [spec.name for spec in env.observation_spec().values()] == list(OBSERVATION_NAMES)


def test_an_episode_starts_hovering_at_the_references_start():
    start = np.array([1.0, -2.0, 3.0])
    env = make_spiral_environment(time_limit=1.0, reference=lambda t: Reference(tuple(start), (0.0, 0.0, 0.0),
                                                                                  (0.0, 0.0, 0.0)))
    env.reset()
    np.testing.assert_array_equal(env.task.plant.state_vector()[0:3], start)
    np.testing.assert_array_equal(env.task.plant.state_vector()[3:], 0.0)


def test_the_plant_given_is_the_one_stepped_at_its_control_period():
    """A plant with a 5 ms MuJoCo timestep still acts every 10 ms control period: two MuJoCo steps a period."""
    plant = QuadrotorPlant(options=PlantOptions(timestep=0.005))
    env = make_spiral_environment(plant=plant, time_limit=0.5)
    assert env.task.plant is plant and env.physics is plant.physics
    assert env.control_timestep() == pytest.approx(0.01)
    env.reset()
    steps = 1
    while not env.step(np.full(4, HOVER_THRUST)).last():
        steps += 1
    assert steps == 50 and plant.physics.data.time == pytest.approx(0.5)
