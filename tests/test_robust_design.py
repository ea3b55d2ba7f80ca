"""The delay design (docs/robust.md): the loop-margin tools against a closed form, and every controller's stated margin."""

from __future__ import annotations

import math

import numpy as np
import pytest

from acnfc.baselines import make_baseline
from acnfc.baselines.geometric import GeometricController, GeometricGains
from acnfc.baselines.indi import INDIController, INDIGains
from acnfc.baselines.l1 import L1AdaptiveGeometric
from acnfc.baselines.linear_hover import (
    CascadeAxisGains,
    cascade_axis_loop,
    discrete_pid_pole_placement,
    double_integrator_loop,
    loop_margins,
)
from acnfc.baselines.mpc import LinearMPC
from acnfc.baselines.pid import CascadedPID, PIDGains
from acnfc.cascade import ACNFCCascade, CascadeOptions, LoopGains
from acnfc.critics import Critic
from models import QuadrotorParams
from sims.effects.plan import EffectPlan
from sims.flight.loop import fly
from sims.plant import QuadrotorPlant
from sims.flight.result import Outcome
from sims.trajectory import Spiral

PARAMS = QuadrotorParams()
T = 0.01
DELAY = 2
# The designs bisect on a 4000-point frequency grid, the checks here use 20000: crossovers interpolated on
# the two grids differ by ~1e-4 deg, hence 45 - 1e-3 in the margin checks below.


@pytest.mark.parametrize("delay", [0, 1, 2])
def test_margins_of_a_delayed_integrator_match_the_closed_form(delay):
    """L(z) = k T z^-d / (z - 1): |L| = 1 at w_c = (2/T) asin(kT/2), PM = pi/2 - w_c T/2 - d w_c T."""
    k = 20.0
    n = 1 + delay
    a = np.zeros((n, n))
    b = np.zeros((n, 1))
    a[0, 0] = 1.0
    if delay:
        a[0, 1] = T  # y += T * (the command sent d periods ago)
        for i in range(1, delay):
            a[i, i + 1] = 1.0
        b[delay, 0] = 1.0
    else:
        b[0, 0] = T
    c = np.zeros((1, n))
    c[0, 0] = -k
    margins = loop_margins(a, b, c, T)
    w_c = 2.0 / T * math.asin(k * T / 2.0)
    assert margins.crossover_rad_s == pytest.approx(w_c, rel=1e-4)  # grid interpolation: 20000 log points
    expected = math.degrees(math.pi / 2 - w_c * T / 2 - delay * w_c * T)
    assert margins.phase_margin_deg == pytest.approx(expected, abs=0.02)
    assert margins.spectral_radius < 1.0


