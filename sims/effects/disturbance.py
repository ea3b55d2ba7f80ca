"""External disturbances: the white-noise roll moment m_x of the paper's Fig. 18."""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field

import numpy as np

__all__ = ["DisturbanceKind", "WhiteNoiseRollMoment"]


class DisturbanceKind(enum.Enum):
    """The disturbance cases of the paper: none (Table 8) and a white-noise roll moment (Table 9)."""

    NONE = "none"
    WHITE_NOISE = "white-noise"


@dataclass(frozen=True)
class WhiteNoiseRollMoment:
    """Band-limited white noise on the body roll moment m_x (Eq. 5), held over each control period.

    The paper shows the signal (Fig. 18) but not its power. This is the discrete equivalent of Simulink's
    Band-Limited White Noise block, which a Simulink model of the paper would most likely use: independent
    Gaussian samples, one per ``sample_time``, with standard deviation sqrt(power / sample_time).

    Default std: 1.1e-3 N m, 10 % of the roll moment the rotors can give at hover without changing the
    total thrust (rotors 1, 2 off and 3, 4 doubled: 4 (m g / 4) l = 0.0111 N m), i.e. a noise power of
    1.21e-8 (N m)^2 s. The paper's disturbed RMSEs barely differ from its nominal ones, so the noise must
    be small against the control authority; docs/reproduction/report.md measures stronger noise too.
    """

    std: float = field(default=1.1e-3, metadata={
        "unit": "N m", "help": "standard deviation of the white-noise roll moment m_x, held over each sample",
        "flags": ("--disturbance-std",)})
    sample_time: float = field(default=0.01, metadata={"unit": "s", "help": "how long each noise sample is held"})

    def __post_init__(self) -> None:
        if not (math.isfinite(self.std) and self.std >= 0.0):
            raise ValueError(f"white-noise std must be a non-negative number of N m, got {self.std!r}")
        if not (math.isfinite(self.sample_time) and self.sample_time > 0.0):
            raise ValueError(f"white-noise sample time must be positive, got {self.sample_time!r}")

    @property
    def power(self) -> float:
        """The equivalent Simulink noise power std^2 * sample_time, in (N m)^2 s."""
        return self.std**2 * self.sample_time

    def samples(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """(n, 3) body torques: m_x drawn from ``rng``, m_y = m_z = 0."""
        torques = np.zeros((n, 3))
        torques[:, 0] = rng.normal(0.0, self.std, size=n)
        return torques
