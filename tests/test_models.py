"""models/ without MuJoCo: Eq. 1's rotation, Eq. 6's Euler rates, Eqs. 3-5 against textbook oracles, the
mixer's boundaries, the quaternion conversion at the poles, parameter and enum-field validation."""

import dataclasses
import enum
import math

import numpy as np
import pytest

import models
from models import (
    Mixer,
    QuadrotorParams,
    State,
    euler_from_quat_wxyz,
    euler_rates,
    mixing_matrix,
    rotation_matrix,
    state_derivative,
)
from models.validation import check_enum_fields

PARAMS = QuadrotorParams()
ANGLES = [(0.3, -0.5, 1.1), (-1.2, 0.9, -2.7), (2.5, -1.3, 0.4)]


def elementary(axis: int, angle: float) -> np.ndarray:
    """The rotation by `angle` about coordinate axis `axis` (0 x, 1 y, 2 z)."""
    c, s = math.cos(angle), math.sin(angle)
    i, j = (axis + 1) % 3, (axis + 2) % 3  # cyclic: y rotates z towards x
    m = np.eye(3)
    m[i, i], m[i, j], m[j, i], m[j, j] = c, -s, s, c
    return m


@pytest.mark.parametrize(("phi", "theta", "psi"), ANGLES)
def test_rotation_matrix_is_rz_ry_rx(phi: float, theta: float, psi: float) -> None:
    expected = elementary(2, psi) @ elementary(1, theta) @ elementary(0, phi)
    np.testing.assert_allclose(rotation_matrix(phi, theta, psi), expected, rtol=0.0, atol=1e-15)


@pytest.mark.parametrize(("phi", "theta", "psi"), ANGLES)
def test_euler_rates_invert_the_body_rate_map(phi: float, theta: float, psi: float) -> None:
    # (p, q, r) = W (phi_dot, theta_dot, psi_dot), the ZYX kinematics written the other way round.
    cf, sf, ct, st = math.cos(phi), math.sin(phi), math.cos(theta), math.sin(theta)
    w = np.array([[1.0, 0.0, -st], [0.0, cf, sf * ct], [0.0, -sf, cf * ct]])
    body = np.array([0.7, -1.9, 0.4])
    np.testing.assert_allclose(w @ euler_rates(phi, theta, body), body, rtol=0.0, atol=1e-14)


def test_hover_is_an_equilibrium_of_the_analytic_model() -> None:
    speeds = np.full(4, PARAMS.hover_rotor_speed)
    derivative = state_derivative(State.hover(1.0, 2.0, 3.0).as_array(), speeds, PARAMS)
    np.testing.assert_allclose(derivative, np.zeros(12), rtol=0.0, atol=1e-12)
    assert derivative[11] == 0.0  # no yaw torque at all: equal speeds and no rotor acceleration by default


def test_external_force_and_torque_enter_newton_and_euler() -> None:
    params = QuadrotorParams(inertia_x=1e-5, inertia_y=2e-5, inertia_z=4e-5)
    state = np.array([0.0, 0.0, 0.0, 0.3, -0.2, 0.1, 0.2, -0.1, 0.5, 3.0, -2.0, 1.5])
    speeds = np.array([1500.0, 1700.0, 1600.0, 1400.0])
    force, torque = np.array([0.01, -0.02, 0.03]), np.array([1e-5, -2e-5, 3e-5])
    base = state_derivative(state, speeds, params, drag=False, gyroscopic=False)
    pushed = state_derivative(state, speeds, params, external_force=force, external_torque=torque,
                              drag=False, gyroscopic=False)
    np.testing.assert_allclose(pushed[3:6] - base[3:6], force / params.mass, rtol=1e-12)
    np.testing.assert_allclose(pushed[9:12] - base[9:12], torque / np.array(params.inertia), rtol=1e-9)
    # Euler's equations with a diagonal inertia: I w_dot = -w x (I w) + tau.
    inertia = np.array(params.inertia)
    omega = state[9:12]
    u = mixing_matrix(params) @ (speeds * speeds)
    expected = (-np.cross(omega, inertia * omega) + u[1:] + torque) / inertia
    np.testing.assert_allclose(pushed[9:12], expected, rtol=1e-12)
    np.testing.assert_array_equal(pushed[0:3], state[3:6])


def test_state_from_array_counts_its_values() -> None:
    assert State.from_array(np.arange(12.0)) == State(*range(12))
    with pytest.raises(ValueError, match=r"^a state has 12 values \(x, y, z, vx, vy, vz, phi, theta, psi, p, q, r\), "
                                         r"got 11$"):
        State.from_array(np.zeros(11))


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_euler_angles_at_the_pole_of_a_slightly_long_quaternion(sign: float) -> None:
    # 2 (w y - x z) = 1.00000012: rounding past 1 must give theta = +-pi/2, not a math domain error.
    half = 0.7071068
    phi, theta, psi = euler_from_quat_wxyz(half, 0.0, sign * half, 0.0)
    assert theta == sign * math.pi / 2 and math.isfinite(phi) and math.isfinite(psi)


