"""The quadrotor of Section 2.1 linearised about hover, in continuous time and discretised with a ZOH.

The baselines derive their gains from this model (pole placement for the PID, LQR/DARE for the MPC's
terminal cost) and the MPC predicts with it. At hover (level, at rest, all four rotors at the hover speed)
Eq. 4 drag is quadratic in the velocity and the gyroscopic terms of Eq. 5 vanish (the signed rotor sum is
zero), so the linearisation of Eqs. 3-6 with yaw psi = 0 is, per axis,

    x'' = g theta,   y'' = -g phi,   z'' = dU1 / m,
    phi'' = dU2 / Ix,   theta'' = dU3 / Iy,   psi'' = dU4 / Iz,

with (dU1..dU4) = Eq. 7's matrix times the deviations of the squared rotor speeds. The inputs here are the
four rotor thrusts' deviations from hover, dT_i = b (Omega_i^2 - Omega_hover^2) in N, so that the rotor
speed limits 0 <= Omega_i <= Omega_max become the box -T_hover <= dT_i <= T_max - T_hover.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np
from scipy.linalg import expm

from models.mixing import mixing_matrix
from models.params import QuadrotorParams

__all__ = [
    "LinearHoverModel",
    "YawReactionCompensator",
    "CascadeAxisGains",
    "DESIGN_DELAY",
    "DESIGN_PHASE_MARGIN_DEG",
    "Loop",
    "fastest_for_margin",
    "LoopMargins",
    "cascade_axis_loop",
    "discrete_hover_model",
    "double_integrator_loop",
    "loop_margins",
    "discrete_pid_pole_placement",
    "hover_model",
    "signed_rotor_speed_sum",
    "yaw_reaction_ratio",
    "zoh",
]


@dataclass(frozen=True)
class LinearHoverModel:
    """x_dot = A x + B u about hover; state in ``models.STATE_NAMES`` order, u the (4,) thrust deviations.

    Attributes:
      a: (12, 12) state matrix.
      b: (12, 4) input matrix; column i is rotor i's thrust deviation in N.
      thrust_to_controls: (4, 4) matrix taking rotor thrusts (N) to (U1, U2, U3, U4) (Eq. 7 divided by b).
      hover_thrust: thrust of each rotor at hover, m g / 4, in N.
      thrust_max: largest thrust of one rotor, b Omega_max^2, in N.
    """

    a: np.ndarray
    b: np.ndarray
    thrust_to_controls: np.ndarray
    hover_thrust: float
    thrust_max: float


def hover_model(params: QuadrotorParams) -> LinearHoverModel:
    """The continuous-time linearisation of Eqs. 3-6 about hover at psi = 0 (module docstring)."""
    g, m = params.gravity, params.mass
    ix, iy, iz = params.inertia
    a = np.zeros((12, 12))
    a[0:3, 3:6] = np.eye(3)  # position' = velocity
    a[3, 7] = g  # x'' = g theta
    a[4, 6] = -g  # y'' = -g phi
    a[6:9, 9:12] = np.eye(3)  # Eq. 6 at level attitude: Euler rates = body rates
    thrust_to_controls = mixing_matrix(params) / params.thrust_coefficient
    b_controls = np.zeros((12, 4))  # columns: dU1..dU4
    b_controls[5, 0] = 1.0 / m
    b_controls[9, 1] = 1.0 / ix
    b_controls[10, 2] = 1.0 / iy
    b_controls[11, 3] = 1.0 / iz
    return LinearHoverModel(
        a=a,
        b=b_controls @ thrust_to_controls,
        thrust_to_controls=thrust_to_controls,
        hover_thrust=params.hover_thrust / 4.0,
        thrust_max=params.thrust_max,
    )


def zoh(a: np.ndarray, b: np.ndarray, period: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretisation: (Ad, Bd) with x[k+1] = Ad x[k] + Bd u[k] over ``period`` s.

    The plant holds each command over a control period, so this is the model the discrete controllers see.
    """
    if not (math.isfinite(period) and period > 0.0):
        raise ValueError(f"discretisation period must be a positive number of seconds, got {period!r}")
    n, m = b.shape
    block = np.zeros((n + m, n + m))
    block[:n, :n] = a
    block[:n, n:] = b
    exp = expm(block * period)
    return exp[:n, :n], exp[:n, n:]


