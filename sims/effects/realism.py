"""What the paper left out, as options that are all off by default: the paper's case stays the paper's.

The paper flies one noise realisation with perfect measurements, instant actuation and a controller that
knows the vehicle exactly. ``Realism`` adds, between the plant and the controller:

* ``SensorNoise``: white Gaussian noise on the measured position, velocity, attitude and body rates
  (the controller sees ``models.State`` built from the noisy values; the metrics use the true state);
* ``control_delay``: the command computed from the measurement of period k reaches the rotors at period
  k + d (sensing, computation and transport latency lumped together);
* ``ModelMismatch``: the controller is built with a ``QuadrotorParams`` whose mass and inertia differ
  from the plant's (fixed fractions, plus optional uniform spreads drawn per run);
* ``wind`` (``sims.effects.wind.Wind``): steady wind and Dryden gusts, acting through Eq. 4's drag on the airspeed.

First-order rotor dynamics are a property of the plant: ``sims.plant.PlantOptions.rotor_time_constant``.

Every random draw comes from a ``numpy.random.Generator`` passed in (``sims.effects.plan.effect_stream`` derives
one stream per effect from the run's seed), never from global state.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from models.params import QuadrotorParams
from sims.effects.wind import Wind

__all__ = ["MAX_CONTROL_DELAY", "ModelMismatch", "Realism", "SensorNoise"]

#: The longest control delay accepted, in periods.
MAX_CONTROL_DELAY = 1000


@dataclass(frozen=True)
class SensorNoise:
    """Independent zero-mean Gaussian noise on each measured state variable, a new sample every period."""

    position_std: float = field(default=0.0, metadata={
        "unit": "m", "help": "sensor noise std on x, y, z", "flags": ("--position-noise",)})
    velocity_std: float = field(default=0.0, metadata={
        "unit": "m/s", "help": "sensor noise std on the velocity", "flags": ("--velocity-noise",)})
    attitude_std: float = field(default=0.0, metadata={
        "unit": "rad", "help": "sensor noise std on phi, theta, psi", "flags": ("--attitude-noise",)})
    rate_std: float = field(default=0.0, metadata={
        "unit": "rad/s", "help": "sensor noise std on p, q, r", "flags": ("--rate-noise",)})

    def __post_init__(self) -> None:
        for name in ("position_std", "velocity_std", "attitude_std", "rate_std"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"SensorNoise.{name} must be a non-negative finite number, got {value!r}")

    @property
    def active(self) -> bool:
        """Whether any noise is added."""
        return any((self.position_std, self.velocity_std, self.attitude_std, self.rate_std))

    @property
    def std(self) -> np.ndarray:
        """(12,) standard deviation of each state variable's noise, in ``models.STATE_NAMES`` order."""
        return np.repeat([self.position_std, self.velocity_std, self.attitude_std, self.rate_std], 3)

    def samples(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """(n, 12) additive measurement noise, one row per control period, drawn from ``rng``."""
        return rng.standard_normal((n, 12)) * self.std


@dataclass(frozen=True)
class ModelMismatch:
    """How the mass and inertia the controller assumes differ from the plant's.

    The controller's values are m (1 + e_m) and I (1 + e_I) (all three inertia axes scaled alike), with
    e = error + U(-spread, +spread), the uniform part drawn per run. A positive error: the controller
    thinks the vehicle heavier than it is.
    """

    mass_error: float = field(default=0.0, metadata={
        "unit": "", "help": "the controller assumes m (1 + F); e.g. 0.1: 10 % heavier than the plant",
        "flags": ("--mass-error",)})
    inertia_error: float = field(default=0.0, metadata={
        "unit": "", "help": "the controller assumes I (1 + F)", "flags": ("--inertia-error",)})
    mass_spread: float = field(default=0.0, metadata={
        "unit": "", "help": "half-width of a uniform per-run draw added to the mass error", "flags": ("--mass-spread",)})
    inertia_spread: float = field(default=0.0, metadata={
        "unit": "", "help": "half-width of a uniform per-run draw added to the inertia error",
        "flags": ("--inertia-spread",)})

    def __post_init__(self) -> None:
        for name in ("mass_error", "inertia_error", "mass_spread", "inertia_spread"):
            if not math.isfinite(getattr(self, name)):
                raise ValueError(f"ModelMismatch.{name} must be finite, got {getattr(self, name)!r}")
        for name in ("mass_spread", "inertia_spread"):
            if getattr(self, name) < 0.0:
                raise ValueError(f"ModelMismatch.{name} must be >= 0, got {getattr(self, name)!r}")
        for what, error, spread in (("mass", self.mass_error, self.mass_spread),
                                    ("inertia", self.inertia_error, self.inertia_spread)):
            if error - spread <= -1.0:
                raise ValueError(f"{what}_error {error:g} (less {what}_spread {spread:g}) would make the controller "
                                 f"assume a {what} of zero or less: it must stay above -1 (-100 %)")

    @property
    def active(self) -> bool:
        """Whether the controller's model can differ from the plant."""
        return any((self.mass_error, self.inertia_error, self.mass_spread, self.inertia_spread))

    def draw(self, rng: np.random.Generator) -> tuple[float, float]:
        """(e_m, e_I) for one run: the fixed errors plus the uniform spreads drawn from ``rng``."""
        spread_m, spread_i = rng.uniform(-1.0, 1.0, size=2)
        return self.mass_error + self.mass_spread * spread_m, self.inertia_error + self.inertia_spread * spread_i

    @staticmethod
    def assumed(params: QuadrotorParams, mass_error: float, inertia_error: float) -> QuadrotorParams:
        """The parameters a controller assuming the given fractional errors is built with."""
        scale = 1.0 + inertia_error
        return replace(params, mass=params.mass * (1.0 + mass_error), inertia_x=params.inertia_x * scale,
                       inertia_y=params.inertia_y * scale, inertia_z=params.inertia_z * scale)


@dataclass(frozen=True)
class Realism:
    """The effects between the plant and the controller (and the wind); the default adds nothing."""

    sensor_noise: SensorNoise = field(default_factory=SensorNoise, metadata={
        "help": "white Gaussian noise on what the controller measures"})
    control_delay: int = field(default=0, metadata={
        "unit": "periods", "help": "control periods between a measurement and the rotors flying its command",
        "flags": ("--control-delay",)})
    mismatch: ModelMismatch = field(default_factory=ModelMismatch, metadata={
        "help": "how the mass and inertia the controller assumes differ from the plant's"})
    wind: Wind = field(default_factory=Wind, metadata={"help": "steady wind and Dryden gusts"})

    def __post_init__(self) -> None:
        if isinstance(self.control_delay, bool) or not isinstance(self.control_delay, int) or self.control_delay < 0:
            raise ValueError(f"control_delay must be a whole number of control periods >= 0, got {self.control_delay!r}")
        if self.control_delay > MAX_CONTROL_DELAY:
            raise ValueError(f"control_delay {self.control_delay} periods is more than {MAX_CONTROL_DELAY} "
                             f"(10 s at the paper's 0.01 s period): no controller can fly that")
        for name, kind in (("sensor_noise", SensorNoise), ("mismatch", ModelMismatch), ("wind", Wind)):
            if not isinstance(getattr(self, name), kind):
                raise ValueError(f"Realism.{name} must be a {kind.__name__}, got {getattr(self, name)!r}")

    @property
    def active(self) -> bool:
        """Whether anything differs from the paper's perfect loop."""
        return (self.sensor_noise.active or self.control_delay > 0 or self.mismatch.active
                or not self.wind.calm)

    def describe(self) -> dict:
        """What is on, for metrics files and recordings (only the effects that are active)."""
        out: dict = {}
        if self.sensor_noise.active:
            s = self.sensor_noise
            out["sensor_noise"] = {"position_std_m": s.position_std, "velocity_std_m_s": s.velocity_std,
                                   "attitude_std_rad": s.attitude_std, "rate_std_rad_s": s.rate_std}
        if self.control_delay:
            out["control_delay_periods"] = self.control_delay
        if self.mismatch.active:
            m = self.mismatch
            out["mismatch"] = {"mass_error": m.mass_error, "inertia_error": m.inertia_error,
                               "mass_spread": m.mass_spread, "inertia_spread": m.inertia_spread}
        if not self.wind.calm:
            wind: dict = {"steady_m_s": list(self.wind.steady)}
            if self.wind.gust is not None:
                g = self.wind.gust
                wind["gust"] = {"intensity_m_s": list(g.intensity), "length_scale_m": list(g.length_scale),
                                "airspeed_m_s": g.airspeed}
            out["wind"] = wind
        return out
