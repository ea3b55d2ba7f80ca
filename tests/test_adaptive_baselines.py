"""The adaptive baselines (L1Quad and INDI): each one's defining property, its filter, and full flights.

The contract tests shared with every baseline (hover, roll offset, short spiral, bit-identical reruns) are
in tests/test_baselines.py, parametrised over ``BASELINES``. Tolerances are stated beside each check with
the measured value.
"""

import math
from dataclasses import dataclass

import numpy as np
import pytest
from scipy import signal

from acnfc.baselines import make_baseline
from acnfc.baselines.geometric import GeometricController, GeometricGains
from acnfc.baselines.indi import AngularAccelerationINDI, ButterworthLowPass, INDIController, INDIGains
from acnfc.baselines.l1 import ForceCompensation, L1AdaptiveGeometric, L1Parameters
from acnfc.baselines.linear_hover import YawReactionCompensator
from models import QuadrotorParams, State
from sims.effects.disturbance import WhiteNoiseRollMoment
from sims.effects.plan import EffectPlan
from sims.flight.loop import fly
from sims.plant import QuadrotorPlant
from sims.effects.realism import ModelMismatch
from sims.flight.result import Outcome
from sims.trajectory import Reference, Spiral

PARAMS = QuadrotorParams()
T = 0.01
#: The plant's mass comes from the MJCF only (QuadrotorPlant's params do not change it), so a heavier
#: vehicle is flown as a controller that assumes 1/1.3 of the true mass: the plant is 30 % heavier.
LIGHT = ModelMismatch.assumed(PARAMS, 1.0 / 1.3 - 1.0, 0.0)


def hold_origin(t: float) -> Reference:
    return Reference((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))


def _augmented_baseline(params=PARAMS):
    """The geometric controller L1 augments: pole-placed gains (the plain baseline's default is now the slower
    delay-margin design of docs/robust.md, which L1 does not use)."""
    return GeometricController(params, control_period=T, gains=GeometricGains.pole_placement(params, T))


class PushedPlant(QuadrotorPlant):
    """The plant with a constant inertial force and body torque from ``start`` s on (``step_controls``)."""

    def __init__(self, force=(0.0, 0.0, 0.0), torque=(0.0, 0.0, 0.0), start: float = 0.0) -> None:
        super().__init__()
        self.push, self.twist, self.start = tuple(force), tuple(torque), start

    def step_controls(self, controls, **kwargs):
        if self.time < self.start - 1e-9:
            return super().step_controls(controls, **kwargs)
        torque = kwargs.pop("disturbance_torque", (0.0, 0.0, 0.0))
        kwargs["disturbance_torque"] = tuple(a + b for a, b in zip(torque, self.twist))
        return super().step_controls(controls, external_force=self.push, **kwargs)


class Logged:
    """A controller that records chosen attributes after every step (the flight loop sees the controller)."""

    def __init__(self, controller, *attributes: str) -> None:
        self.controller, self.attributes, self.name = controller, attributes, controller.name
        self.log: dict[str, list] = {}

    def reset(self) -> None:
        self.controller.reset()
        self.log = {name: [] for name in self.attributes}

    def step(self, t, state, reference):
        command = self.controller.step(t, state, reference)
        for name in self.attributes:
            self.log[name].append(getattr(self.controller, name))
        return command

    def array(self, name: str) -> np.ndarray:
        return np.array(self.log[name], dtype=float)


@pytest.fixture(scope="module")
def plant() -> QuadrotorPlant:
    return QuadrotorPlant()


# -------------------------------------------------------------------------------- parameters refused
def test_bad_adaptation_parameters_are_refused():
    with pytest.raises(ValueError, match="predictor_pole_velocity"):
        L1Parameters(predictor_pole_velocity=0.5)
    with pytest.raises(ValueError, match="moment_cutoff"):
        L1Parameters(moment_cutoff=0.0)
    with pytest.raises(ValueError, match="force_compensation"):
        L1Parameters(force_compensation="full")
    with pytest.raises(ValueError, match="filter_cutoff"):
        INDIGains(position=1.0, velocity=1.0, attitude=1.0, rate=1.0, filter_cutoff=-1.0)
    with pytest.raises(ValueError, match="filter cutoff"):
        ButterworthLowPass(400.0, T, 1)  # above Nyquist (314 rad/s at T = 0.01 s)


