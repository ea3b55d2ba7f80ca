"""Linear model predictive control about hover, with the rotor-speed limits as hard constraints.

Model: ``linear_hover.discrete_hover_model``, the linearisation of Eqs. 3-6 at hover sampled with the
plant's 10 ms zero-order hold, plus the rotor-inertia yaw reaction of Eq. 5 (13 states). Inputs: the four
rotor thrust deviations dT_i from a trim thrust. Because T_i = b Omega_i^2, the limits 0 <= Omega_i <=
Omega_max are exactly the box 0 <= T_i <= T_max on the inputs: linear constraints, no approximation.

Each period solves the condensed QP (states eliminated; decision variables the N inputs and a slack s)

    min  sum_{k=1}^{N-1} |x_k - r_k|_Q^2 + |x_N - r_N|_P^2 + sum_{k=0}^{N-1} |u_k - u_ref|_R^2 + w1 s + w2 s^2
    s.t. x_{k+1} = Ad x_k + Bd u_k,   0 <= T_trim + u_k <= T_max,   |phi_k|, |theta_k| <= 45 deg + s,  s >= 0,

and applies u_0 (receding horizon). The Hessian is constant: built once, factorised by the solver at
set-up; each period only the linear term and the bounds change.

* Tilt bound: PX4's MPC_TILTMAX_AIR default, the limit of the PID and geometric baselines too. It keeps the
  plan where the small-angle model is usable: without it the spiral's 5.1 m/s initial error makes the
  plan ask for a roll the vehicle overshoots past 80 degrees within 0.06 s. It is soft, so that the QP
  stays feasible when a disturbance or the model error puts the vehicle where the bound cannot be met:
  one slack s for all 2N tilt rows, with an L1 weight w1 = 1e4 per rad. That is an exact penalty (s = 0
  whenever the bound can be met) as long as w1 exceeds the sum of the tilt rows' multipliers, which on the
  spiral is at most 6.1e3; s > 0 only at t = 0.04 and 0.05 s, where no input meets the bound (by 1.7 mrad).
* Weights, by Bryson's rule (Q_ii = 1 / (largest acceptable x_i)^2, R_ii = 1 / (largest u_i)^2), stated in
  ``MPCWeights``: 0.1 m of position (the vehicle's span), 1 m/s of velocity (the spiral's climb rate),
  0.5 rad of roll/pitch/yaw (where sin departs 4 % from the small-angle model), 5 rad/s of body rate, and
  0.02 N per rotor of thrust. The thrust maximum was T_max - T_hover = 0.21 N (poles up to 107 rad/s)
  until the delay-augmented model: with it the MPC is exact at the delay it assumes, but 20 ms off (the
  assumed 2 periods flown with none) that bandwidth limit-cycles at metres of error or diverges. A tenth of
  it, 0.02 N, was the largest of 0.05, 0.02, 0.01 N that flew the spiral and the circle at 0, 1 and 2
  periods of delay and with a 30 ms rotor lag (sims/experiments/reports/robust.py; docs/robust.md).
* Terminal cost P: the discrete algebraic Riccati solution for (Ad, Bd, Q, R), so the unconstrained MPC is
  the infinite-horizon LQR and the horizon only matters while constraints are active.
* Horizon N = 20 periods (0.2 s): six time constants of the attitude loop and about the time the rotors
  need to bring the roll rate of a full-authority manoeuvre back to zero, so that the plan sees a tilt
  bound coming before it is too late to brake.
* Reference over the horizon: the controller sees only reference(t), so it extrapolates with the
  reference's own derivatives (p + v tau + a tau^2 / 2, v + a tau, psi + psi' tau). The attitude that
  the linear model needs for that acceleration (theta = a_x / g, phi = -a_y / g in the heading frame) and
  the thrust m a_z are the state and input references.
* Trim: the inputs are deviations from T_trim = m g / (4 cos(phi) cos(theta)) at the current attitude
  (capped at 45 degrees of tilt), so that the linear model's z'' = dU1 / m holds when the vehicle is
  tilted; everything else is the hover model. Yaw is handled by working in the heading frame (errors
  rotated by -psi), where the hover model holds at any psi.
* Delay: the prediction model is augmented with the commands in transit (``MPCOptions.delay`` periods,
  default 2 = 20 ms, the delay every baseline is designed for). The controller remembers the thrusts it
  sent in the last d periods; they are the states of the delay line and not decision variables, so the
  augmented QP is the delay-free one started from the state d periods ahead, x_{k+d} = Ad^d x_k + sum
  Ad^(d-1-j) Bd u_transit_j, with the reference shifted by d T. With delay = 0 this is the MPC as it was.
* Rotor lag: ``MPCOptions.rotor_lag`` (default 30 ms, the slowest rotor the benchmark flies) adds the four
  thrusts the lagging rotors give as states, c+ = beta c + (1 - beta) u with beta = exp(-T / tau), estimated
  from the controller's own commands (it cannot see the rotors). Without it, 2 periods of delay with a
  30 ms lag toppled the MPC in the spiral's first 0.4 s; assuming 15 ms still did (2 of 2 seeds, combined
  cell), 30 ms did not, and costs nothing measurable with instant rotors (spiral 0.276 m against 0.263 m).
* Not modelled: Eq. 4 drag and the gyroscopic p, q coupling (both vanish at hover). With no integral
  action or disturbance estimate, steady drag shows up as a steady position error.

Solver: DAQP (Arnstrom, Bemporad and Axehill, "A dual active-set solver for embedded quadratic programming using
recursive LDL^T updates", IEEE TAC 67(8), 2022), one reusable workspace per ``reset``, set up and called through
DAQP's C API as ``daqp.Model`` calls it (``acnfc.kernels.mpc``: the whole period, ``step`` below, is one compiled
kernel that a compiled flight loop calls too). The condensed QP is small and dense (81 variables, 80 general rows),
which is what a dual active-set method is built for: it returns the exact optimum (no tolerance to tune) and,
started from the previous period's active set, takes a handful of iterations. It is MIT-licensed, has no
dependencies and ships wheels on PyPI. OSQP was tried first: on the 100 QPs of the spiral's first second (where the
constraints are active) OSQP 1.1.3 at eps = 1e-6 needed 25 to 3000 ADMM iterations per QP, median 412 (the Hessian
couples 0.01 s attitude and 1 s position modes), 0.8 s in all, and its first input was still 2.4e-5 N from the
optimum; DAQP solves the same QPs exactly in 35-57 ms, cold-started (``python -m
sims.experiments.reports.controllers --qp-solvers``). The command always respects the rotor limits (clipped to the
box to remove rounding), so the plant never has to clip the MPC.
"""

