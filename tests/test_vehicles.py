"""Vehicles as data: the files, the models built from them, each vehicle's physics, motor lag, bad files."""

from __future__ import annotations

import dataclasses
import math
import os
import re
from pathlib import Path

import mujoco
import numpy as np
import pytest

from models import MODEL_PATH, QuadrotorParams, State, mixing_matrix, signed_rotor_speed_sum, state_derivative
from models.vehicle import BUILTIN_VEHICLES, VehicleError, VehicleSpec, load_vehicle, vehicle_keys
from models.vehicle_model import ROTOR_NAMES, vehicle_spec
from sims.plant import PlantOptions, QuadrotorPlant

PAPER_FILE = Path(__file__).resolve().parents[1] / "models" / "vehicles" / "paper.toml"


def _plus_vehicle() -> VehicleSpec:
    """The paper's vehicle with its rotors on the body axes (layout +), arm 4 cm."""
    return dataclasses.replace(load_vehicle("paper"), name="paper-plus", layout="+")


def _explicit_vehicle() -> VehicleSpec:
    """An asymmetric frame: long front arms, rotors above the centre of mass, its own spin pattern."""
    return dataclasses.replace(
        load_vehicle("hummingbird"), name="asymmetric", layout="explicit", arm_length=None, motor_time_constant=0.0,
        rotor_positions=((0.2, 0.15, 0.03), (0.2, -0.15, 0.03), (-0.12, 0.16, 0.02), (-0.12, -0.16, 0.02)),
        rotor_spins=(1, -1, -1, 1))


VEHICLES = {**{name: (lambda name=name: load_vehicle(name)) for name in BUILTIN_VEHICLES},
            "paper-plus": _plus_vehicle, "asymmetric": _explicit_vehicle}


def instant(vehicle: VehicleSpec) -> VehicleSpec:
    """The vehicle with rotors that follow their command at once (the paper's rotor model)."""
    return dataclasses.replace(vehicle, motor_time_constant=0.0)


# ------------------------------------------------------------------------------------------ the files
def test_the_paper_file_is_table_1():
    assert load_vehicle("paper").params == QuadrotorParams()


def test_the_model_built_from_the_paper_file_equals_models_quadrotor_xml():
    built = vehicle_spec(load_vehicle("paper").params).compile()
    written = mujoco.MjModel.from_xml_path(str(MODEL_PATH))
    for kind, names in (("body", ["quadrotor"]), ("site", list(ROTOR_NAMES)), ("actuator", list(ROTOR_NAMES))):
        for name in names:
            a, b = getattr(built, kind)(name), getattr(written, kind)(name)
            assert a.id == b.id, (kind, name)
    for field in ("body_mass", "body_inertia", "body_ipos", "body_iquat", "body_subtreemass", "site_quat",
                  "actuator_gear", "actuator_ctrlrange", "actuator_ctrllimited", "actuator_trntype", "actuator_trnid",
                  "actuator_gainprm", "actuator_biasprm", "dof_invweight0", "jnt_type"):
        np.testing.assert_array_equal(getattr(built, field), getattr(written, field), err_msg=field)
    # The XML prints l = 0.02 sqrt(2) m with 15 significant digits (0.0282842712474619); the built model has the
    # double nearest 0.02 sqrt(2), one unit in the last place away.
    np.testing.assert_allclose(built.site_pos, written.site_pos, rtol=2e-16, atol=0.0)
    for option in ("timestep", "gravity", "integrator", "disableflags"):
        np.testing.assert_array_equal(getattr(built.opt, option), getattr(written.opt, option), err_msg=option)
    assert built.nu == written.nu == 4 and built.nv == written.nv == 6
    assert built.camera("track").mode == written.camera("track").mode  # sims.output.render films through it


def test_every_builtin_cites_a_source_for_every_value():
    cited = [f.name for f in vehicle_keys() if f.metadata["source"]]
    for name in BUILTIN_VEHICLES:
        vehicle = load_vehicle(name)
        given = {f.name for f in cited_fields(vehicle)}
        missing = [key for key in cited if key in given and not vehicle.source(key)]
        assert not missing, f"{name} cites no source for {missing}"
        estimated = [key for key in given if "ESTIMATED" in vehicle.source(key)]
        assert all(vehicle.source(key).split("ESTIMATED", 1)[1].strip(": ") for key in estimated)


