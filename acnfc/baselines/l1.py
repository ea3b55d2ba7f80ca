"""L1-adaptive augmentation of the geometric controller (L1Quad).

Z. Wu, S. Cheng, P. Zhao, A. Gahlawat, K. A. Ackerman, A. Lakshmanan, C. Yang, J. Yu, N. Hovakimyan,
"L1Quad: L1 adaptive augmentation of geometric control for agile quadrotors with performance guarantees",
IEEE Trans. Control Systems Technology 33(2), 2025 (arXiv:2302.07208); the L1 architecture of
N. Hovakimyan and C. Cao, "L1 Adaptive Control Theory", SIAM 2010 (piecewise-constant adaptation, Sec. 3.3).

The baseline is ``GeometricController`` (Lee et al. 2010, pole-placed gains, acnfc/baselines/geometric.py)
giving u_b = (f_b, M_b). L1 adds u_ad, estimated on the velocity and body-rate dynamics z = (v, W) written
with the controller's model (z up):

    v' = -g e3 + R e3 (f + sigma_m,f) / m + (R e1 sigma_um,1 + R e2 sigma_um,2) / m
    W' = J^-1 (M + sigma_m,M - W x J W)

sigma_m = (sigma_m,f, sigma_m,M) (N, N m) is the matched uncertainty (in the span of the inputs),
sigma_um (N) the unmatched one (horizontal body forces). Everything the model leaves out goes there: an
external force or torque, a mass or inertia error, drag, rotor-inertia effects. Per control period T:

1. State predictor (forward Euler over the period, as L1Quad's implementations):
       v^[k] = v^[k-1] + T (-g e3 + R[k-1] e3 f[k-1] / m + sigma^_v[k-1] + A_v (v^[k-1] - v[k-1]))
       W^[k] = W^[k-1] + T (J^-1 (M[k-1] - W[k-1] x J W[k-1]) + sigma^_W[k-1] + A_W (W^[k-1] - W[k-1]))
   with f, M the inputs the rotors realised over period k-1 (``indi.RealisedControls``: the command
   through Eq. 7 and the rotor limits; the yaw moment with this plant's rotor-inertia reaction).
2. Piecewise-constant adaptation law: with z~ = z^ - z and Phi = A_s^-1 (e^{A_s T} - I),
       sigma^[k] = -Phi^-1 e^{A_s T} z~[k],
   then sigma^_m,f = m (R e3 . sigma^_v), sigma^_um,i = m (R e_i . sigma^_v), sigma^_m,M = J sigma^_W.
   The law drives the prediction error of the next sample to zero: it is an almost deadbeat estimator
   (pole 1 + A_s T - A_s T e^{A_s T} / (e^{A_s T} - 1) = -0.005 here) whose steady gain on a constant
   uncertainty is e^{A_s T} (0.990 for A_s = -1 s^-1 at T = 0.01 s).
3. Low-pass filter and control: u_ad = -C(s) sigma^_m, C(s) = w_c / (s + w_c) on each channel, discretised
   exactly (ZOH): y[k] = e^{-w_c T} y[k-1] + (1 - e^{-w_c T}) sigma^_m[k]. The filter is what bounds the
   adaptive signal's bandwidth (the estimate itself is nearly deadbeat), so a step uncertainty gives a
   first-order u_ad with time constant 1 / w_c.
   The command is (f_b + u_ad,f, M_b + u_ad,M); the unmatched estimate is reported, not compensated (as in
   L1Quad: the baseline's position loop rejects it).

Parameters (``L1Parameters``). Published implementations differ (a RotorPy port of L1Quad: A_s = -1 s^-1,
cutoffs 500 rad/s; the Crazyflie firmware's L1 controller: A_s = -5 and -10 s^-1, cutoffs 1 to 10 rad/s) and
are tuned to their vehicles, so the values here follow stated rules: A_s = -1 s^-1 on v and W (any Hurwitz
A_s gives the near-deadbeat law; a faster one only lowers the steady gain e^{A_s T}); cutoffs
w_c = 30 rad/s for the thrust and the moments (w_c T = 0.3, the rule of every inner loop of these
baselines: five times the position loop's 6 rad/s; equal to the attitude loop's 30 rad/s, so the
one-period delay of the estimate costs little phase, and a white-noise torque, which no estimator can
predict, is passed at (1 - a)/(1 + a) = 15 % of its variance, a = e^{-w_c T}). L1Quad cascades an
optional second filter on the moments; one is used here.

``ForceCompensation.FULL`` (not L1Quad's choice, offered for comparison): the whole filtered force
estimate m sigma^_v (3 inertial components, matched and unmatched) is subtracted from the geometric law's
desired thrust vector F (by lowering the reference acceleration the law feeds forward by the filtered
sigma^_v; F = ... + m x_d'' makes that exact), so that the attitude loop also turns against horizontal
forces; the thrust channel then needs no separate u_ad,f.

The yaw moment: the geometric controller's U4 goes through its ``YawReactionCompensator``; L1 recovers the
law's M_z from it (M_z = (1 + c) U4[k] - c U4[k-1]), adds u_ad,z and passes the sum through its own
compensator, so that the plant gets M_z + u_ad,z.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

from acnfc.baselines.geometric import GeometricController, GeometricGains
from acnfc.baselines.indi import RealisedControls
from acnfc.baselines.linear_hover import YawReactionCompensator, yaw_reaction_ratio
from acnfc.interface import Command, ReferenceLike
from models.params import QuadrotorParams
from models.state import State

__all__ = ["ForceCompensation", "L1AdaptiveGeometric", "L1Parameters"]

Vector3 = tuple[float, float, float]


class ForceCompensation(enum.Enum):
    """Which force estimate L1 compensates."""

    MATCHED = "matched"  # L1Quad: the thrust-axis component only (u_ad,f)
    FULL = "full"  # the whole inertial force estimate, through the geometric law's thrust vector F


@dataclass(frozen=True)
class L1Parameters:
    """The adaptation parameters of L1Quad (module docstring)."""

    predictor_pole_velocity: float = -1.0  # A_s on v, 1/s (Hurwitz: < 0)
    predictor_pole_rate: float = -1.0  # A_s on W, 1/s
    thrust_cutoff: float = 30.0  # w_c of the thrust (or, FULL, force) channel's low-pass, rad/s
    moment_cutoff: float = 30.0  # w_c of the three moment channels' low-pass, rad/s
    force_compensation: ForceCompensation = ForceCompensation.MATCHED

    def __post_init__(self) -> None:
        for name in ("predictor_pole_velocity", "predictor_pole_rate"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value < 0.0):
                raise ValueError(f"L1Parameters.{name} (A_s) must be a negative finite number in 1/s, got {value!r}")
        for name in ("thrust_cutoff", "moment_cutoff"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"L1Parameters.{name} must be a positive finite number of rad/s, got {value!r}")
        if not isinstance(self.force_compensation, ForceCompensation):
            raise ValueError(f"force_compensation must be a ForceCompensation, got {self.force_compensation!r}")


@dataclass(frozen=True)
class _ShiftedReference:
    """The reference with its acceleration lowered by the filtered force estimate (FULL compensation)."""

    position: Vector3
    velocity: Vector3
    acceleration: Vector3
    yaw: float
    yaw_rate: float


class L1AdaptiveGeometric:
    """L1Quad: the geometric controller plus the L1 adaptive input u_ad (module docstring).

    Args:
      params: mass and inertia of the controller's model (Table 1 by default).
      control_period: T in s (the L1 sampling time too).
      adaptation: default ``L1Parameters()``.
      gains: the geometric baseline's; default ``GeometricGains.for_delay(params, control_period)``, the plain
        geometric baseline's delay design (45 deg of phase margin at 2 periods, docs/robust.md);
        ``GeometricGains.pole_placement`` is the faster instant-loop design, which diverges at 2 periods.
      max_tilt: the geometric baseline's tilt limit, rad.

    After each ``step``: ``matched_estimate`` (sigma^_m,f in N, sigma^_m,M in N m: 4 values),
    ``unmatched_estimate`` (2 values, N), ``force_estimate`` (m sigma^_v, inertial, N) and
    ``adaptive_input`` (u_ad: 4 values, N and N m; in FULL mode its first entry is the filtered force
    estimate's thrust-axis component that F was lowered by).
    """

    name = "l1"

    def __init__(self, params: QuadrotorParams | None = None, *, control_period: float = 0.01,
                 adaptation: L1Parameters | None = None, gains: GeometricGains | None = None,
                 max_tilt: float = math.radians(45.0)) -> None:
        self.params = params if params is not None else QuadrotorParams()
        # The geometric law's delay design, as the plain baseline: with the instant-loop gains L1Quad diverged
        # in 2/3 of the benchmark's delay-2, lag-30ms and combined cells (docs/robust.md); the adaptation
        # (A_s, the filters' 30 rad/s) is unchanged, and its filters sit above the delay design's 8 rad/s
        # attitude bandwidth, so it still acts within the loop's bandwidth.
        if gains is None:
            gains = GeometricGains.for_delay(self.params, control_period)
        self.baseline = GeometricController(self.params, control_period=control_period, gains=gains, max_tilt=max_tilt)
        self.control_period = self.baseline.control_period
        self.adaptation = adaptation if adaptation is not None else L1Parameters()
        t = self.control_period
        a = self.adaptation
        # sigma^ = -Phi^-1 e^{A_s T} z~ = -gain z~ per component, gain = A_s e^{A_s T} / (e^{A_s T} - 1) > 0.
        self._gain_v = a.predictor_pole_velocity * math.exp(a.predictor_pole_velocity * t) / math.expm1(
            a.predictor_pole_velocity * t)
        self._gain_w = a.predictor_pole_rate * math.exp(a.predictor_pole_rate * t) / math.expm1(a.predictor_pole_rate * t)
        self._decay_f = math.exp(-a.thrust_cutoff * t)
        self._decay_m = math.exp(-a.moment_cutoff * t)
        self._full = a.force_compensation is ForceCompensation.FULL
        self._reaction = yaw_reaction_ratio(self.params, t)
        self._yaw = YawReactionCompensator(self.params, t)
        self._realised = RealisedControls(self.params)
        self.reset()

    def reset(self) -> None:
        """No estimate, filters at zero, the predictor re-initialised on the next step."""
        self.baseline.reset()
        self._yaw.reset()
        self._started = False
        self._v_hat: Vector3 = (0.0, 0.0, 0.0)
        self._w_hat: Vector3 = (0.0, 0.0, 0.0)
        self._sigma_v: Vector3 = (0.0, 0.0, 0.0)  # m/s^2, inertial
        self._sigma_w: Vector3 = (0.0, 0.0, 0.0)  # rad/s^2, body
        self._filtered_force: Vector3 = (0.0, 0.0, 0.0)  # FULL: N, inertial
        self._filtered = [0.0, 0.0, 0.0, 0.0]  # C(s) sigma^_m: N, N m, N m, N m
        self._previous: tuple | None = None  # v, W, R e3, realised f and M of the last period
        self._baseline_u4 = 0.0
        self._applied_u4 = 0.0
        self.matched_estimate: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
        self.unmatched_estimate: tuple[float, float] = (0.0, 0.0)
        self.force_estimate: Vector3 = (0.0, 0.0, 0.0)
        self.adaptive_input: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)

    def step(self, t: float, state: State, reference: ReferenceLike) -> Command:
        """u_b + u_ad (module docstring): predictor, adaptation law, low-pass filter, baseline."""
        m, g = self.params.mass, self.params.gravity
        jx, jy, jz = self.params.inertia
        period = self.control_period
        v = (state.vx, state.vy, state.vz)
        w = (state.p, state.q, state.r)

        cf, sf = math.cos(state.phi), math.sin(state.phi)
        ct, st = math.cos(state.theta), math.sin(state.theta)
        cp, sp = math.cos(state.psi), math.sin(state.psi)
        b1 = (ct * cp, ct * sp, -st)
        b2 = (sf * st * cp - cf * sp, sf * st * sp + cf * cp, sf * ct)
        b3 = (cf * st * cp + sf * sp, cf * st * sp - sf * cp, cf * ct)

        # 1. State predictor over the last period (first step: start the predictor on the measurement).
        if self._previous is None:
            v_hat, w_hat = v, w
        else:
            v0, w0, e3_0, f0, m0 = self._previous
            av, aw = self.adaptation.predictor_pole_velocity, self.adaptation.predictor_pole_rate
            vh, wh, sv, sw = self._v_hat, self._w_hat, self._sigma_v, self._sigma_w
            fm = f0 / m
            v_hat = (vh[0] + period * (e3_0[0] * fm + sv[0] + av * (vh[0] - v0[0])),
                     vh[1] + period * (e3_0[1] * fm + sv[1] + av * (vh[1] - v0[1])),
                     vh[2] + period * (-g + e3_0[2] * fm + sv[2] + av * (vh[2] - v0[2])))
            p, q, r = w0
            gyro = ((jy - jz) * q * r, (jz - jx) * p * r, (jx - jy) * p * q)  # -(W x J W)
            w_hat = (wh[0] + period * ((m0[0] + gyro[0]) / jx + sw[0] + aw * (wh[0] - p)),
                     wh[1] + period * ((m0[1] + gyro[1]) / jy + sw[1] + aw * (wh[1] - q)),
                     wh[2] + period * ((m0[2] + gyro[2]) / jz + sw[2] + aw * (wh[2] - r)))
        self._v_hat, self._w_hat = v_hat, w_hat

        # 2. Piecewise-constant adaptation law.
        kv, kw = self._gain_v, self._gain_w
        sigma_v = (-kv * (v_hat[0] - v[0]), -kv * (v_hat[1] - v[1]), -kv * (v_hat[2] - v[2]))
        sigma_w = (-kw * (w_hat[0] - w[0]), -kw * (w_hat[1] - w[1]), -kw * (w_hat[2] - w[2]))
        self._sigma_v, self._sigma_w = sigma_v, sigma_w
        sigma_f = m * _dot(b3, sigma_v)
        sigma_m = (sigma_f, jx * sigma_w[0], jy * sigma_w[1], jz * sigma_w[2])
        self.matched_estimate = sigma_m
        self.unmatched_estimate = (m * _dot(b1, sigma_v), m * _dot(b2, sigma_v))
        self.force_estimate = (m * sigma_v[0], m * sigma_v[1], m * sigma_v[2])

        # 3. Low-pass filter C(s) (exact ZOH discretisation of w_c / (s + w_c)).
        y = self._filtered
        df, dm = self._decay_f, self._decay_m
        for i, decay in ((1, dm), (2, dm), (3, dm)):
            y[i] = decay * y[i] + (1.0 - decay) * sigma_m[i]
        if self._full:
            ff = self._filtered_force
            force = self.force_estimate
            ff = (df * ff[0] + (1.0 - df) * force[0], df * ff[1] + (1.0 - df) * force[1],
                  df * ff[2] + (1.0 - df) * force[2])
            self._filtered_force = ff
            y[0] = _dot(b3, ff)
            (axd, ayd, azd) = reference.acceleration
            reference = _ShiftedReference(reference.position, reference.velocity,
                                          (axd - ff[0] / m, ayd - ff[1] / m, azd - ff[2] / m),
                                          reference.yaw, reference.yaw_rate)
        else:
            y[0] = df * y[0] + (1.0 - df) * sigma_f
        self.adaptive_input = (-y[0], -y[1], -y[2], -y[3])

        # Baseline, then u_b + u_ad.
        command = self.baseline.step(t, state, reference)
        f_b, mx_b, my_b, u4_b = command.controls
        c = self._reaction
        mz_b = (1.0 + c) * u4_b - c * self._baseline_u4  # the law's M_z before its yaw compensator
        self._baseline_u4 = u4_b
        thrust = f_b if self._full else f_b - y[0]
        moments = (mx_b - y[1], my_b - y[2], mz_b - y[3])
        u4 = self._yaw.u4(moments[2])
        controls = (thrust, moments[0], moments[1], u4)

        # What the rotors realise over the coming period: the predictor's input of the next step.
        u1r, u2r, u3r, u4r = self._realised(controls)
        yaw_moment = u4r + c * (u4r - self._applied_u4)
        self._applied_u4 = u4r
        self._previous = (v, w, b3, u1r, (u2r, u3r, yaw_moment))
        return Command(controls=controls, attitude_reference=command.attitude_reference)


def _dot(a: Vector3, b: Vector3) -> float:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
