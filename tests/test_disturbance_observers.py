"""The cascade's disturbance observers in isolation (no plant): ``acceleration_observer`` and ``moment_observer``
estimate what their docstrings say (acnfc/options.py, ``ACNFCCascade._observe``) and take it off the commands.

On the interpreted path, whose attributes hold the estimates; the fused kernel is that path bit for bit
(tests/test_acnfc_fused.py flies these options on both)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from acnfc.cascade import ACNFCCascade, CascadeOptions
from acnfc.critics import Critic
from models.params import QuadrotorParams
from models.state import State
from sims.trajectory import Reference

_DT = 0.01
_HOVER = Reference((0.0, 0.0, 1.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 0.0, 0.0, jerk=(0.0, 0.0, 0.0))


def _cascade(options: CascadeOptions) -> ACNFCCascade:
    cascade = ACNFCCascade(Critic.PD, options)
    cascade._fused = None  # the interpreted path, whose attributes the tests read
    return cascade


def _direction(phi: float, theta: float, psi: float) -> np.ndarray:
    return np.array([math.cos(phi) * math.sin(theta) * math.cos(psi) + math.sin(phi) * math.sin(psi),
                     math.cos(phi) * math.sin(theta) * math.sin(psi) - math.sin(phi) * math.cos(psi),
                     math.cos(phi) * math.cos(theta)])


def _fly_open_loop(cascade: ACNFCCascade, *, force: np.ndarray, angular: np.ndarray, mass_ratio: float = 1.0,
                   attitude: tuple[float, float, float] = (0.05, -0.04, 0.3), n: int = 400) -> None:
    """n periods of a vehicle held at a fixed attitude whose velocity and body rates integrate what the
    cascade's realised controls give by Eq. 3 and Eq. 5 (a true mass ``mass_ratio`` times the assumed one) plus the
    constant ``force`` (m/s^2) and ``angular`` (rad/s^2) disturbances; the position stays on the reference."""
    p = cascade.params
    phi, theta, psi = attitude
    b3 = _direction(phi, theta, psi)
    velocity, rates = np.zeros(3), np.zeros(3)
    for k in range(n):
        state = State(0.0, 0.0, 1.0, *velocity.tolist(), phi, theta, psi, *rates.tolist())
        cascade.step(k * _DT, state, _HOVER)
        u1, u2, u3, u4 = cascade._observed[9:13]  # the realised controls the model of _observe uses
        acceleration = u1 / (mass_ratio * p.mass) * b3 - np.array([0.0, 0.0, p.gravity]) + force
        velocity = velocity + _DT * acceleration
        ix, iy, iz = p.inertia_x, p.inertia_y, p.inertia_z
        pr, qr, rr = rates  # Eq. 5 with the rates of the period's start (as the observer's model)
        rates = rates + _DT * (np.array([(u2 + (iy - iz) * qr * rr) / ix, (u3 + (iz - ix) * rr * pr) / iy,
                                         (u4 + (ix - iy) * pr * qr) / iz]) + angular)


def test_both_are_off_in_the_reproduction_and_the_paper_variants() -> None:
    for options in (CascadeOptions(), CascadeOptions.literal(), CascadeOptions.robust()):
        assert options.acceleration_observer is None and options.moment_observer is None


@pytest.mark.parametrize("name", ["acceleration_observer", "moment_observer"])
@pytest.mark.parametrize("value", [0.0, -0.1, math.inf, math.nan])
def test_a_time_constant_must_be_positive(name: str, value: float) -> None:
    with pytest.raises(ValueError, match=name):
        CascadeOptions(**{name: value})


#: The flight preset with the acceleration observer alone, without Eq. 4's drag in its model (the open-loop
#: vehicle of these tests has no drag).
_TRANSLATIONAL = CascadeOptions.flight().replace(acceleration_observer=0.1, moment_observer=None,
                                                 drag_feedforward=False)


def test_the_acceleration_observer_converges_to_a_constant_force() -> None:
    cascade = _cascade(_TRANSLATIONAL)
    force = np.array([0.4, -0.3, 0.7])
    _fly_open_loop(cascade, force=force, angular=np.zeros(3))
    # 400 periods = 40 time constants of the low-pass: the first-order estimate has converged. Horizontally
    # it is the force less the share of the vertical one that the measured lift attributes to the thrust
    # (the mass-free model: the lift is (g + z'') / b_z).
    b = _direction(0.05, -0.04, 0.3)
    expected = [force[0] - force[2] * b[0] / b[2], force[1] - force[2] * b[1] / b[2], force[2]]
    np.testing.assert_allclose(cascade._acceleration_disturbance, expected, atol=1e-9)


def test_drag_feedforward_puts_eq_4_in_the_model() -> None:
    # With drag_feedforward the feed-forward cancels Eq. 4's drag already: the observer's model has it, so a
    # vehicle with that drag and no other force shows no disturbance.
    cascade = _cascade(_TRANSLATIONAL.replace(drag_feedforward=True))
    p = cascade.params
    k = np.array(p.drag_gains)
    phi, theta, psi = 0.05, -0.04, 0.3
    b3 = _direction(phi, theta, psi)
    velocity = np.array([1.5, -1.0, 0.3])
    for n in range(300):
        state = State(0.0, 0.0, 1.0, *velocity.tolist(), phi, theta, psi, 0.0, 0.0, 0.0)
        cascade.step(n * _DT, state, _HOVER)
        u1 = cascade._observed[9]
        drag = -k * velocity * np.abs(velocity) / p.mass  # Eq. 4 at the period's starting velocity
        velocity = velocity + _DT * (u1 / p.mass * b3 - np.array([0.0, 0.0, p.gravity]) + drag)
    np.testing.assert_allclose(cascade._acceleration_disturbance, 0.0, atol=1e-9)


def test_an_unknown_mass_shows_vertically_only() -> None:
    # A vehicle 30 % heavier than assumed: the thrust gives 1/1.3 of the modelled acceleration along b3. The
    # vertical estimate holds the deficit; the horizontal one (against the measured lift) holds no force.
    cascade = _cascade(_TRANSLATIONAL)
    _fly_open_loop(cascade, force=np.zeros(3), angular=np.zeros(3), mass_ratio=1.3)
    dx, dy, dz = cascade._acceleration_disturbance
    u1 = cascade._observed[9]
    b3z = _direction(0.05, -0.04, 0.3)[2]
    assert abs(dx) < 1e-9 and abs(dy) < 1e-9
    # the deficit of the last periods' thrust (the command varies little once the loops settle)
    assert dz == pytest.approx(u1 / cascade.params.mass * b3z * (1 / 1.3 - 1), rel=1e-3)
    assert dz < -0.5


def test_the_moment_observer_converges_to_a_constant_angular_acceleration_and_takes_it_off_u2_u4() -> None:
    options = CascadeOptions.flight().replace(acceleration_observer=None, moment_observer=0.05)
    cascade = _cascade(options)
    angular = np.array([30.0, -20.0, 5.0])
    _fly_open_loop(cascade, force=np.zeros(3), angular=angular)
    np.testing.assert_allclose(cascade._angular_disturbance, angular, rtol=1e-6, atol=1e-9)
    # The same period with the estimate and without it differs by exactly I d in U2..U4.
    p = cascade.params
    state = State(0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.05, -0.04, 0.3, 0.0, 0.0, 0.0)
    without = _cascade(options.replace(moment_observer=None))
    estimate = cascade._angular_disturbance
    cascade.reset()  # both from rest: the observer has no last period, so its estimate is kept at 0 ...
    cascade._angular_disturbance = estimate  # ... but for this one, set by hand
    a, b = cascade.step(0.0, state, _HOVER).controls, without.step(0.0, state, _HOVER).controls
    assert a[0] == b[0]
    np.testing.assert_allclose(np.subtract(b[1:], a[1:]), [p.inertia_x * estimate[0], p.inertia_y * estimate[1],
                                                          p.inertia_z * estimate[2]], rtol=1e-12, atol=1e-15)


def test_a_saturated_command_does_not_wind_the_moment_estimate_up() -> None:
    # A disturbance larger than the rotors can answer: the commands saturate, and because the model uses the
    # realised controls the estimate still converges to the disturbance instead of growing without bound.
    options = CascadeOptions.flight().replace(acceleration_observer=None, moment_observer=0.05)
    cascade = _cascade(options)
    p = QuadrotorParams()
    angular = np.array([1.5 * 4 * p.thrust_coefficient * p.arm_moment * p.rotor_speed_max ** 2 / p.inertia_x, 0, 0])
    _fly_open_loop(cascade, force=np.zeros(3), angular=angular)
    assert cascade.saturates(*cascade._observed[9:13]) or cascade._saturated
    np.testing.assert_allclose(cascade._angular_disturbance, angular, rtol=1e-6, atol=1e-9)


def test_reset_forgets_the_estimates() -> None:
    cascade = _cascade(CascadeOptions.flight().replace(acceleration_observer=0.1, moment_observer=0.05))
    _fly_open_loop(cascade, force=np.array([0.3, 0.0, 0.0]), angular=np.array([5.0, 0.0, 0.0]), n=50)
    assert cascade._acceleration_disturbance != (0.0, 0.0, 0.0) and cascade._angular_disturbance != (0.0, 0.0, 0.0)
    cascade.reset()
    assert cascade._observed is None
    assert cascade._acceleration_disturbance == (0.0, 0.0, 0.0) == cascade._angular_disturbance
