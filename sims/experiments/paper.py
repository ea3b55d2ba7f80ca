"""The paper's spiral flight as a thin constructor: ``SpiralConfig`` builds the ``sims.config.tree.FlightConfig``
of Eq. 20's spiral, and ``run_spiral`` flies it through ``sims.flight.run.run_flight``.

Existing scripts keep working; new code can use ``FlightConfig`` (any trajectory) directly.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from acnfc.baselines import BASELINES, Baseline
from acnfc.cascade import CascadeOptions
from acnfc.critics import Critic
from acnfc.interface import Controller
from models.params import QuadrotorParams
from sims.config.tree import (MAX_DURATION_S, VARIANTS, ACNFCController, BaselineController, FlightConfig, Start)
from sims.effects.disturbance import DisturbanceKind, WhiteNoiseRollMoment
from sims.config.limits import DivergenceLimits
from sims.config.options import flatten
from sims.plant import PlantOptions
from sims.effects.realism import Realism
from sims.flight.result import FlightResult
from sims.flight.run import run_flight
from sims.trajectory import Spiral
from typing import Callable

__all__ = ["CONTROLLERS", "MAX_DURATION_S", "VARIANTS", "SpiralConfig", "Start", "make_controller", "run_spiral"]

#: Every controller ``--controller`` accepts: the paper's ACNFC cascade and the baselines.
CONTROLLERS: tuple[str, ...] = ("acnfc",) + BASELINES


@dataclass(frozen=True)
class SpiralConfig:
    """Everything that defines one spiral flight (same config, same result, bit for bit)."""

    controller: str = "acnfc"
    critic: Critic = Critic.FUZZY
    variant: str = "reproduction"
    cascade: CascadeOptions | None = None  # overrides ``variant`` when given
    duration: float = 40.0  # s
    disturbance: DisturbanceKind = DisturbanceKind.NONE
    noise: WhiteNoiseRollMoment = field(default_factory=WhiteNoiseRollMoment)
    seed: int = 0
    radius: float = 10.0  # m
    angular_rate: float = 0.5  # rad/s
    climb_rate: float = 1.0  # m/s
    start: Start = Start.REST
    plant: PlantOptions = field(default_factory=PlantOptions)
    limits: DivergenceLimits = field(default_factory=DivergenceLimits)
    realism: Realism = field(default_factory=Realism)  # sensor noise, delay, model error, wind: all off

    def __post_init__(self) -> None:
        if self.controller not in CONTROLLERS:
            raise ValueError(f"unknown controller {self.controller!r}; choose from {', '.join(CONTROLLERS)}")
        if self.variant not in VARIANTS:
            raise ValueError(f"unknown ACNFC variant {self.variant!r}; choose from {', '.join(VARIANTS)}")
        if self.controller != "acnfc" and (self.critic is not Critic.FUZZY or self.variant != "reproduction"
                                           or self.cascade is not None):
            raise ValueError(f"critic, variant and cascade apply to the acnfc controller only, not {self.controller}")
        self.flight_config()  # every other field is checked where the flight's configuration is built

    @property
    def spiral(self) -> Spiral:
        """The reference trajectory (Eq. 20 with this config's parameters)."""
        return Spiral(radius=self.radius, angular_rate=self.angular_rate, climb_rate=self.climb_rate)

    @property
    def disturbed(self) -> bool:
        """Whether the white-noise roll moment is on."""
        return self.disturbance is DisturbanceKind.WHITE_NOISE

    @property
    def cascade_options(self) -> CascadeOptions:
        """The ACNFC options this config flies."""
        return self.cascade if self.cascade is not None else VARIANTS[self.variant]()

    def flight_config(self) -> FlightConfig:
        """This flight as a ``FlightConfig``."""
        controller = (ACNFCController(self.critic, self.cascade_options) if self.controller == "acnfc"
                      else BaselineController(Baseline(self.controller)))
        return FlightConfig(trajectory=self.spiral, controller=controller,
                            disturbance=self.noise if self.disturbed else None, plant=self.plant,
                            realism=self.realism, start=self.start, duration=self.duration, seed=self.seed,
                            limits=self.limits)

    def describe(self) -> dict:
        """What was flown (the flight configuration's flat form), for metrics files and recordings."""
        return flatten(self.flight_config())


def make_controller(config: SpiralConfig, params: QuadrotorParams, control_period: float) -> Controller:
    """The controller ``config`` asks for."""
    return config.flight_config().controller.build(params, control_period)


def run_spiral(
    config: SpiralConfig,
    *,
    params: QuadrotorParams | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> FlightResult:
    """Flies ``config`` on a fresh MuJoCo plant (``sims.flight.run.run_flight`` of ``config.flight_config()``)."""
    return run_flight(config.flight_config(), params=params, progress=progress)
