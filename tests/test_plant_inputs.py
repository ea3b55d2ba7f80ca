"""Bad input to the plant: refused with a message naming the value, or clipped and counted."""

import math

import numpy as np
import pytest

from models import ModelLoadError, QuadrotorParams, State
from sims.plant.physics import QuadrotorPhysics
from sims.plant import PlantOptions, QuadrotorPlant

PARAMS = QuadrotorParams()
HOVER = PARAMS.hover_rotor_speed


@pytest.fixture
def plant() -> QuadrotorPlant:
    return QuadrotorPlant()


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_rotor_speed_is_refused(plant, bad):
    with pytest.raises(ValueError, match=r"rotor speeds must be finite.*(nan|inf)"):
        plant.step([HOVER, bad, HOVER, HOVER])
    assert plant.time == 0.0, "a refused command must not advance the simulation"


def test_non_finite_thrust_command_is_refused(plant):
    with pytest.raises(ValueError, match="finite.*nan"):
        plant.step_controls([math.nan, 0.0, 0.0, 0.0])


def test_non_finite_disturbance_and_force_are_refused(plant):
    with pytest.raises(ValueError, match=r"disturbance torque must be finite.*inf"):
        plant.step([HOVER] * 4, disturbance_torque=(math.inf, 0.0, 0.0))
    with pytest.raises(ValueError, match=r"external force must be finite.*nan"):
        plant.step([HOVER] * 4, external_force=(0.0, math.nan, 0.0))


def test_wrong_number_of_rotor_speeds_is_refused(plant):
    with pytest.raises(ValueError, match="4 values"):
        plant.step([HOVER] * 3)


def test_speeds_outside_limits_are_clipped_and_counted(plant):
    clipped = plant.step([-10.0, HOVER, 1e5, HOVER])
    assert clipped == 2 and plant.saturation_count == 2
    np.testing.assert_array_equal(plant.rotor_speeds, [0.0, HOVER, PARAMS.rotor_speed_max, HOVER])
    thrusts = plant.physics.rotor_thrusts()
    np.testing.assert_allclose(thrusts, PARAMS.thrust_coefficient * plant.rotor_speeds**2)
    plant.step_controls([10.0, 0.0, 0.0, 0.0])  # far beyond 4 b Omega_max^2: all four clip
    assert plant.saturation_count == 6
    plant.reset()
    assert plant.saturation_count == 0


def test_controls_path_matches_speeds_path():
    a, b = QuadrotorPlant(), QuadrotorPlant()
    controls = [0.45, 1e-4, -2e-4, 5e-5]
    a.step_controls(controls)
    b.step(a.mixer.rotor_speeds(controls).rotor_speeds)
    np.testing.assert_array_equal(a.state_vector(), b.state_vector())


def test_non_finite_initial_state_is_refused(plant):
    with pytest.raises(ValueError, match="initial state must be finite"):
        plant.reset(State(0, 0, math.nan, 0, 0, 0, 0, 0, 0, 0, 0, 0))


def test_missing_model_names_the_path(tmp_path):
    with pytest.raises(ModelLoadError, match="missing.xml"):
        QuadrotorPlant(tmp_path / "missing.xml")


def test_model_without_rotors_is_refused(tmp_path):
    path = tmp_path / "no_rotors.xml"
    path.write_text("<mujoco><worldbody><body name='quadrotor'><freejoint name='root'/>"
                    "<geom size='0.1'/></body></worldbody></mujoco>")
    with pytest.raises(ModelLoadError, match=r"no_rotors.xml lacks actuators \['rotor1'"):
        QuadrotorPhysics.load(path)


def test_control_period_must_be_whole_timesteps():
    with pytest.raises(ValueError, match="whole number"):
        QuadrotorPlant(options=PlantOptions(control_period=0.015))
    with pytest.raises(ValueError, match="timestep must be a positive"):
        PlantOptions(timestep=-1.0)


def test_finer_timestep_substeps_the_control_period():
    plant = QuadrotorPlant(options=PlantOptions(timestep=0.002))
    assert plant.substeps == 5
    plant.step([HOVER] * 4)
    assert plant.time == pytest.approx(0.01)


def test_physics_getters_use_names(plant):
    plant.reset(State(1.0, 2.0, 3.0, 0.1, 0.2, 0.3, 0, 0, 0, 0.4, 0.5, 0.6))
    np.testing.assert_allclose(plant.physics.position(), [1.0, 2.0, 3.0])
    np.testing.assert_allclose(plant.physics.linear_velocity(), [0.1, 0.2, 0.3])
    np.testing.assert_allclose(plant.physics.body_rates(), [0.4, 0.5, 0.6])
    np.testing.assert_allclose(plant.physics.quat_wxyz(), [1, 0, 0, 0])


def test_two_plants_keep_their_own_gyroscopic_state():
    """The passive callback is process-wide; each plant's forces must reach only its own data."""
    fast = np.array([HOVER + 300.0, HOVER, HOVER, HOVER + 300.0])
    spinning = State(0, 0, 0, 0, 0, 0, 0, 0, 0, 1.0, 1.0, 0.0)
    a, b, alone = QuadrotorPlant(), QuadrotorPlant(), QuadrotorPlant()
    for plant in (a, b, alone):
        plant.reset(spinning, rotor_speeds=fast)
    for _ in range(10):
        a.step(fast)
        b.step([HOVER] * 4)
        alone.step(fast)
    np.testing.assert_array_equal(a.state_vector(), alone.state_vector())
    assert not np.array_equal(a.state_vector(), b.state_vector())
