"""The plant's faults and loads (sims.plant.faults) against analytic oracles, and bit-identity when they are off."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from models.params import QuadrotorParams
from models.state import State
from sims.config.tree import FlightConfig
from sims.plant.faults import ExternalWrench, Faults, Payload, RotorFault, WrenchShape
from sims.config.options import ConfigError, unflatten
from sims.plant import QuadrotorPlant
from models.loader import PAYLOAD_BODY

P = QuadrotorParams()
G = 9.81  # m/s^2, the MJCF's gravity
# Accelerations of a balanced vehicle come out of MuJoCo's mass-matrix solve: zero to rounding of
# forces ~0.5 N over masses ~0.05 kg and inertias ~2e-5 kg m^2, i.e. ~1e-13 m/s^2 and ~1e-10 rad/s^2.
LINEAR_TOL, ANGULAR_TOL = 1e-12, 1e-9


def _speeds_for(plant: QuadrotorPlant, controls) -> np.ndarray:
    result = plant.mixer.rotor_speeds(np.asarray(controls, dtype=float))
    assert not result.saturated.any()
    return result.rotor_speeds


def _hover_speeds(total_mass: float) -> tuple[float, ...]:
    return (math.sqrt(total_mass * G / 4.0 / P.thrust_coefficient),) * 4


# ------------------------------------------------------------------------------------------------ payload
def test_payload_hover_thrust_is_total_weight():
    m_p = 0.012
    plant = QuadrotorPlant(faults=Faults(payload=Payload(mass=m_p)))
    assert plant.model.body(PAYLOAD_BODY).mass[0] == m_p
    plant.reset(State.hover(0.0, 0.0, 1.0))
    plant.set_inputs(_hover_speeds(P.mass + m_p))
    linear, angular = plant.accelerations()
    np.testing.assert_allclose(linear, 0.0, atol=LINEAR_TOL)
    np.testing.assert_allclose(angular, 0.0, atol=ANGULAR_TOL)
    # The nominal hover thrust m g now falls short by m_p g: a = -m_p g / (m + m_p).
    plant.set_inputs(_hover_speeds(P.mass))
    linear, _ = plant.accelerations()
    assert linear[2] == pytest.approx(-m_p * G / (P.mass + m_p), rel=1e-12)


@pytest.mark.parametrize("offset", [(0.01, 0.0, 0.0), (0.0, -0.015, 0.0), (0.004, 0.007, -0.01)])
def test_com_offset_gives_the_weight_moment_at_hover(offset):
    m_p = 0.01
    r = np.array(offset)
    plant = QuadrotorPlant(faults=Faults(payload=Payload(mass=m_p, position=offset)))
    plant.reset(State.hover(0.0, 0.0, 1.0))
    weight_moment = np.cross(r, [0.0, 0.0, -m_p * G])  # r x (m_p g), about the body origin, body = world at hover
    # Gravity's generalised force at rest (the negative of qfrc_bias) is that moment.
    mujoco.mj_forward(plant.model, plant.data)
    np.testing.assert_allclose(-plant.data.qfrc_bias[3:6], weight_moment, rtol=1e-12, atol=1e-18)
    # Rotors that carry (m + m_p) g and cancel the moment hold the vehicle still ...
    speeds = _speeds_for(plant, (P.mass * G + m_p * G, *(-weight_moment)))
    plant.set_inputs(speeds)
    plant.set_inputs(speeds)  # again: the rotor speeds no longer change, so no -Jp Omega_dot yaw reaction
    linear, angular = plant.accelerations()
    np.testing.assert_allclose(linear, 0.0, atol=LINEAR_TOL)
    np.testing.assert_allclose(angular, 0.0, atol=ANGULAR_TOL)
    # ... and equal rotors do not: the vehicle starts to turn (about the axis of the roll/pitch moment).
    plant.set_inputs(_hover_speeds(P.mass + m_p))
    _, angular = plant.accelerations()
    if abs(weight_moment[0]) + abs(weight_moment[1]) > 0:
        assert np.dot(angular[:2], weight_moment[:2]) > 0.0


def test_payload_picked_up_at_its_time():
    m_p, pick = 0.01, 0.5
    nominal = QuadrotorPlant()
    plant = QuadrotorPlant(faults=Faults(payload=Payload(mass=m_p, pick_time=pick)))
    start = State.hover(0.0, 0.0, 1.0)
    for p in (nominal, plant):
        p.reset(start)
    hover = _hover_speeds(P.mass)
    for _ in range(50):  # 0 .. 0.5 s: no payload yet, the same vehicle bit for bit
        nominal.step(hover)
        plant.step(hover)
    np.testing.assert_array_equal(plant.state_vector(), nominal.state_vector())
    assert plant.model.body_subtreemass[0] == pytest.approx(P.mass, rel=1e-15)
    plant.set_inputs(_hover_speeds(P.mass + m_p))  # the period starting at 0.5 s: picked up
    assert plant.model.body_mass[plant.model.body(PAYLOAD_BODY).id] == m_p
    # mj_setConst recomputed the subtree mass (on a scratch MjData: the plant's state is untouched).
    assert plant.model.body_subtreemass[0] == pytest.approx(P.mass + m_p, rel=1e-15)
    np.testing.assert_array_equal(plant.state_vector(), nominal.state_vector())
    linear, angular = plant.accelerations()
    np.testing.assert_allclose(linear, 0.0, atol=LINEAR_TOL)
    np.testing.assert_allclose(angular, 0.0, atol=ANGULAR_TOL)
    plant.reset(start)  # a new flight starts without it
    assert plant.model.body_mass[plant.model.body(PAYLOAD_BODY).id] == 0.0


# ------------------------------------------------------------------------------------------------ rotors
@pytest.mark.parametrize("rotor", range(4))
@pytest.mark.parametrize("loss", [0.3, 1.0])
def test_rotor_at_efficiency_k_gives_k_times_its_eq7_wrench(rotor, loss):
    fault_time = 0.2
    losses = [0.0] * 4
    losses[rotor] = loss
    plant = QuadrotorPlant(faults=Faults(rotor=RotorFault(loss=tuple(losses), time=fault_time)))
    omega = 2500.0  # rad/s
    speeds = [0.0] * 4
    speeds[rotor] = omega
    wrench = plant.mixer.matrix @ (np.array(speeds) ** 2)  # Eq. 7: (U1, U2, U3, U4) of this rotor alone
    plant.reset(State.hover(0.0, 0.0, 1.0))
    for k in (1.0, 1.0 - loss):  # before the fault, then from the period that starts at its time
        plant.set_inputs(speeds)
        mujoco.mj_forward(plant.model, plant.data)
        generalised = plant.data.qfrc_actuator[0:6]
        np.testing.assert_allclose(generalised, k * np.array([0.0, 0.0, wrench[0], *wrench[1:]]),
                                   rtol=1e-12, atol=1e-15)
        while plant.time < fault_time - 1e-9:
            plant.step([0.0] * 4)


def test_rotor_fault_time_is_the_first_period_at_or_after_it():
    plant = QuadrotorPlant(faults=Faults(rotor=RotorFault(loss=(0.5, 0.0, 0.0, 0.0), time=0.055)))
    plant.reset(State.hover(0.0, 0.0, 1.0))
    gains = []
    for _ in range(8):
        plant.set_inputs(_hover_speeds(P.mass))
        gains.append(float(plant.model.actuator_gainprm[plant.model.actuator("rotor1").id, 0]))
        mujoco.mj_step(plant.model, plant.data)
    assert gains == [1.0] * 6 + [0.5] * 2  # periods start at 0, 0.01, ..., 0.05 (healthy), 0.06: faulty


# ------------------------------------------------------------------------------------------------ wrench
def test_step_force_and_torque_give_their_accelerations():
    force, torque = (0.02, -0.01, 0.03), (1e-5, -2e-5, 3e-5)
    plant = QuadrotorPlant(faults=Faults(wrench=ExternalWrench(force=force, torque=torque, start=0.1, stop=0.3)))
    plant.reset(State.hover(0.0, 0.0, 1.0))
    inertia = np.array([P.inertia_x, P.inertia_y, P.inertia_z])
    hover = _hover_speeds(P.mass)
    for k in range(40):
        plant.set_inputs(hover)
        linear, angular = plant.accelerations()
        on = 0.1 - 1e-9 <= k * 0.01 < 0.3 - 1e-9
        if k == 0:  # at rest: exactly F/m and I^-1 tau (no rates yet)
            np.testing.assert_allclose(linear, 0.0, atol=LINEAR_TOL)
        if on and k == 10:
            np.testing.assert_allclose(linear, np.array(force) / P.mass, rtol=1e-9)
            # Rates were zero until now, so Euler's equations reduce to I omega_dot = tau.
            np.testing.assert_allclose(angular, np.array(torque) / inertia, rtol=1e-9)
        mujoco.mj_step(plant.model, plant.data)
        if not on and k > 30:
            assert np.all(np.abs(plant.data.qfrc_applied[0:3]) < 1e-18)


def test_sine_force_is_taken_at_the_period_midpoint():
    amplitude, frequency, start = 0.02, 2.0, 0.05
    plant = QuadrotorPlant(faults=Faults(wrench=ExternalWrench(shape=WrenchShape.SINE, force=(amplitude, 0.0, 0.0),
                                                                start=start, frequency=frequency)))
    plant.reset(State.hover(0.0, 0.0, 1.0))
    hover = _hover_speeds(P.mass)
    for k in range(30):
        plant.set_inputs(hover)
        mid = k * 0.01 + 0.005
        expected = amplitude * math.sin(2 * math.pi * frequency * (mid - start)) if mid >= start else 0.0
        assert plant.data.qfrc_applied[0] == pytest.approx(expected, rel=1e-12, abs=1e-18)
        mujoco.mj_step(plant.model, plant.data)


# ---------------------------------------------------------------------------------------- off, identical
def test_faults_off_or_not_yet_due_fly_the_nominal_plant_bit_for_bit():
    rng = np.random.default_rng(3)
    commands = P.hover_rotor_speed * (1.0 + 0.05 * rng.standard_normal((60, 4)))
    late = Faults(rotor=RotorFault(loss=(1.0, 0.0, 0.0, 0.0), time=5.0),
                  wrench=ExternalWrench(force=(1.0, 0.0, 0.0), start=5.0))
    plants = [QuadrotorPlant(), QuadrotorPlant(faults=Faults()), QuadrotorPlant(faults=late)]
    for plant in plants:
        plant.reset(State.hover(0.0, 0.0, 1.0))
        for row in commands:
            plant.step(row, disturbance_torque=(1e-5, 0.0, 0.0))
    for plant in plants[1:]:
        np.testing.assert_array_equal(plant.state_vector(), plants[0].state_vector())


def test_faults_are_configuration_keys_with_checked_values():
    config = unflatten({"faults.payload.mass": 0.01, "faults.rotor.loss": "0.5,0,0,0",
                        "faults.wrench.shape": "sine"}, FlightConfig)
    assert config.faults.payload.mass == 0.01 and config.faults.rotor.efficiency == (0.5, 1.0, 1.0, 1.0)
    assert config.faults.wrench.shape is WrenchShape.SINE
    for bad in ({"faults.payload.mass": -0.01}, {"faults.rotor.loss": "1.5,0,0,0"},
                {"faults.wrench.start": 2.0, "faults.wrench.stop": 1.0}):
        with pytest.raises(ConfigError):
            unflatten(bad, FlightConfig)


# ------------------------------------------------------------------------------- the controller is not told
class Recorder:
    """A geometric controller that notes the parameters it was built with (a user controller)."""

    built_with: list = []

    def __init__(self, params, control_period):
        from acnfc.baselines import make_baseline

        Recorder.built_with.append(params)
        self._inner = make_baseline("geometric", params=params, control_period=control_period)
        self.name = "recorder"

    def reset(self):
        self._inner.reset()

    def step(self, t, state, reference):
        return self._inner.step(t, state, reference)


def test_controllers_fly_the_nominal_model_whatever_the_faults(monkeypatch):
    import importlib
    from pathlib import Path

    from sims.flight.run import run_flight

    # The class the flight loads by name (pytest may have imported this file under another module name, and
    # the repository root need not be on sys.path: put it there for "tests.test_plant_faults").
    monkeypatch.syspath_prepend(str(Path(__file__).resolve().parent.parent))
    recorder = importlib.import_module("tests.test_plant_faults").Recorder
    recorder.built_with.clear()
    settings = {"controller": "tests.test_plant_faults:Recorder", "trajectory": "hover", "duration": 1.0,
                "disturbance": "none"}
    nominal = run_flight(unflatten(settings, FlightConfig))
    loaded = run_flight(unflatten(settings | {"faults.payload.mass": 0.01, "faults.rotor.loss": "0.2,0,0,0"},
                                  FlightConfig))
    assert recorder.built_with == [QuadrotorParams(), QuadrotorParams()]
    assert nominal.state[-1, 2] == pytest.approx(nominal.state[0, 2], abs=1e-9)  # hovers still
    assert loaded.state[-1, 2] < loaded.state[0, 2] - 1e-3  # the plant is heavier: it sinks at first
    assert loaded.info["faults.payload.mass"] == 0.01
