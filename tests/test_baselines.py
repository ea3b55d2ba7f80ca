"""The baseline controllers (PID, geometric, MPC): contract, physics oracles for their design, and flights.

Flight tolerances are stated beside each check. They are bounds that a working controller meets by a wide
margin on this plant (measured values in the comments), not figures tuned to pass.
"""

import math

import numpy as np
import pytest
from scipy.linalg import solve_discrete_are

from acnfc.baselines import BASELINES, make_baseline
from acnfc.baselines.geometric import GeometricController, GeometricGains
from acnfc.baselines.linear_hover import (
    YawReactionCompensator,
    discrete_hover_model,
    discrete_pid_pole_placement,
    hover_model,
    yaw_reaction_ratio,
)
from acnfc.baselines.mpc import LinearMPC, MPCOptions, MPCWeights
from acnfc.baselines.pid import CascadedPID, PIDGains
from acnfc.interface import Controller
from models import QuadrotorParams, State, state_derivative
from sims.effects.disturbance import WhiteNoiseRollMoment
from sims.effects.plan import EffectPlan
from sims.flight.loop import fly
from sims.plant import QuadrotorPlant
from sims.flight.result import Outcome
from sims.trajectory import Reference, Spiral

PARAMS = QuadrotorParams()
T = 0.01


def hold_origin(t: float) -> Reference:
    return Reference((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))


@pytest.fixture(scope="module")
def plant() -> QuadrotorPlant:
    return QuadrotorPlant()


# ------------------------------------------------------------------------------------------ registry
#: The analytic baselines, held to exact hover and tight tracking bounds below; the learned "rl" baseline has
#: its own, looser contract tests in tests/test_rl.py.
ANALYTIC = ("pid", "geometric", "mpc", "l1", "indi")


def test_registry_names_and_types():
    assert BASELINES == ANALYTIC + ("rl",)
    for name in BASELINES:
        controller = make_baseline(name)
        assert isinstance(controller, Controller) and controller.name == name


def test_registry_refuses_unknown_name_with_one_line():
    message = r"unknown baseline controller 'lqr'; choose one of pid, geometric, mpc, l1, indi, rl"
    with pytest.raises(ValueError, match=message) as info:
        make_baseline("lqr")
    assert "\n" not in str(info.value)


@pytest.mark.parametrize("period", [0.0, -0.01, math.nan, math.inf])
def test_registry_refuses_bad_control_period(period):
    with pytest.raises(ValueError, match="control_period must be a positive number of seconds"):
        make_baseline("pid", control_period=period)


def test_bad_gain_and_option_values_are_refused():
    with pytest.raises(ValueError, match="horizon"):
        MPCOptions(horizon=0)
    with pytest.raises(ValueError, match="velocity"):
        MPCWeights(velocity=-1.0)
    with pytest.raises(ValueError, match="max_tilt"):
        GeometricController(max_tilt=2.0)
    with pytest.raises(ValueError, match="attitude_pole_times_period"):
        PIDGains.derive(PARAMS, T, attitude_pole_times_period=3.0)
    with pytest.raises(ValueError, match="position"):
        GeometricGains(position=0.0, velocity=1.0, attitude=1.0, rate=1.0)


# ---------------------------------------------------------------------- design oracles: the models
def test_hover_model_is_the_jacobian_of_the_analytic_model():
    """A and B equal central differences of Eqs. 3-6 (models.analytic) at hover; B in rotor thrusts."""
    model = hover_model(PARAMS)
    hover = np.zeros(12)
    speeds = np.full(4, PARAMS.hover_rotor_speed)
    np.testing.assert_allclose(state_derivative(hover, speeds, PARAMS), 0.0, atol=1e-12)
    a = np.zeros((12, 12))
    for j in range(12):
        step = np.zeros(12)
        step[j] = 1e-6
        a[:, j] = (state_derivative(hover + step, speeds, PARAMS)
                   - state_derivative(hover - step, speeds, PARAMS)) / 2e-6
    b = np.zeros((12, 4))
    thrust = PARAMS.hover_thrust / 4.0
    for i in range(4):
        up, down = np.full(4, thrust), np.full(4, thrust)
        up[i] += 1e-6
        down[i] -= 1e-6
        b[:, i] = (state_derivative(hover, np.sqrt(up / PARAMS.thrust_coefficient), PARAMS)
                   - state_derivative(hover, np.sqrt(down / PARAMS.thrust_coefficient), PARAMS)) / 2e-6
    # Central differences of a smooth function: error ~ h^2 * third derivative, far below 1e-6 relative.
    np.testing.assert_allclose(model.a, a, atol=1e-6)
    np.testing.assert_allclose(model.b, b, rtol=1e-6, atol=1e-6)


