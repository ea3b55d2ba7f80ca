"""acnfc.cascade in isolation (no plant): the presets field by field, option checks, the saturation test of
inverted Eq. 7, the freeze, the attitude-reference rate with jerk feed-forward, yaw rotation and its filter,
and the critic-noise estimate behind the dead-zone."""

from __future__ import annotations

import math
import re
from dataclasses import fields

import numpy as np
import pytest

from acnfc.cascade import (ACNFCCascade, AttitudeOutput, CascadeOptions, ErrorRate, LoopGains, NoiseFloor,
                           PositionOutput, Seed, ThrustOutput, YJacobian, critic_noise_std)
from acnfc.critics import Critic, Defuzzification, FuzzyCritic, MamdaniOptions, PDCritic, PDCriticGains
from acnfc.learning import LearningRateMode
from acnfc.tables import FUZZY_CRITIC_TABLES, Axis
from models import QuadrotorParams, State, mixing_matrix
from sims.trajectory import Reference

PARAMS = QuadrotorParams()


def test_loop_gains_need_a_positive_frequency_and_a_non_negative_damping() -> None:
    assert LoopGains(position=(0.5, 0.0)).pd(Axis.X) == (0.25, 0.0)  # slow and undamped: allowed
    for bad in ((0.0, 0.7), (-1.0, 0.7), (math.nan, 0.7), (math.inf, 0.7), (2.0, -0.1), (2.0, math.nan),
                (2.0, math.inf)):
        with pytest.raises(ValueError, match=rf"^LoopGains.attitude needs omega > 0 and zeta >= 0, got "
                                             rf"{re.escape(str(bad))}$"):
            LoopGains(attitude=bad)


def test_noise_floor_of_each_loop() -> None:
    floor = NoiseFloor(position=0.1, velocity=0.2, attitude=0.3, rate=0.4)
    for axis in (Axis.X, Axis.Y, Axis.Z):
        assert floor.of(axis) == (0.1, 0.2)
    for axis in (Axis.PHI, Axis.THETA, Axis.PSI):
        assert floor.of(axis) == (0.3, 0.4)


def test_the_literal_and_robust_presets_are_what_their_docstrings_say() -> None:
    literal = CascadeOptions.literal()
    expected = dict(seed=Seed.ZERO, position_output=PositionOutput.ANGLE, thrust_output=ThrustOutput.FORCE,
                    attitude_output=AttitudeOutput.TORQUE, tilt_limit=None, reference_feedforward=False,
                    position_learning=LearningRateMode.PER_SAMPLE, attitude_learning=LearningRateMode.PER_SAMPLE,
                    error_rate=ErrorRate.FINITE_DIFFERENCE, y_jacobian=YJacobian.PAPER)
    assert {name: getattr(literal, name) for name in expected} == expected
    robust = CascadeOptions.robust()
    assert robust.attitude_output is AttitudeOutput.ANGULAR_ACCELERATION
    assert robust.attitude_learning is LearningRateMode.PER_SAMPLE
    assert [f.name for f in fields(robust) if getattr(robust, f.name) != getattr(CascadeOptions(), f.name)] == [
        "attitude_output", "attitude_learning"]


def test_the_flight_preset_values() -> None:
    flight = CascadeOptions.flight()
    assert flight.tilt_limit == math.radians(45.0) and flight.thrust_tilt_floor == math.cos(math.radians(45.0))
    assert flight.yaw_rotation is True and flight.reference_feedforward is True and flight.jerk_feedforward is True
    assert flight.normalised_learning is True and flight.saturation_freeze is True
    assert flight.attitude_reference_filter == 0.2 and flight.leakage == 0.2
    assert flight.critic_dead_zone == 2.0 and flight.consequent_bound == 0.5
    assert flight.gains == LoopGains.for_delay(attitude_reference_filter=0.2) != LoopGains()
    assert flight.exact_tilt is True and flight.drag_feedforward is True
    assert flight.tilt_acceleration_feedforward is True
    assert flight.acceleration_observer == 0.1 and flight.moment_observer == 0.05