def cited_fields(vehicle: VehicleSpec) -> list[dataclasses.Field]:
    return [f for f in vehicle_keys() if f.metadata["source"] and getattr(vehicle, f.name) is not None]


# ------------------------------------------------------------------------------------ each vehicle's model
@pytest.fixture(scope="module", params=list(VEHICLES))
def vehicle(request) -> VehicleSpec:
    return VEHICLES[request.param]()


def test_the_model_matches_its_file(vehicle):
    p = vehicle.params
    model = vehicle_spec(p).compile()
    body = model.body("quadrotor")
    assert body.mass[0] == p.mass
    np.testing.assert_array_equal(body.inertia, p.inertia)
    np.testing.assert_array_equal(body.ipos, np.zeros(3))
    assert model.body_subtreemass[body.id] == p.mass  # the visual geoms have no mass
    for name, position, spin in zip(ROTOR_NAMES, p.rotor_xyz, p.rotor_spin_signs):
        np.testing.assert_array_equal(model.site(name).pos, position)
        actuator = model.actuator(name)
        assert model.site(actuator.trnid[0]).name == name
        np.testing.assert_array_equal(actuator.gear, [0, 0, 1, 0, 0, -spin * p.drag_torque_coefficient
                                                      / p.thrust_coefficient])
        np.testing.assert_array_equal(actuator.ctrlrange, [0.0, p.thrust_max])


def test_each_rotor_alone_gives_the_mixers_wrench(vehicle):
    p = vehicle.params
    model = vehicle_spec(p).compile()
    data = mujoco.MjData(model)
    matrix = mixing_matrix(p)
    speed = 0.7 * p.rotor_speed_max
    for k, name in enumerate(ROTOR_NAMES):
        data.ctrl[:] = 0.0
        data.ctrl[model.actuator(name).id] = p.thrust_coefficient * speed**2
        mujoco.mj_forward(model, data)  # level, at the origin: body and world axes agree
        u = matrix[:, k] * speed**2  # this rotor's column of Eq. 7 (the vehicle's layout)
        np.testing.assert_allclose(data.qfrc_actuator[0:3], [0.0, 0.0, u[0]], rtol=1e-13, atol=1e-15 * u[0])
        scale = np.max(np.abs(u[1:]))
        np.testing.assert_allclose(data.qfrc_actuator[3:6], u[1:], rtol=1e-12, atol=1e-13 * scale)


def test_the_mixer_inverts_to_the_hover_speed(vehicle):
    p = vehicle.params
    from models import Mixer

    speeds, clipped = Mixer(p).clipped_rotor_speeds((p.hover_thrust, 0.0, 0.0, 0.0))
    if vehicle.layout == "explicit":  # an asymmetric frame hovers with unequal rotors: their wrench must be hover's
        np.testing.assert_allclose(mixing_matrix(p) @ np.square(speeds), [p.hover_thrust, 0, 0, 0],
                                   atol=1e-12 * p.hover_thrust)
    else:
        np.testing.assert_allclose(speeds, [p.hover_rotor_speed] * 4, rtol=1e-13)
    assert clipped == 0


def test_hover_at_the_computed_speed_holds_still(vehicle):
    plant = QuadrotorPlant(vehicle=vehicle)
    assert plant.params == vehicle.params
    for _ in range(round(2.0 / plant.control_period)):
        plant.step_controls((vehicle.params.hover_thrust, 0.0, 0.0, 0.0))
    state = plant.state
    assert plant.time == pytest.approx(2.0)
    # Rounding only: 2 s of hover thrust that cancels gravity to the last bit or two.
    assert np.max(np.abs(state.position)) < 1e-9
    assert np.max(np.abs(state.euler)) < 1e-9