def test_discrete_hover_model_predicts_the_mujoco_plant():
    """Small thrust changes from hover: the 13-state model matches MuJoCo to second order in the inputs.

    Inputs of 1 % of the hover thrust over 10 periods; the neglected terms (sin/cos, the sqrt of the
    rotor speed, drag, gyroscopic coupling) are quadratic, so the mismatch must be a small fraction of
    the response itself.
    """
    ad, bd = discrete_hover_model(PARAMS, T)
    plant = QuadrotorPlant()
    plant.reset()
    rng = np.random.default_rng(7)
    x = np.zeros(13)
    thrust = PARAMS.hover_thrust / 4.0
    for _ in range(10):
        du = 0.01 * thrust * rng.standard_normal(4)
        plant.step(np.sqrt((thrust + du) / PARAMS.thrust_coefficient))
        x = ad @ x + bd @ du
    measured = plant.state_vector()
    scale = np.abs(x[:12]).max()
    assert scale > 1e-3  # the inputs did something
    assert np.abs(measured - x[:12]).max() < 0.02 * scale


def test_yaw_reaction_is_what_the_plant_does_and_is_compensated():
    """The plant's yaw response to a U4 step is (1 + c) then 1 times Eq. 7 (c = Jp / (2 d Omega T))."""
    c = yaw_reaction_ratio(PARAMS, T)
    assert c == pytest.approx(1.5557, rel=1e-4)
    plant = QuadrotorPlant()
    u4 = 1e-4
    plant.step_controls([PARAMS.hover_thrust, 0.0, 0.0, u4])
    first = plant.state.r / (T * u4 / PARAMS.inertia_z)
    # c is the reaction linearised at the hover speed; U4 = 1e-4 N m moves the rotors by ~1 %, hence 1e-4.
    assert first == pytest.approx(1.0 + c, rel=1e-4)
    # With the compensator, every period gets the asked-for yaw moment.
    plant.reset()
    compensator = YawReactionCompensator(PARAMS, T)
    rates = []
    for _ in range(3):
        plant.step_controls([PARAMS.hover_thrust, 0.0, 0.0, compensator.u4(u4)])
        rates.append(plant.state.r)
    np.testing.assert_allclose(np.diff([0.0] + rates), T * u4 / PARAMS.inertia_z, rtol=1e-3)


def test_pid_pole_placement_puts_the_triple_pole_where_asked():
    """The sampled double integrator with the derived PID has characteristic polynomial (z - e^{-wT})^3."""
    for gain, pole in ((1.0, 6.0), (1.0 / PARAMS.inertia_x, 30.0)):
        kp, ki, kd = discrete_pid_pole_placement(gain, pole, T)
        a = np.array([[1.0, T, 0.0], [0.0, 1.0, 0.0], [-T, 0.0, 1.0]])
        b = np.array([[0.5 * T * T * gain], [T * gain], [0.0]])
        closed = a - b @ np.array([[kp, kd, -ki]])
        np.testing.assert_allclose(np.poly(closed), np.poly([math.exp(-pole * T)] * 3), atol=1e-10)


def test_pid_gains_follow_the_stated_rule():
    gains = PIDGains.derive(PARAMS, T)
    assert gains.attitude_pole == pytest.approx(30.0) and gains.position_pole == pytest.approx(6.0)
    # Continuous-time limit of the triple pole: kp ~ 3 w^2 / g, ki ~ w^3 / g, kd ~ 3 w / g (within 10 %).
    w = gains.position_pole
    assert gains.x.kp == pytest.approx(3 * w * w, rel=0.1)
    assert gains.x.kd == pytest.approx(3 * w, rel=0.1)