def test_without_names_the_fields_and_replace_changes_only_what_it_is_given() -> None:
    names = ", ".join(f.name for f in fields(CascadeOptions))
    with pytest.raises(ValueError, match=re.escape(f"CascadeOptions has no field 'nonsense'; fields: {names}")):
        CascadeOptions().without("nonsense")
    changed = CascadeOptions.literal().replace(tilt_limit=0.5, seed=Seed.POLE_PLACEMENT)
    assert changed.tilt_limit == 0.5 and changed.seed is Seed.POLE_PLACEMENT
    assert changed.thrust_output is ThrustOutput.FORCE and changed.error_rate is ErrorRate.FINITE_DIFFERENCE


def test_saturates_is_inverted_eq_7_against_zero_and_the_top_speed() -> None:
    cascade = ACNFCCascade(Critic.PD, CascadeOptions(saturation_freeze=True))
    matrix = mixing_matrix(PARAMS)
    top = PARAMS.rotor_speed_max ** 2
    assert not cascade.saturates(0.0, 0.0, 0.0, 0.0)  # all rotors stopped: inside [0, Omega_max^2]
    assert not cascade.saturates(*(matrix @ np.full(4, 0.5)))  # squares of 0.5 rad^2/s^2
    rng = np.random.default_rng(2)
    for _ in range(400):
        squares = rng.uniform(-0.05, 1.05, 4) * top
        controls = matrix @ squares
        solved = np.linalg.solve(matrix, controls)
        assert cascade.saturates(*controls) == bool(np.any(solved < 0.0) or np.any(solved > top)), squares
    # One rotor at exactly Omega_max^2 is not outside the range.
    squares = np.array([0.3, 0.6, 0.9, 1.0]) * top
    controls = matrix @ squares
    rows = np.linalg.inv(matrix)
    for _ in range(64):
        largest = max(float(sum(float(c) * float(u) for c, u in zip(row, controls))) for row in rows)
        if largest == top:
            break
        controls[0] = math.nextafter(controls[0], -math.inf if largest > top else math.inf)
    assert largest == top
    assert not cascade.saturates(*controls)


def _hover_reference(t: float) -> Reference:
    return Reference((0.05 * math.sin(t), -0.04, 0.02), (0.01, 0.0, -0.01), (0.0, 0.0, 0.0))


def test_the_freeze_changes_nothing_while_no_rotor_would_clip() -> None:
    frozen = ACNFCCascade(Critic.FUZZY, CascadeOptions(saturation_freeze=True))
    free = ACNFCCascade(Critic.FUZZY, CascadeOptions())
    rng = np.random.default_rng(4)
    for k in range(30):
        t = 0.01 * k
        state = State(*(rng.normal(0.0, 0.01, 12)).tolist())
        a, b = frozen.step(t, state, _hover_reference(t)), free.step(t, state, _hover_reference(t))
        assert not frozen.saturates(*a.controls)
        assert a == b
    for axis in Axis:
        np.testing.assert_array_equal(frozen.loops[axis].consequents, free.loops[axis].consequents)
        assert frozen.loops[axis].diagnostics == free.loops[axis].diagnostics


def _moving_reference(k: int, jerk: bool = True):
    values = dict(position=(0.2 + 0.01 * k, -0.1 + 0.02 * k, 0.0), velocity=(0.1, -0.2, 0.0),
                  acceleration=(0.5 + 0.1 * k, -0.3 + 0.05 * k, 0.2), yaw=0.7, yaw_rate=0.0)
    if jerk:
        return Reference(**values, jerk=(1.0 - 0.2 * k, 0.4 + 0.1 * k, 3.0))

    class WithoutJerk:  # a user's reference type that has no jerk attribute
        position, velocity, acceleration = values["position"], values["velocity"], values["acceleration"]
        yaw, yaw_rate = values["yaw"], values["yaw_rate"]

    return WithoutJerk()


