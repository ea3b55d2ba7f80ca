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
attitude reference, its jerk tilt rates and the reference yaw rate; their backward difference is extrapolated
linearly to the middle of the coming period (2 a_k - a_(k-1)); and the moment is I w' - (I_y - I_z) q r, ... at the
measured rates (the coupling cancelled, as in the geometric controller's omega x J omega).

``attitude_moment`` is the one implementation: the interpreted cascade calls it on a list, the fused kernel
(acnfc/kernels/fused.py) on its memory array, compiled from this same function.
"""

from __future__ import annotations

import math
from typing import Any

__all__ = ["SIZE", "attitude_moment"]

#: Values of the memory: the last period's reference body rates (3) and 1.0 once there are some, the last
#: backward difference of them (3) and 1.0 once there is one.
SIZE = 8


def attitude_moment(memory: Any, phi: float, theta: float, phi_dot: float, theta_dot: float, psi_dot: float,
                    p: float, q: float, r: float, ix: float, iy: float, iz: float,
                    dt: float) -> tuple[float, float, float]:
    """The feed-forward moments (N m) to add to U2, U3, U4 this period; ``memory`` (``SIZE`` values, zero at the
    start) is updated in place. (phi, theta): the attitude reference; (phi', theta'): its feed-forward rates;
    psi': the reference yaw rate; (p, q, r): the measured body rates; I: the inertia assumed."""
    cf, sf = math.cos(phi), math.sin(phi)  # Eq. 6 inverted: w = (phi' - s_theta psi', c_phi theta' + ..., ...)
    ct, st = math.cos(theta), math.sin(theta)
    wp = phi_dot - st * psi_dot
    wq = cf * theta_dot + sf * ct * psi_dot
    wr = cf * ct * psi_dot - sf * theta_dot
    ap = aq = ar = 0.0
    if memory[3] != 0.0:
        dp, dq, dr = (wp - memory[0]) / dt, (wq - memory[1]) / dt, (wr - memory[2]) / dt
        if memory[7] != 0.0:
            ap, aq, ar = 2.0 * dp - memory[4], 2.0 * dq - memory[5], 2.0 * dr - memory[6]
        else:
            ap, aq, ar = dp, dq, dr
        memory[4], memory[5], memory[6], memory[7] = dp, dq, dr, 1.0
    memory[0], memory[1], memory[2], memory[3] = wp, wq, wr, 1.0
    return (ix * ap - (iy - iz) * q * r,
            iy * aq - (iz - ix) * p * r,
            iz * ar - (ix - iy) * p * q)