# ------------------------------------------------------------------------------------ L1: properties
def test_l1_gains_are_stated_values():
    l1 = L1AdaptiveGeometric()
    assert l1.adaptation == L1Parameters(-1.0, -1.0, 30.0, 30.0, ForceCompensation.MATCHED)
    # The plain geometric baseline's delay design (45 deg at 2 periods), as GeometricController's default.
    assert l1.baseline.gains == GeometricGains.for_delay(PARAMS, T) == GeometricController().gains


def _fast_l1(params: QuadrotorParams = PARAMS, **kwargs) -> L1AdaptiveGeometric:
    """L1Quad on the instant-loop gains that _augmented_baseline has: the property tests below compare the
    two and use that design's closed-form offsets (f / k_x); the adaptation does not depend on the gains."""
    return L1AdaptiveGeometric(params, gains=GeometricGains.pole_placement(params, T), **kwargs)


@pytest.mark.parametrize("force, torque", [((0.0, 0.0, -0.1 * PARAMS.hover_thrust), (0.0, 0.0, 0.0)),
                                           ((0.0, 0.0, 0.0), (2e-4, -1e-4, 5e-5))])
def test_l1_estimate_converges_to_the_injected_matched_uncertainty(force, torque):
    """A constant vertical force or body torque at hover: sigma^_m -> e^{A_s T} times the injected value.

    e^{A_s T} = 0.990 is the piecewise-constant law's steady gain (module docstring). The geometric
    controller alone is left with the analytic offset f_z / k_x (force) or a tilt (torque); L1 removes
    99 % of it.
    """
    plant = PushedPlant(force, torque)
    l1 = Logged(_fast_l1(), "matched_estimate", "adaptive_input")
    result = fly(plant, l1, hold_origin, duration=2.0)
    assert result.outcome is Outcome.COMPLETED
    injected = np.array([force[2], *torque])
    gain = math.exp(-1.0 * T)
    estimate = l1.array("matched_estimate")[-1]
    np.testing.assert_allclose(estimate, gain * injected, rtol=2e-5, atol=1e-12)  # measured rtol 1e-8
    np.testing.assert_allclose(l1.array("adaptive_input")[-1], -gain * injected, rtol=2e-5, atol=1e-12)
    plain = fly(plant, _augmented_baseline(), hold_origin, duration=2.0)
    plain_error = np.linalg.norm(plain.position_error[-1]) + np.abs(plain.state[-1, 6:9]).max()
    l1_error = np.linalg.norm(result.position_error[-1]) + np.abs(result.state[-1, 6:9]).max()
    if force[2]:  # the geometric law's steady sag is f_z / k_x (error = reference - position)
        gains = GeometricGains.pole_placement(PARAMS, T)
        # 5e-3: after 2 s the 6 rad/s position pair has not quite settled (measured 1.1e-3).
        assert plain.position_error[-1, 2] == pytest.approx(-force[2] / gains.position, rel=5e-3)
    assert l1_error < 0.012 * plain_error  # the 1 % left by e^{A_s T}; measured 0.010


def test_l1_estimates_a_mass_error_and_beats_the_geometric_controller(plant):
    """The vehicle 30 % heavier than the model: sigma^_m,f -> (m_model - m) g e^{A_s T}; hover held."""
    l1 = Logged(_fast_l1(LIGHT), "matched_estimate")
    result = fly(plant, l1, hold_origin, duration=3.0)
    plain = fly(plant, _augmented_baseline(LIGHT), hold_origin, duration=3.0)
    expected = (LIGHT.mass - PARAMS.mass) * PARAMS.gravity * math.exp(-T)
    assert l1.array("matched_estimate")[-1, 0] == pytest.approx(expected, rel=1e-4)  # measured 2e-7
    # The geometric law sags by (m - m_model) g / k_x; L1 keeps 1 % of that.
    sag = (PARAMS.mass - LIGHT.mass) * PARAMS.gravity / GeometricGains.pole_placement(LIGHT, T).position
    assert plain.position_error[-1, 2] == pytest.approx(sag, rel=2e-3)  # measured 3e-4 (not fully settled)
    assert abs(result.position_error[-1, 2]) < 0.012 * abs(sag)  # measured 0.010