@pytest.mark.parametrize(("tau", "jerk"), [(None, True), (0.2, True), (0.2, False)])
def test_attitude_error_rate_is_the_filtered_feedback_rate_plus_the_jerk_tilt_rate(tau, jerk) -> None:
    """Level and still at yaw 0.7: the attitude e_dot is exactly the rate of the attitude reference.

    That rate is the feedback part of (phi_d, theta_d) (the references minus the acceleration feed-forward
    a / g, both rotated by the yaw) differenced over the period and low-passed with a = dt / (tau + dt),
    plus the jerk's tilt rate (theta_d' = j_x / g, phi_d' = -j_y / g, rotated alike); at the first step there
    is no earlier reference, and only the jerk term counts. Without jerk feed-forward the whole reference is
    differenced and filtered."""
    options = CascadeOptions(reference_feedforward=True, jerk_feedforward=jerk, yaw_rotation=True, tilt_limit=None,
                             attitude_reference_filter=tau)
    cascade = ACNFCCascade(Critic.PD, options)
    g, dt, psi = PARAMS.gravity, cascade.control_period, 0.7
    c, s = math.cos(psi), math.sin(psi)
    state = State(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, psi, 0.0, 0.0, 0.0)
    a = 1.0 if tau is None else dt / (tau + dt)
    previous, rate = None, (0.0, 0.0)
    for k in range(8):
        reference = _moving_reference(k)
        phi_d, theta_d, _ = cascade.step(0.01 * k, state, reference).attitude_reference
        ax, ay, _ = reference.acceleration
        jx, jy, _ = reference.jerk
        ff_theta, ff_phi = (ax / g) * c - (-ay / g) * s, (ax / g) * s + (-ay / g) * c
        jerk_theta, jerk_phi = (jx / g) * c - (-jy / g) * s, (jx / g) * s + (-jy / g) * c
        if not jerk:  # without jerk feed-forward the whole reference is differenced
            ff_theta = ff_phi = jerk_theta = jerk_phi = 0.0
        feedback = (phi_d - ff_phi, theta_d - ff_theta)
        if previous is not None:
            raw = ((feedback[0] - previous[0]) / dt, (feedback[1] - previous[1]) / dt)
            rate = (rate[0] + a * (raw[0] - rate[0]), rate[1] + a * (raw[1] - rate[1]))
        previous = feedback
        assert abs(feedback[0]) > 1e-3 and abs(feedback[1]) > 1e-3  # the position loops do command a tilt
        phi_rate = cascade.loops[Axis.PHI].diagnostics.error_rate
        theta_rate = cascade.loops[Axis.THETA].diagnostics.error_rate
        assert phi_rate == pytest.approx(rate[0] + jerk_phi, rel=1e-9, abs=1e-9), k
        assert theta_rate == pytest.approx(rate[1] + jerk_theta, rel=1e-9, abs=1e-9), k


def test_a_reference_without_a_jerk_has_no_jerk_term() -> None:
    options = CascadeOptions(reference_feedforward=True, jerk_feedforward=True, tilt_limit=None)
    cascade = ACNFCCascade(Critic.PD, options)
    cascade.step(0.0, State.hover(), _moving_reference(0, jerk=False))
    assert cascade.loops[Axis.PHI].diagnostics.error_rate == 0.0
    assert cascade.loops[Axis.THETA].diagnostics.error_rate == 0.0