def test_mixer_uses_its_parameters_or_table_1() -> None:
    assert Mixer().params == PARAMS
    heavy = QuadrotorParams(mass=0.08)
    assert Mixer(heavy).params is heavy
    np.testing.assert_array_equal(Mixer(heavy).matrix, mixing_matrix(heavy))


def test_the_mixer_boundaries_are_flyable_and_not_flagged() -> None:
    mixer = Mixer(PARAMS)
    zero = mixer.rotor_speeds([0.0, 0.0, 0.0, 0.0])
    assert zero.rotor_speeds.tolist() == [0.0] * 4 and zero.n_saturated == 0
    slow = mixer.rotor_speeds(mixer.controls([0.5, 0.5, 0.5, 0.5]))  # squares of 0.25 rad^2/s^2
    np.testing.assert_allclose(slow.rotor_speeds, 0.5, rtol=1e-9)
    assert slow.n_saturated == 0
    # A thrust whose square for rotor 1 rounds to exactly Omega_max^2: the top speed itself is not clipped.
    w_max = PARAMS.rotor_speed_max
    c1 = mixer.inverse_matrix[0, 0]
    u1 = w_max * w_max / c1
    for _ in range(64):
        speed = math.sqrt(c1 * u1)
        if speed == w_max:
            break
        u1 = math.nextafter(u1, math.inf if speed < w_max else -math.inf)
    assert speed == w_max
    speeds, clipped = mixer.clipped_rotor_speeds([u1, 0.0, 0.0, 0.0])
    assert speeds[0] == w_max and not mixer.rotor_speeds([u1, 0.0, 0.0, 0.0]).saturated[0]


def test_clipped_rotor_speeds_are_plain_floats_and_a_count() -> None:
    mixer = Mixer(PARAMS)
    # Three rotors inside their range, rotor 4 asked for more than Omega_max: one clipped.
    wanted = [1000.0, 1200.0, 1100.0, 2.0 * PARAMS.rotor_speed_max]
    controls = mixer.controls(wanted)
    speeds, clipped = mixer.clipped_rotor_speeds(controls)
    assert clipped == 1 and all(type(s) is float for s in speeds)
    np.testing.assert_allclose(speeds[:3], wanted[:3], rtol=1e-9)
    assert speeds[3] == PARAMS.rotor_speed_max
    result = mixer.rotor_speeds(controls)
    assert result.saturated.tolist() == [False, False, False, True]


@pytest.mark.parametrize("name", ["rotor_inertia", "air_density", "drag_coefficient", "area_x"])
def test_non_negative_parameters_accept_zero_and_refuse_negative_and_infinite(name: str) -> None:
    assert getattr(QuadrotorParams(**{name: 0.0}), name) == 0.0
    for bad in (-1e-9, math.inf, math.nan):
        with pytest.raises(ValueError, match=rf"^QuadrotorParams.{name} must be a non-negative finite number"):
            QuadrotorParams(**{name: bad})


def test_the_loader_names_are_reached_lazily_and_others_are_refused() -> None:
    from models import loader

    assert getattr(models, "MODEL_PATH") == loader.MODEL_PATH
    assert getattr(models, "ModelLoadError") is loader.ModelLoadError
    assert getattr(models, "load_model") is loader.load_model
    with pytest.raises(AttributeError, match=r"^module 'models' has no attribute 'nothing_here'$"):
        getattr(models, "nothing_here")


class Colour(enum.Enum):
    RED = "red"
    BLUE = "blue"


@dataclasses.dataclass(frozen=True)
class Paint:
    accent: Colour | None
    base: Colour

    def __post_init__(self) -> None:
        check_enum_fields(self)


def test_enum_fields_refuse_anything_but_their_enum() -> None:
    assert Paint(None, Colour.RED).base is Colour.RED and Paint(Colour.BLUE, Colour.RED).accent is Colour.BLUE
    with pytest.raises(ValueError, match=r"^Paint.base must be one of Colour.RED, Colour.BLUE, got 'red'$"):
        Paint(None, "red")  # type: ignore[arg-type]  # a None accent does not end the checks
    with pytest.raises(ValueError, match=r"^Paint.accent must be one of Colour.RED, Colour.BLUE or None, got 'blue'$"):
        Paint("blue", Colour.RED)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=r"^Paint.base must be one of Colour.RED, Colour.BLUE, got None$"):
        Paint(Colour.RED, None)  # type: ignore[arg-type]