def test_published_geometric_gains_scaled_are_unstable_and_pole_placement_is_exact():
    """Why the geometric controller does not use Lee et al.'s gains: the hover linearisation fails Routh."""
    paper = GeometricGains.scaled_from_paper(PARAMS)
    assert paper.position / PARAMS.mass == pytest.approx(16.0)
    assert paper.attitude / PARAMS.inertia_x == pytest.approx(8.81 / 0.0820)
    roots = np.roots(paper.roll_characteristic_polynomial(PARAMS))
    assert roots.real.max() > 0.0
    placed = GeometricGains.pole_placement(PARAMS, T)
    roots = np.sort_complex(np.roots(placed.roll_characteristic_polynomial(PARAMS)))
    zeta = math.sqrt(0.5)
    wanted = []
    for w in (6.0, 30.0):
        wanted += [complex(-zeta * w, s * w * math.sqrt(1 - zeta * zeta)) for s in (1, -1)]
    np.testing.assert_allclose(roots, np.sort_complex(np.array(wanted)), rtol=1e-9)


def test_published_geometric_gains_scaled_do_not_settle_a_roll_offset(plant):
    """Flown, the paper's gains (scaled) keep a 0.3 rad roll offset swinging: still > 0.2 rad after 2 s."""
    controller = GeometricController(gains=GeometricGains.scaled_from_paper(PARAMS))
    start = State(0, 0, 0, 0, 0, 0, 0.3, 0, 0, 0, 0, 0)
    result = fly(plant, controller, hold_origin, duration=3.0, initial_state=start)
    assert np.abs(result.state[200:, 6]).max() > 0.2  # measured 0.26; the default gains: < 1e-3


def test_unconstrained_mpc_is_the_lqr():
    """With no constraint active, the MPC with the DARE terminal cost applies exactly the LQR gain."""
    # The delay-free, lag-free model (the default predicts through 2 periods of commands in transit and a
    # 30 ms rotor lag).
    mpc = LinearMPC(PARAMS, control_period=T, options=MPCOptions(delay=0, rotor_lag=0.0))
    ad, bd = discrete_hover_model(PARAMS, T)
    q, r = MPCWeights().matrices(PARAMS)
    p = solve_discrete_are(ad, bd, q, r)
    k = np.linalg.solve(r + bd.T @ p @ bd, bd.T @ p @ ad)
    # psi = 0, so the MPC's heading frame is the world frame and x0 is the state itself.
    state = State(0.01, -0.02, 0.005, 0.0, 0.01, 0.0, 0.01, -0.005, 0.0, 0.0, 0.01, 0.02)
    command = mpc.step(0.0, state, hold_origin(0.0))
    assert mpc.last_tilt_slack == 0.0
    trim = PARAMS.hover_thrust / 4.0 / (math.cos(state.phi) * math.cos(state.theta))
    x0 = np.append(state.as_array(), 0.0)
    expected_thrusts = trim - k @ x0
    controls_expected = hover_model(PARAMS).thrust_to_controls @ expected_thrusts
    np.testing.assert_allclose(command.controls, controls_expected, rtol=1e-8, atol=1e-12)


# -------------------------------------------------------------------------------- flights (contract)
@pytest.mark.parametrize("name", ANALYTIC)
def test_holds_hover_exactly(name, plant):
    """At hover with the reference at hover every controller commands exactly m g and nothing moves."""
    result = fly(plant, make_baseline(name), hold_origin, duration=2.0)
    assert result.outcome is Outcome.COMPLETED
    assert np.abs(result.state).max() < 1e-9  # measured 0.0
    np.testing.assert_allclose(result.controls[:, 0], PARAMS.hover_thrust, rtol=1e-12)


