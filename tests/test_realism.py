"""Realism options: rotor lag and wind in the plant, sensor noise, delay and model error in the loop, Dryden gusts.

Every option is off by default, and off means bit-identical to the paper's plant and loop.
"""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from acnfc.cascade import ACNFCCascade, CascadeOptions
from acnfc.critics import Critic
from acnfc.interface import Command
from models import QuadrotorParams, State, signed_rotor_speed_sum, state_derivative
from models.analytic import air_drag
from sims.config.tree import FlightConfig
from sims.effects.plan import EffectPlan
from sims.flight.loop import fly
from sims.plant import PlantOptions, QuadrotorPlant
from sims.effects.realism import ModelMismatch, Realism, SensorNoise
from sims.flight.run import run_flight
from sims.trajectory import Spiral
from sims.effects.wind import DrydenGust, Wind, discretise

from flights import spiral_config

PARAMS = QuadrotorParams()
HOVER = PARAMS.hover_rotor_speed


# ----------------------------------------------------------------------------------------- off = paper
def test_every_option_is_off_by_default():
    assert PlantOptions().rotor_time_constant is None
    assert not Realism().active and Wind().calm and not SensorNoise().active and not ModelMismatch().active
    assert not FlightConfig().realism.active  # the paper's case


def test_zero_wind_zero_noise_and_no_delay_are_bit_identical_to_the_paper_loop():
    paper = run_flight(spiral_config(disturbed=True, duration=3.0, seed=5))
    plant = QuadrotorPlant()
    n = paper.n_periods
    # Built by hand rather than from the config: the same controller, spiral and start; the flight's m_x draws.
    controller = ACNFCCascade(Critic.FUZZY, CascadeOptions(), params=PARAMS, control_period=plant.control_period)
    spiral = Spiral()
    explicit = fly(plant, controller, spiral, duration=3.0, initial_state=State.hover(*spiral(0.0).position),
                   inputs=EffectPlan(disturbance_torque=paper.disturbance_torque, measurement_noise=np.zeros((n, 12)),
                                     control_delay=0, wind_velocity=np.zeros((n, 3))))
    for name in ("state", "controls", "rotor_speeds", "critic_signal"):
        assert np.array_equal(getattr(paper, name), getattr(explicit, name)), name


# ---------------------------------------------------------------------------------------------- rotor lag
def test_rotor_lag_shorter_than_the_timestep_is_refused():
    with pytest.raises(ValueError, match="shorter than the MuJoCo timestep"):
        QuadrotorPlant(options=PlantOptions(rotor_time_constant=0.005))
    QuadrotorPlant(options=PlantOptions(rotor_time_constant=0.005, timestep=0.005))  # substepping allows it
    for bad in (0.0, -0.01, math.inf, math.nan):
        with pytest.raises(ValueError, match="rotor_time_constant"):
            PlantOptions(rotor_time_constant=bad)


def test_rotor_speeds_follow_the_first_order_step_response():
    tau = 0.03
    plant = QuadrotorPlant(options=PlantOptions(rotor_time_constant=tau, drag=False))
    command = np.array([1.1, 0.9, 1.05, 0.95]) * HOVER
    for k in range(1, 11):
        plant.step(command)
        expected = command + (HOVER - command) * math.exp(-k * plant.control_period / tau)
        np.testing.assert_allclose(plant.rotor_speeds, expected, rtol=1e-13)
    # MuJoCo's actuators carry the lagged thrust of the last stage: b Omega(t)^2 at the period's end.
    np.testing.assert_allclose(plant.data.actuator_force, PARAMS.thrust_coefficient * plant.rotor_speeds**2,
                               rtol=1e-12)


def test_a_rotor_already_at_its_command_behaves_as_no_lag():
    lagged = QuadrotorPlant(options=PlantOptions(rotor_time_constant=0.05))
    instant = QuadrotorPlant()
    state = State(0.0, 0.0, 0.0, 1.0, -2.0, 0.5, 0.1, -0.2, 0.3, 1.0, -2.0, 0.5)
    speeds = np.array([1.02, 0.98, 1.01, 0.99]) * HOVER
    for plant in (lagged, instant):
        plant.reset(state, rotor_speeds=speeds)
        for _ in range(50):
            plant.step(speeds)
    # Same equations, summed in a different order (ctrl written in-stage rather than before the step).
    np.testing.assert_allclose(lagged.state_vector(), instant.state_vector(), rtol=1e-12, atol=1e-12)