def test_mujoco_agrees_with_the_analytic_model_from_random_states(vehicle):
    """The oracle of tests/test_plant_dynamics.py, on this vehicle's model, with its instant rotors."""
    vehicle = instant(vehicle)
    p = vehicle.params
    plant = QuadrotorPlant(vehicle=vehicle)
    rng = np.random.default_rng(11)
    worst = 0.0
    for _ in range(40):
        state = State.from_array(np.concatenate([rng.uniform(-5, 5, 3), rng.uniform(-8, 8, 3),
                                                 rng.uniform(-1.2, 1.2, 2), rng.uniform(-3, 3, 1),
                                                 rng.uniform(-15, 15, 3)]))
        previous = rng.uniform(0.0, p.rotor_speed_max, 4)
        speeds = rng.uniform(0.0, p.rotor_speed_max, 4)
        torque = rng.normal(scale=0.05 * p.mass * p.arm_moment * p.gravity, size=3)
        force = rng.normal(scale=0.5 * p.mass * p.gravity, size=3)
        plant.reset(state, rotor_speeds=previous)
        plant.set_inputs(speeds, disturbance_torque=torque, external_force=force)
        linear, angular = plant.accelerations()
        rate = (signed_rotor_speed_sum(speeds, p) - signed_rotor_speed_sum(previous, p)) / plant.control_period
        expected = state_derivative(state.as_array(), speeds, p, rotor_speed_sum_rate=rate, external_force=force,
                                    external_torque=torque)
        for got, want in ((linear, expected[3:6]), (angular, expected[9:12])):
            worst = max(worst, np.max(np.abs(got - want)) / np.max(np.abs(want)))
    # The same Newton-Euler equations in double precision on both sides: only rounding differs.
    assert worst < 1e-9


# -------------------------------------------------------------------------------------------- motor lag
def _lagged(tau: float, timestep: float, *, gyroscopic: bool = True) -> QuadrotorPlant:
    vehicle = dataclasses.replace(load_vehicle("paper"), name="paper-lagged", motor_time_constant=tau)
    return QuadrotorPlant(vehicle=vehicle, options=PlantOptions(timestep=timestep, drag=False, gyroscopic=gyroscopic))


def test_a_speed_step_follows_one_minus_exp_and_its_thrust_integrates_to_match():
    tau, p = 0.02, QuadrotorParams()
    plant = _lagged(tau, 0.0025)
    start = 0.6 * p.hover_rotor_speed
    command = 1.3 * p.hover_rotor_speed
    plant.reset(State.hover(), rotor_speeds=[start] * 4)
    for k in range(1, 21):
        plant.step([command] * 4)
        t = k * plant.control_period
        expected = command + (start - command) * math.exp(-t / tau)
        np.testing.assert_allclose(plant.rotor_speed_values, [expected] * 4, rtol=1e-14)
    # The climb rate is the integral of 4 b Omega(t)^2 / m - g: closed form against MuJoCo's RK4.
    t, s, c = plant.time, start, command
    integral = c * c * t + 2 * c * (s - c) * tau * (1 - math.exp(-t / tau)) + (s - c) ** 2 * tau / 2 * (
        1 - math.exp(-2 * t / tau))
    vz = 4 * p.thrust_coefficient * integral / p.mass - p.gravity * t
    # RK4 at a step of tau / 8 integrates the exponentials to ~(h / tau)^4 / 120 relative: ~3e-6 of each step's
    # change of vz, far less overall.
    assert plant.state.vz == pytest.approx(vz, rel=1e-7)


def test_the_yaw_reaction_is_minus_jp_times_the_lagged_rotor_acceleration_with_spin_signs():
    tau, p = 0.02, QuadrotorParams()
    plant = _lagged(tau, 0.01)
    rng = np.random.default_rng(5)
    for _ in range(10):
        before = rng.uniform(0.3, 0.9, 4) * p.rotor_speed_max
        command = rng.uniform(0.3, 0.9, 4) * p.rotor_speed_max
        rates = np.array([0.0, 0.0, rng.uniform(-3, 3)])  # p = q = 0: no Jp Omega p, q terms, no p q coupling
        plant.reset(State(0, 0, 0, 0, 0, 0, 0, 0, 0, *rates), rotor_speeds=before)
        plant.set_inputs(command)
        _, angular = plant.accelerations()  # at the period's start: the rotors are at ``before``
        rotor_acceleration = (command - before) / tau  # rad/s^2, of the first-order lag
        yaw_drag = mixing_matrix(p)[3] @ (before * before)  # U4 of the speeds the rotors have
        reaction = -p.rotor_inertia * float(np.dot(p.rotor_spin_signs, rotor_acceleration))
        assert angular[2] * p.inertia_z == pytest.approx(yaw_drag + reaction, rel=1e-12)
        assert abs(reaction) > 0.1 * abs(yaw_drag)  # the reaction is a real part of the yaw torque here


