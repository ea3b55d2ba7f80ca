"""The learning process: the learning-rate schedule (Table 7) and the update rule (Eqs. 14-18)."""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass
from enum import Enum

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]


class LearningRateMode(Enum):
    """How the learning rate eta of Table 7 scales one update of Eq. 18."""

    PER_SAMPLE = "per_sample"
    """Delta a_i = eta r e u_i every control step, as the paper words Eq. 18 (the default)."""
    PER_SECOND = "per_second"
    """Delta a_i = eta dt r e u_i: eta is a rate per second, so the result does not depend on dt."""


class UpdateOrder(Enum):
    """Whether the effort of a step uses the consequents before or after that step's update."""

    ACT_THEN_UPDATE = "act_then_update"
    """f_k = f(e_k, de_k; w_k), then w_{k+1} = w_k + Delta_k: a discrete loop with the weights in a
    unit delay (the default; the update cannot change the effort already sent)."""
    UPDATE_THEN_ACT = "update_then_act"
    """w_{k+1} = w_k + Delta_k, then f_k = f(e_k, de_k; w_{k+1}): reacts one step sooner."""


@dataclass(frozen=True)
class LearningRateSchedule:
    """A piecewise-constant learning rate eta(t): one row of Table 7.

    eta(t) = rates[i] for breakpoints_s[i-1] <= t < breakpoints_s[i], so at a breakpoint the later
    rate applies ("10 <= t < 20" in Table 7).

    Attributes:
        rates: eta on each interval, len(breakpoints_s) + 1 values, each >= 0 and finite.
        breakpoints_s: strictly increasing switching times, s.
    """

    rates: tuple[float, ...]
    breakpoints_s: tuple[float, ...] = ()

    def __post_init__(self) -> None:
        rates = tuple(float(r) for r in self.rates)
        breaks = tuple(float(b) for b in self.breakpoints_s)
        if len(rates) != len(breaks) + 1:
            raise ValueError(
                f"learning-rate schedule: {len(breaks)} breakpoints need {len(breaks) + 1} rates, "
                f"got {len(rates)}"
            )
        for index, rate in enumerate(rates):
            if not (math.isfinite(rate) and rate >= 0.0):
                raise ValueError(
                    f"learning-rate schedule: rate {index} must be finite and >= 0, got {rate!r}"
                )
        for index, brk in enumerate(breaks):
            if not math.isfinite(brk):
                raise ValueError(f"learning-rate schedule: breakpoint {index} is not finite: {brk!r}")
            if index and brk <= breaks[index - 1]:
                raise ValueError(
                    f"learning-rate schedule: breakpoints must increase strictly, got {breaks}"
                )
        object.__setattr__(self, "rates", rates)
        object.__setattr__(self, "breakpoints_s", breaks)

    @classmethod
    def constant(cls, rate: float) -> "LearningRateSchedule":
        """A schedule with one rate for all time."""
        return cls((rate,))

    def __call__(self, t: float) -> float:
        """eta at time `t` (s)."""
        return self.rates[bisect.bisect_right(self.breakpoints_s, t)]


def rate_factor(mode: LearningRateMode, dt: float) -> float:
    """The factor kappa multiplying eta in one update: 1 (per sample) or dt (per second)."""
    return dt if mode is LearningRateMode.PER_SECOND else 1.0


def consequent_update(
    firing_strengths: ArrayLike,
    e: float,
    e_dot: float,
    critic_signal: float,
    learning_rate: float,
    jacobian_sign: float,
    rate_scale: float = 1.0,
) -> FloatArray:
    """The change of the consequents in one learning step, Eq. 18 (plain reference).

    With g = sign(J) eta kappa r (Eq. 17: Delta w = -eta dE/dw with dE/dr = r, dr/de = 1,
    de/dO = -1, dO/df replaced by sign(J)):

        Delta a_i = g e u_i,   Delta b_i = g e_dot u_i,   Delta c_i = g u_i.

    Args:
        firing_strengths: normalised firing strengths u_i, (n_rules,) (Eq. 9).
        e: controller error x1.
        e_dot: error derivative x2.
        critic_signal: reinforcement signal r.
        learning_rate: eta (Table 7).
        jacobian_sign: +1 or -1, the sign of the plant Jacobian dO/df.
        rate_scale: kappa, 1 per sample or dt per second (`rate_factor`).

    Returns:
        (n_rules, 3) changes of the columns (a, b, c).
    """
    u = np.asarray(firing_strengths, dtype=np.float64)
    gain = jacobian_sign * learning_rate * rate_scale * critic_signal
    return np.column_stack([(gain * e) * u, (gain * e_dot) * u, gain * u])


# --- robust adaptive-control modifications of Eq. 18 (all off in the paper's rule) -----------------------
# Plain references of what ``ACNFC`` does when the flight preset turns them on (acnfc/cascade.py,
# CascadeOptions.flight); the per-step code in controller.py and _fastpath.py is checked against these.


def dead_zone(critic_signal: float, width: float) -> float:
    """The critic signal with a continuous dead-zone of half-width ``width``: 0 inside, r -/+ width outside.

    Below the noise floor the critic only reports sensor noise; learning from it makes the consequents
    drift (the classic parameter-drift failure of adaptive laws, Ioannou & Sun, Robust Adaptive Control,
    section 8.5.4). Continuous, so the update does not jump at the edge.
    """
    if width <= 0.0:
        return critic_signal
    if critic_signal > width:
        return critic_signal - width
    if critic_signal < -width:
        return critic_signal + width
    return 0.0


def normalised_gain(gain: float, e: float, e_dot: float, scale: tuple[float, float] = (1.0, 1.0)) -> float:
    """Eq. 18's gain divided by 1 + (e / e_0)^2 + (e_dot / e_dot_0)^2: the normalised gradient law.

    The regressor of Eq. 18 is u_i (e, e_dot, 1), so a large error makes a large step; normalising by the
    regressor's squared size bounds one step's change whatever the error (Ioannou & Sun, section 4.3.5).
    ``scale`` = (e_0, e_dot_0) gives the error the size at which normalisation starts to bite.
    """
    a, b = e / scale[0], e_dot / scale[1]
    return gain / (1.0 + a * a + b * b)


def leak_and_project(consequents: ArrayLike, seed: ArrayLike, leakage: float, radius: float) -> FloatArray:
    """sigma-modification toward the seed, then projection onto the ball |w - seed| <= radius.

    w <- w - leakage (w - seed): the consequents relax toward the seed at ``leakage`` per step (sigma dt),
    so that with a zero critic signal they return to the seed instead of keeping what noise taught them.
    Then, if radius > 0 and |w - seed|_F > radius, w <- seed + (w - seed) radius / |w - seed|_F: the
    consequents can never leave a bounded set around the designed law (Ioannou & Sun, section 8.5.2).

    Args:
        consequents: (n_rules, 3) after this step's Eq. 18 update.
        seed: (n_rules, 3) the initial consequents.
        leakage: fraction per step in [0, 1).
        radius: Frobenius radius in consequent units; 0 for no projection.

    Returns:
        (n_rules, 3) regularised consequents.
    """
    w = np.asarray(consequents, dtype=np.float64)
    w0 = np.asarray(seed, dtype=np.float64)
    w = w - leakage * (w - w0)
    if radius > 0.0:
        distance = math.sqrt(float(np.sum((w - w0) ** 2)))
        if distance > radius:
            w = w0 + (w - w0) * (radius / distance)
    return w