from __future__ import annotations

import functools
import math
import operator
import types
from dataclasses import dataclass
from typing import Any

import daqp  # noqa: F401  (the solver, called by address from acnfc.kernels.mpc: a missing one fails here)
import numpy as np
from scipy.linalg import solve_discrete_are

from acnfc.baselines.linear_hover import discrete_hover_model, hover_model
from acnfc.interface import Command, ReferenceLike
from acnfc.kernels import mpc as kernel
from models.params import QuadrotorParams
from models import STATE_NAMES
from models.state import State

__all__ = ["LinearMPC", "MPCOptions", "MPCWeights"]

_N_STATES = 13  # the 12 hover states and the held signed rotor-speed sum
_N_INPUTS = 4
_INFINITY = 1e30  # DAQP's "no bound"
_state_values = operator.attrgetter(*STATE_NAMES)


@dataclass(frozen=True)
class MPCWeights:
    """Bryson's-rule maxima: Q_ii = 1 / max_i^2, R_ii = 1 / max_u^2 (module docstring for the reasons)."""

    position: float = 0.1  # m
    velocity: float = 1.0  # m/s
    angle: float = 0.5  # rad, roll, pitch and yaw
    rate: float = 5.0  # rad/s, body rates
    thrust: float | None = 0.02  # N per rotor of the paper's vehicle (scaled to another's authority, ``matrices``);
    # None: T_max - T_hover (0.21 N for the paper's, the delay-free design)

    def __post_init__(self) -> None:
        for name in ("position", "velocity", "angle", "rate", "thrust"):
            value = getattr(self, name)
            if value is not None and not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"MPC weight maximum {name} must be a positive finite number, got {value!r}")

    def matrices(self, params: QuadrotorParams) -> tuple[np.ndarray, np.ndarray]:
        """(13, 13) Q and (4, 4) R; the held rotor-speed sum (13th state) is not penalised."""
        # 0.02 N is a rotor thrust of the paper's vehicle: scaled by the rotors' authority b Omega_max^2 over
        # Table 1's (exactly 1 for the paper's, and under a model error of mass and inertia, which leaves the rotors).
        paper = QuadrotorParams()
        authority = params.thrust_max / paper.thrust_max
        thrust = self.thrust * authority if self.thrust is not None else params.thrust_max - params.hover_thrust / 4.0
        maxima = [self.position] * 3 + [self.velocity] * 3 + [self.angle] * 3 + [self.rate] * 3
        q = np.zeros((_N_STATES, _N_STATES))
        q[:12, :12] = np.diag([1.0 / v**2 for v in maxima])
        return q, np.eye(_N_INPUTS) / thrust**2