def test_tau_zero_is_todays_instant_plant_bit_for_bit():
    rng = np.random.default_rng(3)
    commands = rng.uniform(0.8, 1.2, (50, 4)) * QuadrotorParams().hover_rotor_speed
    lagless = dataclasses.replace(load_vehicle("crazyflie"), motor_time_constant=0.0)
    for plant, reference in ((QuadrotorPlant(vehicle=load_vehicle("paper")), QuadrotorPlant()),
                             (QuadrotorPlant(vehicle=lagless), None)):
        flown = []
        for command in commands:
            plant.step(command * (lagless.params.hover_rotor_speed / QuadrotorParams().hover_rotor_speed
                                  if reference is None else 1.0))
            flown.append(plant.state.as_array())
        if reference is not None:
            for command, state in zip(commands, flown):
                reference.step(command)
                np.testing.assert_array_equal(reference.state.as_array(), state)
        else:
            assert not plant._lagging and plant.timestep == 0.01


def test_a_short_time_constant_converges_to_the_instant_plant():
    p = QuadrotorParams()
    rng = np.random.default_rng(9)
    commands = p.hover_rotor_speed * (1.0 + 0.05 * rng.standard_normal((30, 4)))
    finals = {}
    # Without the gyroscopic terms: with them, the instant plant spreads each period's yaw reaction -Jp dOmega
    # uniformly over the period (its Omega_dot is a backward difference, sims/plant/plant.py), while a lag of
    # tau -> 0 delivers the same impulse at the period's start: equal impulses, timed apart by half a period.
    for tau in (0.0, 4e-4, 2e-4):
        plant = _lagged(tau, 1e-4, gyroscopic=False)
        for command in commands:
            plant.step(command)
        finals[tau] = plant.state.as_array()
    far, near = (np.max(np.abs(finals[tau] - finals[0.0])) for tau in (4e-4, 2e-4))
    # The lag delays each period's change by about tau: the difference is first order in tau.
    assert near < far and near == pytest.approx(far / 2, rel=0.1)


def test_a_vehicle_motor_faster_than_the_step_makes_the_plant_step_finer():
    plant = QuadrotorPlant(vehicle=load_vehicle("hummingbird"))  # tau = 5 ms, the step 10 ms
    assert plant.timestep == 0.005 and plant.substeps == 2 and plant.control_period == pytest.approx(0.01)


# --------------------------------------------------------------------------------------------- bad files
_GOOD = PAPER_FILE.read_text()


def _with(text: str, key: str, value: str | None) -> str:
    """The file ``text`` with ``key`` set to ``value`` (None: removed); its [sources] citation kept."""
    lines, in_sources = [], False
    for line in text.splitlines():
        in_sources = in_sources or line.strip() == "[sources]"
        if not in_sources and line.split("=")[0].strip() == key:
            if value is not None:
                lines.append(f"{key} = {value}")
            continue
        lines.append(line)
    return "\n".join(lines) + "\n"


BAD_FILES = {
    "missing key": (_with(_GOOD, "thrust_coefficient", None), "missing key thrust_coefficient"),
    "negative mass": (_with(_GOOD, "mass", "-0.04"), "mass must be positive"),
    "non-positive-definite inertia": (_with(_GOOD, "inertia", "[2e-5, -1e-6, 4e-5]"), "not positive definite"),
    "not a rigid body's inertia": (_with(_GOOD, "inertia", "[1e-5, 1e-5, 4e-5]"), "exceeds the sum"),
    "thrust below weight": (_with(_GOOD, "rotor_speed_max_rpm", "10000.0"), "cannot hover the vehicle"),
    "singular mixer": (_with(_with(_GOOD, "layout", '"explicit"'), "arm_length", None).replace(
        "[sources]", 'rotor_positions = [[0.03, 0.03, 0], [0.03, -0.03, 0], [-0.03, 0.03, 0], [-0.03, -0.03, 0]]\n'
        'rotor_spins = [1, 1, 1, 1]\n[sources]'), "mixer (Eq. 7) is singular"),
    "unknown key": (_GOOD.replace("[sources]", "masss = 1.0\n[sources]"), "unknown key 'masss' (did you mean mass?)"),
}


@pytest.mark.parametrize("case", list(BAD_FILES))
def test_a_bad_vehicle_file_is_one_clear_line_and_exit_2(case, tmp_path, capsys, monkeypatch):
    from sims.cli.fly import main

    text, message = BAD_FILES[case]
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(VehicleError, match=re.escape(message)):
        VehicleSpec.read(path)
    monkeypatch.chdir(tmp_path)
    before = sorted(os.listdir(tmp_path))
    with pytest.raises(SystemExit) as exit_info:
        main(["--vehicle", str(path), "--duration", "0.1", "--no-recording"])  # no recording writer to start
    err = capsys.readouterr().err
    assert exit_info.value.code == 2, err
    assert err.count("\n") == 1 and message in err and str(path) in err and "Traceback" not in err, err
    assert sorted(os.listdir(tmp_path)) == before


