"""QuadrotorPlant's small contracts one by one: arguments, limits and messages, clip counts, wind and lag
inputs, the forces it writes (found by mutation testing of sims/plant/)."""

from __future__ import annotations

import dataclasses
import logging

import mujoco
import numpy as np
import pytest

from models import QuadrotorParams, State
from sims.plant.faults import ExternalWrench, Faults, Payload
from sims.plant import PlantOptions, QuadrotorPlant, plant as plant_module
from models.loader import MODEL_PATH, PAYLOAD_BODY, ModelLoadError
from sims.plant.physics import QuadrotorPhysics

PARAMS = QuadrotorParams()
HOVER = PARAMS.hover_rotor_speed
TOP = PARAMS.rotor_speed_max


def test_the_bad_acceleration_filter_is_added_to_absl_once(monkeypatch):
    logger = logging.getLogger("absl")
    monkeypatch.setattr(logger, "filters", [])
    QuadrotorPlant()
    QuadrotorPlant()
    assert [type(f) for f in logger.filters] == [plant_module._BadQaccFilter]


def test_the_parameters_given_are_the_ones_flown():
    heavy = dataclasses.replace(PARAMS, thrust_coefficient=2.0 * PARAMS.thrust_coefficient)
    plant = QuadrotorPlant(params=heavy)
    assert plant.params is heavy and plant.mixer.params is heavy
    plant.step([HOVER] * 4)
    np.testing.assert_allclose(plant.physics.rotor_thrusts(), 2.0 * PARAMS.thrust_coefficient * HOVER**2, rtol=1e-15)


def test_faults_of_the_wrong_type_are_refused_naming_them():
    with pytest.raises(ValueError, match=r"^faults must be a sims.plant.faults.Faults, got 'payload'$"):
        QuadrotorPlant(faults="payload")


def test_a_payload_plant_compiles_the_model_it_was_given(tmp_path):
    spec = mujoco.MjSpec.from_file(str(MODEL_PATH))
    spec.option.timestep = 0.005
    path = tmp_path / "fine.xml"
    path.write_text(spec.to_xml())
    plant = QuadrotorPlant(path, faults=Faults(payload=Payload(mass=0.01)))
    assert plant.timestep == 0.005 and plant.substeps == 2
    assert plant.model.body(PAYLOAD_BODY).mass[0] == 0.01


def test_a_thousand_substeps_are_allowed_and_more_are_refused_with_the_smallest_timestep():
    assert QuadrotorPlant(options=PlantOptions(timestep=1e-5)).substeps == 1000
    with pytest.raises(ValueError, match=r"^timestep 1e-06 s makes 10000 MuJoCo steps per 0.01 s control period, "
                                         r"more than 1000 \(a 40 s flight would take hours\); use a timestep of at "
                                         r"least 1e-05 s$"):
        QuadrotorPlant(options=PlantOptions(timestep=1e-6))


def test_reset_sets_the_rotor_speeds_it_is_given():
    plant = QuadrotorPlant()
    plant.reset(rotor_speeds=[500.0, 510.0, 520.0, 530.0])
    assert plant.rotor_speed_values == (500.0, 510.0, 520.0, 530.0)
    np.testing.assert_allclose(plant.physics.rotor_thrusts(),
                               PARAMS.thrust_coefficient * np.array([500.0, 510.0, 520.0, 530.0]) ** 2, rtol=1e-15)


@pytest.mark.parametrize("lag", [None, 0.03])
def test_speeds_at_zero_small_and_exactly_omega_max_are_not_clipped(lag):
    plant = QuadrotorPlant(options=PlantOptions(rotor_time_constant=lag))
    assert plant.step([0.0, 0.5, TOP, HOVER]) == 0 and plant.saturation_count == 0
    # with one rotor clipped the others keep their speeds: 0.5 rad/s stays 0.5
    assert plant.step([0.5, 0.0, TOP * 1.5, HOVER]) == 1 and plant.saturation_count == 1
    if lag is None:
        assert plant.rotor_speed_values == (0.5, 0.0, TOP, HOVER)
    else:
        assert plant._lag_command == (0.5, 0.0, TOP, HOVER)
    assert plant.step([-1.0, -2.0, 1e9, TOP]) == 3 and plant.saturation_count == 4


