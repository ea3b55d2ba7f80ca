"""Wind: a steady velocity plus Dryden turbulence, drawn once per flight and held over each control period.

The wind acts on the vehicle through Eq. 4's drag, which ``QuadrotorPlant`` then computes on the airspeed
v - w instead of v (in every RK4 stage): the world-frame force f of Eq. 3 becomes -k_i (v_i - w_i)|v_i - w_i|.

Dryden turbulence (MIL-F-8785C, section 3.7.3; MIL-HDBK-1797): the vehicle flies at airspeed V through a
frozen field of gusts, so spatial correlation lengths L become correlation times L / V. Each gust
component is white noise through a forming filter,

    H_u(s) = sigma_u sqrt(2 L_u / (pi V)) / (1 + (L_u / V) s)
    H_v(s) = sigma_v sqrt(L_v / (pi V)) (1 + sqrt(3) (L_v / V) s) / (1 + (L_v / V) s)^2     (w likewise)

with autocorrelations R_u(tau) = sigma_u^2 exp(-V tau / L_u) and
R_v(tau) = sigma_v^2 (1 - V tau / (2 L_v)) exp(-V tau / L_v). Simplification: the longitudinal component
is taken along the world x axis, the lateral along y and the vertical along z (the spiral turns through
every heading, so no body axis is special); V is a fixed parameter (default 5 m/s, the spiral's speed).

The filters are discretised exactly (Van Loan's method) at the control period, so the sampled gusts have
the continuous model's variance and autocorrelation at every lag, and each filter starts from its
stationary distribution: the gusts are statistically the same at t = 0 as at t = 40 s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from sims.config.options import Choice

__all__ = ["MAX_WIND_SPEED", "DrydenGust", "LowAltitudeGust", "Wind"]

_FEET = 0.3048  # m per ft

#: m/s, the largest wind speed (steady, W20, airspeed) a flight accepts: faster than any surface wind measured
#: (the record gust, Barrow Island 1996, is 113 m/s); beyond it the numbers describe no weather, only overflow.
MAX_WIND_SPEED = 100.0


@dataclass(frozen=True)
class DrydenGust:
    """Dryden turbulence: intensities and length scales of the longitudinal (x), lateral (y), vertical (z) gusts."""

    intensity: tuple[float, float, float] = field(default=(1.0, 1.0, 0.5), metadata={
        "unit": "m/s", "help": "gust standard deviations sigma_u, sigma_v, sigma_w (world x, y, z)"})
    length_scale: tuple[float, float, float] = field(default=(60.0, 60.0, 10.0), metadata={
        "unit": "m", "help": "gust length scales L_u, L_v, L_w"})
    airspeed: float = field(default=5.0, metadata={
        "unit": "m/s", "help": "V: how fast the vehicle moves through the frozen gust field"})

    def __post_init__(self) -> None:
        if len(self.intensity) != 3 or not all(math.isfinite(s) and s >= 0.0 for s in self.intensity):
            raise ValueError(f"gust intensity needs 3 non-negative m/s values, got {self.intensity!r}")
        # 3-sigma gusts within MAX_WIND_SPEED (MIL-F-8785C's severe low-altitude case has sigma_u about 4.5 m/s)
        if max(self.intensity) > MAX_WIND_SPEED / 3.0:
            raise ValueError(f"gust intensity must be at most {MAX_WIND_SPEED / 3.0:.3g} m/s per axis (3-sigma "
                             f"gusts beyond {MAX_WIND_SPEED:g} m/s are no weather), got {self.intensity!r}")
        if len(self.length_scale) != 3 or not all(math.isfinite(v) and v > 0.0 for v in self.length_scale):
            raise ValueError(f"gust length_scale needs 3 positive m values, got {self.length_scale!r}")
        _check_airspeed(self.airspeed)

    @classmethod
    def low_altitude(cls, wind_speed_20ft: float, altitude: float = 10.0, airspeed: float = 5.0) -> DrydenGust:
        """MIL-F-8785C low-altitude turbulence (below 1000 ft) from the mean wind speed at 20 ft.

        Args:
          wind_speed_20ft: W20 in m/s (light turbulence: about 7.7 m/s = 15 kn; moderate 15.4 m/s = 30 kn).
          altitude: h in m, at least 3.048 m (10 ft, where the specification starts).
          airspeed: V in m/s.
        """
        if not (math.isfinite(wind_speed_20ft) and 0.0 <= wind_speed_20ft <= MAX_WIND_SPEED):
            raise ValueError(f"w20 (the mean wind at 20 ft) must be within 0 and {MAX_WIND_SPEED:g} m/s (severe "
                             f"turbulence is 23 m/s, 45 kn), got {wind_speed_20ft!r}")
        if not (math.isfinite(altitude) and 10.0 * _FEET <= altitude <= 1000.0 * _FEET):
            raise ValueError(f"altitude must be within 3.048 m and 304.8 m (10 to 1000 ft: low-altitude Dryden), "
                             f"got {altitude!r}")
        h = altitude / _FEET  # the specification's formulas are in feet
        denominator = 0.177 + 0.000823 * h
        sigma_w = 0.1 * wind_speed_20ft
        sigma_uv = sigma_w / denominator**0.4
        length_uv = h / denominator**1.2 * _FEET
        return cls(intensity=(sigma_uv, sigma_uv, sigma_w), length_scale=(length_uv, length_uv, altitude),
                   airspeed=airspeed)

    def filters(self) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
        """Each component's forming filter as a state-space (A, B, C) driven by unit white noise.

        "Unit" means E[n(t) n(t + tau)] = pi delta(tau), the intensity for which the H above give the
        variances sigma^2 (MIL-F-8785C writes its spectra per rad/m over positive frequencies only).
        """
        v = self.airspeed
        (su, sv, sw), (lu, lv, lw) = self.intensity, self.length_scale
        out = []
        a = v / lu
        out.append((np.array([[-a]]), np.array([[1.0]]), np.array([[su * math.sqrt(2.0 * lu / (math.pi * v)) * a]])))
        for sigma, length in ((sv, lv), (sw, lw)):
            a = v / length
            gain = sigma * math.sqrt(length / (math.pi * v)) * a * a  # H = gain (1 + sqrt(3) s / a) / (s + a)^2
            # Controllable canonical form of gain (1 + sqrt(3) s / a) / (s^2 + 2 a s + a^2).
            A = np.array([[0.0, 1.0], [-a * a, -2.0 * a]])
            B = np.array([[0.0], [1.0]])
            C = np.array([[gain, gain * math.sqrt(3.0) / a]])
            out.append((A, B, C))
        return out

    def samples(self, n: int, period: float, rng: np.random.Generator) -> np.ndarray:
        """(n, 3) gust velocities in m/s at t = 0, period, 2 period, ..., drawn from ``rng``."""
        if not (math.isfinite(period) and period > 0.0):
            raise ValueError(f"period must be a positive number of seconds, got {period!r}")
        gusts = np.zeros((n, 3))
        for axis, (A, B, C) in enumerate(self.filters()):
            Ad, Qd, P = discretise(A, B * math.sqrt(math.pi), period)
            order = A.shape[0]
            x = _draw(P, rng)
            noise = (rng.standard_normal((n, order)) @ _factor(Qd).T).tolist()
            # The recursion in plain floats: ten times faster than a numpy product per sample.
            if order == 1:
                a, c, x1 = float(Ad[0, 0]), float(C[0, 0]), float(x[0])
                column = []
                for (w,) in noise:
                    column.append(c * x1)
                    x1 = a * x1 + w
            else:
                (a11, a12), (a21, a22) = Ad.tolist()
                c1, c2 = C[0].tolist()
                x1, x2 = x.tolist()
                column = []
                for w1, w2 in noise:
                    column.append(c1 * x1 + c2 * x2)
                    x1, x2 = a11 * x1 + a12 * x2 + w1, a21 * x1 + a22 * x2 + w2
            gusts[:, axis] = column
        return gusts


def _check_airspeed(airspeed: float) -> None:
    if not (math.isfinite(airspeed) and 0.0 < airspeed <= MAX_WIND_SPEED):
        raise ValueError(f"gust airspeed must be a positive number of m/s, at most {MAX_WIND_SPEED:g} (faster than a "
                         f"quadrotor flies), got {airspeed!r}")


def discretise(A: np.ndarray, B: np.ndarray, period: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Exact discretisation of dx = A x dt + B dW (unit-intensity W) at ``period`` (Van Loan, 1978).

    Returns:
      Ad = exp(A period); Qd, the covariance of the noise added over one period; and P, the stationary
      covariance (A P + P A^T + B B^T = 0), which also solves P = Ad P Ad^T + Qd.
    """
    import scipy.linalg  # here, not at the top: only a gust model's discretisation needs scipy (~0.2 s)

    order = A.shape[0]
    M = np.zeros((2 * order, 2 * order))
    M[:order, :order] = -A
    M[:order, order:] = B @ B.T
    M[order:, order:] = A.T
    G = scipy.linalg.expm(M * period)
    Ad = G[order:, order:].T
    Qd = Ad @ G[:order, order:]
    Qd = 0.5 * (Qd + Qd.T)
    P = scipy.linalg.solve_continuous_lyapunov(A, -B @ B.T)
    return Ad, Qd, 0.5 * (P + P.T)