def test_critic_noise_std_uses_the_slopes_at_the_origin() -> None:
    pd = PDCritic(PDCriticGains(2.0, 3.0))
    assert critic_noise_std(pd, 0.1, 0.2) == pytest.approx(math.hypot(2.0 * 0.1, 3.0 * 0.2), rel=1e-9)
    assert critic_noise_std(pd, 0.1, 0.0) == pytest.approx(0.2, rel=1e-9)
    assert critic_noise_std(pd, 0.0, 0.2) == pytest.approx(0.6, rel=1e-9)
    fuzzy = FuzzyCritic(FUZZY_CRITIC_TABLES[Axis.X])
    h = 1e-5  # the slopes from the numpy reference, a central difference ten times wider
    k1 = (fuzzy.evaluate(h, 0.0) - fuzzy.evaluate(-h, 0.0)) / (2 * h)
    k2 = (fuzzy.evaluate(0.0, h) - fuzzy.evaluate(0.0, -h)) / (2 * h)
    assert k1 > 0.0 and k2 > 0.0
    assert critic_noise_std(fuzzy, 0.01, 0.0) == pytest.approx(0.01 * k1, rel=1e-3)
    assert critic_noise_std(fuzzy, 0.0, 0.02) == pytest.approx(0.02 * k2, rel=1e-3)
    assert critic_noise_std(fuzzy, 0.01, 0.02) == pytest.approx(math.hypot(0.01 * k1, 0.02 * k2), rel=1e-3)





def _seed_scales(options: CascadeOptions, params: QuadrotorParams) -> dict[Axis, float]:
    """Each network's output unit relative to an acceleration, as the class docstrings of the outputs say."""
    angle = options.position_output is PositionOutput.ANGLE
    torque = options.attitude_output is AttitudeOutput.TORQUE
    return {Axis.X: 1.0 / params.gravity if angle else 1.0, Axis.Y: -1.0 / params.gravity if angle else 1.0,
            Axis.Z: params.mass if options.thrust_output is ThrustOutput.FORCE else 1.0,
            Axis.PHI: params.inertia_x if torque else 1.0, Axis.THETA: params.inertia_y if torque else 1.0,
            Axis.PSI: params.inertia_z if torque else 1.0}


@pytest.mark.parametrize("options", [CascadeOptions(), CascadeOptions(
    position_output=PositionOutput.ACCELERATION, thrust_output=ThrustOutput.FORCE,
    attitude_output=AttitudeOutput.ANGULAR_ACCELERATION, attitude_learning=LearningRateMode.PER_SAMPLE,
    position_learning=LearningRateMode.PER_SECOND)], ids=["default", "other-units"])
def test_each_loop_is_seeded_as_its_pd_law_in_its_output_unit(options: CascadeOptions) -> None:
    params = QuadrotorParams(mass=0.05, inertia_x=3e-5, inertia_y=4e-5, inertia_z=6e-5)
    cascade = ACNFCCascade(Critic.PD, options, params=params, control_period=0.02)
    assert cascade.params is params and cascade.critic is Critic.PD and cascade.name == "acnfc-pd"
    assert cascade.control_period == 0.02
    scales = _seed_scales(options, params)
    for axis in Axis:
        omega, zeta = {Axis.X: options.gains.position, Axis.Y: options.gains.position, Axis.Z: options.gains.altitude,
                       Axis.PSI: options.gains.yaw}.get(axis, options.gains.attitude)
        kp, kd = omega * omega, 2.0 * zeta * omega
        assert options.gains.pd(axis) == (kp, kd)
        loop = cascade.loops[axis]
        expected = np.tile([kp * scales[axis], kd * scales[axis], 0.0], (loop.n_rules, 1))
        np.testing.assert_allclose(loop.initial_consequents, expected, rtol=1e-15)
        attitude = axis in (Axis.PHI, Axis.THETA, Axis.PSI)
        assert loop.learning_rate_mode is (options.attitude_learning if attitude else options.position_learning)
        assert loop.dt == 0.02 and loop.axis is axis
    zero = ACNFCCascade(Critic.PD, options.replace(seed=Seed.ZERO))
    assert all(not loop.initial_consequents.any() for loop in zero.loops.values())
    assert ACNFCCascade(Critic.FUZZY).control_period == 0.01 and ACNFCCascade(Critic.FUZZY).name == "acnfc-fuzzy"