def test_step_controls_returns_the_count_of_rotors_it_clipped():
    plant = QuadrotorPlant()
    assert plant.step_controls((10.0, 0.0, 0.0, 0.0)) == 4 and plant.saturation_count == 4
    assert plant.step_controls((PARAMS.hover_thrust, 0.0, 0.0, 0.0)) == 0 and plant.saturation_count == 4


def test_a_wrong_number_of_input_values_is_refused_naming_them():
    plant = QuadrotorPlant()
    with pytest.raises(ValueError, match=r"^disturbance torque needs 3 values, got 2$"):
        plant.step([HOVER] * 4, disturbance_torque=(0.0, 0.0))
    with pytest.raises(ValueError, match=r"^wind velocity must be finite, got \[0.0, nan, 0.0\]$"):
        plant.step([HOVER] * 4, wind_velocity=(0.0, float("nan"), 0.0))


@pytest.mark.parametrize("wind", [(1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0), (0.0, 0.0, -1e-3)])
def test_wind_without_drag_is_refused_in_any_direction(wind):
    plant = QuadrotorPlant(options=PlantOptions(drag=False))
    with pytest.raises(ValueError, match=r"^wind acts through Eq. 4 drag, which PlantOptions\(drag=False\) "
                                         r"switched off$"):
        plant.step([HOVER] * 4, wind_velocity=wind)
    assert plant.step([HOVER] * 4, wind_velocity=(0.0, 0.0, 0.0)) == 0


@pytest.mark.parametrize("wind", [(1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0), (1.0, -2.0, 3.0)])
def test_still_air_after_wind_is_still_air(wind):
    """Wind given and then none: Eq. 4 drag acts on the velocity alone again (-k v|v| / m, hover thrust = m g)."""
    state = State(0.0, 0.0, 1.0, 2.0, -1.0, 0.5, 0, 0, 0, 0, 0, 0)
    plant = QuadrotorPlant(options=PlantOptions(gyroscopic=False))
    plant.reset(state)
    plant.set_inputs([HOVER] * 4, wind_velocity=wind)
    windy, _ = plant.accelerations()
    plant.set_inputs([HOVER] * 4)
    calm, _ = plant.accelerations()
    v = np.array([2.0, -1.0, 0.5])
    np.testing.assert_allclose(calm, -np.array(PARAMS.drag_gains) * v * np.abs(v) / PARAMS.mass, rtol=1e-9)
    airspeed = v - np.array(wind)
    np.testing.assert_allclose(windy, -np.array(PARAMS.drag_gains) * airspeed * np.abs(airspeed) / PARAMS.mass,
                               rtol=1e-9, atol=1e-12)


def test_calm_wind_given_explicitly_lets_the_compiled_loop_take_over():
    plant = QuadrotorPlant()
    plant.step([HOVER] * 4, wind_velocity=(1.0, 0.0, 0.0))
    assert plant.native_stepping() is None  # wind not calm now
    plant.step([HOVER] * 4, wind_velocity=(0.0, 0.0, 0.0))
    assert plant.native_stepping() is not None


def test_with_rotor_lag_the_inputs_written_are_where_the_rotors_are_and_the_wrench():
    plant = QuadrotorPlant(options=PlantOptions(rotor_time_constant=0.03))
    start = (500.0, 510.0, 520.0, 530.0)
    plant.reset(rotor_speeds=start)
    force, torque = (0.01, -0.02, 0.03), (1e-5, -2e-5, 3e-5)
    assert plant.set_inputs([HOVER] * 4, external_force=force, disturbance_torque=torque) == 0
    # the rotors are still at their start speeds: b Omega^2 now, the callback lags them inside the period
    np.testing.assert_allclose(plant.physics.rotor_thrusts(), PARAMS.thrust_coefficient * np.array(start) ** 2,
                               rtol=1e-15)
    np.testing.assert_array_equal(plant.data.qfrc_applied[0:6], [*force, *torque])
    assert plant.step([-5.0, HOVER, HOVER, 1e6]) == 2