def _factor(covariance: np.ndarray) -> np.ndarray:
    """L with L L^T = covariance, for a positive semi-definite covariance (eigen-decomposition, no pivoting)."""
    values, vectors = np.linalg.eigh(covariance)
    return vectors * np.sqrt(np.clip(values, 0.0, None))


def _draw(covariance: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    return _factor(covariance) @ rng.standard_normal(covariance.shape[0])


@dataclass(frozen=True)
class LowAltitudeGust:
    """MIL-F-8785C low-altitude Dryden turbulence given by the mean wind speed at 20 ft (``DrydenGust.low_altitude``).

    The parameters a user knows (W20, altitude, airspeed); ``dryden`` gives the intensities and length scales.
    """

    w20: float = field(default=7.7, metadata={
        "unit": "m/s", "help": "mean wind speed at 20 ft (light turbulence 7.7, moderate 15.4); 0: no gusts",
        "flags": ("--gust-w20",)})
    altitude: float = field(default=10.0, metadata={
        "unit": "m", "help": "altitude for the Dryden length scales (3.048 to 304.8)", "flags": ("--gust-altitude",)})
    airspeed: float = field(default=5.0, metadata={
        "unit": "m/s", "help": "V: how fast the vehicle moves through the frozen gust field"})

    def __post_init__(self) -> None:
        self.dryden  # the specification's own checks, with their messages

    @property
    def dryden(self) -> DrydenGust:
        """The Dryden intensities and length scales of this W20 and altitude."""
        return DrydenGust.low_altitude(self.w20, self.altitude, self.airspeed)

    @property
    def intensity(self) -> tuple[float, float, float]:
        """sigma_u, sigma_v, sigma_w in m/s."""
        return self.dryden.intensity

    def samples(self, n: int, period: float, rng: np.random.Generator) -> np.ndarray:
        """(n, 3) gust velocities in m/s (``DrydenGust.samples``)."""
        return self.dryden.samples(n, period, rng)


@dataclass(frozen=True)
class Wind:
    """World-frame wind: a steady velocity plus optional Dryden gusts."""

    steady: tuple[float, float, float] = field(default=(0.0, 0.0, 0.0), metadata={
        "unit": "m/s", "help": "steady wind velocity, inertial frame (acts through Eq. 4's drag)",
        "flags": ("--wind",)})
    gust: LowAltitudeGust | DrydenGust | None = field(default=None, metadata={
        "help": "Dryden turbulence: none, low-altitude (from W20) or dryden (intensities and length scales)",
        "choice": Choice({"none": None, "low-altitude": LowAltitudeGust, "dryden": DrydenGust},
                         tag_of=lambda g: "none" if g is None else ("low-altitude" if isinstance(g, LowAltitudeGust)
                                                                    else "dryden"),
                         implicit=True),
        "flags": ("--gust",)})

    def __post_init__(self) -> None:
        if len(self.steady) != 3 or not all(math.isfinite(v) for v in self.steady):
            raise ValueError(f"steady (the wind velocity) needs 3 finite m/s values, got {self.steady!r}")
        speed = math.hypot(*self.steady)
        if speed > MAX_WIND_SPEED:
            raise ValueError(f"steady (the wind velocity) must be at most {MAX_WIND_SPEED:g} m/s fast (faster than any "
                             f"surface wind measured), got {speed:g} m/s")
        if self.gust is not None and not isinstance(self.gust, (LowAltitudeGust, DrydenGust)):
            raise ValueError(f"gust must be a LowAltitudeGust, a DrydenGust or None, got {self.gust!r}")

    @property
    def calm(self) -> bool:
        """No wind at all (the paper's still air)."""
        return self.steady == (0.0, 0.0, 0.0) and (self.gust is None or not any(self.gust.intensity))

    def samples(self, n: int, period: float, rng: np.random.Generator) -> np.ndarray:
        """(n, 3) wind velocity in m/s, one row per control period, gusts drawn from ``rng``."""
        wind = np.tile(np.asarray(self.steady, dtype=float), (n, 1))
        if self.gust is not None:
            wind += self.gust.samples(n, period, rng)
        return wind