def test_l1_step_uncertainty_gives_a_first_order_response_at_the_cutoff():
    """A vertical force switched on at 0.5 s: u_ad,f rises as 1 - e^{-w_c t}, one sample late.

    The estimator is almost deadbeat, so after its first sample each increment of u_ad is e^{-w_c T}
    times the previous one (w_c = 30 rad/s: 0.7408): the filter, not the estimator, sets the bandwidth.
    """
    force = -0.1 * PARAMS.hover_thrust
    l1 = Logged(_fast_l1(), "adaptive_input")
    fly(PushedPlant((0.0, 0.0, force), start=0.5), l1, hold_origin, duration=1.0)
    u = l1.array("adaptive_input")[:, 0]
    assert np.all(u[:51] == 0.0)  # nothing before the force has acted for a period
    steps = np.diff(u[50:75])
    ratios = steps[2:] / steps[1:-1]
    np.testing.assert_allclose(ratios, math.exp(-30.0 * T), rtol=2e-3)  # measured 6e-4
    # 63 % of the final value after 1 / w_c = 3.3 periods (between samples 3 and 4 after the onset).
    final = -force * math.exp(-T)
    assert u[50 + 3] < 0.632 * final < u[50 + 4]


def test_l1_adaptive_input_is_the_estimate_low_passed():
    """With the paper's white-noise roll moment the estimate follows it one period late (deadbeat law),
    and u_ad is exactly that estimate through w_c / (s + w_c): the filter bounds the adaptive spectrum."""
    n = 300
    torques = WhiteNoiseRollMoment().samples(n, np.random.default_rng(3))
    l1 = Logged(_fast_l1(), "matched_estimate", "adaptive_input")
    fly(QuadrotorPlant(), l1, hold_origin, duration=n * T, inputs=EffectPlan(disturbance_torque=torques))
    estimate = l1.array("matched_estimate")[:, 1]
    # sigma^[k] estimates the torque of period k-1 (gain e^{A_s T}); the rest is the model's small error.
    # 3 % of the noise's std: the Euler predictor against the plant's RK4 while the vehicle rolls, and the
    # estimator's own pole at -0.005 (measured 2.3 %).
    np.testing.assert_allclose(estimate[1:], math.exp(-T) * torques[:-1, 0], atol=0.03 * 1.1e-3)
    alpha = math.exp(-30.0 * T)
    filtered = signal.lfilter([1.0 - alpha], [1.0, -alpha], estimate)
    np.testing.assert_allclose(l1.array("adaptive_input")[:, 1], -filtered, rtol=1e-9, atol=1e-18)
    # Its variance is (1 - a) / (1 + a) = 0.149 of the estimate's for white input (measured 0.15).
    ratio = np.var(filtered[20:]) / np.var(estimate[20:])
    assert ratio == pytest.approx((1 - alpha) / (1 + alpha), rel=0.25)  # sampling spread of 280 samples