def signed_rotor_speed_sum(thrusts: tuple[float, float, float, float], params: QuadrotorParams) -> float:
    """Omega of Eq. 5, sum of sign_i Omega_i in rad/s, for rotor thrusts T_i = b Omega_i^2 (N); 0 at hover."""
    b = params.thrust_coefficient
    return sum(sign * math.sqrt(max(thrust, 0.0) / b) for sign, thrust in zip(params.rotor_spin_signs, thrusts))


def discrete_hover_model(params: QuadrotorParams, period: float) -> tuple[np.ndarray, np.ndarray]:
    """The hover model as the plant samples it: (13, 13) Ad and (13, 4) Bd, one step per control period.

    State: the 12 hover deviations of ``hover_model`` and, 13th, the signed rotor-speed sum Omega of
    Eq. 5 held over the previous period (rad/s). Input: the four thrust deviations (N), held over the
    period. Besides the ZOH of ``hover_model`` this carries the yaw reaction -Jp Omega_dot that the plant
    applies over the period after a change of Omega (sims/plant.py): -Jp (Omega[k] - Omega[k-1]) / T with
    Omega[k] linearised at hover as sum sign_i dT_i / (2 b Omega_hover).
    """
    model = hover_model(params)
    ad12, bd12 = zoh(model.a, model.b, period)
    # Response of the 12 states to a constant body yaw torque over one period (N m).
    torque_column = np.zeros((12, 1))
    torque_column[11, 0] = 1.0 / params.inertia_z
    _, yaw_torque = zoh(model.a, torque_column, period)
    sigma = np.array(params.rotor_spin_signs, dtype=float) / (2.0 * params.thrust_coefficient * params.hover_rotor_speed)
    jp_over_t = params.rotor_inertia / period
    ad = np.zeros((13, 13))
    bd = np.zeros((13, 4))
    ad[:12, :12] = ad12
    ad[:12, 12] = yaw_torque[:, 0] * jp_over_t
    bd[:12, :] = bd12 - jp_over_t * yaw_torque @ sigma[None, :]
    bd[12, :] = sigma
    return ad, bd


def discrete_pid_pole_placement(plant_gain: float, pole: float, period: float) -> tuple[float, float, float]:
    """PID gains (kp, ki, kd) that put all three closed-loop poles of a sampled double integrator at z = e^{-pole T}.

    The loop is y'' = plant_gain * u with u held over each period T (ZOH) and the discrete PID
    ``u[k] = kp e[k] + ki xi[k] + kd e_dot[k]``, ``xi[k+1] = xi[k] + T e[k]``, where e = r - y and e_dot
    is the measured rate error (no numerical differentiation). With the state (y, y_dot, xi) the closed loop
    is single-input, so Ackermann's formula places the triple pole exactly.

    Args:
      plant_gain: the double integrator's gain (1 for an acceleration command, 1/I for a torque), > 0.
      pole: continuous-time pole magnitude in rad/s (the triple pole s = -pole), > 0.
      period: control period T in s, > 0.

    Returns:
      (kp, ki, kd) in units of u per unit of e, per unit of e*s, per unit of e/s.
    """
    for name, value in (("plant_gain", plant_gain), ("pole", pole), ("period", period)):
        if not (math.isfinite(value) and value > 0.0):
            raise ValueError(f"{name} must be a positive finite number, got {value!r}")
    t, g = period, plant_gain
    a = np.array([[1.0, t, 0.0], [0.0, 1.0, 0.0], [-t, 0.0, 1.0]])  # (y, y_dot, xi) with r = 0
    b = np.array([[0.5 * t * t * g], [t * g], [0.0]])
    controllability = np.hstack([b, a @ b, a @ a @ b])
    z = math.exp(-pole * t)
    shifted = a - z * np.eye(3)
    k = np.linalg.solve(controllability.T, np.array([0.0, 0.0, 1.0])) @ (shifted @ shifted @ shifted)
    # u = -k (y, y_dot, xi) and u = kp e + kd e_dot + ki xi with e = -y: kp = k0, kd = k1, ki = -k2.
    return float(k[0]), float(-k[2]), float(k[1])


def yaw_reaction_ratio(params: QuadrotorParams, period: float) -> float:
    """c in tau_z = U4 + c (U4[k] - U4[k-1]): the rotor-inertia reaction -Jp Omega_dot of Eq. 5, at hover.

    The plant holds the rotor speeds over each period and applies -Jp (Omega[k] - Omega[k-1]) / T over the
    period after a change (sims/plant.py). Near hover a yaw command U4 = -2 d Omega_hover * Omega (Eq. 7
    linearised, Omega the signed rotor sum of Eq. 5), so a change of U4 adds c times itself for one period,
    c = Jp / (2 d Omega_hover T): 1.56 for Table 1 at T = 0.01 s, i.e. the first period after a yaw command
    sees 2.56 times the torque Eq. 7 alone predicts.
    """
    return params.rotor_inertia / (2.0 * params.drag_torque_coefficient * params.hover_rotor_speed * period)