def _lagged_reference(commands, winds, tau, period):
    """DOP853 of Eqs. 3-6 with the rotor speeds as four more states (tau Omega_dot = Omega_cmd - Omega)."""
    def derivative(t, y, command, wind):
        x, speeds = y[:12], y[12:]
        speeds_dot = (command - speeds) / tau
        force = air_drag(x[3:6] - wind, PARAMS)  # Eq. 4 on the airspeed
        dx = state_derivative(x, speeds, PARAMS, rotor_speed_sum_rate=signed_rotor_speed_sum(speeds_dot),
                              external_force=force, drag=False)
        return np.concatenate([dx, speeds_dot])

    y = np.concatenate([np.zeros(12), [HOVER] * 4])
    out = []
    for k, (command, wind) in enumerate(zip(commands, winds)):
        y = solve_ivp(derivative, (k * period, (k + 1) * period), y, method="DOP853", rtol=1e-12, atol=1e-12,
                      args=(command, wind)).y[:, -1]
        out.append(y)
    return np.array(out)


def test_rotor_lag_and_wind_agree_with_the_analytic_model_and_converge_at_fourth_order():
    tau, period = 0.03, 0.01
    rng = np.random.default_rng(7)
    n = 100  # 1 s of piecewise-constant commands around hover, gusty wind
    commands = HOVER * (1.0 + rng.uniform(-0.01, 0.01, (n, 4)))
    winds = rng.normal(0.0, 3.0, (n, 3))
    reference = _lagged_reference(commands, winds, tau, period)
    errors = []
    for timestep in (0.01, 0.005):
        plant = QuadrotorPlant(options=PlantOptions(rotor_time_constant=tau, timestep=timestep))
        flown = []
        for command, wind in zip(commands, winds):
            plant.step(command, wind_velocity=wind)
            flown.append(np.concatenate([plant.state_vector(), plant.rotor_speeds]))
        flown = np.array(flown)
        errors.append(np.max(np.abs(flown[:, :12] - reference[:, :12])))
        np.testing.assert_allclose(flown[:, 12:], reference[:, 12:], rtol=1e-10)
    # Measured (largest error over the 12 states, SI units): 3.6e-7 at 0.01 s, 2.2e-8 at 0.005 s, a ratio of 16:
    # RK4 samples the thrusts' exponential at four points a step, and its error falls as the fourth power.
    assert errors[0] < 1e-6
    assert errors[0] / errors[1] > 10.0  # 2^4 = 16 for a fourth-order method


# ------------------------------------------------------------------------------------------------ wind
def test_wind_makes_eq_4_drag_act_on_the_airspeed():
    plant = QuadrotorPlant(options=PlantOptions(gyroscopic=False))
    velocity, wind = np.array([3.0, -1.0, 0.5]), np.array([-2.0, 4.0, 1.0])
    plant.reset(State(0, 0, 0, *velocity, 0, 0, 0, 0, 0, 0), rotor_speeds=[HOVER] * 4)
    plant.set_inputs([HOVER] * 4, wind_velocity=wind)
    linear, _ = plant.accelerations()
    np.testing.assert_allclose(linear, air_drag(velocity - wind, PARAMS) / PARAMS.mass, rtol=1e-9)


def test_a_vehicle_at_rest_is_pushed_downwind():
    plant = QuadrotorPlant()
    for _ in range(100):
        plant.step([HOVER] * 4, wind_velocity=(5.0, 0.0, 0.0))
    assert plant.state.x > 0.0 and plant.state.vx > 0.0
    plant.step([HOVER] * 4)  # no wind argument: still air again
    assert plant._wind == (0.0, 0.0, 0.0)


def test_wind_without_drag_is_refused():
    plant = QuadrotorPlant(options=PlantOptions(drag=False))
    with pytest.raises(ValueError, match="drag"):
        plant.step([HOVER] * 4, wind_velocity=(1.0, 0.0, 0.0))
    with pytest.raises(ValueError, match="drag"):
        run_flight(spiral_config(duration=0.1, plant=PlantOptions(drag=False), realism=Realism(wind=Wind((1, 0, 0)))))
    with pytest.raises(ValueError, match="finite"):
        QuadrotorPlant().step([HOVER] * 4, wind_velocity=(math.nan, 0.0, 0.0))


def test_dryden_filters_have_the_specified_variance_and_autocorrelation():
    gust = DrydenGust(intensity=(1.3, 0.8, 0.4), length_scale=(50.0, 30.0, 8.0), airspeed=4.0)
    period = 0.01
    for axis, (A, B, C) in enumerate(gust.filters()):
        Ad, Qd, P = discretise(A, B * math.sqrt(math.pi), period)
        np.testing.assert_allclose(Ad @ P @ Ad.T + Qd, P, rtol=1e-10, atol=1e-16)  # exact discretisation
        sigma, length = gust.intensity[axis], gust.length_scale[axis]
        assert (C @ P @ C.T).item() == pytest.approx(sigma**2, rel=1e-10)
        for lag in (1, 10, 100, 1000):
            s = gust.airspeed * lag * period / length
            closed = math.exp(-s) if axis == 0 else (1.0 - 0.5 * s) * math.exp(-s)  # R(tau) / sigma^2, MIL-F-8785C
            got = (C @ np.linalg.matrix_power(Ad, lag) @ P @ C.T).item() / sigma**2
            assert got == pytest.approx(closed, rel=1e-9, abs=1e-12)