def test_without_lag_the_wrench_written_is_the_force_and_the_torque():
    plant = QuadrotorPlant(options=PlantOptions(gyroscopic=False))
    force, torque = (0.01, -0.02, 0.03), (1e-5, -2e-5, 3e-5)
    plant.set_inputs([HOVER] * 4, external_force=force, disturbance_torque=torque)
    np.testing.assert_array_equal(plant.data.qfrc_applied[0:6], [*force, *torque])


def test_a_wrench_fault_adds_to_the_force_and_torque_given():
    wrench = ExternalWrench(force=(0.1, 0.2, 0.3), torque=(1e-4, 2e-4, 3e-4))
    plant = QuadrotorPlant(options=PlantOptions(gyroscopic=False), faults=Faults(wrench=wrench))
    force, torque = (0.01, -0.02, 0.04), (1e-5, -2e-5, 4e-5)
    plant.set_inputs([HOVER] * 4, external_force=force, disturbance_torque=torque)
    np.testing.assert_allclose(plant.data.qfrc_applied[0:6], [0.11, 0.18, 0.34, 1.1e-4, 1.8e-4, 3.4e-4], rtol=1e-12)


def test_a_payload_picked_up_at_zero_is_carried_from_the_start():
    plant = QuadrotorPlant(faults=Faults(payload=Payload(mass=0.01, pick_time=0.0)))
    assert plant.model.body(PAYLOAD_BODY).mass[0] == 0.01  # after the reset, before any step


def test_a_model_without_the_quadrotor_body_is_refused_naming_it(tmp_path):
    spec = mujoco.MjSpec.from_file(str(MODEL_PATH))
    spec.body("quadrotor").name = "frame"
    path = tmp_path / "renamed.xml"
    path.write_text(spec.to_xml())
    with pytest.raises(ModelLoadError, match=rf"^quadrotor model {path} lacks body 'quadrotor'$"):
        QuadrotorPhysics.load(path)


def test_the_rotor_sites_are_where_the_model_puts_them():
    plant = QuadrotorPlant()
    plant.reset(State.hover(1.0, -2.0, 3.0))
    expected = [np.array([1.0, -2.0, 3.0]) + plant.model.site(f"rotor{i}").pos for i in range(1, 5)]
    np.testing.assert_allclose(plant.physics.rotor_site_positions(), expected, atol=1e-15)


def test_a_bad_state_is_reported_once_the_next_sane_period_flies(caplog):
    """The warning MuJoCo counted for one bad period is reported once: the next sane period flies."""
    from sims.plant import PlantDivergedError

    plant = QuadrotorPlant()
    with caplog.at_level(logging.DEBUG):
        with pytest.raises(PlantDivergedError, match=r"at t = 0.010 s \(in the period from 0.000 s\)"):
            plant.step([HOVER] * 4, wind_velocity=(1e12, 0.0, 0.0))
        assert plant.step([HOVER] * 4) == 0
    assert np.all(np.isfinite(plant.state_vector()))


def test_a_payload_of_no_mass_with_a_pick_time_leaves_the_vehicle_as_it_is():
    """Beside an active rotor fault, an empty payload's pick time must not switch any body's mass."""
    from sims.plant.faults import RotorFault

    nominal = QuadrotorPlant()
    plant = QuadrotorPlant(faults=Faults(payload=Payload(mass=0.0, pick_time=0.02),
                                         rotor=RotorFault(loss=(0.5, 0.0, 0.0, 0.0))))
    for _ in range(3):
        plant.step([HOVER] * 4)
        np.testing.assert_array_equal(plant.model.body_mass, nominal.model.body_mass)
