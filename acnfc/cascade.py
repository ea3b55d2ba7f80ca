"""Fig. 2's control structure: six ACNFCs in a cascade that turns position errors into U1..U4.

The x loop gives the pitch reference theta_d, the y loop the roll reference phi_d, the z loop U1, and the
phi, theta, psi loops U2, U3, U4 (Eq. 7 then gives the rotor speeds, outside this module).

The paper leaves open how the pieces meet (units, seeds, limits, how e_dot is obtained). Each such
choice is a field of ``CascadeOptions``; ``CascadeOptions()`` is the default this project measured to
reproduce Tables 8-10 best, ``CascadeOptions.literal()`` the most literal reading of the text, and
``CascadeOptions.robust()`` a variant that tolerates far stronger disturbances. docs/reproduction.md
gives the measurements behind every choice.

``CascadeOptions.flight()`` is the preset a practitioner would fly (docs/robust.md): the paper's
networks, critics and Eq. 18, plus what robust adaptive control adds, each a separate field that is off
in ``CascadeOptions()``: reference feed-forward (acceleration and jerk), leakage toward the seed, a
dead-zone on the critic signal sized to the sensor noise, projection of the consequents onto a ball
around the seed, a normalised learning rate, adaptation frozen while the commanded U1..U4 would saturate
a rotor (Eq. 7), a filtered attitude-reference rate in e_dot, and loop gains designed for 45 deg of phase
margin with two periods (20 ms) of delay.

Three precision switches make the feed-forward model-exact where the small-angle reading leaves errors the
feedback must take (docs/robust.md, "Precision on the development set"): the tilt references from the exact
inverse of Eq. 3 (``exact_tilt``), Eq. 4's drag at the reference velocity (``drag_feedforward``), and the
feed-forward tilt's angular acceleration times the inertia in U2, U3 (``tilt_acceleration_feedforward``).

Two disturbance observers give the cascade what it lacks against steady or slow disturbances (it has no
integral action): ``acceleration_observer`` estimates the acceleration an unknown mass, payload, gust or drag
adds to Eq. 3's and takes it off the feed-forward, ``moment_observer`` the angular acceleration a disturbance
moment, an inertia error or a lost rotor adds to Eq. 5's and takes I times it off U2..U4 (``_observe``: a
first-order disturbance observer, Ohnishi et al. 1996, on accelerations differenced once per period as the
project's INDI does; docs/robust.md, "Disturbance observers on the development set").

Two more act on the feed-forward alone, so the loops' transfer functions stay as designed (docs/robust.md, "The
catch-up and the attitude feed-forward on the development set"): ``rejoin`` gives a flight that starts off the
reference a feasible way back (acnfc/rejoin.py: the loops track the reference plus an offset a square-root law
returns to zero, its acceleration and jerk fed forward), and ``body_feedforward`` makes the attitude feed-forward
the body's (acnfc/body_feedforward.py: Eq. 6 inverted for the reference's body rates, Eq. 5's inertia coupling
cancelled) in place of ``tilt_acceleration_feedforward``'s Euler-angle accelerations.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any, Mapping, NamedTuple

import numpy as np

from acnfc.critics import Critic, FuzzyCritic, FuzzyCriticTable, MamdaniOptions, PDCritic, PDCriticGains
from acnfc.interface import Command, LearningDiagnostics, ReferenceLike
from acnfc.learning import LearningRateSchedule
from acnfc.body_feedforward import SIZE as _BODY_MEMORY_SIZE, attitude_moment
from acnfc.delay_test import SIZE as _DELAY_TEST_SIZE, delay_test, keeps_fast
from acnfc.rejoin import START as _REJOIN_START, rejoin_update
from acnfc.tables import LEARNING_RATES, NETWORK_INPUTS, Axis
from acnfc.tsk import TSKNetwork
from models.mixing import mixing_matrix
from models.params import QuadrotorParams
from models.state import State
from acnfc.options import (AttitudeOutput, CascadeOptions, ErrorRate, LoopGains, NoiseFloor, PositionOutput, Seed,
                           ThrustOutput, YJacobian)

if TYPE_CHECKING:
    from acnfc.kernels.fused import FusedCascade
    from acnfc.controller import ACNFC, PDSeed

__all__ = [
    "ACNFCCascade",
    "AttitudeOutput",
    "CascadeOptions",
    "ErrorRate",
    "LoopGains",
    "NoiseFloor",
    "PositionOutput",
    "Seed",
    "ThrustOutput",
    "YJacobian",
    "critic_noise_std",
]


_AXES = (Axis.X, Axis.Y, Axis.Z, Axis.PHI, Axis.THETA, Axis.PSI)


class _Shifted(NamedTuple):
    """A reference with the re-join model's offset added (``ACNFCCascade._rejoined``): ``ReferenceLike``."""

    position: tuple[float, float, float]
    velocity: tuple[float, float, float]
    acceleration: tuple[float, float, float]
    yaw: float
    yaw_rate: float
    jerk: tuple[float, float, float]


