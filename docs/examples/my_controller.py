"""A controller of your own, flown with `python -m sims.fly --controller my_controller:CascadedPD`.

Any object with `name`, `reset()` and `step(t, state, reference) -> Command` is a controller
(acnfc/interface.py). This one is a cascaded PD on the hover model (Eqs. 3-5 linearised): position errors
give tilt references, attitude errors give torques. Run from this folder, or put it on PYTHONPATH.
"""

import math

from acnfc.interface import Command


class CascadedPD:
    """Position PD -> tilt references -> attitude PD -> U1..U4, with the reference's acceleration fed forward."""

    def __init__(self, params, control_period):
        self.name = "my-cascaded-pd"
        self.mass, self.g = params.mass, params.gravity
        self.inertia = params.inertia  # (Ix, Iy, Iz), kg m^2
        self.kp, self.kd = 4.0, 2.8  # position loop: omega 2 rad/s, zeta 0.7
        self.ka, self.kr = 400.0, 32.0  # attitude loop: omega 20 rad/s, zeta 0.8

    def reset(self):
        pass  # no internal state

    def step(self, t, state, reference):
        (xd, yd, zd), (vxd, vyd, vzd), (axd, ayd, azd) = reference.position, reference.velocity, reference.acceleration
        ax = axd + self.kp * (xd - state.x) + self.kd * (vxd - state.vx)
        ay = ayd + self.kp * (yd - state.y) + self.kd * (vyd - state.vy)
        az = azd + 9.0 * (zd - state.z) + 6.0 * (vzd - state.vz)
        c, s = math.cos(state.psi), math.sin(state.psi)
        theta_d = max(-0.5, min(0.5, (ax * c + ay * s) / self.g))  # small-angle inverse of Eq. 3
        phi_d = max(-0.5, min(0.5, (ax * s - ay * c) / self.g))
        psi_d = reference.yaw
        u1 = self.mass * (self.g + az) / max(0.5, math.cos(state.phi) * math.cos(state.theta))
        torques = [i * (self.ka * (ref - angle) - self.kr * rate) for i, ref, angle, rate in zip(
            self.inertia, (phi_d, theta_d, psi_d), (state.phi, state.theta, state.psi), (state.p, state.q, state.r))]
        return Command((u1, *torques), (phi_d, theta_d, psi_d))
