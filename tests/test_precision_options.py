"""The cascade's precision switches in isolation (no plant): ``exact_tilt``, ``drag_feedforward`` and
``tilt_acceleration_feedforward`` do what their docstrings say (acnfc/options.py, acnfc/cascade.py).

Each test holds the vehicle exactly on the reference (position and velocity errors zero, so that every
position network outputs its bias, 0 for the pole-placement seed): what the cascade commands is then the
feed-forward alone, and Eq. 3 (``models.analytic``) tells what acceleration that command gives.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from acnfc.cascade import ACNFCCascade, CascadeOptions, ThrustOutput
from acnfc.critics import Critic
from acnfc.tables import Axis
from models import QuadrotorParams, State
from models.analytic import air_drag, rotation_matrix
from sims.trajectory import Reference

PARAMS = QuadrotorParams()
G = PARAMS.gravity


def _on_reference(reference: Reference, phi: float = 0.0, theta: float = 0.0, psi: float = 0.0) -> State:
    (x, y, z), (vx, vy, vz) = reference.position, reference.velocity
    return State(x, y, z, vx, vy, vz, phi, theta, psi, 0.0, 0.0, 0.0)


def _reference(acceleration=(3.2, -1.9, 0.8), velocity=(0.0, 0.0, 0.0), jerk=(0.0, 0.0, 0.0)) -> Reference:
    return Reference((1.0, 2.0, 1.0), velocity, acceleration, 0.0, 0.0, jerk=jerk)


def _delivered(cascade: ACNFCCascade, reference: Reference, psi: float = 0.0, drag: bool = False) -> np.ndarray:
    """Eq. 3's acceleration when the vehicle holds the attitude the cascade asks for, with the U1 it then
    commands (the z loop's tilt compensation at that attitude)."""
    phi_d, theta_d, _ = cascade.step(0.0, _on_reference(reference, psi=psi), reference).attitude_reference
    cascade.reset()
    state = _on_reference(reference, phi_d, theta_d, psi)
    u1 = cascade.step(0.0, state, reference).controls[0]
    cascade.reset()
    thrust = u1 / PARAMS.mass * rotation_matrix(phi_d, theta_d, psi)[:, 2] - np.array([0.0, 0.0, G])
    if drag:
        thrust += air_drag(np.array(reference.velocity), PARAMS) / PARAMS.mass
    return thrust


_BASE = dict(reference_feedforward=True, tilt_limit=None, thrust_tilt_floor=0.2)


@pytest.mark.parametrize("psi", [0.0, 0.6])
def test_exact_tilt_delivers_the_commanded_acceleration_through_eq_3(psi: float) -> None:
    reference = _reference()
    exact = ACNFCCascade(Critic.PD, CascadeOptions(exact_tilt=True, yaw_rotation=True, **_BASE))
    small = ACNFCCascade(Critic.PD, CascadeOptions(yaw_rotation=True, **_BASE))
    delivered = _delivered(exact, reference, psi)
    assert delivered == pytest.approx(reference.acceleration, abs=1e-12)
    # The small-angle reading a / g over-delivers (tan(a / g) > a / g) by several percent at 0.34 rad.
    error = np.abs(_delivered(small, reference, psi) - reference.acceleration)
    assert error.max() > 0.1


def test_exact_tilt_is_the_atan_of_the_acceleration_over_the_lift() -> None:
    ax, ay, az = 3.2, -1.9, 0.8
    cascade = ACNFCCascade(Critic.PD, CascadeOptions(exact_tilt=True, **_BASE))
    reference = _reference((ax, ay, az))
    phi_d, theta_d, _ = cascade.step(0.0, _on_reference(reference), reference).attitude_reference
    assert theta_d == pytest.approx(math.atan(ax / (G + az)), rel=1e-14)
    assert phi_d == pytest.approx(math.atan(-ay * math.cos(theta_d) / (G + az)), rel=1e-14)


def test_exact_tilt_divides_by_the_references_lift_not_the_z_command() -> None:
    # The lift is g + the reference's a_z, whatever the z loop commands: with U1 in N, and with the vehicle
    # 0.3 m below the reference (the z loop then asks for more than a_z). A reference falling faster than
    # 0.9 g is floored at 0.1 g: the tilt keeps the sign of a / g and stays below pi / 2. Without reference
    # feed-forward there is no feed-forward tilt to map: the switch changes nothing.
    force = ACNFCCascade(Critic.PD, CascadeOptions(exact_tilt=True, thrust_output=ThrustOutput.FORCE, **_BASE))
    reference = _reference((3.2, 0.0, -5.0))
    _, theta_d, _ = force.step(0.0, _on_reference(reference), reference).attitude_reference
    assert theta_d == pytest.approx(math.atan(3.2 / (G - 5.0)), rel=1e-14)
    low = ACNFCCascade(Critic.PD, CascadeOptions(exact_tilt=True, **_BASE))
    reference = _reference((3.2, 0.0, 0.5))
    (x, y, z), (vx, vy, vz) = reference.position, reference.velocity
    command = low.step(0.0, State(x, y, z - 0.3, vx, vy, vz, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0), reference)
    _, theta_d, _ = command.attitude_reference
    assert command.controls[0] > PARAMS.mass * (G + 0.5 + 1.0)  # the z loop asks for well over a_z ...
    assert theta_d == pytest.approx(math.atan(3.2 / (G + 0.5)), rel=1e-14)  # ... the tilt does not follow it
    falling = ACNFCCascade(Critic.PD, CascadeOptions(exact_tilt=True, **_BASE))
    reference = _reference((1.0, -1.0, -12.0))
    phi_d, theta_d, _ = falling.step(0.0, _on_reference(reference), reference).attitude_reference
    assert theta_d == pytest.approx(math.atan(1.0 / (0.1 * G)), rel=1e-14) and 0.0 < phi_d < math.pi / 2
    base = dict(_BASE, reference_feedforward=False)
    state = State(0.8, 2.2, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    assert ACNFCCascade(Critic.PD, CascadeOptions(exact_tilt=True, **base)).step(0.0, state, reference) == \
        ACNFCCascade(Critic.PD, CascadeOptions(**base)).step(0.0, state, reference)


def test_exact_tilt_changes_the_feed_forward_only() -> None:
    # 0.2 m off in x and y with no reference acceleration: the feedback's tilt is the same bit for bit; with
    # the circle's acceleration the two differ by exactly the feed-forward's exact minus small-angle tilt.
    state = State(0.8, 2.2, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.4, 0.0, 0.0, 0.0)
    options = CascadeOptions(yaw_rotation=True, **_BASE)
    for acceleration in ((0.0, 0.0, 0.0), (3.2, -1.9, 0.8)):
        reference = _reference(acceleration)
        exact = ACNFCCascade(Critic.PD, options.replace(exact_tilt=True)).step(0.0, state, reference)
        small = ACNFCCascade(Critic.PD, options).step(0.0, state, reference)
        if acceleration == (0.0, 0.0, 0.0):
            assert exact.attitude_reference == small.attitude_reference
            continue
        ax, ay, az = acceleration
        c, s = math.cos(0.4), math.sin(0.4)
        bx, by = ax * c + ay * s, ay * c - ax * s  # the yaw frame
        theta = math.atan(bx / (G + az))
        phi = math.atan(-by * math.cos(theta) / (G + az))
        small_theta, small_phi = bx / G, -by / G
        assert exact.attitude_reference[1] - small.attitude_reference[1] == pytest.approx(theta - small_theta, abs=1e-14)
        assert exact.attitude_reference[0] - small.attitude_reference[0] == pytest.approx(phi - small_phi, abs=1e-14)


@pytest.mark.parametrize("exact", [False, True])
def test_drag_feedforward_cancels_eq_4_at_the_reference_velocity(exact: bool) -> None:
    reference = _reference(acceleration=(0.5, -0.4, 0.1), velocity=(2.5, -1.8, 0.6))
    on = ACNFCCascade(Critic.PD, CascadeOptions(exact_tilt=exact, drag_feedforward=True, **_BASE))
    off = ACNFCCascade(Critic.PD, CascadeOptions(exact_tilt=exact, **_BASE))
    # With drag on the vehicle, the feed-forward's net acceleration is the reference's (exactly with the exact
    # tilt; to the small-angle error without it), and without the switch it falls short by the drag.
    net = _delivered(on, reference, drag=True)
    short = _delivered(off, reference, drag=True)
    drag = air_drag(np.array(reference.velocity), PARAMS) / PARAMS.mass
    if exact:
        assert net == pytest.approx(reference.acceleration, abs=1e-12)
        assert short == pytest.approx(np.array(reference.acceleration) + drag, abs=1e-12)
    else:
        assert np.abs(net - reference.acceleration).max() < 0.2 * np.abs(drag).max()
    assert np.abs(drag).max() > 0.1  # 2.5 m/s: 0.12 m/s^2 on this 40 g vehicle, what the switch removes


def test_drag_feedforward_adds_the_drags_derivative_to_the_jerk_tilt_rate() -> None:
    # d/dt (k v |v| / m) = 2 k |v| a / m: in the attitude e_dot as the jerk's tilt rate is (level, still, yaw 0).
    a, v, j = (0.5, -0.4, 0.0), (2.5, -1.8, 0.0), (0.3, 0.2, 0.0)
    k, m = PARAMS.drag_gains, PARAMS.mass
    cascade = ACNFCCascade(Critic.PD, CascadeOptions(drag_feedforward=True, jerk_feedforward=True, **_BASE))
    reference = Reference((0.0, 0.0, 1.0), v, a, 0.0, 0.0, jerk=j)
    state = State(0.0, 0.0, 1.0, *v, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    cascade.step(0.0, state, reference)  # the first step: no earlier reference, only the jerk's rate counts
    jx = j[0] + 2.0 * k[0] * abs(v[0]) * a[0] / m
    jy = j[1] + 2.0 * k[1] * abs(v[1]) * a[1] / m
    assert cascade.loops[Axis.THETA].diagnostics.error_rate == pytest.approx(jx / G, rel=1e-14)
    assert cascade.loops[Axis.PHI].diagnostics.error_rate == pytest.approx(-jy / G, rel=1e-14)


def _snap_references(n: int, snap: tuple[float, float]) -> list[Reference]:
    """A reference whose jerk grows linearly (constant snap); acceleration 0 so that the tilt stays level."""
    return [Reference((0.0, 0.0, 1.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 0.0, 0.0,
                      jerk=(0.4 + snap[0] * 0.01 * k, -0.2 + snap[1] * 0.01 * k, 0.0)) for k in range(n)]


@pytest.mark.parametrize("critic", list(Critic))
def test_tilt_acceleration_feedforward_adds_inertia_times_the_snaps_tilt_acceleration(critic: Critic) -> None:
    snap = (2.0, -3.0)
    options = CascadeOptions(jerk_feedforward=True, attitude_reference_filter=0.2, **_BASE)
    on = ACNFCCascade(critic, options.replace(tilt_acceleration_feedforward=True))
    off = ACNFCCascade(critic, options)
    state = State(0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.01, -0.02, 0.0, 0.1, -0.1, 0.0)
    for k, reference in enumerate(_snap_references(6, snap)):
        a, b = on.step(0.01 * k, state, reference).controls, off.step(0.01 * k, state, reference).controls
        # The loops learn the same (the feed-forward is added after them): only U2 and U3 differ, by
        # I theta_d'' = I s_x / g and I phi_d'' = -I s_y / g (0 at the first step: no earlier rate).
        expected = (0.0, 0.0) if k == 0 else (-PARAMS.inertia_x * snap[1] / G, PARAMS.inertia_y * snap[0] / G)
        assert (a[0], a[3]) == (b[0], b[3])
        assert a[1] - b[1] == pytest.approx(expected[0], rel=1e-9, abs=1e-15), k
        assert a[2] - b[2] == pytest.approx(expected[1], rel=1e-9, abs=1e-15), k
    for loop_on, loop_off in zip(on._ordered, off._ordered):
        assert np.array_equal(loop_on.consequents, loop_off.consequents)


def test_tilt_acceleration_feedforward_needs_the_jerks_rate_and_forgets_it_on_reset() -> None:
    state = State(0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    references = _snap_references(4, (2.0, -3.0))
    without_jerk = ACNFCCascade(Critic.PD, CascadeOptions(tilt_acceleration_feedforward=True, **_BASE))
    plain = ACNFCCascade(Critic.PD, CascadeOptions(**_BASE))
    for k, reference in enumerate(references):  # no jerk_feedforward: no rate to difference, no effect
        assert without_jerk.step(0.01 * k, state, reference) == plain.step(0.01 * k, state, reference)
    cascade = ACNFCCascade(Critic.PD, CascadeOptions(jerk_feedforward=True, tilt_acceleration_feedforward=True,
                                                     **_BASE))
    first = [cascade.step(0.01 * k, state, r).controls for k, r in enumerate(references)]
    cascade.reset()
    assert [cascade.step(0.01 * k, state, r).controls for k, r in enumerate(references)] == first
