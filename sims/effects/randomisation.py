"""Domain randomisation: the realism effects of the benchmark's cells, drawn afresh for every training episode.

``Effects`` declares the ranges (each field with its unit, default and help: ``python -m sims.train_rl``'s
``--effects.*`` flags come from it); ``Effects.draw(rng, timestep)`` draws one episode's ``EpisodeEffects``
from the episode's generator. ``sims.envs.gym.QuadrotorTrackingEnv(effects=...)`` applies them the way
``sims.flight.run.run_flight`` applies a benchmark cell's ``realism`` (the mismatch to the rate loop, the controller
side, as a flown ``rl`` controller gets it); ``sims.train_rl.validate_policy`` flies the same draws through
``sims.flight.loop.fly``. No gymnasium here: ``sims.train_rl``'s parser imports it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from models.params import QuadrotorParams
from sims.effects.disturbance import WhiteNoiseRollMoment
from sims.config.options import option
from sims.effects.realism import ModelMismatch, SensorNoise
from sims.effects.wind import LowAltitudeGust, Wind

__all__ = ["Effects", "EpisodeEffects", "ROTOR_LAG_STEP"]

#: s, the grid the drawn rotor time constants are rounded to (``Effects``).
ROTOR_LAG_STEP = 0.005


@dataclass(frozen=True)
class EpisodeEffects:
    """The realism effects of one episode, as ``Effects.draw`` drew them (all zero: the nominal plant)."""

    control_delay: int = 0  # periods
    sensor_noise: SensorNoise = SensorNoise()
    rotor_time_constant: float | None = None  # s; None: the vehicle's own (instant rotors for the paper's)
    mass_error: float = 0.0  # the rate loop assumes m (1 + mass_error)
    inertia_error: float = 0.0  # the rate loop assumes J (1 + inertia_error)
    gust_w20: float = 0.0  # m/s, MIL-F-8785C low-altitude Dryden gusts (0: still air)
    roll_moment_std: float = 0.0  # N m, the paper's white-noise roll moment m_x (0: none)

    def roll_moment(self) -> WhiteNoiseRollMoment | None:
        """The paper's white-noise roll moment at the drawn std, or None."""
        return WhiteNoiseRollMoment(std=self.roll_moment_std) if self.roll_moment_std else None

    def wind(self) -> Wind:
        """Dryden gusts at the drawn W20 (still air at 0)."""
        return Wind(gust=LowAltitudeGust(w20=self.gust_w20)) if self.gust_w20 else Wind()

    def assumed(self, params: QuadrotorParams) -> QuadrotorParams:
        """The vehicle the controller (the rl rate loop) assumes: ``params`` with the drawn mass and inertia errors."""
        return ModelMismatch.assumed(params, self.mass_error, self.inertia_error)

    def describe(self) -> dict:
        """The drawn values as plain numbers (for ``info``)."""
        n = self.sensor_noise
        return {"control_delay": self.control_delay, "position_noise": n.position_std,
                "velocity_noise": n.velocity_std, "attitude_noise": n.attitude_std, "rate_noise": n.rate_std,
                "rotor_time_constant": self.rotor_time_constant or 0.0, "mass_error": self.mass_error,
                "inertia_error": self.inertia_error, "gust_w20": self.gust_w20,
                "roll_moment_std": self.roll_moment_std}