def test_an_unknown_vehicle_name_lists_the_builtins():
    with pytest.raises(VehicleError, match="unknown vehicle 'crazyfly' .did you mean crazyflie.*paper"):
        load_vehicle("crazyfly")



# ------------------------------------------------------------------------------ controllers from the vehicle
def _controllers() -> dict:
    from acnfc.critics import Critic
    from sims.config.tree import CONTROLLER_CHOICE, ACNFCController

    makers = {tag: make for tag, make in CONTROLLER_CHOICE.kinds.items()}
    makers["acnfc-pd"] = lambda: ACNFCController(critic=Critic.PD)
    return makers


@pytest.mark.parametrize("tag", list(_controllers()))
def test_every_controller_is_designed_from_the_vehicle_it_is_given(tag):
    """A vehicle k times heavier in every mass-like number (mass, inertias, Jp, b, d, drag areas) has the same
    accelerations for k times the controls (Eqs. 3-5, 7). A controller designed from the parameters it is given
    commands exactly k times as much; a constant of the paper's vehicle left in it (a gain in N m/rad, a thrust
    in N, a hover speed) would break the ratio."""
    from sims.trajectory import Circle

    k = 3.0
    a = load_vehicle("paper").params
    b = dataclasses.replace(a, mass=k * a.mass, inertia_x=k * a.inertia_x, inertia_y=k * a.inertia_y,
                            inertia_z=k * a.inertia_z, rotor_inertia=k * a.rotor_inertia,
                            thrust_coefficient=k * a.thrust_coefficient,
                            drag_torque_coefficient=k * a.drag_torque_coefficient,
                            area_x=k * a.area_x, area_y=k * a.area_y, area_z=k * a.area_z)
    make = _controllers()[tag]
    if tag.endswith("-tuned"):
        from acnfc.baselines import law_of
        from acnfc.baselines.designs import tuned_path

        if not tuned_path(law_of(tag)).is_file():  # a tuned design is a study's output: none committed yet
            pytest.skip(f"no {tuned_path(law_of(tag)).name} (python -m sims.tune --controller {law_of(tag)} writes it)")
    reference = Circle(radius=1.0)
    states = [State(0.3, -0.2, 0.1, 0.5, 0.2, -0.1, 0.05, -0.04, 0.1, 0.3, -0.2, 0.1),
              State(0.2, -0.1, 0.2, 0.4, 0.1, 0.0, 0.02, -0.03, 0.2, 0.1, -0.1, 0.2),
              State(0.1, 0.0, 0.2, 0.3, 0.1, 0.1, 0.01, -0.02, 0.25, 0.0, 0.0, 0.1)]
    if tag.startswith("acnfc"):
        # The ACNFC's design (the seed of its consequents, Table 3's PD gains times the vehicle's mass or inertia)
        # is the vehicle's; its learning is not: Table 7's rates move the consequents by amounts in the paper's
        # vehicle's units (N m per unit of critic signal for the torque outputs), the same on any vehicle, and
        # the model-error flights (sims.effects.realism.ModelMismatch) and the studies tuned on them rely on
        # that. So only the first command, before any learning has acted, scales.
        states = states[:1]
    commands = {}
    for name, params in (("a", a), ("b", b)):
        controller = make().build(params, 0.01)
        controller.reset()
        commands[name] = np.array([controller.step(i * 0.01, s, reference(i * 0.01)).controls
                                   for i, s in enumerate(states)])
    # Rounding only: the same operations on numbers k times as large.
    np.testing.assert_allclose(commands["b"], k * commands["a"], rtol=1e-9, atol=1e-12 * np.max(np.abs(commands["b"])))
    # the states ask for torques on every axis (each axis by some state: mpc-tuned's box constraint leaves a state's
    # roll and yaw torque at exactly 0, two rotor pairs at their bounds)
    assert np.all(np.abs(commands["a"][:, 1:]).max(axis=0) > 0)