def test_l1_full_compensation_removes_a_horizontal_force():
    """A horizontal push is unmatched: L1Quad (matched only) leaves the geometric offset, FULL removes it."""
    force = (0.02, 0.0, 0.0)
    full = _fast_l1(adaptation=L1Parameters(force_compensation=ForceCompensation.FULL))
    matched = fly(PushedPlant(force), _fast_l1(), hold_origin, duration=2.0)
    compensated = fly(PushedPlant(force), full, hold_origin, duration=2.0)
    plain = fly(PushedPlant(force), _augmented_baseline(), hold_origin, duration=2.0)
    offset = -force[0] / GeometricGains.pole_placement(PARAMS, T).position  # error = reference - position
    assert plain.position_error[-1, 0] == pytest.approx(offset, rel=0.02)  # tilted thrust: 2 % nonlinearity
    assert matched.position_error[-1, 0] == pytest.approx(offset, rel=0.02)
    assert abs(compensated.position_error[-1, 0]) < 0.012 * abs(offset)  # measured 0.010
    # y and z: 1e-9 N of a 0.02 N push (model error while tilted).
    np.testing.assert_allclose(full.force_estimate, np.array(force) * math.exp(-T), rtol=1e-3, atol=1e-7)


# ---------------------------------------------------------------------------------- INDI: the filter
def test_butterworth_matches_scipy_and_its_closed_form_step_response():
    """Coefficients equal scipy's digital Butterworth; the step response equals the residue formula."""
    cutoff = 30.0
    lowpass = ButterworthLowPass(cutoff, T, 1)
    b, a = signal.butter(2, cutoff / (2 * math.pi), fs=1.0 / T)
    np.testing.assert_allclose([lowpass.b0, lowpass.b1, lowpass.b2], b, rtol=1e-12)
    np.testing.assert_allclose([1.0, lowpass.a1, lowpass.a2], a, rtol=1e-12)
    # |H| at the cutoff is exactly 1/sqrt(2) (prewarped bilinear transform), 1 at DC, 0 at Nyquist.
    _, h = signal.freqz(b, a, worN=[0.0, cutoff * T, math.pi])
    np.testing.assert_allclose(np.abs(h), [1.0, math.sqrt(0.5), 0.0], atol=1e-12)
    # Step response y[n] = 1 + 2 Re(R p^n): Y(z) = b0 (1 + z^-1)^2 / ((1 - z^-1)(1 - p z^-1)(1 - p* z^-1)).
    p = np.roots([1.0, lowpass.a1, lowpass.a2])[0]
    residue = lowpass.b0 * (1 + 1 / p) ** 2 / ((1 - 1 / p) * (1 - np.conj(p) / p))
    n = np.arange(60)
    closed_form = 1.0 + 2.0 * np.real(residue * p**n)
    response = [lowpass.step((1.0,))[0] for _ in n]
    np.testing.assert_allclose(response, closed_form, atol=1e-13)


def test_butterworth_reset_is_at_rest():
    lowpass = ButterworthLowPass(30.0, T, 2)
    lowpass.reset((0.392, -1.5))
    for _ in range(5):
        np.testing.assert_allclose(lowpass.step((0.392, -1.5)), (0.392, -1.5), rtol=1e-14)


# ----------------------------------------------------------------------- INDI: the incremental law
@pytest.mark.parametrize("axis", [0, 1, 2])
@pytest.mark.parametrize("inertia_scale", [0.6, 1.6])
def test_indi_tracks_angular_acceleration_with_a_wrong_inertia(axis, inertia_scale, plant):
    """Smeur's defining property: with J_model = s J and a constant torque disturbance, the achieved
    angular acceleration converges to the commanded nu; NDI (M = J_model nu) misses by the analytic
    nu (s - 1) + d / J.

    One axis at a time, so that no gyroscopic coupling ramps up (a ramping disturbance leaves INDI the
    filter's lag times its slope).
    """
    nu = [0.0, 0.0, 0.0]
    nu[axis] = (10.0, -8.0, 4.0)[axis]
    torque = [0.0, 0.0, 0.0]
    torque[axis] = 1e-4  # N m: 4.8, 4.8 and 2.4 rad/s^2
    model_inertia = tuple(inertia_scale * j for j in PARAMS.inertia)
    for incremental in (True, False):
        plant.reset()
        inner = AngularAccelerationINDI(model_inertia, T, 30.0)
        yaw = YawReactionCompensator(PARAMS, T)
        achieved = []
        for _ in range(100):
            before = plant.state
            rates = (before.p, before.q, before.r)
            moments = inner.moments(rates, tuple(nu)) if incremental else tuple(j * a for j, a in zip(model_inertia, nu))
            inner.applied(moments)
            plant.step_controls((PARAMS.hover_thrust, moments[0], moments[1], yaw.u4(moments[2])),
                                disturbance_torque=torque)
            after = plant.state
            achieved.append(((after.p - before.p) / T, (after.q - before.q) / T, (after.r - before.r) / T))
        final = np.array(achieved[-1])
        ndi_miss = nu[axis] * inertia_scale + torque[axis] / PARAMS.inertia[axis]
        # The first period nothing has been measured yet: INDI's first command is NDI's, and misses alike.
        assert achieved[0][axis] == pytest.approx(ndi_miss, rel=1e-3)
        if incremental:
            np.testing.assert_allclose(final, nu, atol=2e-3)  # rad/s^2 after 1 s; measured <= 6e-4
        else:
            assert final[axis] == pytest.approx(ndi_miss, rel=1e-3)