def test_the_control_period_must_be_positive_and_finite() -> None:
    for bad in (0.0, -0.01, math.nan, math.inf):
        with pytest.raises(ValueError, match=rf"^control_period must be a positive number of seconds, got {bad!r}$"):
            ACNFCCascade(Critic.PD, control_period=bad)


def test_tuned_tables_gains_and_schedules_replace_only_their_axes() -> None:
    from acnfc.learning import LearningRateSchedule
    from acnfc.tables import LEARNING_RATES, PD_CRITIC_GAINS

    table = FUZZY_CRITIC_TABLES[Axis.PHI]  # the phi rule base on the x loop
    mamdani = MamdaniOptions(defuzzification=Defuzzification.CENTROID_SAMPLE_SUM)
    schedule = LearningRateSchedule.constant(0.5)
    fuzzy = ACNFCCascade(Critic.FUZZY, CascadeOptions(mamdani=mamdani), critic_tables={Axis.X: table},
                         pd_gains={Axis.X: PDCriticGains(9.0, 9.0)}, learning_rates={Axis.Y: schedule})
    assert fuzzy.loops[Axis.X].critic.table is table and fuzzy.loops[Axis.X].critic.options is mamdani
    assert fuzzy.loops[Axis.Z].critic.table is FUZZY_CRITIC_TABLES[Axis.Z]
    assert fuzzy.loops[Axis.Z].critic.options is mamdani
    assert fuzzy.loops[Axis.Y].learning_rate is schedule and fuzzy.loops[Axis.X].learning_rate is LEARNING_RATES[Axis.X]
    gains = PDCriticGains(5.0, 6.0)
    pd = ACNFCCascade(Critic.PD, pd_gains={Axis.Z: gains}, critic_tables={Axis.Z: table})
    assert pd.loops[Axis.Z].critic.gains is gains
    assert pd.loops[Axis.X].critic.gains == PD_CRITIC_GAINS[Axis.X]


def test_the_robust_switches_reach_every_loop() -> None:
    """The ACNFC keyword arguments of each switch (tests/test_flight_preset.py checks what each one does)."""
    options = CascadeOptions(leakage=0.5, critic_dead_zone=0.5, consequent_bound=0.25, normalised_learning=True,
                             noise_floor=NoiseFloor(position=0.1, velocity=0.2, attitude=0.3, rate=0.4),
                             normalisation_scales=(1.0, 2.0, 3.0, 4.0))
    cascade = ACNFCCascade(Critic.PD, options)
    for axis, loop in cascade.loops.items():
        attitude = axis in (Axis.PHI, Axis.THETA, Axis.PSI)
        assert loop._leakage == pytest.approx(0.5 * 0.01, rel=1e-15)
        e_std, rate_std = (0.3, 0.4) if attitude else (0.1, 0.2)
        gains = loop.critic.gains
        assert loop._dead_zone == pytest.approx(0.5 * math.hypot(gains.k1 * e_std, gains.k2 * rate_std), rel=1e-9)
        assert loop._projection_radius == pytest.approx(0.25 * np.linalg.norm(loop.initial_consequents), rel=1e-12)
        assert loop._normalisation == ((3.0, 4.0) if attitude else (1.0, 2.0))
    plain = ACNFCCascade(Critic.PD)
    assert all(loop._leakage == 0.0 and loop._dead_zone == 0.0 and loop._projection_radius == 0.0
               and loop._normalisation is None for loop in plain.loops.values())
    with pytest.raises(ValueError, match=r"^consequent_bound is relative to the seed's norm: it needs "
                                         r"Seed.POLE_PLACEMENT$"):
        ACNFCCascade(Critic.PD, CascadeOptions(consequent_bound=0.25, seed=Seed.ZERO))