@dataclass(frozen=True)
class MPCOptions:
    """Horizon, constraints and solver settings."""

    horizon: int = 20  # periods
    max_tilt: float = math.radians(45.0)  # rad, bound on the predicted |phi| and |theta| (PX4 MPC_TILTMAX_AIR)
    max_trim_tilt: float = math.radians(45.0)  # rad, tilt beyond which the trim thrust is not raised further
    tilt_slack_linear: float = 1e4  # w1, objective per rad of tilt-bound violation (exact-penalty weight)
    tilt_slack_quadratic: float = 1e6  # w2, objective per rad^2 of violation (keeps the Hessian definite)
    iter_limit: int = 1000  # DAQP active-set iterations per solve
    delay: int = 2  # periods of command latency in the prediction model (the commands in transit as states)
    rotor_lag: float = 0.03  # s, first-order rotor time constant the model assumes; 0: rotors follow at once

    def __post_init__(self) -> None:
        if not (isinstance(self.horizon, int) and self.horizon >= 1):
            raise ValueError(f"MPC horizon must be a whole number of periods >= 1, got {self.horizon!r}")
        for name in ("max_tilt", "max_trim_tilt"):
            value = getattr(self, name)
            if not (0.0 < value < math.pi / 2):
                raise ValueError(f"{name} must be in (0, pi/2) rad, got {value!r}")
        for name in ("tilt_slack_linear", "tilt_slack_quadratic"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"{name} must be a positive number, got {value!r}")
        if not (isinstance(self.iter_limit, int) and self.iter_limit >= 1):
            raise ValueError(f"iter_limit must be a whole number >= 1, got {self.iter_limit!r}")
        if isinstance(self.delay, bool) or not (isinstance(self.delay, int) and self.delay >= 0):
            raise ValueError(f"MPC delay must be a whole number of periods >= 0, got {self.delay!r}")
        if not (math.isfinite(self.rotor_lag) and self.rotor_lag >= 0.0):
            raise ValueError(f"MPC rotor_lag must be a time constant in s >= 0 (0: none), got {self.rotor_lag!r}")


