"""The re-join reference model of ``CascadeOptions.rejoin``: a feasible way back onto the reference.

A flight that starts off the reference (the spiral of Eq. 20 starts with the vehicle at rest and the reference
already moving) asks the position loops for a catch-up that their delay-margin bandwidth makes slow: the seed
gains (``LoopGains.for_delay``, 1.77 rad/s) close a 5 m/s velocity gap in about 4 s. Raising the bandwidth would
spend the loops' margin under delay. A reference model spends none of it: the cascade tracks the reference plus
an offset d(t) whose own dynamics bring it to zero, and the offset's acceleration and jerk join the
feed-forward. The loops' transfer functions, and so their margins, are unchanged; what is faster is the
reference they are asked to follow (two-degree-of-freedom design, e.g. Astrom & Murray, Feedback Systems,
sec. 8.5 / 12.5).

The offset starts as the vehicle's measured position and velocity minus the reference's at the first period,
with no acceleration or jerk, if that gap is larger than ``START`` standard deviations of the sensor-noise floor
(``CascadeOptions.noise_floor``: 5 cm or 10 cm/s on some axis); otherwise it is zero at every period, and the flight
flies bit for bit as without the model (measured on the development set: started from the noise of the first
sample, the model made the noisy circle and minimum-snap flights up to 14 % less accurate). Its dynamics, per inertial axis:

* a commanded acceleration c = k_v (v_target(-d) - d'), where v_target is the square-root law of a
  time-optimal approach with braking ``BRAKING`` times the acceleration bound (linear, gain ``GAIN``, near zero; the
  law of ArduPilot's ``sqrt_controller``), the horizontal (c_x, c_y) scaled into the bound ``acceleration`` (the
  option's value), c_z clipped to ``VERTICAL``;
* the offset's acceleration following c through a critically damped second-order filter of ``BANDWIDTH``, its
  snap and jerk bounded (``SNAP``, ``JERK``), so that its jerk (the tilt rate the attitude loops are asked for,
  through ``jerk_feedforward``) starts at zero and stays one the rotors can follow;
* integrated exactly over each period with the snap held constant.

``rejoin_update`` is the one implementation: the interpreted cascade calls it on a list, the fused kernel
(acnfc/kernels/fused.py) on its memory array, compiled from this same function.
"""

from __future__ import annotations

import math
from typing import Any

__all__ = ["BANDWIDTH", "BRAKING", "GAIN", "JERK", "SIZE", "SNAP", "START", "VELOCITY_GAIN", "VERTICAL", "rejoin_update"]

#: Values of the model's state: offset, its rate, acceleration and jerk, x, y, z each (m, m/s, m/s^2, m/s^3).
SIZE = 12
#: Noise-floor standard deviations a start gap must exceed on some axis (position or velocity) for the model to act.
START = 5.0
#: 1/s: the square-root law's gain near d = 0 (where it is linear), faster than the loops' 1.77 rad/s.
GAIN = 3.0
#: The braking the square-root law plans with, as a share of the acceleration bound: the rest is margin for the
#: attitude loops' lag at the switch from accelerating to braking.
BRAKING = 0.75
#: 1/s: how fast the commanded acceleration follows the velocity error of the square-root law.
VELOCITY_GAIN = 8.0
#: m/s^2: the bound on the vertical acceleration (0.4 g: the rotors keep thrust for the tilt).
VERTICAL = 4.0
#: rad/s: the critically damped filter from commanded to model acceleration (about 4.5 times the attitude loops'
#: seed bandwidth; the tilt-acceleration feed-forward carries the attitude along).
BANDWIDTH = 40.0
#: m/s^3 and m/s^4: bounds on the offset's jerk and snap, g times a tilt rate of about 10 rad/s and a tilt
#: acceleration of about 300 rad/s^2 (a fifth of what the rotors give the paper's vehicle in roll): the attitude that
#: the feed-forward asks for stays one the rotors can fly (unbounded, the first period's snap asked for a roll
#: moment that saturated all four rotors).
JERK = 100.0
SNAP = 3000.0


def rejoin_update(m: Any, acceleration: float, dt: float) -> None:
    """One period of the re-join model on its state ``m`` (``SIZE`` values: d_x, d_y, d_z, d_x', d_y', d_z',
    d_x'', ..., d_z'''), updated in place; ``acceleration`` is the horizontal bound (m/s^2), ``dt`` the period.

    Plain float arithmetic only (``math.sqrt``, ``math.copysign``, ``abs``), in one order: the fused kernel
    compiles this function, and both paths must give the same bits."""
    c0 = 0.0
    c1 = 0.0
    c2 = 0.0
    for i in range(3):
        bound = acceleration if i < 2 else VERTICAL
        braking = BRAKING * bound
        e = -m[i]
        linear = braking / (GAIN * GAIN)
        if abs(e) <= linear:
            target = GAIN * e
        else:
            target = math.copysign(math.sqrt(2.0 * braking * (abs(e) - 0.5 * linear)), e)
        c = VELOCITY_GAIN * (target - m[3 + i])
        if i == 0:
            c0 = c
        elif i == 1:
            c1 = c
        else:
            c2 = c
    norm = math.sqrt(c0 * c0 + c1 * c1)
    if norm > acceleration:
        scale = acceleration / norm
        c0, c1 = c0 * scale, c1 * scale
    c2 = -VERTICAL if c2 < -VERTICAL else (VERTICAL if c2 > VERTICAL else c2)
    w = BANDWIDTH
    dt2 = dt * dt
    dt3 = dt2 * dt
    for i in range(3):
        c = c0 if i == 0 else (c1 if i == 1 else c2)
        d, v, a, j = m[i], m[3 + i], m[6 + i], m[9 + i]
        snap = w * w * (c - a) - 2.0 * w * j
        snap = -SNAP if snap < -SNAP else (SNAP if snap > SNAP else snap)
        if j + snap * dt > JERK:
            snap = (JERK - j) / dt
        elif j + snap * dt < -JERK:
            snap = (-JERK - j) / dt
        m[i] = d + v * dt + a * dt2 / 2.0 + j * dt3 / 6.0 + snap * dt3 * dt / 24.0
        m[3 + i] = v + a * dt + j * dt2 / 2.0 + snap * dt3 / 6.0
        m[6 + i] = a + j * dt + snap * dt2 / 2.0
        m[9 + i] = j + snap * dt