# ------------------------------------------------------------------------ the yaw impulse of instant rotors
def yaw_impulse_ratio(p: QuadrotorParams, period: float) -> float:
    """Jp / (2 d Omega_hover T): the yaw impulse of the reaction -Jp dOmega over the drag torque's dU4 T, for a
    small change dU4 of the yaw command held for one period T at hover, with rotors that follow at once (linearised:
    dU4 = -2 d Omega_hover dOmega, dOmega the change of the signed rotor sum of Eq. 5)."""
    return p.rotor_inertia / (2.0 * p.drag_torque_coefficient * p.hover_rotor_speed * period)


def test_instant_rotors_add_jp_over_2_d_omega_t_periods_of_yaw_impulse_per_change_of_u4():
    """docs/vehicles.md: with instant rotor speeds, a step of U4 turns the vehicle, in its first period, 1 + 1.56
    times as much as U4 alone would (the paper's vehicle): the reaction of the step in rotor speed lands as one
    period's impulse. A yaw loop designed on U4 / Iz alone sees its gain 2.56 times larger at once."""
    p = QuadrotorParams()
    du4 = 1e-3 * p.hover_thrust * p.arm_moment  # small: the linearisation holds to ~1e-3
    turned = {}
    for gyroscopic in (False, True):
        plant = QuadrotorPlant(options=PlantOptions(drag=False, gyroscopic=gyroscopic))
        plant.step_controls((p.hover_thrust, 0.0, 0.0, du4))
        turned[gyroscopic] = plant.state.r
    assert turned[False] == pytest.approx(du4 * plant.control_period / p.inertia_z, rel=1e-9)
    ratio = yaw_impulse_ratio(p, plant.control_period)
    assert ratio == pytest.approx(1.556, abs=1e-3)
    assert turned[True] / turned[False] == pytest.approx(1.0 + ratio, rel=2e-3)
    # The next period, with U4 held, the rotors no longer change: the reaction is gone.
    plant.step_controls((p.hover_thrust, 0.0, 0.0, du4))
    assert plant.state.r - turned[True] == pytest.approx(turned[False], rel=2e-3)


def test_docs_vehicles_md_holds_the_generated_key_table():
    from models.vehicle import keys_markdown

    page = (Path(__file__).resolve().parents[1] / "docs" / "vehicles.md").read_text()
    assert keys_markdown() in page, "docs/vehicles.md's key table is stale: paste models.vehicle.keys_markdown()"


# ------------------------------------------------------------------------------------- every surface flies it
@pytest.mark.parametrize("flat", [
    {"vehicle": "hummingbird", "controller": "acnfc"},  # lag 5 ms: a 5 ms MuJoCo step, 2 per period
    {"vehicle": "crazyflie", "controller": "acnfc", "trajectory": "hover", "start_offset": (0.1, 0.0, 0.0)},
    # the fixed-gain baselines fly the compiled loop too, with the vehicle's model
    {"vehicle": "crazyflie", "controller": "pid"},
    {"vehicle": "hummingbird", "controller": "indi"},
])
def test_a_lagged_vehicle_flies_the_compiled_loop_bit_for_bit_as_the_interpreted_one(flat, monkeypatch):
    from sims.config.options import unflatten
    from sims.config.tree import FlightConfig
    from sims.flight import compiled as fastloop
    from sims.flight.run import run_flight

    config = unflatten({"trajectory": "circle", "duration": 1.0, **flat}, FlightConfig)
    planned = []
    original = fastloop.plan
    monkeypatch.setattr(fastloop, "plan", lambda *a, **k: planned.append(original(*a, **k)) or planned[-1])
    compiled = run_flight(config)
    assert planned[-1] is not None, "the compiled loop refused the vehicle's flight"
    monkeypatch.setenv(fastloop.ENV_INTERPRETED, "1")
    assert run_flight(config) == compiled


def test_the_gymnasium_environment_flies_the_vehicle_it_is_given():
    from sims.envs.gym import QuadrotorTrackingEnv

    env = QuadrotorTrackingEnv(vehicle="f450", duration=0.1)
    assert env.params == load_vehicle("f450").params and env.plant.params == env.params
    assert env.plant.model.body("quadrotor").mass[0] == 1.5 and env.plant._lagging
    env.reset(seed=0)
    _, _, terminated, _, _ = env.step(np.zeros(4, dtype=np.float32))
    assert not terminated
    with pytest.raises(ValueError, match="not both"):
        QuadrotorTrackingEnv(vehicle="f450", params=QuadrotorParams())