def instant_loop_design(name: str) -> Controller:
    """The baseline designed for a loop without delay (the defaults before the delay-margin designs of docs/robust.md):
    the speed bounds below were stated for these; the delay designs trade that speed for 45 deg of phase
    margin at 2 periods (tests/test_robust_design.py)."""
    if name == "pid":
        return CascadedPID(PARAMS, control_period=T, gains=PIDGains.derive(PARAMS, T))
    if name == "geometric":
        return GeometricController(PARAMS, control_period=T, gains=GeometricGains.pole_placement(PARAMS, T))
    return LinearMPC(PARAMS, control_period=T, weights=MPCWeights(thrust=None),
                     options=MPCOptions(delay=0, rotor_lag=0.0))


@pytest.mark.parametrize("name", ANALYTIC)
def test_recovers_from_a_roll_offset(name, plant):
    """0.3 rad of roll at rest: level again within 1 s, back on the spot within 1.5 s."""
    start = State(0, 0, 0, 0, 0, 0, 0.3, 0, 0, 0, 0, 0)
    result = fly(plant, instant_loop_design(name), hold_origin, duration=2.0, initial_state=start)
    assert result.outcome is Outcome.COMPLETED
    roll = np.abs(result.state[:, 6])
    assert roll.max() <= 0.3 + 1e-9  # no overshoot beyond the offset
    assert roll[100:].max() < 0.01  # rad after 1 s; measured 0.001-0.003
    error = np.linalg.norm(result.position_error, axis=1)
    assert error.max() < 0.05  # m; measured 0.005-0.02
    assert error[150:].max() < 1e-3  # m after 1.5 s; measured 3e-5


@pytest.mark.parametrize("name", ANALYTIC)
def test_flies_a_short_spiral_with_bounded_error(name, plant):
    """5 s of Eq. 20 from rest at the origin: the 5.1 m/s initial deficit is made up, then tracked closely."""
    result = fly(plant, instant_loop_design(name), Spiral(), duration=5.0)
    assert result.outcome is Outcome.COMPLETED
    error = np.linalg.norm(result.position_error, axis=1)
    assert error.max() < 1.5  # m, the catch-up; measured 1.03-1.17
    assert error[400:].max() < 0.05  # m over the last second; measured 0.007-0.016


@pytest.mark.parametrize("name", ANALYTIC)
def test_reset_and_same_seed_give_bit_identical_flights(name, plant):
    controller = make_baseline(name)
    torques = WhiteNoiseRollMoment().samples(150, np.random.default_rng(0))
    first = fly(plant, controller, Spiral(), duration=1.5, inputs=EffectPlan(disturbance_torque=torques))
    again = fly(plant, controller, Spiral(), duration=1.5, inputs=EffectPlan(disturbance_torque=torques))  # fly() resets it
    fresh = fly(plant, make_baseline(name), Spiral(), duration=1.5,
                inputs=EffectPlan(disturbance_torque=WhiteNoiseRollMoment().samples(150, np.random.default_rng(0))))
    for other in (again, fresh):
        np.testing.assert_array_equal(first.state, other.state)
        np.testing.assert_array_equal(first.controls, other.controls)


def test_mpc_never_makes_the_plant_clip(plant):
    """The rotor box is a constraint of the QP: the spiral's saturating first second is flown unclipped."""
    mpc = make_baseline("mpc")
    result = fly(plant, mpc, Spiral(), duration=1.0)
    assert result.outcome is Outcome.COMPLETED
    assert result.rotors_saturated.sum() == 0
    at_limit = np.isclose(result.rotor_speeds, PARAMS.rotor_speed_max, rtol=1e-6) | (result.rotor_speeds < 1e-3)
    assert at_limit.any()  # the constraint was active: this is not a vacuous check


def test_controllers_do_not_import_mujoco_or_sims():
    """Controllers know nothing of MuJoCo or the simulator (one-way dependency)."""
    import ast
    import pathlib

    folder = pathlib.Path(__file__).resolve().parents[1] / "acnfc" / "baselines"
    for path in folder.glob("*.py"):
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            names = []
            if isinstance(node, ast.Import):
                names = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module:
                names = [node.module]
            for name in names:
                assert not name.startswith(("mujoco", "dm_control", "sims")), f"{path.name} imports {name}"