def test_dryden_samples_are_stationary_and_seeded():
    gust = DrydenGust(intensity=(1.0, 0.6, 0.3), length_scale=(2.5, 2.5, 1.0), airspeed=5.0)
    samples = gust.samples(100_000, 0.01, np.random.default_rng(1))
    # Correlation times L / V of 0.5 s and less: 1000 s of samples hold about 1000 independent stretches, so
    # the sample standard deviations are within a few per cent (8 % is about 4 standard errors).
    np.testing.assert_allclose(samples.std(axis=0), gust.intensity, rtol=0.08)
    first = np.corrcoef(samples[:-1, 0], samples[1:, 0])[0, 1]
    assert first == pytest.approx(math.exp(-gust.airspeed * 0.01 / gust.length_scale[0]), abs=0.01)
    again = gust.samples(1000, 0.01, np.random.default_rng(1))
    assert np.array_equal(again, gust.samples(1000, 0.01, np.random.default_rng(1)))
    assert not np.array_equal(again, gust.samples(1000, 0.01, np.random.default_rng(2)))


def test_low_altitude_dryden_follows_mil_f_8785c():
    gust = DrydenGust.low_altitude(wind_speed_20ft=7.7, altitude=10.0)
    h_ft = 10.0 / 0.3048
    assert gust.intensity[2] == pytest.approx(0.77)  # sigma_w = 0.1 W20
    assert gust.intensity[0] == pytest.approx(0.77 / (0.177 + 0.000823 * h_ft) ** 0.4)  # about 1.45 m/s
    assert gust.length_scale[0] == pytest.approx(h_ft / (0.177 + 0.000823 * h_ft) ** 1.2 * 0.3048)  # about 67 m
    assert gust.length_scale[2] == pytest.approx(10.0)  # L_w = h
    with pytest.raises(ValueError, match="altitude"):
        DrydenGust.low_altitude(7.7, altitude=1.0)


def test_wind_adds_steady_and_gusts():
    wind = Wind((2.0, -1.0, 0.0), DrydenGust())
    samples = wind.samples(4000, 0.01, np.random.default_rng(0))
    assert samples.shape == (4000, 3)
    np.testing.assert_allclose(samples.mean(axis=0), (2.0, -1.0, 0.0), atol=0.8)
    assert np.array_equal(Wind((2.0, -1.0, 0.0)).samples(3, 0.01, np.random.default_rng(0)), [[2.0, -1.0, 0.0]] * 3)


# --------------------------------------------------------------------------- between plant and controller
class Hover:
    """Holds hover thrust and remembers every state it is shown; command k carries k in U4 (tiny)."""

    name = "hover"

    def __init__(self, params=PARAMS):
        self.params = params
        self.seen = []

    def reset(self):
        self.seen = []

    def step(self, t, state, reference):
        self.seen.append(state.as_array())
        k = len(self.seen)
        return Command((self.params.hover_thrust, 0.0, 0.0, 1e-9 * k), (0.0, 0.0, 0.0))


def test_the_controller_sees_the_noisy_state_and_the_result_records_the_true_one():
    noise = SensorNoise(position_std=0.01, velocity_std=0.02, attitude_std=0.003, rate_std=0.05)
    n = 50
    samples = noise.samples(n, np.random.default_rng(3))
    assert samples.shape == (n, 12)
    np.testing.assert_allclose(samples.std(axis=0), noise.std, rtol=0.5)
    controller = Hover()
    result = fly(QuadrotorPlant(), controller, Spiral(), duration=n * 0.01, inputs=EffectPlan(measurement_noise=samples))
    np.testing.assert_allclose(np.array(controller.seen) - result.state, samples, rtol=0, atol=1e-12)


def test_a_delayed_command_reaches_the_rotors_d_periods_later():
    delay, n = 3, 40
    delayed = fly(QuadrotorPlant(), Hover(), Spiral(), duration=n * 0.01, inputs=EffectPlan(control_delay=delay))
    # The same flight by hand: hover for `delay` periods, then command k - delay.
    plant = QuadrotorPlant()
    plant.reset(State.hover(*Spiral()(0.0).position))
    commands = [(PARAMS.hover_thrust, 0.0, 0.0, 0.0)] * delay + [
        (PARAMS.hover_thrust, 0.0, 0.0, 1e-9 * (k + 1)) for k in range(n - delay)]
    states = []
    for command in commands:
        states.append(plant.state_vector())
        plant.step_controls(command)
    assert np.array_equal(delayed.state, np.array(states))
    assert delayed.controls[5, 3] == pytest.approx(6e-9)  # the result keeps what the controller asked for