class YawReactionCompensator:
    """Chooses U4 so that U4 plus the rotor-inertia reaction equals the yaw moment the control law wants.

    Inverts ``tau_z[k] = (1 + c) U4[k] - c U4[k-1]`` (``yaw_reaction_ratio``): U4[k] = (tau_z + c U4[k-1])
    / (1 + c), a stable first-order filter (pole c / (1 + c) = 0.61 for Table 1). Without it the yaw loop
    of a controller with a well-damped continuous design sees 2.56 times its rate gain for one period and,
    at the PID's bandwidth, oscillates at the Nyquist frequency.
    """

    def __init__(self, params: QuadrotorParams, period: float) -> None:
        self.ratio = yaw_reaction_ratio(params, period)
        self.reset()

    def reset(self) -> None:
        """Back to the hover state: the last U4 was 0."""
        self._previous_u4 = 0.0

    def u4(self, yaw_moment: float) -> float:
        """U4 in N m that makes the yaw moment over the coming period equal ``yaw_moment`` (N m)."""
        c = self.ratio
        u4 = (yaw_moment + c * self._previous_u4) / (1.0 + c)
        self._previous_u4 = u4
        return u4


# ------------------------------------------------------------------------------------- loop margins with delay
@dataclass(frozen=True)
class CascadeAxisGains:
    """One horizontal axis of a cascade linearised at hover, every gain in acceleration units.

    Outer: a_cmd = kp e + kd e_dot + ki integral(e) (m/s^2 per m, per m/s, per m s), turned into the tilt
    reference theta_d = a_cmd / g. Inner: alpha_cmd = kp e + kd (c_r rho - omega) + ki integral(e) with
    e = theta_d - theta (rad/s^2 per rad, per rad/s, per rad s) and rho the reference's rate, a first-order
    filter of the differenced theta_d: rho[k] = alpha rho[k-1] + (1 - alpha) (theta_d[k] - theta_d[k-1]) / T.
    c_r = 0 (the baselines: the derivative acts on the measured rate alone) or 1 (the ACNFC's e_dot).
    """

    outer_kp: float
    outer_kd: float
    inner_kp: float
    inner_kd: float
    outer_ki: float = 0.0
    inner_ki: float = 0.0
    reference_rate_weight: float = 0.0  # c_r
    reference_rate_filter: float = 0.0  # alpha in [0, 1): 0 is the plain difference


@dataclass(frozen=True)
class LoopMargins:
    """Stability margins of a sampled loop broken at one signal, all other loops closed.

    Attributes:
      phase_margin_deg: the smallest 180 deg + arg L over the gain crossovers (|L| = 1); inf without one.
      crossover_rad_s: the gain-crossover frequency that sets the phase margin (nan without one).
      gain_margin: the smallest 1 / |L| over the phase crossovers (arg L = -180 deg); inf without one.
      spectral_radius: largest |eigenvalue| of the closed loop (< 1: stable).
    """

    phase_margin_deg: float
    crossover_rad_s: float
    gain_margin: float
    spectral_radius: float