# --- tuned-critic hook (acnfc.tuning): per-axis replacements of Tables 3-7, the paper's where absent ---
def _tuned_critic(axis: Axis, critic: Critic, mamdani: MamdaniOptions,
                  tables: Mapping[Axis, FuzzyCriticTable] | None,
                  gains: Mapping[Axis, PDCriticGains] | None) -> PDCritic | FuzzyCritic:
    if critic is Critic.FUZZY and tables is not None and axis in tables:
        return FuzzyCritic(tables[axis], mamdani)
    if critic is Critic.PD and gains is not None and axis in gains:
        return PDCritic(gains[axis])
    from acnfc.controller import make_critic  # lazily, as in ACNFCCascade: numba's kernels load on first use

    return make_critic(axis, critic, mamdani=mamdani)


def _tuned_schedule(axis: Axis, schedules: Mapping[Axis, LearningRateSchedule] | None) -> LearningRateSchedule:
    if schedules is not None and axis in schedules:
        return schedules[axis]
    return LEARNING_RATES[axis]
# --- end of the tuned-critic hook ---


class ACNFCCascade:
    """Six ACNFCs wired as in Fig. 2; implements ``acnfc.interface.Controller``.

    Args:
      critic: Critic.PD (Table 3) or Critic.FUZZY (Tables 4-6) for all six loops.
      options: the open choices (default: the measured reproduction).
      params: the vehicle the controller assumes (mass, inertia, gravity).
      control_period: s, the sample time (the paper's 0.01 s).
      critic_tables, pd_gains, learning_rates: per-axis replacements of Tables 4-6 (fuzzy critic rule
        bases), Table 3 (PD critic gains) and Table 7 (learning-rate schedules); an axis missing from a
        mapping, or a mapping left None, keeps the paper's values. This is the hook a tuned critic
        (``acnfc.tuning``, ``sims.tune``) enters by; it changes nothing else in the cascade.
    """

    def __init__(
        self,
        critic: Critic,
        options: CascadeOptions | None = None,
        *,
        params: QuadrotorParams | None = None,
        control_period: float = 0.01,
        critic_tables: Mapping[Axis, FuzzyCriticTable] | None = None,
        pd_gains: Mapping[Axis, PDCriticGains] | None = None,
        learning_rates: Mapping[Axis, LearningRateSchedule] | None = None,
    ) -> None:
        # Imported here, not at the top: the controllers load numba's kernels, and the CLIs import this module
        # for CascadeOptions alone (a --help must not start numba).
        from acnfc.kernels import fused as _fused
        from acnfc.controller import ACNFC, PDSeed, make_critic

        if not isinstance(critic, Critic):
            raise ValueError(f"critic must be Critic.PD or Critic.FUZZY, got {critic!r}")
        if not (math.isfinite(control_period) and control_period > 0.0):
            raise ValueError(f"control_period must be a positive number of seconds, got {control_period!r}")
        self.critic = critic
        self.options = options if options is not None else CascadeOptions()
        self.params = params if params is not None else QuadrotorParams()
        self.control_period = float(control_period)
        self.name = f"acnfc-{critic.value}"
        o, p = self.options, self.params
        g = p.gravity

        # Unit of each network's output relative to "acceleration" (what the PD gains are in), and the
        # sign of d(output of the plant)/d(network output) that Eq. 17 uses.
        angle = o.position_output is PositionOutput.ANGLE
        self._scale = {
            Axis.X: 1.0 / g if angle else 1.0,
            Axis.Y: -1.0 / g if angle else 1.0,
            Axis.Z: p.mass if o.thrust_output is ThrustOutput.FORCE else 1.0,
            Axis.PHI: p.inertia_x if o.attitude_output is AttitudeOutput.TORQUE else 1.0,
            Axis.THETA: p.inertia_y if o.attitude_output is AttitudeOutput.TORQUE else 1.0,
            Axis.PSI: p.inertia_z if o.attitude_output is AttitudeOutput.TORQUE else 1.0,
        }
        y_sign = -1 if (o.y_jacobian is YJacobian.PAPER or angle) else 1
        self.loops: dict[Axis, ACNFC] = {}
        for axis in _AXES:
            kp, kd = o.gains.pd(axis)
            scale = self._scale[axis]
            seed = PDSeed(kp * scale, kd * scale) if o.seed is Seed.POLE_PLACEMENT else None
            attitude = axis in (Axis.PHI, Axis.THETA, Axis.PSI)
            chosen_critic = _tuned_critic(axis, critic, o.mamdani, critic_tables, pd_gains)
            self.loops[axis] = ACNFC(
                TSKNetwork(NETWORK_INPUTS[axis]),
                chosen_critic,
                _tuned_schedule(axis, learning_rates),
                jacobian_sign=y_sign if axis is Axis.Y else 1,
                initial_consequents=seed,
                learning_rate_mode=o.attitude_learning if attitude else o.position_learning,
                dt=self.control_period,
                axis=axis,
                **self._robust_learning(axis, chosen_critic, seed),
            )
        self._ordered = tuple(self.loops[axis] for axis in _AXES)
        # Inverted Eq. 7 as plain-float rows, for the saturation freeze (the controller cannot see the
        # plant's clipping: it checks its own command against the rotor limits of the vehicle it assumes).
        inverse = np.linalg.inv(mixing_matrix(self.params))
        self._inv_rows = tuple(tuple(float(v) for v in row) for row in inverse)
        self._square_max = self.params.rotor_speed_max ** 2
        tau = o.attitude_reference_filter
        self._reference_filter = None if tau is None else self.control_period / (tau + self.control_period)
        # The disturbance observers' low-pass coefficients dt / (tau + dt) (None: off), and Eq. 7's rows for the
        # controls the rotors can realise (``_remember``).
        tau_a, tau_m = o.acceleration_observer, o.moment_observer
        self._acceleration_gain = None if tau_a is None else self.control_period / (tau_a + self.control_period)
        self._moment_gain = None if tau_m is None else self.control_period / (tau_m + self.control_period)
        # Their faster coefficients while the delay test (acnfc/delay_test.py) finds none (None: no test).
        # The test needs the moment observer's residuals; the faster translational one needs both observers on.
        tau_m, tau_a = o.undelayed_moment_observer, o.undelayed_acceleration_observer
        tested = tau_m is not None and self._moment_gain is not None
        self._undelayed_moment_gain = self.control_period / (tau_m + self.control_period) if tested else None
        self._undelayed_acceleration_gain = self.control_period / (tau_a + self.control_period) if (
            tested and tau_a is not None and self._acceleration_gain is not None) else None
        self._mix_rows = tuple(tuple(float(v) for v in row) for row in mixing_matrix(self.params))
        # The start gap the re-join model acts on (m, m/s): START deviations of the noise floor.
        self._rejoin_start = (_REJOIN_START * o.noise_floor.position, _REJOIN_START * o.noise_floor.velocity)
        # The whole period as one compiled call (acnfc/kernels/fused.py) when the kernel implements every option;
        # None: the interpreted path below, which stays the reference the fused kernel is tested against.
        self._fused: FusedCascade | None = _fused.build(self)
        self.reset()

    def _robust_learning(self, axis: Axis, critic: Any, seed: PDSeed | None) -> dict[str, Any]:
        """The ACNFC keyword arguments of the robust switches for one loop (all off: none)."""
        o = self.options
        out: dict[str, Any] = {}
        if o.leakage > 0.0:
            out["leakage"] = o.leakage * self.control_period  # sigma dt per step
        if o.critic_dead_zone > 0.0:
            out["dead_zone"] = o.critic_dead_zone * critic_noise_std(critic, *o.noise_floor.of(axis))
        if o.consequent_bound > 0.0:
            if seed is None:
                raise ValueError("consequent_bound is relative to the seed's norm: it needs Seed.POLE_PLACEMENT")
            out["projection_radius"] = o.consequent_bound * float(np.linalg.norm(seed(TSKNetwork(NETWORK_INPUTS[axis]).n_rules)))
        if o.normalised_learning:
            attitude = axis in (Axis.PHI, Axis.THETA, Axis.PSI)
            out["normalisation"] = o.normalisation_scales[2:] if attitude else o.normalisation_scales[:2]
        return out

    def reset(self) -> None:
        """Back to the initial consequents and no memory of earlier errors."""
        for loop in self._ordered:
            loop.reset()
        self._previous_error: list[float] | None = None  # x, y, z, phi, theta, psi at the last step
        self._previous_attitude_reference: tuple[float, float, float] | None = None
        self._filtered_reference_rate = (0.0, 0.0)  # phi_d', theta_d' through attitude_reference_filter
        self._previous_feedback_reference: tuple[float, float] | None = None
        self._feedforward_rate = (0.0, 0.0)  # the jerk's phi_d', theta_d' of this step (_attitude_reference_rate)
        self._feedforward_tilt = (0.0, 0.0)  # ... and the feed-forward phi_d, theta_d they are the rates of
        self._previous_feedforward_rate: tuple[float, float] | None = None  # ... of the last step
        self._saturated = False  # whether the last command needed a rotor outside [0, Omega_max]
        self._body_memory = [0.0] * _BODY_MEMORY_SIZE  # body_feedforward's last reference body rates and their rate
        self._rejoin_state: list[float] | None = None  # the re-join model (``_rejoined``; None: no period yet)
        self._rejoin_active = False
        # The observers' memory (``_observe``, ``_remember``): the last period's velocity, body rates, thrust
        # direction and realised U1..U4 (None: no period yet), and the two low-passed estimates.
        self._observed: tuple[float, ...] | None = None
        self._acceleration_disturbance = (0.0, 0.0, 0.0)  # m/s^2, inertial
        self._angular_disturbance = (0.0, 0.0, 0.0)  # rad/s^2, body p', q', r'
        self._delay_test = [0.0] * _DELAY_TEST_SIZE  # acnfc/delay_test.py's memory
        if self._fused is not None:
            self._fused.reset()

    @property
    def kernel(self) -> FusedCascade | None:
        """The fused kernel ``step`` runs on (``acnfc.kernels.fused``: one compiled call per control period, the
        same operations as the Python loops), or None where the options need the Python loops: what a compiled
        flight loop calls in place of ``step`` (``sims.flight.compiled``), bit for bit the same period."""
        return self._fused

    def step(self, t: float, state: State, reference: ReferenceLike) -> Command:
        """One control period of Fig. 2: position loops, then attitude loops; returns U1..U4."""
        if self._fused is not None:  # the same operations compiled into one call (acnfc/kernels/fused.py)
            return self._fused.step(t, state, reference)
        # This runs every 10 ms of flight: the options are read once into locals, and the arithmetic is
        # plain floats (benchmarks/bench_spiral.py measures the whole loop).
        o, p = self.options, self.params
        dt, g = self.control_period, p.gravity
        if o.rejoin is not None:
            reference = self._rejoined(state, reference)
        observe = self._acceleration_gain is not None or self._moment_gain is not None
        if observe:
            self._observe(state)
        (xd, yd, zd), (vxd, vyd, vzd), (axd, ayd, azd) = reference.position, reference.velocity, \
            reference.acceleration
        if o.drag_feedforward:
            (axd, ayd, azd), _ = self._feedforward_acceleration(reference)
        if self._acceleration_gain is not None:  # the feed-forward asks for what the disturbance does not give
            dx, dy, dz = self._acceleration_disturbance
            axd, ayd, azd = axd - dx, ayd - dy, azd - dz
        ex, ey, ez = xd - state.x, yd - state.y, zd - state.z
        finite_difference = o.error_rate is ErrorRate.FINITE_DIFFERENCE
        if finite_difference:
            ex_dot, ey_dot, ez_dot = self._differences((ex, ey, ez), 0)
        else:
            ex_dot, ey_dot, ez_dot = vxd - state.vx, vyd - state.vy, vzd - state.vz

        loop_x, loop_y, loop_z, loop_phi, loop_theta, loop_psi = self._ordered
        if o.saturation_freeze:
            adapt = not self._saturated
            fx = loop_x.step(t, ex, ex_dot, adapt)
            fy = loop_y.step(t, ey, ey_dot, adapt)
            fz = loop_z.step(t, ez, ez_dot, adapt)
        else:
            fx = loop_x.step(t, ex, ex_dot)
            fy = loop_y.step(t, ey, ey_dot)
            fz = loop_z.step(t, ez, ez_dot)

        # x and y outputs -> attitude references (theta_d from x, phi_d from y, as Fig. 2 draws).
        feedforward = o.reference_feedforward
        if o.position_output is PositionOutput.ACCELERATION:
            if feedforward:
                fx, fy = fx + axd, fy + ayd
            theta_d, phi_d = fx / g, -fy / g
        else:
            theta_d, phi_d = fx, fy
            if feedforward:
                theta_d, phi_d = theta_d + axd / g, phi_d - ayd / g
        if o.yaw_rotation:
            # Small-angle inverse of Eq. 3's yaw rotation: the commands are inertial, the tilts body-level.
            c, s = math.cos(state.psi), math.sin(state.psi)
            theta_d, phi_d = theta_d * c - phi_d * s, theta_d * s + phi_d * c
        if o.thrust_output is ThrustOutput.ACCELERATION and feedforward:
            fz += azd
        if o.exact_tilt and feedforward:
            theta_d, phi_d = self._exact_tilt(theta_d, phi_d, axd, ayd, reference, state.psi)
        limit = o.tilt_limit
        if limit is not None:
            theta_d = -limit if theta_d < -limit else (limit if theta_d > limit else theta_d)
            phi_d = -limit if phi_d < -limit else (limit if phi_d > limit else phi_d)
        psi_d = reference.yaw

        phi, theta = state.phi, state.theta
        cphi, sphi, ctheta = math.cos(phi), math.sin(phi), math.cos(theta)
        if o.thrust_output is ThrustOutput.ACCELERATION:
            tilt = cphi * ctheta
            floor = o.thrust_tilt_floor
            u1 = p.mass * (g + fz) / (tilt if tilt > floor else floor)
        else:
            u1 = fz + (p.mass * azd if feedforward else 0.0)

        # Attitude loops. e = reference - measured Euler angle; e_dot from the reference's change over
        # the last period minus the Euler rates of Eq. 6 (what a rate gyro and Eq. 6 give), or by
        # finite difference of e.
        e_phi, e_theta, e_psi = phi_d - phi, theta_d - theta, psi_d - state.psi
        if finite_difference:
            e_phi_dot, e_theta_dot, e_psi_dot = self._differences((e_phi, e_theta, e_psi), 3)
        else:
            q, r = state.q, state.r
            ttheta = math.tan(theta)
            previous = self._previous_attitude_reference
            yaw_rate = reference.yaw_rate
            if self._reference_filter is not None or o.jerk_feedforward:
                phi_d_rate, theta_d_rate = self._attitude_reference_rate(phi_d, theta_d, reference, state.psi)
            elif previous is None:
                phi_d_rate = theta_d_rate = 0.0
            else:
                phi_d_rate, theta_d_rate = (phi_d - previous[0]) / dt, (theta_d - previous[1]) / dt
            e_phi_dot = phi_d_rate - (state.p + sphi * ttheta * q + cphi * ttheta * r)
            e_theta_dot = theta_d_rate - (cphi * q - sphi * r)
            e_psi_dot = yaw_rate - (sphi * q + cphi * r) / ctheta
        self._previous_attitude_reference = (phi_d, theta_d, psi_d)

        if o.saturation_freeze:
            u2 = loop_phi.step(t, e_phi, e_phi_dot, adapt)
            u3 = loop_theta.step(t, e_theta, e_theta_dot, adapt)
            u4 = loop_psi.step(t, e_psi, e_psi_dot, adapt)
        else:
            u2 = loop_phi.step(t, e_phi, e_phi_dot)
            u3 = loop_theta.step(t, e_theta, e_theta_dot)
            u4 = loop_psi.step(t, e_psi, e_psi_dot)
        if o.attitude_output is AttitudeOutput.ANGULAR_ACCELERATION:
            u2, u3, u4 = p.inertia_x * u2, p.inertia_y * u3, p.inertia_z * u4
        if o.body_feedforward:
            (tilt_phi, tilt_theta), (rate_phi, rate_theta) = self._feedforward_tilt, self._feedforward_rate
            du2, du3, du4 = attitude_moment(self._body_memory, tilt_phi, tilt_theta, rate_phi, rate_theta,
                                            reference.yaw_rate, p.inertia_x, p.inertia_y, p.inertia_z, dt)
            u2, u3, u4 = u2 + du2, u3 + du3, u4 + du4
        elif o.tilt_acceleration_feedforward:
            phi_dd, theta_dd = self._tilt_acceleration()
            u2, u3 = u2 + p.inertia_x * phi_dd, u3 + p.inertia_y * theta_dd
        if self._moment_gain is not None:
            dp, dq, dr = self._angular_disturbance
            u2, u3, u4 = u2 - p.inertia_x * dp, u3 - p.inertia_y * dq, u4 - p.inertia_z * dr
        if o.saturation_freeze:
            self._saturated = self.saturates(u1, u2, u3, u4)
        if observe:
            self._remember(state, u1, u2, u3, u4)

        return Command((u1, u2, u3, u4), (phi_d, theta_d, psi_d), self._learning())

    def _rejoined(self, state: State, reference: ReferenceLike) -> ReferenceLike:
        """The reference plus the re-join model's offset (``rejoin``, acnfc/rejoin.py), then one period of the
        model. The offset starts at the first period as the measured position and velocity minus the
        reference's, if that gap exceeds ``rejoin.START`` noise-floor deviations on some axis; otherwise it
        stays zero and the reference is returned as given."""
        m = self._rejoin_state
        if m is None:
            m = [state.x - reference.position[0], state.y - reference.position[1], state.z - reference.position[2],
                 state.vx - reference.velocity[0], state.vy - reference.velocity[1],
                 state.vz - reference.velocity[2]] + [0.0] * 6
            position, velocity = self._rejoin_start
            self._rejoin_active = any(abs(v) > position for v in m[:3]) or any(abs(v) > velocity for v in m[3:6])
            self._rejoin_state = m
        if not self._rejoin_active:
            return reference
        (x, y, z), (vx, vy, vz), (ax, ay, az) = reference.position, reference.velocity, reference.acceleration
        jx, jy, jz = getattr(reference, "jerk", (0.0, 0.0, 0.0))
        shifted = _Shifted((x + m[0], y + m[1], z + m[2]), (vx + m[3], vy + m[4], vz + m[5]),
                           (ax + m[6], ay + m[7], az + m[8]), reference.yaw, reference.yaw_rate,
                           (jx + m[9], jy + m[10], jz + m[11]))
        rejoin_update(m, self.options.rejoin, self.control_period)
        return shifted

    def saturates(self, u1: float, u2: float, u3: float, u4: float) -> bool:
        """Whether inverted Eq. 7 (for the assumed vehicle) needs a squared rotor speed outside [0, Omega_max^2]."""
        top = self._square_max
        for c1, c2, c3, c4 in self._inv_rows:
            square = c1 * u1 + c2 * u2 + c3 * u3 + c4 * u4
            if square < 0.0 or square > top:
                return True
        return False

    def _attitude_reference_rate(self, phi_d: float, theta_d: float, reference: ReferenceLike,
                                 psi: float) -> tuple[float, float]:
        """(phi_d', theta_d') for the attitude e_dot: the differenced reference through the first-order
        low-pass of ``attitude_reference_filter`` and, with ``jerk_feedforward``, the reference jerk's exact
        tilt rate (theta_d' = j_x / g, phi_d' = -j_y / g) in place of differencing the feed-forward part."""
        o, g, dt = self.options, self.params.gravity, self.control_period
        feedforward_phi = feedforward_theta = 0.0
        jerk_phi = jerk_theta = 0.0
        if o.jerk_feedforward and o.reference_feedforward and o.position_output is PositionOutput.ANGLE:
            if o.exact_tilt:
                feedforward_phi, feedforward_theta, jerk_phi, jerk_theta = self._exact_feedforward_tilt(reference, psi)
            else:
                if o.drag_feedforward:
                    (ax, ay, _), (jx, jy, _) = self._feedforward_acceleration(reference)
                else:
                    ax, ay, _ = reference.acceleration
                    jx, jy, _ = getattr(reference, "jerk", (0.0, 0.0, 0.0))
                if self._acceleration_gain is not None:  # as step() took it off the feed-forward
                    dx, dy, _ = self._acceleration_disturbance
                    ax, ay = ax - dx, ay - dy
                feedforward_phi, feedforward_theta = -ay / g, ax / g
                jerk_phi, jerk_theta = -jy / g, jx / g
                if o.yaw_rotation:  # the same rotation step() gave theta_d and phi_d
                    c, s = math.cos(psi), math.sin(psi)
                    feedforward_theta, feedforward_phi = (feedforward_theta * c - feedforward_phi * s,
                                                          feedforward_theta * s + feedforward_phi * c)
                    jerk_theta, jerk_phi = jerk_theta * c - jerk_phi * s, jerk_theta * s + jerk_phi * c
        self._feedforward_rate = (jerk_phi, jerk_theta)
        self._feedforward_tilt = (feedforward_phi, feedforward_theta)
        feedback_phi, feedback_theta = phi_d - feedforward_phi, theta_d - feedforward_theta
        previous = self._previous_feedback_reference
        self._previous_feedback_reference = (feedback_phi, feedback_theta)
        if previous is None:
            return jerk_phi, jerk_theta
        raw_phi, raw_theta = (feedback_phi - previous[0]) / dt, (feedback_theta - previous[1]) / dt
        a = self._reference_filter
        if a is None:
            rate_phi, rate_theta = raw_phi, raw_theta
        else:
            rate_phi, rate_theta = self._filtered_reference_rate
            rate_phi, rate_theta = rate_phi + a * (raw_phi - rate_phi), rate_theta + a * (raw_theta - rate_theta)
            self._filtered_reference_rate = (rate_phi, rate_theta)
        return rate_phi + jerk_phi, rate_theta + jerk_theta

    def _exact_tilt(self, theta_d: float, phi_d: float, ax: float, ay: float, reference: ReferenceLike,
                    psi: float) -> tuple[float, float]:
        """(theta_d, phi_d) with the acceleration feed-forward's small-angle tilt (a_x / g, -a_y / g, rotated
        into the yaw frame with ``yaw_rotation``; ``ax``, ``ay`` with the drag's share under ``drag_feedforward``)
        replaced by the exact one of ``_exact_feedforward_tilt``; the feedback's tilt stays as the networks and
        their pole-placed seed give it, in the small-angle units the seed gains were designed in.

        The small-angle reading asks for a / g and gets (g + a_z) tan(a / g): 3.6 % too much at 0.32 rad (the
        benchmark circle's 3.2 m/s^2), an error the feedback must take. Only the feed-forward is mapped:
        through atan, a large feedback command would get less tilt than the small-angle law's, which is slower
        to recover a large error (measured on the development set, mapping the whole command: the rotor-loss
        flights 1.25-1.45 times further off).
        """
        g = self.params.gravity
        small_theta, small_phi = ax / g, -ay / g
        if self.options.yaw_rotation:  # as step() rotated the whole command
            c, s = math.cos(psi), math.sin(psi)
            small_theta, small_phi = small_theta * c - small_phi * s, small_theta * s + small_phi * c
        exact_phi, exact_theta, _, _ = self._exact_feedforward_tilt(reference, psi)
        return theta_d - small_theta + exact_theta, phi_d - small_phi + exact_phi

    def _exact_feedforward_tilt(self, reference: ReferenceLike, psi: float) -> tuple[float, float, float, float]:
        """(phi_ff, theta_ff, phi_ff', theta_ff') with ``exact_tilt``: the tilt that the reference acceleration a
        asks for through the exact inverse of Eq. 3, and its rate by the chain rule with the reference jerk.

        A vehicle that follows the reference accelerates upward at its a_z, so the thrust's vertical part is
        m (g + a_z); Eq. 3 at psi = 0 gives x'' = (g + a_z) tan theta and y'' = -(g + a_z) tan phi / cos theta,
        hence theta = atan(a_x / (g + a_z)), phi = atan(-a_y cos theta / (g + a_z)), with a (and the jerk) in the
        yaw frame under ``yaw_rotation`` (the yaw rate's share of the rotation left out, as the small-angle path
        leaves it out). The lift is the reference's g + a_z, not the z loop's command: under a mass error or a
        payload that command holds the model's error, not an acceleration of the vehicle (measured on the
        development set with the command in its place: the mismatch and payload cells 1.2-6.5 times less
        accurate)."""
        o, g = self.options, self.params.gravity
        (ax, ay, az), (jx, jy, jz) = self._feedforward_acceleration(reference)
        if self._acceleration_gain is not None:  # the horizontal estimate only: the lift stays the reference's
            dx, dy, _ = self._acceleration_disturbance
            ax, ay = ax - dx, ay - dy
        if o.yaw_rotation:  # the small-angle path's rotation of (theta, phi) = (a_x / g, -a_y / g), on a and j
            c, s = math.cos(psi), math.sin(psi)
            ax, ay = ax * c + ay * s, ay * c - ax * s
            jx, jy = jx * c + jy * s, jy * c - jx * s
        lift = g + az
        if lift <= 0.1 * g:  # the reference falls faster than 0.9 g: as _exact_tilt, a floor, and no rate from it
            lift, jz = 0.1 * g, 0.0
        u = ax / lift
        theta = math.atan(u)
        theta_rate = (jx - u * jz) / lift / (1.0 + u * u)
        ct, st = math.cos(theta), math.sin(theta)
        v = -ay * ct / lift
        phi = math.atan(v)
        v_rate = (-jy * ct + ay * st * theta_rate - v * jz) / lift
        return phi, theta, v_rate / (1.0 + v * v), theta_rate

    def _feedforward_acceleration(self, reference: ReferenceLike) -> tuple[tuple[float, float, float],
                                                                            tuple[float, float, float]]:
        """The acceleration and jerk the feed-forward asks for: the reference's, plus with ``drag_feedforward``
        Eq. 4's drag at the reference velocity (F_di = -k_i v_i |v_i|, ``QuadrotorParams.drag_gains``) cancelled:
        a_i + k_i v_i |v_i| / m, and its derivative j_i + 2 k_i |v_i| a_i / m."""
        a, j = reference.acceleration, getattr(reference, "jerk", (0.0, 0.0, 0.0))
        if not self.options.drag_feedforward:
            return tuple(a), tuple(j)
        v, m = reference.velocity, self.params.mass
        k = self.params.drag_gains
        return (tuple(a[i] + k[i] * v[i] * abs(v[i]) / m for i in range(3)),  # type: ignore[return-value]
                tuple(j[i] + 2.0 * k[i] * abs(v[i]) * a[i] / m for i in range(3)))

    def _tilt_acceleration(self) -> tuple[float, float]:
        """(phi_d'', theta_d'') of the feed-forward tilt for ``tilt_acceleration_feedforward``: its rate (the
        jerk's, ``_attitude_reference_rate``) differenced over one period, 0 at the first step; what the attitude
        loops (Eq. 5: I_x p' = U2, I_y q' = U3 about hover) need on top of their feedback to follow the tilt
        the acceleration feed-forward asks for."""
        rate = self._feedforward_rate
        previous = self._previous_feedforward_rate
        self._previous_feedforward_rate = rate
        if previous is None:
            return 0.0, 0.0
        dt = self.control_period
        return (rate[0] - previous[0]) / dt, (rate[1] - previous[1]) / dt

    @property
    def observers_undelayed(self) -> bool:
        """Whether the observers fly their faster constants (``undelayed_moment_observer``): the delay test
        (acnfc/delay_test.py) has kept them so far. False without the option or the moment observer."""
        if self._undelayed_moment_gain is None:
            return False
        return keeps_fast(self._delay_test if self._fused is None else self._fused.delay_test_memory())

    def _observe(self, state: State) -> None:
        """The disturbance observers' update at the start of a period (``acceleration_observer``,
        ``moment_observer``): the residual between the acceleration measured over the last period and the one
        the last period's controls should have given, through the first-order low-pass Q(s) = 1 / (tau s + 1).

        This is the disturbance observer of K. Ohnishi, M. Shibata, T. Murakami, "Motion control for advanced
        mechatronics", IEEE/ASME Trans. Mechatronics 1(1), 1996 (d_hat = Q (measured - nominal)), with the
        accelerations differenced from what the cascade measures once per period, as the project's INDI
        (acnfc/baselines/indi.py, Smeur et al. 2016) does: under the zero-order hold, (v[k] - v[k-1]) / T is the
        mean acceleration of the period in which the last controls acted; the thrust direction is the mean of
        the two periods' ends. The same filter on the same residual is INDI's increment; the cascade keeps its
        networks and subtracts the estimate instead.

        Translational (m/s^2, inertial): vertically, the residual against Eq. 3, z'' = U1 cos(phi) cos(theta) / m
        - g (an unknown mass or payload, a vertical gust); horizontally, against the thrust direction b times the
        lift the vertical acceleration measured, (g + z'') / b_z: an unknown mass scales the thrust, not the tilt
        it needs, so the horizontal estimate holds forces only (gusts, drag), as ``exact_tilt``'s lift is the
        reference's. With ``drag_feedforward`` the model has Eq. 4's drag at the measured velocity, so the drag
        the feed-forward cancels is not cancelled twice.
        Angular (rad/s^2, body): the differenced p, q, r against Eq. 5's I w' = U + (I_y - I_z) q r, ... with the
        realised controls (``_remember``), so a saturated rotor is not read as a disturbance and the estimate
        cannot wind up on it.
        With ``undelayed_moment_observer`` (and ``undelayed_acceleration_observer``), the roll and pitch (and the
        translational) estimates use those faster time constants while acnfc/delay_test.py's test finds the
        controls acting without delay; the yaw estimate keeps ``moment_observer``'s (this plant's rotor-inertia
        reaction, which Eq. 5 does not model, makes a faster yaw observer diverge: docs/robust.md).
        """
        previous = self._observed
        if previous is None:
            return
        vx, vy, vz, p0, q0, r0, bx, by, bz, u1, u2, u3, u4 = previous
        params, dt, g = self.params, self.control_period, self.params.gravity
        a, b = self._acceleration_gain, self._moment_gain
        if b is not None:
            ix, iy, iz = params.inertia_x, params.inertia_y, params.inertia_z
            raw_p = (state.p - p0) / dt - (u2 + (iy - iz) * q0 * r0) / ix
            raw_q = (state.q - q0) / dt - (u3 + (iz - ix) * r0 * p0) / iy
            raw_r = (state.r - r0) / dt - (u4 + (ix - iy) * p0 * q0) / iz
        b_tilt = b
        if self._undelayed_moment_gain is not None and delay_test(self._delay_test, raw_p, raw_q, u2, u3, ix, iy, dt):
            b_tilt = self._undelayed_moment_gain
            if self._undelayed_acceleration_gain is not None:
                a = self._undelayed_acceleration_gain
        if a is not None:
            cx, cy, cz = _thrust_direction(state.phi, state.theta, state.psi)
            bx, by, bz = 0.5 * (bx + cx), 0.5 * (by + cy), 0.5 * (bz + cz)
            ax, ay, az = (state.vx - vx) / dt, (state.vy - vy) / dt, (state.vz - vz) / dt
            if self.options.drag_feedforward:
                k, m = params.drag_gains, params.mass
                ax, ay, az = ax + k[0] * vx * abs(vx) / m, ay + k[1] * vy * abs(vy) / m, az + k[2] * vz * abs(vz) / m
            raw_z = az - (u1 / params.mass * bz - g)
            lift = (g + az) / (bz if bz > 0.1 else 0.1)  # the thrust per unit mass the vertical motion shows
            raw_x, raw_y = ax - lift * bx, ay - lift * by
            dx, dy, dz = self._acceleration_disturbance
            self._acceleration_disturbance = (dx + a * (raw_x - dx), dy + a * (raw_y - dy), dz + a * (raw_z - dz))
        if b is not None:
            dp, dq, dr = self._angular_disturbance
            self._angular_disturbance = (dp + b_tilt * (raw_p - dp), dq + b_tilt * (raw_q - dq), dr + b * (raw_r - dr))

    def _remember(self, state: State, u1: float, u2: float, u3: float, u4: float) -> None:
        """What ``_observe`` needs of this period: the velocity, body rates and thrust direction measured, and
        U1..U4 as the rotors can realise them (inverted Eq. 7 for the assumed vehicle, each Omega^2 clipped to
        [0, Omega_max^2], Eq. 7 again)."""
        top = self._square_max
        squares = []
        for c1, c2, c3, c4 in self._inv_rows:
            square = c1 * u1 + c2 * u2 + c3 * u3 + c4 * u4
            squares.append(0.0 if square < 0.0 else (top if square > top else square))
        s1, s2, s3, s4 = squares
        realised = [m1 * s1 + m2 * s2 + m3 * s3 + m4 * s4 for m1, m2, m3, m4 in self._mix_rows]
        bx, by, bz = _thrust_direction(state.phi, state.theta, state.psi)
        self._observed = (state.vx, state.vy, state.vz, state.p, state.q, state.r, bx, by, bz, *realised)

    def _differences(self, errors: tuple[float, float, float], offset: int) -> list[float]:
        previous = self._previous_error
        if previous is None:
            previous = self._previous_error = [math.nan] * 6
        rates = []
        for i, e in enumerate(errors):
            before = previous[offset + i]
            rates.append(0.0 if before != before else (e - before) / self.control_period)
            previous[offset + i] = e
        return rates

    def _learning(self) -> LearningDiagnostics:
        # zip(*) turns six (r, eta, norm) triples into the three per-axis tuples.
        critic_signal, learning_rate, consequent_norm = zip(*[loop.learning_signals() for loop in self._ordered])
        return LearningDiagnostics(critic_signal, learning_rate, consequent_norm)


def _thrust_direction(phi: float, theta: float, psi: float) -> tuple[float, float, float]:
    """The body z axis in the inertial frame (Eq. 3's factors of U1 / m)."""
    cphi, sphi, ctheta, stheta = math.cos(phi), math.sin(phi), math.cos(theta), math.sin(theta)
    cpsi, spsi = math.cos(psi), math.sin(psi)
    return (cphi * stheta * cpsi + sphi * spsi, cphi * stheta * spsi - sphi * cpsi, cphi * ctheta)


def critic_noise_std(critic: Any, error_std: float, rate_std: float) -> float:
    """Standard deviation of the critic signal r when e and e_dot carry independent noise of these stds,
    from r's slopes at the origin (exact for the PD critic, central differences for the fuzzy one)."""
    h = 1e-6
    k1 = (critic(h, 0.0) - critic(-h, 0.0)) / (2.0 * h)
    k2 = (critic(0.0, h) - critic(0.0, -h)) / (2.0 * h)
    return math.hypot(k1 * error_std, k2 * rate_std)