def test_fly_refuses_badly_shaped_realism_inputs():
    for kwargs, match in ((dict(measurement_noise=np.zeros((3, 12))), "measurement_noise"),
                          (dict(wind_velocity=np.zeros((10, 2))), "wind_velocity"),
                          (dict(control_delay=-1), "control_delay"), (dict(control_delay=1.5), "control_delay")):
        with pytest.raises(ValueError, match=match):
            fly(QuadrotorPlant(), Hover(), Spiral(), duration=0.1, inputs=EffectPlan(**kwargs))


def test_model_mismatch_scales_what_the_controller_assumes():
    assumed = ModelMismatch.assumed(PARAMS, 0.1, -0.2)
    assert assumed.mass == pytest.approx(1.1 * PARAMS.mass)
    np.testing.assert_allclose(assumed.inertia, 0.8 * np.array(PARAMS.inertia))
    assert assumed.thrust_coefficient == PARAMS.thrust_coefficient  # only mass and inertia
    mismatch = ModelMismatch(mass_error=0.05, mass_spread=0.1, inertia_spread=0.2)
    draws = np.array([mismatch.draw(np.random.default_rng(seed)) for seed in range(200)])
    assert np.all((draws[:, 0] >= -0.05) & (draws[:, 0] <= 0.15)) and np.all(np.abs(draws[:, 1]) <= 0.2)
    assert draws[:, 0].std() > 0.04  # uniform over a width of 0.2: std 0.058
    for bad, match in ((dict(mass_error=-1.0), "mass_error"), (dict(inertia_spread=-0.1), "inertia_spread"),
                       (dict(mass_error=-0.5, mass_spread=0.6), "mass_error")):
        with pytest.raises(ValueError, match=match):
            ModelMismatch(**bad)


def test_a_mismatched_controller_flies_differently_and_the_draw_is_recorded():
    paper = run_flight(spiral_config(duration=2.0))
    heavy = run_flight(spiral_config(duration=2.0, realism=Realism(mismatch=ModelMismatch(mass_error=0.2))))
    assert not np.array_equal(paper.state, heavy.state)
    assert heavy.controls[0, 0] > paper.controls[0, 0]  # U1 = m (g + a_z) with the assumed m
    assert heavy.info["drawn.mass_error"] == 0.2


# ---------------------------------------------------------------------------------------------- seeding
ALL = Realism(sensor_noise=SensorNoise(0.001, 0.002, 0.001, 0.005), control_delay=1,
              mismatch=ModelMismatch(mass_spread=0.1, inertia_spread=0.1),
              wind=Wind((1.0, 0.0, 0.0), DrydenGust.low_altitude(5.0)))


def _config(seed, realism=ALL):
    return spiral_config(disturbed=True, duration=2.0, seed=seed, realism=realism,
                         plant=PlantOptions(rotor_time_constant=0.02))


def test_same_seed_same_flight_with_every_option_on():
    first, second = run_flight(_config(11)), run_flight(_config(11))
    for name in ("state", "controls", "rotor_speeds", "disturbance_torque", "critic_signal"):
        assert np.array_equal(getattr(first, name), getattr(second, name)), name
    assert first.info == second.info and first == second


def test_different_seeds_draw_different_noise_and_each_effect_has_its_own_stream():
    a, b = run_flight(_config(11)), run_flight(_config(12))
    assert not np.array_equal(a.disturbance_torque, b.disturbance_torque)
    assert not np.array_equal(a.state, b.state)
    assert a.info["drawn.mass_error"] != b.info["drawn.mass_error"]
    # Switching sensor noise off changes neither the disturbance nor the drawn model error.
    quiet = run_flight(_config(11, realism=Realism(mismatch=ALL.mismatch, wind=ALL.wind, control_delay=1)))
    assert np.array_equal(quiet.disturbance_torque, a.disturbance_torque)
    assert quiet.info["drawn.mass_error"] == a.info["drawn.mass_error"]


def test_invalid_realism_settings_are_refused_with_the_field_named():
    for build, match in ((lambda: SensorNoise(position_std=-1.0), "position_std"),
                         (lambda: SensorNoise(rate_std=math.nan), "rate_std"),
                         (lambda: Realism(control_delay=-2), "control_delay"),
                         (lambda: Realism(control_delay=True), "control_delay"),
                         (lambda: Wind((1.0, math.inf, 0.0)), "steady"),
                         (lambda: DrydenGust(intensity=(1.0, -1.0, 0.0)), "intensity"),
                         (lambda: DrydenGust(length_scale=(0.0, 1.0, 1.0)), "length_scale"),
                         (lambda: DrydenGust(airspeed=0.0), "airspeed")):
        with pytest.raises(ValueError, match=match):
            build()