class LinearMPC:
    """Condensed linear MPC about hover, solved exactly by DAQP every period (module docstring).

    Args:
      params: the vehicle the model is built for.
      control_period: T in s, the prediction step and the period ``step`` is called at.
      weights: Bryson maxima (default ``MPCWeights()``).
      options: horizon, constraints and solver settings (default ``MPCOptions()``).

    After each ``step``: ``last_exitflag`` (DAQP's, 1 = optimal, 2 = optimal with soft constraints),
    ``last_iterations`` and ``last_tilt_slack`` (rad by which the plan exceeds the tilt bound, 0 normally).
    """

    name = "mpc"

    def __init__(self, params: QuadrotorParams | None = None, *, control_period: float = 0.01,
                 weights: MPCWeights | None = None, options: MPCOptions | None = None) -> None:
        if not (math.isfinite(control_period) and control_period > 0.0):
            raise ValueError(f"control_period must be a positive number of seconds, got {control_period!r}")
        self.params = params if params is not None else QuadrotorParams()
        self.control_period = float(control_period)
        self.weights = weights if weights is not None else MPCWeights()
        self.options = options if options is not None else MPCOptions()
        for name, value in _design(self.params, self.control_period, self.weights, self.options).items():
            setattr(self, name, value)
        self.reset()

    # ------------------------------------------------------------------------------------------ API
    def reset(self) -> None:
        """A fresh solver workspace (no warm start) and the hover history: runs repeat bit for bit."""
        upper, lower = self._bounds(self._hover_thrust, np.zeros(self._n_tilt))
        if getattr(self, "_solver", None) is not None:
            self._solver.close()  # the previous flight's DAQP memory, now rather than at collection
        # DAQP's workspace as daqp.Model().setup(H, 0, A, upper, lower) with settings {"iter_limit": ...} builds
        # it, through DAQP's C API, so that the compiled period (acnfc.kernels.mpc) calls DAQP by address.
        self._solver = kernel.DAQPSolver(self._objective, np.zeros(self._n_var), self._constraint_matrix, upper,
                                         lower, iter_limit=self.options.iter_limit)
        delay, lagging = self.options.delay, self._beta > 0.0
        n_z = self._stacked.shape[1]
        idata = np.zeros(kernel.I_SIZE, dtype=np.int64)
        idata[kernel.I_N_VAR], idata[kernel.I_N_TILT], idata[kernel.I_DELAY] = self._n_var, self._n_tilt, delay
        idata[kernel.I_LAGGING], idata[kernel.I_NZ] = lagging, n_z
        idata[kernel.I_WORKSPACE:kernel.I_SIZE] = self._solver.addresses
        fdata = np.zeros(kernel.F_SIZE)
        p = self.params
        fdata[kernel.F_QUARTER_WEIGHT] = 0.25 * p.mass * p.gravity  # step's 0.25 m g / tilt, the same rounding
        fdata[kernel.F_MIN_TRIM_COS], fdata[kernel.F_LOWER], fdata[kernel.F_UPPER] = (
            self._min_trim_cos, self._lower, self._upper)
        fdata[kernel.F_BETA], fdata[kernel.F_ONE_MINUS_BETA] = self._beta, 1.0 - self._beta
        fdata[kernel.F_SLACK_LINEAR], fdata[kernel.F_MAX_TILT] = self.options.tilt_slack_linear, self.options.max_tilt
        fdata[kernel.F_THRUST_COEFFICIENT] = p.thrust_coefficient
        fdata[kernel.F_TO_CONTROLS:kernel.F_TO_CONTROLS + 16] = np.asarray(self._thrust_to_controls).ravel()
        fdata[kernel.F_BD_ATTITUDE:kernel.F_BD_ATTITUDE + 12] = np.asarray(self._bd_attitude).ravel()
        fdata[kernel.F_SIGNS:kernel.F_SIGNS + 4] = p.rotor_spin_signs
        solver = self._solver
        buffers = [np.zeros(n_z), np.zeros(self._stacked.shape[0]), solver.f, solver.bupper, solver.blower, solver.x,
                   solver.lam, solver.result, np.zeros(4)]
        buffers += [np.zeros(1)] * (kernel.N_BUFFERS - len(buffers))
        self._work = np.zeros(kernel.MEMORY + kernel.M_TRANSIT + 4 * delay)
        memory = self._work[kernel.MEMORY:]
        # The thrusts the model last held, the lag state c (from the commands alone: the controller cannot see
        # the rotors) and the d commands in transit (the rotors fly them in the coming d periods): hover.
        memory[kernel.M_PREVIOUS:kernel.M_PREVIOUS + 4] = self._hover_thrust
        memory[kernel.M_ROTOR:kernel.M_ROTOR + 4] = self._hover_thrust
        memory[kernel.M_TRANSIT:] = self._hover_thrust
        # The stacked map transposed (the kernel's loop order), a writable copy (its compiled specialisation takes
        # writable arrays).
        self._kernel_arguments = (self._work, fdata, idata, np.array(self._stacked.T, order="C"), tuple(buffers))

    @property
    def last_exitflag(self) -> int:
        """DAQP's exit flag of the last ``step`` (0 before the first)."""
        return int(self._work[kernel.MEMORY + kernel.M_EXITFLAG])

    @property
    def last_iterations(self) -> int:
        """DAQP's active-set iterations in the last ``step``."""
        return int(self._work[kernel.MEMORY + kernel.M_ITERATIONS])

    @property
    def last_tilt_slack(self) -> float:
        """s of the last ``step``'s plan: rad by which it exceeds the tilt bound (0 normally)."""
        return float(self._work[kernel.MEMORY + kernel.M_SLACK])

    def memory(self) -> dict[str, Any]:
        """What the controller remembers between periods, as plain floats: the thrusts the model last held (the
        13th state's previous), the lag estimate, the commands in transit (oldest first), DAQP's last solution,
        exit flag and iterations, and the tilt slack (DAQP's warm-start working set is in its workspace)."""
        values = self._work[kernel.MEMORY:].tolist()
        transit = values[kernel.M_TRANSIT:]
        return {"previous_thrusts": tuple(values[kernel.M_PREVIOUS:kernel.M_PREVIOUS + 4]),
                "rotor_thrusts": tuple(values[kernel.M_ROTOR:kernel.M_ROTOR + 4]),
                "in_transit": [tuple(transit[i:i + 4]) for i in range(0, len(transit), 4)],
                "last_solution": self._solver.x.tolist(), "last_exitflag": self.last_exitflag,
                "last_iterations": self.last_iterations, "last_tilt_slack": self.last_tilt_slack}

    def kernel_arguments(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, tuple[np.ndarray, ...]]:
        """(work, fdata, idata, rows, buffers) for ``acnfc.kernels.mpc.step(t, *arguments)``, what ``step`` calls
        and a compiled flight loop calls itself: the state and the reference into ``work`` first (the fused
        cascade's layout), the command out at ``WORK_OUT``. The controller's memory is in ``work``."""
        return self._kernel_arguments

    def step(self, t: float, state: State, reference: ReferenceLike) -> Command:
        """Solves the QP for the state at ``t`` and returns u_0 as U1..U4 (Eq. 7): the period is one compiled
        kernel (``acnfc.kernels.mpc.step``; the arithmetic of the module docstring)."""
        t = float(t)  # an int would make numba compile another specialisation
        work = self._work
        (rx, ry, rz), (rvx, rvy, rvz), (rax, ray, raz) = reference.position, reference.velocity, reference.acceleration
        # The fused cascade's packing, the jerk included (unused, but a compiled loop writes it: the same work array)
        jx, jy, jz = getattr(reference, "jerk", (0.0, 0.0, 0.0))
        work[kernel.WORK_STATE:kernel.WORK_STATE + 26] = (
            *_state_values(state), rx, ry, rz, rvx, rvy, rvz, rax, ray, raz, reference.yaw, reference.yaw_rate, jx, jy,
            jz)
        status = kernel.step(t, *self._kernel_arguments)
        if status != kernel.OK:
            self.raise_failure(t, state, reference, status)
        u1, u2, u3, u4, phi, theta, psi = work[kernel.WORK_OUT:kernel.WORK_OUT + 7].tolist()
        return Command(controls=(u1, u2, u3, u4), attitude_reference=(phi, theta, psi))

    def raise_failure(self, t: float, state: State, reference: ReferenceLike, status: int) -> None:
        """The error of a period the kernel returned ``status`` (not OK) for: DAQP's exit flag < 0, or the math
        domain error Python's ``math.cos`` / ``math.remainder`` raise for an infinite angle."""
        if status == kernel.FAILED_QP:
            raise RuntimeError(f"MPC QP failed at t = {t:.2f} s: DAQP exit flag {self.last_exitflag}")
        for angle in (state.psi, state.phi, state.theta):
            math.cos(angle)  # raises for an infinity
        math.remainder(state.psi - reference.yaw, 2.0 * math.pi)
        raise RuntimeError(f"the MPC kernel failed at t = {t:.2f} s (status {status}) where Python does not")

    # ------------------------------------------------------------------------------------ internals
    def _bounds(self, trim: float, free_tilt: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(bupper, blower) for DAQP: simple bounds on (U, s), then the two blocks of tilt rows.

        ``free_tilt`` is the (2N,) roll/pitch prediction with U = 0 (Sx x0 on the tilt rows).
        """
        n_inputs, n_tilt, max_tilt = self._n_var - 1, self._n_tilt, self.options.max_tilt
        upper = np.empty(self._n_var + 2 * n_tilt)
        lower = np.empty(self._n_var + 2 * n_tilt)
        upper[:n_inputs] = self._upper - trim
        lower[:n_inputs] = self._lower - trim
        upper[n_inputs], lower[n_inputs] = _INFINITY, 0.0  # s >= 0
        upper[self._n_var:self._n_var + n_tilt] = max_tilt - free_tilt  # tilt - s <= max
        lower[self._n_var:self._n_var + n_tilt] = -_INFINITY
        upper[self._n_var + n_tilt:] = _INFINITY  # tilt + s >= -max
        lower[self._n_var + n_tilt:] = -max_tilt - free_tilt
        return upper, lower


@functools.lru_cache(maxsize=16)
def _design(params: QuadrotorParams, control_period: float, weights: MPCWeights, options: MPCOptions
            ) -> types.MappingProxyType:
    """The MPC's offline part (prediction model, DARE terminal cost, condensed QP matrices, constraint rows)
    for one (vehicle, period, weights, options): about 0.1 s of CPU that every flight of a campaign paid
    again (docs/benchmark.md); cached, and every array read-only so that no controller can change another's.
    The attributes ``LinearMPC.__init__`` sets from it, by name."""
    d: dict[str, Any] = {}
    n, nu, t = options.horizon, _N_INPUTS, control_period

    ad, bd = discrete_hover_model(params, t)
    q, r = weights.matrices(params)
    lag = options.rotor_lag
    # beta = 0 (a lag so short that exp(-T / tau) underflows) is a rotor that follows at once: no lag states,
    # as ``step`` decides from beta (a 2e-16 s lag once built the lag states that step then left out)
    beta = math.exp(-t / lag) if lag > 0.0 else 0.0
    if beta > 0.0:
        # Rotor lag as 4 more states, the thrusts c the rotors give: c+ = beta c + (1 - beta) u, and the
        # hover model driven by c+ held over the period (sampled to first order in T / tau).
        ad = np.block([[ad, beta * bd], [np.zeros((nu, _N_STATES)), beta * np.eye(nu)]])
        bd = np.vstack([(1.0 - beta) * bd, (1.0 - beta) * np.eye(nu)])
        q = np.block([[q, np.zeros((_N_STATES, nu))], [np.zeros((nu, _N_STATES + nu))]])
        d["_beta"] = beta
    else:
        d["_beta"] = 0.0
    nx = ad.shape[0]
    d["_n_model"] = nx
    d["terminal_cost"] = solve_discrete_are(ad, bd, q, r)
    d["_ad"], d["_bd"] = ad, bd

    # Prediction X = Sx x0 + Su U with X = (x_1..x_N), U = (u_0..u_{N-1}).
    sx = np.zeros((n * nx, nx))
    su = np.zeros((n * nx, n * nu))
    powers = [np.eye(nx)]
    for _ in range(max(n, options.delay)):  # Ad^0..Ad^N for the prediction, up to Ad^d for the delay line
        powers.append(ad @ powers[-1])
    for k in range(n):
        sx[k * nx:(k + 1) * nx] = powers[k + 1]
        for j in range(k + 1):
            su[k * nx:(k + 1) * nx, j * nu:(j + 1) * nu] = powers[k - j] @ bd
    q_bar = np.zeros((n * nx, n * nx))
    for k in range(n):
        q_bar[k * nx:(k + 1) * nx, k * nx:(k + 1) * nx] = d["terminal_cost"] if k == n - 1 else q
    r_bar = np.kron(np.eye(n), r)
    hessian = su.T @ q_bar @ su + r_bar
    # The objective is U^T H U / 2 + f^T U: f = G_x x0 - G_r X_ref - R_bar U_ref (constant terms dropped).
    hessian = 2.0 * 0.5 * (hessian + hessian.T)
    d["_gain_state"] = 2.0 * su.T @ q_bar @ sx  # (N nu, nx)
    d["_gain_reference"] = 2.0 * su.T @ q_bar  # (N nu, N nx)
    d["_gain_input_reference"] = 2.0 * r_bar  # (N nu, N nu)

    # Variables z = (U, s). Simple bounds: the rotor box on U and s >= 0. General rows: for the predicted
    # roll and pitch of x_1..x_N, tilt - s <= max (upper only) and tilt + s >= -max (lower only).
    tilt_rows = np.array([k * nx + i for k in range(n) for i in (6, 7)])
    d["_tilt_state"] = sx[tilt_rows]  # (2N, nx)
    tilt_input = su[tilt_rows]  # (2N, N nu)
    n_var, n_tilt = n * nu + 1, 2 * n
    column = np.ones((n_tilt, 1))
    d["_constraint_matrix"] = np.vstack([np.hstack([tilt_input, -column]), np.hstack([tilt_input, column])])
    d["_objective"] = np.zeros((n_var, n_var))
    d["_objective"][:-1, :-1] = hessian
    d["_objective"][-1, -1] = 2.0 * options.tilt_slack_quadratic
    d["_n_var"], d["_n_tilt"] = n_var, n_tilt

    # The per-period data as one linear map of z = (x0, the d commands in transit, trim, the reference's
    # hv_x, hv_y, v_z, ha_x, ha_y, a_z, psi'), so that ``step`` does one matrix-vector product:
    #   x_d = Ad^d x0 + sum_j Ad^(d-1-j) Bd (u_j - trim)      (the delay line)
    #   X_ref = K (hv, ha, psi'),  U_ref = m a_z / 4           (the extrapolated reference, module docstring)
    #   f = G_x x_d - G_r X_ref - G_u U_ref,  free tilt = S_tilt x_d,  x_1 - Bd[6:9] u_0 = Ad x_d - Bd 1 trim.
    # The same arithmetic as propagating the delay line and building X_ref each period, summed in another
    # order (so flights agree with that form to rounding, not bit for bit), at a third of the cost.
    delay = options.delay
    transit = np.zeros((nx, nu * delay))  # x_d's dependence on the commands in transit, oldest first
    for j in range(delay):
        transit[:, j * nu:(j + 1) * nu] = powers[delay - 1 - j] @ bd
    ahead = powers[delay]
    # x_d = [ahead | transit | -transit 1] (x0, u, trim)
    x_d = np.hstack([ahead, transit, -transit.sum(axis=1, keepdims=True)])
    tau = t * np.arange(1 + delay, n + 1 + delay)  # prediction times of x_{d+1}..x_{d+N}, s
    k_ref = np.zeros((n * nx, 7))  # X_ref from (hv_x, hv_y, v_z, ha_x, ha_y, a_z, psi')
    for k in range(n):
        row = k * nx
        for i in range(3):
            k_ref[row + i, i], k_ref[row + i, 3 + i] = tau[k], 0.5 * tau[k] ** 2
            k_ref[row + 3 + i, i], k_ref[row + 3 + i, 3 + i] = 1.0, tau[k]
        k_ref[row + 6, 4] = -1.0 / params.gravity
        k_ref[row + 7, 3] = 1.0 / params.gravity
        k_ref[row + 8, 6] = tau[k]
        k_ref[row + 11, 6] = 1.0
    reference_part = -d["_gain_reference"] @ k_ref
    reference_part[:, 5] -= d["_gain_input_reference"] @ np.full(n * nu, 0.25 * params.mass)
    x_d_part = np.vstack([d["_gain_state"], d["_tilt_state"], ad[6:9]]) @ x_d
    x_d_part[-3:, -1] -= bd[6:9].sum(axis=1)  # x_1 = Ad x_d + Bd (u_0 - trim): the trim's share
    reference_rows = np.vstack([reference_part, np.zeros((n_tilt + 3, 7))])
    d["_stacked"] = np.hstack([x_d_part, reference_rows])  # (N nu + 2N + 3, nx + 4d + 1 + 7)
    d["_bd_attitude"] = bd[6:9]

    model = hover_model(params)
    d["_thrust_to_controls"] = model.thrust_to_controls
    d["_hover_thrust"] = model.hover_thrust
    # Just inside [0, T_max], so that the mixer's rounding never counts an MPC command as clipped.
    d["_lower"] = model.thrust_max * 1e-9
    d["_upper"] = model.thrust_max * (1.0 - 1e-9)
    d["_min_trim_cos"] = math.cos(options.max_trim_tilt)
    for value in d.values():
        if isinstance(value, np.ndarray):
            value.setflags(write=False)
    return types.MappingProxyType(d)