def _fast_indi(params: QuadrotorParams = PARAMS) -> INDIController:
    """INDI on the instant-loop poles (6 and 30 rad/s): the settling times and bounds below are that design's;
    the increments they test do not depend on the gains."""
    return INDIController(params, gains=INDIGains.pole_placement(T))


def test_indi_closed_loop_with_a_wrong_inertia_still_follows_its_angular_acceleration_command(plant):
    """The whole INDI with J_model = 1.6 J recovers a 0.3 rad roll offset like the exact model does."""
    exact = fly(plant, _fast_indi(), hold_origin, duration=2.0, initial_state=State(0, 0, 0, 0, 0, 0, 0.3, 0, 0, 0, 0, 0))
    wrong = Logged(_fast_indi(ModelMismatch.assumed(PARAMS, 0.0, 0.6)), "angular_acceleration_command",
                   "measured_angular_acceleration")
    result = fly(plant, wrong, hold_origin, duration=2.0, initial_state=State(0, 0, 0, 0, 0, 0, 0.3, 0, 0, 0, 0, 0))
    assert result.outcome is Outcome.COMPLETED
    assert np.abs(result.state[100:, 6]).max() < 0.01  # level after 1 s; measured 1.4e-3 (exact J: 1.4e-3)
    assert np.abs(result.state[100:] - exact.state[100:]).max() < 0.01
    commanded = wrong.array("angular_acceleration_command")[:-1, 0]
    achieved = wrong.array("measured_angular_acceleration")[1:, 0]  # the period after each command
    late = slice(30, None)
    assert np.abs(achieved[late] - commanded[late]).max() < 0.05 * np.abs(commanded).max()  # measured 0.03


def test_indi_holds_hover_under_a_mass_error_where_the_geometric_law_sags(plant):
    """The vehicle 30 % heavier than the model: a wrong mass is a wrong effectiveness, the increment absorbs it."""
    result = fly(plant, _fast_indi(LIGHT), hold_origin, duration=3.0)
    plain = fly(plant, _augmented_baseline(LIGHT), hold_origin, duration=3.0)
    assert abs(plain.position_error[-1, 2]) > 0.1  # m: the analytic (m - m_model) g / k_x = 0.118
    assert np.abs(result.position_error[-1]).max() < 1e-5  # m; measured 5e-7
    assert np.abs(result.state[-1, 3:6]).max() < 1e-5


