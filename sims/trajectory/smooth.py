"""A smooth start for any trajectory: a time warp that starts the reference at rest.

The warped reference is P(s(t)) for the base trajectory P. With D = ``duration`` and tau = t / D, the warp's
rate is the quintic smoothstep s'(t) = 6 tau^5 - 15 tau^4 + 10 tau^3 for 0 <= t <= D, so

    s(t) = D (tau^6 - 3 tau^5 + 5/2 tau^4),   s(0) = s'(0) = s''(0) = s'''(0) = 0,
    s'(D) = 1, s''(D) = s'''(D) = 0,          s(D) = D / 2,

and s(t) = t - D / 2 afterwards (s(t) = 0 before t = 0). The reference therefore starts at the base
trajectory's start point with zero velocity, acceleration and jerk, speeds up over D seconds, and from t = D on
is the base trajectory delayed by D / 2: reference(t) = base(t - D / 2). By the chain rule (exact, from the
base's own derivatives):

    v = P' s',   a = P'' s'^2 + P' s'',   j = P''' s'^3 + 3 P'' s' s'' + P' s''',
    yaw = psi(s),   yaw rate = psi' s'.

A user's trajectory whose references have no ``jerk`` (or ``yaw_rate``) is taken to have zero there.
"""

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from sims.trajectory.base import Reference, param, positions_of, require_at_least, require_positive

__all__ = ["SmoothStart", "smooth_start"]

_ZERO3 = (0.0, 0.0, 0.0)


@dataclass(frozen=True)
class SmoothStart:
    """``trajectory`` started from rest over ``duration`` seconds, delayed by duration / 2 afterwards (module doc)."""

    trajectory: Any = field(metadata={"unit": "", "help": "the trajectory to start from rest"})  # a Trajectory
    duration: float = param(2.0, "s", "smooth-start time D; the reference then lags the trajectory by D / 2")  # s

    def __post_init__(self) -> None:
        if not callable(self.trajectory):
            raise ValueError(f"smooth start trajectory must be callable t -> Reference, got {self.trajectory!r}")
        require_positive("smooth start", "duration", self.duration, "s")

    @property
    def delay(self) -> float:
        """The lag (s) behind the base trajectory from t = duration on: duration / 2."""
        return 0.5 * self.duration

    def warp(self, t: float) -> tuple[float, float, float, float]:
        """(s, s', s'', s''') of the time warp at time t (s, 1, 1/s, 1/s^2)."""
        d = self.duration
        if t <= 0.0:
            return 0.0, 0.0, 0.0, 0.0
        if t >= d:
            return t - 0.5 * d, 1.0, 0.0, 0.0
        tau = t / d
        tau2 = tau * tau
        s = d * tau2 * tau2 * (tau * (tau - 3.0) + 2.5)
        rate = tau2 * tau * (tau * (6.0 * tau - 15.0) + 10.0)
        rate_dot = 30.0 * tau2 * (tau - 1.0) * (tau - 1.0) / d
        rate_ddot = 60.0 * tau * (tau - 1.0) * (2.0 * tau - 1.0) / (d * d)
        return s, rate, rate_dot, rate_ddot

    def __call__(self, t: float) -> Reference:
        s, s1, s2, s3 = self.warp(t)
        base = self.trajectory(s)
        v, a = base.velocity, base.acceleration
        j = getattr(base, "jerk", _ZERO3)
        s1_sq = s1 * s1
        # Written out per axis: this runs every control period, where generator expressions cost.
        p0, p1, p2 = base.position
        v0, v1, v2 = v
        a0, a1, a2 = a
        j0, j1, j2 = j
        return Reference(
            position=(float(p0), float(p1), float(p2)),
            velocity=(float(v0 * s1), float(v1 * s1), float(v2 * s1)),
            acceleration=(float(a0 * s1_sq + v0 * s2), float(a1 * s1_sq + v1 * s2), float(a2 * s1_sq + v2 * s2)),
            yaw=float(getattr(base, "yaw", 0.0)),
            yaw_rate=float(getattr(base, "yaw_rate", 0.0) * s1),
            jerk=(float(j0 * s1_sq * s1 + 3.0 * a0 * s1 * s2 + v0 * s3),
                  float(j1 * s1_sq * s1 + 3.0 * a1 * s1 * s2 + v1 * s3),
                  float(j2 * s1_sq * s1 + 3.0 * a2 * s1 * s2 + v2 * s3)),
        )

    def positions(self, times: np.ndarray) -> np.ndarray:
        """(n, 3) reference positions at the (n,) times: the base trajectory's at the warped times."""
        t = np.asarray(times, dtype=float).reshape(-1)
        d = self.duration
        tau = np.clip(t / d, 0.0, 1.0)
        tau2 = tau * tau
        warped = np.where(t >= d, t - 0.5 * d, d * tau2 * tau2 * (tau * (tau - 3.0) + 2.5))  # as in ``warp``
        return positions_of(self.trajectory, np.where(t <= 0.0, 0.0, warped))


def smooth_start(trajectory: Any, duration: float) -> Any:
    """``SmoothStart(trajectory, duration)``, or the trajectory itself when duration is 0 (s, >= 0)."""
    require_at_least("smooth start", "duration", duration, "s", 0.0)
    return trajectory if duration == 0.0 else SmoothStart(trajectory, duration)
