"""The attitude feed-forward in the body frame (``CascadeOptions.body_feedforward``), one implementation.

``tilt_acceleration_feedforward`` adds I_x phi_d'' and I_y theta_d'' to U2, U3: the Euler angles' accelerations
taken as the body's. On a turning path that leaves three errors, each of the size of the attitude loops' whole
tracking error (measured on the development circle: roll 0.31 mrad rms, pitch 0.10, yaw 0.75, with the y position
error 0.51 mm against x's 0.09):

* Eq. 5's inertia coupling (I_y - I_z) q r: holding the yaw while pitching at q with roll phi asks for a body yaw
  rate r = -theta' sin phi, and the product q r acts on the roll as a moment the loops do not know (correlation 0.93
  with the roll error);
* Eq. 6: the body rates of the attitude reference are not its Euler rates (q = theta' cos phi + ..., and the yaw
  loop must turn at r without a feed-forward);
* the period: a backward difference of the rates is the acceleration half a period ago, held for the next.

So the reference's body rates w = (p, q, r) come from Eq. 6 inverted at the
feed-forward tilt (the exact tilt of the reference acceleration), its jerk tilt rates and the reference yaw rate;
their backward difference is extrapolated linearly by ``LEAD`` = half a period (a_k + (a_k - a_(k-1)) / 2: the
acceleration at the period's start, not half a period before it); and the
moment is I w' - (I_y - I_z) w_q w_r, ... (the coupling of the reference's own rates cancelled, the feed-forward
half of the geometric controller's omega x J omega). Every input is the reference's: a first version took the
attitude command (feedback included) and the measured rates, which made the feed-forward part of the loops
(differenced twice) and cost delay margin (it diverged where the earlier preset did not; docs/robust.md).

``attitude_moment`` is the one implementation: the interpreted cascade calls it on a list, the fused kernel
(acnfc/kernels/fused.py) on its memory array, compiled from this same function.
"""

from __future__ import annotations

import math
from typing import Any

__all__ = ["SIZE", "attitude_moment"]

#: Periods the backward difference of the body rates is extrapolated by: 0.5, from the middle of the last period to
#: the start of the coming one (chosen on the development set: 1, to the middle of the coming period, lost spirals
#: with a 45 ms rotor lag; 0, none, made the nominal circle 0.24 mm against 0.14; docs/robust.md).
LEAD = 0.5
#: Values of the memory: the last period's reference body rates (3) and 1.0 once there are some, the last
#: backward difference of them (3) and 1.0 once there is one.
SIZE = 8


def attitude_moment(memory: Any, phi: float, theta: float, phi_dot: float, theta_dot: float, psi_dot: float,
                    ix: float, iy: float, iz: float, dt: float) -> tuple[float, float, float]:
    """The feed-forward moments (N m) to add to U2, U3, U4 this period; ``memory`` (``SIZE`` values, zero at the
    start) is updated in place. (phi, theta): the feed-forward tilt (the reference's, not the loops' command);
    (phi', theta'): its rates; psi': the reference yaw rate; I: the inertia assumed. Nothing measured enters: the
    moments are a function of the reference alone, so the loops' transfer functions (and margins) do not change."""
    cf, sf = math.cos(phi), math.sin(phi)  # Eq. 6 inverted: w = (phi' - s_theta psi', c_phi theta' + ..., ...)
    ct, st = math.cos(theta), math.sin(theta)
    wp = phi_dot - st * psi_dot
    wq = cf * theta_dot + sf * ct * psi_dot
    wr = cf * ct * psi_dot - sf * theta_dot
    ap = aq = ar = 0.0
    if memory[3] != 0.0:
        dp, dq, dr = (wp - memory[0]) / dt, (wq - memory[1]) / dt, (wr - memory[2]) / dt
        if memory[7] != 0.0:
            ap, aq, ar = (dp + LEAD * (dp - memory[4]), dq + LEAD * (dq - memory[5]),
                          dr + LEAD * (dr - memory[6]))
        else:
            ap, aq, ar = dp, dq, dr
        memory[4], memory[5], memory[6], memory[7] = dp, dq, dr, 1.0
    memory[0], memory[1], memory[2], memory[3] = wp, wq, wr, 1.0
    return (ix * ap - (iy - iz) * wq * wr,
            iy * aq - (iz - ix) * wp * wr,
            iz * ar - (ix - iy) * wp * wq)