@dataclass(frozen=True)
class Effects:
    """Domain randomisation: the realism effects drawn afresh for every episode from the episode's generator.

    Every magnitude is drawn independently and uniformly: from 0 to its maximum (the mass and inertia errors
    from -max to +max), so that each episode flies another mix of the effects of the benchmark's cells
    (``sims.experiments.benchmark.CELLS``), most of them weaker than the cells' and a few all at once; a
    share ``nominal`` of the episodes flies without any. All zero (the default) is the nominal plant.
    ``sims.experiments.train_rl.benchmark_effects()`` spans the benchmark's cells, with each maximum read from
    the cell registry (which this layer is below). The mismatch acts as it does on a flown ``rl`` controller: the
    rate loop is built with the assumed mass and inertia (``ModelMismatch.assumed``), the plant stays the true
    vehicle.
    """

    nominal: float = option(0.0, help="share of the episodes flown without any effect (0 to 1)")
    max_control_delay: int = option(0, unit="periods", help="control delay drawn uniformly from 0 to this")
    max_position_noise: float = option(0.0, unit="m", help="sensor-noise std on x, y, z drawn from 0 to this")
    max_velocity_noise: float = option(0.0, unit="m/s", help="sensor-noise std on the velocity drawn from 0 to this")
    max_attitude_noise: float = option(0.0, unit="rad", help="sensor-noise std on phi, theta, psi drawn from 0 to this")
    max_rate_noise: float = option(0.0, unit="rad/s", help="sensor-noise std on p, q, r drawn from 0 to this")
    max_rotor_time_constant: float = option(0.0, unit="s", help=(
        "first-order rotor lag drawn from 0 to this, rounded to 5 ms; below the plant's timestep (10 ms) the "
        "rotors follow at once (the plant cannot resolve a faster lag)"))
    max_mass_error: float = option(0.0, help="the rate loop assumes m (1 + e), e drawn from -F to F")
    max_inertia_error: float = option(0.0, help="the rate loop assumes J (1 + e), e drawn from -F to F")
    max_gust_w20: float = option(0.0, unit="m/s", help="Dryden low-altitude gusts, W20 drawn from 0 to this")
    max_roll_moment_std: float = option(0.0, unit="N m", help=(
        "std of the paper's white-noise roll moment m_x (Table 9's: 1.1e-3) drawn from 0 to this"))

    def __post_init__(self) -> None:
        if not (isinstance(self.nominal, (int, float)) and 0.0 <= self.nominal <= 1.0):
            raise ValueError(f"nominal must be a share between 0 and 1, got {self.nominal!r}")
        delay = self.max_control_delay
        if isinstance(delay, bool) or not isinstance(delay, int) or not 0 <= delay <= 100:
            raise ValueError(f"max_control_delay must be a whole number of periods from 0 to 100, got {delay!r}")
        for name in ("max_position_noise", "max_velocity_noise", "max_attitude_noise", "max_rate_noise",
                     "max_rotor_time_constant", "max_gust_w20", "max_roll_moment_std"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0.0):
                raise ValueError(f"{name} must be a non-negative finite number, got {value!r}")
        for name in ("max_mass_error", "max_inertia_error"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and 0.0 <= value < 1.0):
                raise ValueError(f"{name} must be in [0, 1): the assumed value must stay positive, got {value!r}")
        LowAltitudeGust(w20=self.max_gust_w20)  # the specification's own bound on W20, with its message

    @property
    def active(self) -> bool:
        """Whether any effect can be drawn."""
        return self.nominal < 1.0 and any((
            self.max_control_delay, self.max_position_noise, self.max_velocity_noise, self.max_attitude_noise,
            self.max_rate_noise, self.max_rotor_time_constant, self.max_mass_error, self.max_inertia_error,
            self.max_gust_w20, self.max_roll_moment_std))

    def draw(self, rng: np.random.Generator, timestep: float) -> EpisodeEffects:
        """One episode's effects. Always the same number of draws from ``rng`` (the nominal episodes' too), so
        that the episode's later draws do not depend on which effects it got. ``timestep``: the plant's, s."""
        nominal = rng.random() < self.nominal
        u = rng.random(10)
        if nominal:
            return EpisodeEffects()
        delay = min(int(u[0] * (self.max_control_delay + 1)), self.max_control_delay)
        noise = SensorNoise(position_std=float(u[1] * self.max_position_noise),
                            velocity_std=float(u[2] * self.max_velocity_noise),
                            attitude_std=float(u[3] * self.max_attitude_noise),
                            rate_std=float(u[4] * self.max_rate_noise))
        # Rounded to ROTOR_LAG_STEP: the environment keeps one plant per value, and building one takes 0.3 s.
        tau = round(round(float(u[5] * self.max_rotor_time_constant) / ROTOR_LAG_STEP) * ROTOR_LAG_STEP, 6)
        return EpisodeEffects(
            control_delay=delay, sensor_noise=noise, rotor_time_constant=tau if tau >= timestep else None,
            mass_error=float((2.0 * u[6] - 1.0) * self.max_mass_error),
            inertia_error=float((2.0 * u[7] - 1.0) * self.max_inertia_error),
            gust_w20=float(u[8] * self.max_gust_w20), roll_moment_std=float(u[9] * self.max_roll_moment_std))