def test_mpc_design_is_shared_read_only_and_flies_as_a_fresh_one():
    """LinearMPC's offline matrices are built once per (vehicle, period, weights, options) and shared
    read-only; a second controller of the same design flies bit for bit like the first, and one of
    another vehicle gets its own design."""
    from acnfc.baselines.mpc import LinearMPC
    from models.state import State
    from sims.trajectory import Reference

    first, second = LinearMPC(), LinearMPC()
    assert second._objective is first._objective and not first._objective.flags.writeable
    heavy = LinearMPC(QuadrotorParams(mass=0.05))
    assert heavy._objective is not first._objective and not np.array_equal(heavy._gain_state, first._gain_state)
    reference = Reference((0.5, -0.2, 1.0), (0.1, 0.0, 0.0), (0.0, 0.0, 0.0))
    start = State(0.0, 0.0, 0.9, 0.0, 0.0, 0.0, 0.05, -0.02, 0.0, 0.0, 0.0, 0.0)
    for _ in range(3):  # the shared design survives each controller's steps unchanged
        a, b = first.step(0.0, start, reference), second.step(0.0, start, reference)
        assert a.controls == b.controls


@pytest.mark.parametrize("options", [MPCOptions(), MPCOptions(delay=0, rotor_lag=0.0), MPCOptions(delay=3, horizon=5),
                                     MPCOptions(delay=30, horizon=4, rotor_lag=0.01)])
def test_mpc_stacked_map_is_the_delay_line_and_the_extrapolated_reference(options):
    """``step``'s one matrix-vector product gives the QP data of the condensed form written out (module
    docstring): x_d from the delay line run period by period, X_ref and U_ref from the reference's derivatives
    row by row, f = G_x x_d - G_r X_ref - G_u U_ref, the free tilt S_tilt x_d and x_1's attitude; random z."""
    mpc = LinearMPC(PARAMS, control_period=T, options=options)
    rng = np.random.default_rng(3)
    nx, n, d, g = mpc._n_model, options.horizon, options.delay, PARAMS.gravity
    ad, bd = mpc._ad, mpc._bd
    for _ in range(5):
        x0, transit = rng.normal(size=nx), rng.normal(0.03, 0.01, size=(d, 4))
        trim = 0.06 + 0.01 * rng.random()
        hv, ha, yaw_rate = rng.normal(size=3), rng.normal(size=3), rng.normal()
        x_d = x0.copy()
        for u in transit:  # oldest first: the rotors fly it next
            x_d = ad @ x_d + bd @ (u - trim)
        x_ref = np.zeros((n, nx))
        for k in range(n):
            tau = T * (k + 1 + d)
            x_ref[k, 0:3], x_ref[k, 3:6] = hv * tau + 0.5 * ha * tau**2, hv + ha * tau
            x_ref[k, 6], x_ref[k, 7] = -ha[1] / g, ha[0] / g
            x_ref[k, 8], x_ref[k, 11] = yaw_rate * tau, yaw_rate
        u_ref = np.full(n * 4, 0.25 * PARAMS.mass * ha[2])
        f = mpc._gain_state @ x_d - mpc._gain_reference @ x_ref.ravel() - mpc._gain_input_reference @ u_ref
        u0 = rng.normal(0.06, 0.01, size=4)
        x1 = ad @ x_d + bd @ (u0 - trim)
        z = np.concatenate([x0, transit.ravel(), [trim], hv, ha, [yaw_rate]])
        data = mpc._stacked @ z
        n_f, n_tilt = mpc._n_var - 1, mpc._n_tilt
        scale = 1.0 + np.abs(f).max()
        np.testing.assert_allclose(data[:n_f], f, rtol=1e-9, atol=1e-9 * scale)  # sums in another order
        np.testing.assert_allclose(data[n_f:n_f + n_tilt], mpc._tilt_state @ x_d, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(data[n_f + n_tilt:] + mpc._bd_attitude @ u0, x1[6:9], rtol=1e-9, atol=1e-12)