def _linear_map(step, n_state: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(A, B, C) of a linear step function s, u -> (s_next, y) from its response to unit vectors."""
    a = np.zeros((n_state, n_state))
    c = np.zeros((1, n_state))
    for i in range(n_state):
        unit = np.zeros(n_state)
        unit[i] = 1.0
        a[:, i], c[0, i] = step(unit, 0.0)
    b_col, d = step(np.zeros(n_state), 1.0)
    if abs(d) > 1e-12:
        raise ValueError("the broken signal must not feed through within the step")
    # States nothing reads and nothing drives (an integrator with ki = 0, a filter with c_r = 0) would put
    # a fixed eigenvalue at 1 in the closed loop: drop them so the spectral radius speaks of the loop.
    used = [i for i in range(n_state)
            if np.any(a[np.arange(n_state) != i, i]) or c[0, i] != 0.0]
    driven = [i for i in used if np.any(a[i, np.arange(n_state) != i]) or b_col[i] != 0.0]
    keep = np.array(driven)
    return a[np.ix_(keep, keep)], b_col[keep].reshape(len(keep), 1), c[:, keep]


def cascade_axis_loop(gains: CascadeAxisGains, *, period: float, delay: int, gravity: float = 9.81,
                      broken_at: str = "inner", rotor_lag: float = 0.0,
                      plant_gain: float = 1.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The discrete x-axis cascade (x'' = g theta, theta'' = alpha) with ``delay`` periods between the
    inner command and the plant, as (A, B, C): the loop broken at the inner command ("inner") or the outer
    acceleration command ("outer"); L(z) = -C (zI - A)^-1 B, the closed loop A + B C.

    Per period: measure, compute a_cmd, theta_d, rho and alpha_cmd; the plant flies the command of ``delay``
    periods ago, held over the period (exact ZOH of the chain of integrators). Two robustness checks:
    ``plant_gain`` scales the angular acceleration a command gives (an inertia the controller has wrong:
    1 / (1 + e_I)), and ``rotor_lag`` (s, 0: none) puts a first-order lag on the command, sampled as
    c[k+1] = beta c[k] + (1 - beta) u[k] with beta = exp(-T / tau) (the lagged command then held: an
    approximation of the exponential within the period, good to first order in T / tau).
    """
    if broken_at not in ("inner", "outer"):
        raise ValueError(f"broken_at must be 'inner' or 'outer', got {broken_at!r}")
    if isinstance(delay, bool) or not isinstance(delay, int) or delay < 0:
        raise ValueError(f"delay must be a whole number of periods >= 0, got {delay!r}")
    t, g, k = period, gravity, gains
    beta = math.exp(-t / rotor_lag) if rotor_lag > 0.0 else 0.0
    # p, v, theta, omega, delay buffer, outer and inner integrals, theta_d[k-1], rho, lagged command
    n = 4 + delay + 5

    def step(s: np.ndarray, injected: float) -> tuple[np.ndarray, float]:
        p, v, theta, omega = s[0:4]
        buffer = s[4:4 + delay]
        xi_p, xi_a, theta_d_previous, rho, lagged = s[4 + delay:]
        a_cmd = -k.outer_kp * p - k.outer_kd * v + k.outer_ki * xi_p
        theta_d = (injected if broken_at == "outer" else a_cmd) / g
        f = k.reference_rate_filter
        rate = f * rho + (1.0 - f) * (theta_d - theta_d_previous) / t
        alpha_cmd = (k.inner_kp * (theta_d - theta) + k.inner_kd * (k.reference_rate_weight * rate - omega)
                     + k.inner_ki * xi_a)
        command = injected if broken_at == "inner" else alpha_cmd
        sent = buffer[0] if delay else command
        new_lagged = beta * lagged + (1.0 - beta) * sent
        applied = plant_gain * (new_lagged if rotor_lag > 0.0 else sent)
        out = np.empty(n)
        # Exact ZOH of p' = v, v' = g theta, theta' = omega, omega' = alpha over one period.
        out[0] = p + t * v + g * (t * t / 2.0 * theta + t ** 3 / 6.0 * omega + t ** 4 / 24.0 * applied)
        out[1] = v + g * (t * theta + t * t / 2.0 * omega + t ** 3 / 6.0 * applied)
        out[2] = theta + t * omega + 0.5 * t * t * applied
        out[3] = omega + t * applied
        if delay:
            out[4:4 + delay - 1] = buffer[1:]
            out[4 + delay - 1] = command
        out[4 + delay:] = (xi_p - t * p, xi_a + t * (theta_d - theta), theta_d, rate, new_lagged)
        return out, (a_cmd if broken_at == "outer" else alpha_cmd)

    return _linear_map(step, n)


def double_integrator_loop(kp: float, kd: float, ki: float = 0.0, *, period: float, delay: int,
                           rotor_lag: float = 0.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One axis y'' = u with u = kp e + kd e_dot + ki integral(e), e = -y, e_dot = -y' (z, yaw, or an
    attitude loop alone), ``delay`` periods late and held, optionally through ``cascade_axis_loop``'s
    sampled first-order ``rotor_lag`` (s); (A, B, C) as ``cascade_axis_loop``."""
    if isinstance(delay, bool) or not isinstance(delay, int) or delay < 0:
        raise ValueError(f"delay must be a whole number of periods >= 0, got {delay!r}")
    t, n = period, 4 + delay
    beta = math.exp(-t / rotor_lag) if rotor_lag > 0.0 else 0.0

    def step(s: np.ndarray, injected: float) -> tuple[np.ndarray, float]:
        y, v = s[0:2]
        buffer = s[2:2 + delay]
        xi, lagged = s[2 + delay:]
        command = -kp * y - kd * v + ki * xi
        sent = buffer[0] if delay else injected
        new_lagged = beta * lagged + (1.0 - beta) * sent
        applied = new_lagged if rotor_lag > 0.0 else sent
        out = np.empty(n)
        out[0] = y + t * v + 0.5 * t * t * applied
        out[1] = v + t * applied
        if delay:
            out[2:2 + delay - 1] = buffer[1:]
            out[2 + delay - 1] = injected
        out[2 + delay:] = (xi - t * y, new_lagged)
        return out, command

    return _linear_map(step, n)


def loop_margins(a: np.ndarray, b: np.ndarray, c: np.ndarray, period: float, *,
                 n_frequencies: int = 20000) -> LoopMargins:
    """Phase and gain margins of L(z) = -C (zI - A)^-1 B on z = exp(j w T), 0 < w < pi / T (a dense grid,
    each crossover refined by linear interpolation), and the closed loop's spectral radius (A + B C)."""
    omegas = np.geomspace(1e-2, math.pi / period * (1.0 - 1e-9), n_frequencies)
    eye = np.eye(a.shape[0])
    z = np.exp(1j * omegas * period)[:, None, None]
    response = -(c @ np.linalg.solve(z * eye - a, np.broadcast_to(b, (len(omegas),) + b.shape)))[:, 0, 0]
    magnitude = np.abs(response)
    phase_margins, crossovers, gain_margins = [], [], []
    log_magnitude = np.log(magnitude)
    for i in np.flatnonzero(np.sign(log_magnitude[:-1]) != np.sign(log_magnitude[1:])):
        s = log_magnitude[i] / (log_magnitude[i] - log_magnitude[i + 1])
        value = response[i] + s * (response[i + 1] - response[i])
        phase_margins.append(math.degrees(np.angle(-value)))
        crossovers.append(omegas[i] + s * (omegas[i + 1] - omegas[i]))
    if phase_margins:
        index = int(np.argmin(phase_margins))
        pm, wc = phase_margins[index], crossovers[index]
    else:
        pm, wc = math.inf, math.nan
    # The gain margin that matters is the upper one: phase crossovers above the gain crossover (with an
    # integrator there is also one below it, where lowering the gain destabilises: a lower margin).
    imag = response.imag
    lowest = crossovers[0] if crossovers else 0.0
    for i in np.flatnonzero(np.sign(imag[:-1]) != np.sign(imag[1:])):
        s = imag[i] / (imag[i] - imag[i + 1])
        value = response[i] + s * (response[i + 1] - response[i])
        if value.real < 0.0 and omegas[i] > lowest:
            gain_margins.append(1.0 / abs(value.real))
    radius = float(np.max(np.abs(np.linalg.eigvals(a + b @ c))))
    return LoopMargins(float(pm), float(wc), float(min(gain_margins)) if gain_margins else math.inf, radius)


#: The design rule every controller's default gains follow here: at least this phase margin on each loop
#: with DESIGN_DELAY periods between measurement and rotors (and the loops it serves closed).
DESIGN_PHASE_MARGIN_DEG = 45.0
DESIGN_DELAY = 2  # control periods (20 ms at the paper's 10 ms)


Loop = tuple[np.ndarray, np.ndarray, np.ndarray]


def fastest_for_margin(loops: Callable[[float], list[tuple[Loop, float]]], period: float, *, low: float = 0.1,
                       high: float | None = None, iterations: int = 30) -> float:
    """The largest bandwidth w in [low, high] rad/s at which every loop of ``loops(w)`` (pairs of an (A, B, C)
    and the phase margin in deg it must keep) keeps its margin with a stable closed loop, by bisection (the
    margins fall as w rises for every loop used here)."""
    high = high if high is not None else 0.5 * math.pi / period

    def ok(w: float) -> bool:
        for loop, phase_margin_deg in loops(w):
            margins = loop_margins(*loop, period, n_frequencies=4000)
            if not (margins.spectral_radius < 1.0 and margins.phase_margin_deg >= phase_margin_deg):
                return False
        return True

    if not ok(low):
        raise ValueError(f"no bandwidth in [{low}, {high}] rad/s keeps the asked phase margins")
    if ok(high):
        return high
    for _ in range(iterations):  # log(high / low) halved 30 times: w to ~1e-8 relative
        middle = math.sqrt(low * high)
        low, high = (middle, high) if ok(middle) else (low, middle)
    return low