def test_the_linear_cascade_is_the_exact_sampled_chain_of_integrators():
    """With no control (all gains 0) one period of the model is exp(A T) of p' = v, v' = g theta, theta' = w."""
    from scipy.linalg import expm

    a, b, c = cascade_axis_loop(CascadeAxisGains(1e-300, 0.0, 1e-300, 0.0), period=T, delay=0, broken_at="inner")
    continuous = np.zeros((5, 5))
    continuous[0, 1], continuous[1, 2], continuous[2, 3], continuous[3, 4] = 1.0, 9.81, 1.0, 1.0
    exact = expm(continuous * T)
    np.testing.assert_allclose(a[:4, :4], exact[:4, :4], rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(b[:4, 0], exact[:4, 4], rtol=1e-12, atol=1e-18)


def _cascade_margins(gains: CascadeAxisGains, delay: int) -> list[float]:
    return [loop_margins(*cascade_axis_loop(gains, period=T, delay=delay, broken_at=where), T)
            for where in ("inner", "outer")]


def test_flight_preset_gains_keep_45_degrees_at_two_periods():
    gains = CascadeOptions.flight().gains
    assert gains == LoopGains.for_delay(attitude_reference_filter=0.2)
    (w_pos, z_pos), (w_att, z_att) = gains.position, gains.attitude
    alpha = 0.2 / (0.2 + T)
    cascade = CascadeAxisGains(w_pos**2, 2 * z_pos * w_pos, w_att**2, 2 * z_att * w_att,
                               reference_rate_weight=1.0, reference_rate_filter=alpha)
    for margins in _cascade_margins(cascade, DELAY):
        assert margins.spectral_radius < 1.0
        assert margins.phase_margin_deg >= 45.0 - 1e-3
    # With less delay the attitude loop gains margin; the position loop's stays at 44.9 deg (set by the
    # closed attitude loop and the reference-rate filter, not by the delay: measured 44.85, 44.91, 45.0).
    for delay in (0, 1):
        inner, outer = _cascade_margins(cascade, delay)
        assert inner.phase_margin_deg > 50.0 and outer.phase_margin_deg > 44.5
    for w, zeta in (gains.altitude, gains.yaw):
        margins = loop_margins(*double_integrator_loop(w * w, 2 * zeta * w, period=T, delay=DELAY), T)
        assert margins.phase_margin_deg >= 45.0 - 1e-3 and margins.gain_margin > 2.0
    # And the reproduction's gains do not: their attitude loop has 6 deg left at 2 periods.
    w, zeta = LoopGains().attitude
    old = loop_margins(*double_integrator_loop(w * w, 2 * zeta * w, period=T, delay=DELAY), T)
    assert old.phase_margin_deg < 10.0


def test_pid_and_geometric_defaults_keep_their_stated_margins_at_two_periods():
    pid = CascadedPID().gains
    assert pid == PIDGains.for_delay(PARAMS, T)
    inner = (pid.phi.kp / PARAMS.inertia_x, pid.phi.ki / PARAMS.inertia_x, pid.phi.kd / PARAMS.inertia_x)  # torque -> accel
    cascade = CascadeAxisGains(pid.x.kp, pid.x.kd, inner[0], inner[2], outer_ki=pid.x.ki, inner_ki=inner[1])
    attitude, position = _cascade_margins(cascade, DELAY)
    assert attitude.phase_margin_deg >= 45.0 - 1e-3 and position.phase_margin_deg >= 25.0 - 1e-3
    z = loop_margins(*double_integrator_loop(pid.z.kp, pid.z.kd, pid.z.ki, period=T, delay=DELAY), T)
    assert z.phase_margin_deg >= 45.0 - 1e-3
    yaw = [v / PARAMS.inertia_z for v in (pid.psi.kp, pid.psi.kd, pid.psi.ki)]
    lagged = loop_margins(*double_integrator_loop(*yaw, period=T, delay=DELAY, rotor_lag=0.03), T)
    assert lagged.phase_margin_deg >= 45.0 - 1e-3
    # The instant-loop design (w_att T = 0.3) is unstable with those 20 ms.
    fast = PIDGains.derive(PARAMS, T)
    kp, ki, kd = discrete_pid_pole_placement(1.0, fast.attitude_pole, T)
    assert loop_margins(*double_integrator_loop(kp, kd, ki, period=T, delay=DELAY), T).spectral_radius > 1.0

    geo = GeometricController().gains
    assert geo == GeometricGains.for_delay(PARAMS, T)
    j, m = PARAMS.inertia_x, PARAMS.mass
    cascade = CascadeAxisGains(geo.position / m, geo.velocity / m, geo.attitude / j, geo.rate / j)
    for margins in _cascade_margins(cascade, DELAY):
        assert margins.phase_margin_deg >= 45.0 - 1e-3 and margins.spectral_radius < 1.0
    fast = GeometricGains.pole_placement(PARAMS, T)
    cascade = CascadeAxisGains(fast.position / m, fast.velocity / m, fast.attitude / j, fast.rate / j)
    assert min(mg.phase_margin_deg for mg in _cascade_margins(cascade, DELAY)) < 0.0


@pytest.fixture(scope="module")
def plant() -> QuadrotorPlant:
    return QuadrotorPlant()


def _controllers():
    yield "flight-fuzzy", lambda: ACNFCCascade(Critic.FUZZY, CascadeOptions.flight())
    yield "flight-pd", lambda: ACNFCCascade(Critic.PD, CascadeOptions.flight())
    yield "pid", CascadedPID
    yield "geometric", GeometricController
    yield "mpc", LinearMPC
    yield "l1", L1AdaptiveGeometric
    yield "indi", INDIController
    yield "rl", lambda: make_baseline("rl")  # the shipped policy, trained under drawn delays (docs/rl.md)


@pytest.mark.parametrize("name, build", list(_controllers()), ids=[n for n, _ in _controllers()])
def test_two_periods_of_delay_do_not_topple_any_controller(name, build, plant):
    """3 s of Eq. 20's spiral from rest (5.1 m/s behind at t = 0) with every command 20 ms late."""
    result = fly(plant, build(), Spiral(), duration=3.0, inputs=EffectPlan(control_delay=2))
    assert result.outcome is Outcome.COMPLETED, result.message
    assert np.abs(result.state[:, 6:8]).max() < math.radians(60.0)  # measured 0.69-0.99 rad (rl 0.96)
    error = np.linalg.norm(result.position_error, axis=1)
    assert error[-50:].max() < 1.5  # m, still catching up on the spiral at 3 s; measured 0.03-0.72


@pytest.mark.parametrize("build", [lambda: CascadedPID(gains=PIDGains.derive(PARAMS, T)),
                                   lambda: GeometricController(gains=GeometricGains.pole_placement(PARAMS, T)),
                                   lambda: L1AdaptiveGeometric(gains=GeometricGains.pole_placement(PARAMS, T)),
                                   lambda: INDIController(gains=INDIGains.pole_placement(T))],
                         ids=["pid", "geometric", "l1", "indi"])
def test_the_instant_loop_designs_topple_at_two_periods(build, plant):
    """What the delay design is for: the previous defaults diverge within 0.2 s on the same flight."""
    result = fly(plant, build(), Spiral(), duration=3.0, inputs=EffectPlan(control_delay=2))
    assert result.outcome is Outcome.DIVERGED


def test_delay_augmented_mpc_plans_from_the_state_its_commands_in_transit_reach():
    """The delay line is the delay-free MPC started d periods ahead: with the hover commands in transit and a
    level start, MPC(delay=2) at x equals MPC(delay=0) at Ad^2 x, to rounding."""
    from acnfc.baselines.linear_hover import discrete_hover_model
    from acnfc.baselines.mpc import MPCOptions
    from models.state import State
    from sims.trajectory import Reference

    def hold(t: float) -> Reference:
        return Reference((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))

    delayed = LinearMPC(PARAMS, control_period=T, options=MPCOptions(delay=2, rotor_lag=0.0))
    instant = LinearMPC(PARAMS, control_period=T, options=MPCOptions(delay=0, rotor_lag=0.0))
    start = State(0.02, -0.01, 0.005, 0.3, -0.2, 0.1, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    ad, _ = discrete_hover_model(PARAMS, T)
    ahead = np.linalg.matrix_power(ad, 2) @ np.append(start.as_array(), 0.0)
    assert abs(ahead[6]) + abs(ahead[7]) < 1e-12  # still level: the trim is the same
    np.testing.assert_allclose(delayed.step(0.0, start, hold(0.0)).controls,
                               instant.step(0.0, State.from_array(ahead[:12]), hold(0.0)).controls,
                               rtol=1e-9, atol=1e-12)