def test_indi_gains_are_the_geometric_poles_per_unit_mass():
    gains = INDIGains.pole_placement(T)
    geometric = GeometricGains.pole_placement(PARAMS, T)
    assert gains.position == pytest.approx(geometric.position / PARAMS.mass, rel=1e-12)
    assert gains.velocity == pytest.approx(geometric.velocity / PARAMS.mass, rel=1e-12)
    assert gains.attitude == pytest.approx(geometric.attitude / PARAMS.inertia_x, rel=1e-12)
    assert gains.rate == pytest.approx(geometric.rate / PARAMS.inertia_x, rel=1e-12)
    assert gains.filter_cutoff == pytest.approx(30.0)
    # The default: the geometric delay design per unit mass and inertia, the same poles as GeometricController().
    default, geometric = INDIController().gains, GeometricController().gains
    assert default == INDIGains.for_delay(T)
    assert default.position == pytest.approx(geometric.position / PARAMS.mass, rel=1e-12)
    assert default.velocity == pytest.approx(geometric.velocity / PARAMS.mass, rel=1e-12)
    assert default.attitude == pytest.approx(geometric.attitude / PARAMS.inertia_x, rel=1e-12)
    assert default.rate == pytest.approx(geometric.rate / PARAMS.inertia_x, rel=1e-12)
    assert default.filter_cutoff == pytest.approx(30.0)


# ------------------------------------------------------------------------------ both: whole flights
@pytest.fixture(scope="module")
def geometric_spiral_errors(plant):
    """Per-axis RMSE over t >= 10 s of the geometric baseline on Eq. 20's spiral, nominal and disturbed."""
    return [_late_spiral_rmse(plant, make_baseline("geometric"), disturbance) for disturbance in _spiral_disturbances()]


def _spiral_disturbances():
    return None, WhiteNoiseRollMoment().samples(4000, np.random.default_rng(0))


def _late_spiral_rmse(plant, controller, disturbance) -> np.ndarray:
    result = fly(plant, controller, Spiral(), duration=40.0, inputs=EffectPlan(disturbance_torque=disturbance))
    assert result.outcome is Outcome.COMPLETED
    late = result.position_error[result.time >= 10.0]
    return np.sqrt(np.mean(late**2, axis=0))


@pytest.mark.parametrize("name", ["l1", "indi"])
def test_flies_the_whole_spiral(name, plant, geometric_spiral_errors):
    """Eq. 20's 40 s spiral, nominal and under the paper's white-noise roll moment: completed, and in steady
    tracking at least as accurate as the geometric controller whose law (and delay-design gains) each
    augments, on every axis. Measured (m, x/y/z): geometric 0.190/0.193/0.032, disturbed 0.194/0.470/0.190;
    l1 0.189/0.191/0.012 and 0.189/0.194/0.006; indi 0.018/0.018/0.004 and 0.022/0.036/0.023."""
    for disturbance, geometric in zip(_spiral_disturbances(), geometric_spiral_errors):
        errors = _late_spiral_rmse(plant, make_baseline(name), disturbance)
        assert np.all(errors <= geometric)


@dataclass(frozen=True)
class _CircleReference:
    position: tuple
    velocity: tuple
    acceleration: tuple
    jerk: tuple
    yaw: float = 0.0
    yaw_rate: float = 0.0


def _circle(t: float, with_jerk: bool) -> _CircleReference:
    """r = 2 m at 0.2 Hz, z = 1 m; the jerk zero unless asked for."""
    r, w = 2.0, 2.0 * math.pi * 0.2
    c, s = math.cos(w * t), math.sin(w * t)
    jerk = (r * w**3 * s, -r * w**3 * c, 0.0) if with_jerk else (0.0, 0.0, 0.0)
    return _CircleReference((r * c, r * s, 1.0), (-r * w * s, r * w * c, 0.0), (-r * w * w * c, -r * w * w * s, 0.0), jerk)


def test_indi_feeds_the_reference_jerk_forward(plant):
    """Tal & Karaman's flatness feed-forward: given the jerk, the attitude loop no longer lags the turning
    thrust direction on a circle (without it: ~6 mm of steady error, the geometric law's too)."""
    errors = []
    for with_jerk in (False, True):
        result = fly(plant, INDIController(), lambda t: _circle(t, with_jerk), duration=10.0)
        late = result.position_error[result.time >= 5.0]
        errors.append(np.sqrt(np.mean(np.sum(late**2, axis=1))))
    assert errors[0] > 4e-3  # m; measured 6.2e-3
    assert errors[1] < 0.15 * errors[0]  # measured 0.06