@pytest.mark.parametrize(("change", "message"), [
    ({"gains": (2.0, 0.7)}, r"^CascadeOptions.gains must be a LoopGains, got \(2.0, 0.7\)$"),
    ({"mamdani": "min"}, r"^CascadeOptions.mamdani must be a MamdaniOptions, got 'min'$"),
    ({"tilt_limit": 0.0}, r"^tilt_limit must be in \(0, pi/2\) rad or None, got 0.0$"),
    ({"tilt_limit": math.pi / 2}, r"^tilt_limit must be in \(0, pi/2\) rad or None, got 1.57"),
    ({"thrust_tilt_floor": 0.0}, r"^thrust_tilt_floor must be in \(0, 1\], got 0.0$"),
    ({"thrust_tilt_floor": 1.5}, r"^thrust_tilt_floor must be in \(0, 1\], got 1.5$"),
    ({"attitude_reference_filter": 0.0}, r"^attitude_reference_filter must be a positive time constant in s or None, "
                                         r"got 0.0$"),
    ({"attitude_reference_filter": math.inf}, "attitude_reference_filter must be a positive"),
    ({"leakage": -0.1}, r"^leakage must be finite and >= 0 \(0 turns it off\), got -0.1$"),
    ({"critic_dead_zone": math.inf}, r"^critic_dead_zone must be finite and >= 0"),
    ({"normalisation_scales": (0.1, 0.5, 0.1)}, r"^normalisation_scales needs four positive scales \(e_0, e_dot_0 for "
                                               r"position, then for attitude\), got \(0.1, 0.5, 0.1\)$"),
    ({"normalisation_scales": (0.1, 0.0, 0.1, 1.0)}, "normalisation_scales needs four positive scales"),
    ({"normalisation_scales": (0.1, math.inf, 0.1, 1.0)}, "normalisation_scales needs four positive scales"),
])
def test_bad_cascade_options_are_refused_in_one_line(change: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        CascadeOptions(**change)


def test_the_option_bounds_themselves_are_allowed() -> None:
    options = CascadeOptions(tilt_limit=1.5, thrust_tilt_floor=1.0, attitude_reference_filter=1e-3)
    assert (options.tilt_limit, options.thrust_tilt_floor, options.attitude_reference_filter) == (1.5, 1.0, 1e-3)
    floor = NoiseFloor(position=0.0, velocity=0.0, attitude=0.0, rate=0.0)
    assert floor.of(Axis.X) == (0.0, 0.0)
    for bad in (-1e-3, math.inf, math.nan):
        with pytest.raises(ValueError, match=r"^NoiseFloor.rate must be a non-negative standard deviation, got "):
            NoiseFloor(rate=bad)


def test_while_saturated_no_loop_learns_even_with_errors_in_all_six() -> None:
    cascade = ACNFCCascade(Critic.PD, CascadeOptions(saturation_freeze=True))
    low = State(0.3, -0.2, -3.0, 0.1, 0.1, 0.0, 0.05, -0.04, 0.1, 0.2, -0.1, 0.3)  # 3 m low: U1 far above 4 T_max
    reference = Reference((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    assert cascade.saturates(*cascade.step(0.0, low, reference).controls)
    before = {axis: loop.consequents for axis, loop in cascade.loops.items()}
    cascade.step(0.01, low, reference)
    for axis, loop in cascade.loops.items():
        np.testing.assert_array_equal(loop.consequents, before[axis], err_msg=axis.name)
    learning = ACNFCCascade(Critic.PD, CascadeOptions())  # without the freeze the same errors move every loop
    learning.step(0.0, low, reference)
    first = {axis: loop.consequents for axis, loop in learning.loops.items()}
    learning.step(0.01, low, reference)
    assert all(not np.array_equal(loop.consequents, first[axis]) for axis, loop in learning.loops.items())
