"""The compiled MJCF agrees with Table 1 and Eq. 7; the loader fails clearly on bad files."""

import math

import mujoco
import numpy as np
import pytest

from models import MODEL_PATH, ROTOR_SPIN_SIGNS, ModelLoadError, QuadrotorParams, load_model, mixing_matrix
from sims.plant.physics import ROTOR_NAMES

PARAMS = QuadrotorParams()


@pytest.fixture(scope="module")
def model() -> mujoco.MjModel:
    return load_model()


def test_mass_inertia_and_centre_of_mass_are_table_1(model):
    body = model.body("quadrotor")
    assert body.mass[0] == pytest.approx(PARAMS.mass, rel=1e-12)
    np.testing.assert_allclose(body.inertia, PARAMS.inertia, rtol=1e-12)
    np.testing.assert_array_equal(body.ipos, np.zeros(3))
    # Principal axes aligned with the body axes: Table 1 gives a diagonal tensor.
    np.testing.assert_allclose(body.iquat, [1, 0, 0, 0], atol=1e-15)
    # Visual geoms must not add mass or collide.
    assert model.body_subtreemass[body.id] == pytest.approx(PARAMS.mass, rel=1e-12)
    assert np.all(model.geom_contype == 0) and np.all(model.geom_conaffinity == 0)


def test_rotor_sites_sit_at_plus_minus_l(model):
    l = PARAMS.arm_moment
    expected = {"rotor1": (-l, -l), "rotor2": (l, -l), "rotor3": (-l, l), "rotor4": (l, l)}
    for name, (x, y) in expected.items():
        site = model.site(name)
        np.testing.assert_allclose(site.pos, [x, y, 0.0], rtol=1e-14, atol=1e-16)
        np.testing.assert_allclose(site.quat, [1, 0, 0, 0])


def test_gear_and_ctrlrange_are_eq_7_and_omega_max(model):
    ratio = PARAMS.drag_torque_coefficient / PARAMS.thrust_coefficient
    for name, sign in zip(ROTOR_NAMES, ROTOR_SPIN_SIGNS):
        actuator = model.actuator(name)
        assert model.site(actuator.trnid[0]).name == name
        # A rotor spinning about +z (sign +1) pushes the body about -z: gear torque -d/b.
        np.testing.assert_allclose(actuator.gear, [0, 0, 1, 0, 0, -sign * ratio], rtol=1e-14)
        assert actuator.ctrllimited[0] == 1
        np.testing.assert_allclose(actuator.ctrlrange, [0.0, PARAMS.thrust_max], rtol=1e-14)
    assert PARAMS.rotor_speed_max == pytest.approx(31000 * 2 * math.pi / 60)


def test_options_gravity_integrator_timestep(model):
    np.testing.assert_array_equal(model.opt.gravity, [0, 0, -PARAMS.gravity])
    assert model.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4
    # The control period (the paper's 0.01 s) must be a whole number of MuJoCo steps.
    assert 0.01 / model.opt.timestep == pytest.approx(round(0.01 / model.opt.timestep), abs=1e-9)


def test_each_rotor_alone_gives_its_eq_7_column(model):
    data = mujoco.MjData(model)
    matrix = mixing_matrix(PARAMS)
    rng = np.random.default_rng(7)
    for k, name in enumerate(ROTOR_NAMES):
        # At a random attitude: the torque about the centre of mass is body-frame (free-joint rotational
        # dofs), the force is inertial and must be R (0, 0, T).
        quat = rng.normal(size=4)
        quat /= np.linalg.norm(quat)
        data.qpos[:] = [0.3, -0.2, 1.0, *quat]
        data.qvel[:] = 0.0
        data.ctrl[:] = 0.0
        speed = 2500.0
        thrust = PARAMS.thrust_coefficient * speed**2
        data.ctrl[model.actuator(name).id] = thrust
        mujoco.mj_forward(model, data)
        rotation = np.empty(9)
        mujoco.mju_quat2Mat(rotation, quat)
        force_world = data.qfrc_actuator[0:3]
        torque_body = data.qfrc_actuator[3:6]
        np.testing.assert_allclose(force_world, rotation.reshape(3, 3) @ [0, 0, thrust], rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(torque_body, matrix[1:, k] * speed**2, rtol=1e-12, atol=1e-17)
        assert matrix[0, k] * speed**2 == pytest.approx(thrust, rel=1e-15)


def test_missing_model_file_names_the_path(tmp_path):
    path = tmp_path / "nope.xml"
    with pytest.raises(ModelLoadError, match="nope.xml"):
        load_model(path)


def test_malformed_model_file_names_the_path(tmp_path):
    path = tmp_path / "broken.xml"
    path.write_text("<mujoco><worldbody><body><geom typ='sphere'/></body></worldbody>")
    with pytest.raises(ModelLoadError, match="broken.xml"):
        load_model(path)


def test_packaged_model_path_exists():
    assert MODEL_PATH.is_file() and MODEL_PATH.name == "quadrotor.xml"
