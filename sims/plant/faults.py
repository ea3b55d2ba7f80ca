"""What can go wrong with the vehicle itself: a payload, rotor faults and an external push (all off by default).

These are the plant's business alone: the controllers fly the nominal model (Table 1) and are never told.
``FlightConfig.faults`` holds one ``Faults``; ``sims.plant.QuadrotorPlant(faults=...)`` applies it and
docs/stress.md gives the equations and the oracle tests.

* ``Payload``: a point mass m_p rigidly attached at r (body frame, from the vehicle's centre of mass, which
  is the body origin). Built into the model with ``mujoco.MjSpec`` when the plant is made; with a pick-up
  time its mass is switched on then (``mj_setConst`` recomputes what depends on it). At hover the rotors
  must carry (m + m_p) g and cancel the moment r x (m_p g) of its weight.
* ``RotorFault``: rotor i's thrust and drag torque scaled by its efficiency k_i from a given time: the
  rotor gives k_i times its Eq. 7 wrench (k_i = 0: the rotor is lost).
* ``ExternalWrench``: a step or sinusoidal inertial force f and body torque m_b (Eqs. 3 and 5) over a time
  window: a bump or a tether's pull, held over each control period at its mid-period value.

An event at time t takes effect at the start of the first control period that begins at or after t (the
plant switches between periods; its resolution is the control period, 0.01 s by default).
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field

from sims.config.options import option

__all__ = ["ExternalWrench", "Faults", "Payload", "RotorFault", "WrenchShape"]


def _finite(values: tuple[float, ...], n: int, what: str, unit: str) -> None:
    if len(values) != n or not all(isinstance(v, (int, float)) and math.isfinite(v) for v in values):
        raise ValueError(f"{what} needs {n} finite values in {unit}, got {values!r}")


def _time(value: float | None, what: str, *, optional: bool) -> None:
    if value is None and optional:
        return
    if not (isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value) and value >= 0.0):
        none = " or none" if optional else ""
        raise ValueError(f"{what} must be a time >= 0 s{none}, got {value!r}")


@dataclass(frozen=True)
class Payload:
    """A point mass rigidly attached to the airframe, optionally picked up in flight."""

    mass: float = option(0.0, unit="kg", help="added point mass m_p (0: no payload)", flags=("--payload",))
    position: tuple[float, float, float] = option((0.0, 0.0, 0.0), unit="m", flags=("--payload-position",),
                                                  help="where the mass sits, body frame, from the vehicle's "
                                                       "centre of mass: a centre-of-mass offset")
    pick_time: float | None = option(None, unit="s", help="the payload is picked up at this time (its mass "
                                                          "switched on, the vehicle's velocity kept); none: "
                                                          "carried from the start")

    def __post_init__(self) -> None:
        if not (isinstance(self.mass, (int, float)) and math.isfinite(self.mass) and self.mass >= 0.0):
            raise ValueError(f"payload mass must be a finite number of kg >= 0, got {self.mass!r}")
        _finite(self.position, 3, "payload position", "m")
        _time(self.pick_time, "payload pick_time", optional=True)

    @property
    def active(self) -> bool:
        """Whether there is a payload (its mass is positive)."""
        return self.mass > 0.0


@dataclass(frozen=True)
class RotorFault:
    """Loss of efficiency of one or more rotors from a given time."""

    loss: tuple[float, float, float, float] = option(
        (0.0, 0.0, 0.0, 0.0), unit="", flags=("--rotor-loss",),
        help="loss of efficiency of rotors 1..4: rotor i gives k_i = 1 - loss_i times its thrust and drag torque "
             "(0: healthy, 1: the rotor is lost)")
    time: float = option(0.0, unit="s", flags=("--rotor-fault-time",), help="when the rotors lose efficiency")

    def __post_init__(self) -> None:
        _finite(self.loss, 4, "rotor loss", "(fractions)")
        if not all(0.0 <= loss <= 1.0 for loss in self.loss):
            raise ValueError(f"loss must be fractions between 0 (healthy) and 1 (rotor lost) for each rotor, got {self.loss!r}")
        _time(self.time, "rotor fault time", optional=False)

    @property
    def efficiency(self) -> tuple[float, float, float, float]:
        """The factors k_i = 1 - loss_i on rotors 1..4 after the fault."""
        a, b, c, d = (1.0 - loss for loss in self.loss)
        return a, b, c, d

    @property
    def active(self) -> bool:
        """Whether any rotor loses efficiency."""
        return any(loss != 0.0 for loss in self.loss)


class WrenchShape(enum.Enum):
    """How an external wrench varies over its window."""

    STEP = "step"  # constant amplitude from start to stop
    SINE = "sine"  # amplitude x sin(2 pi f (t - start))


@dataclass(frozen=True)
class ExternalWrench:
    """A step or sinusoidal external force and torque (a bump or a tether stand-in)."""

    shape: WrenchShape = option(WrenchShape.STEP, help="step: constant over the window; sine: amplitude times "
                                                       "sin(2 pi f (t - start))")
    force: tuple[float, float, float] = option((0.0, 0.0, 0.0), unit="N", flags=("--push-force",),
                                               help="inertial force f of Eq. 3 (amplitude for a sine), at the "
                                                    "airframe's origin")
    torque: tuple[float, float, float] = option((0.0, 0.0, 0.0), unit="N m", flags=("--push-torque",),
                                                help="body-frame torque of Eq. 5 (amplitude for a sine)")
    start: float = option(0.0, unit="s", help="when the wrench starts")
    stop: float | None = option(None, unit="s", help="when it ends; none: at the end of the flight")
    frequency: float = option(1.0, unit="Hz", help="frequency f of a sine")

    def __post_init__(self) -> None:
        if not isinstance(self.shape, WrenchShape):
            raise ValueError(f"wrench shape must be a WrenchShape (step or sine), got {self.shape!r}")
        _finite(self.force, 3, "external force", "N")
        _finite(self.torque, 3, "external torque", "N m")
        _time(self.start, "wrench start", optional=False)
        _time(self.stop, "wrench stop", optional=True)
        if self.stop is not None and self.stop <= self.start:
            raise ValueError(f"wrench stop ({self.stop:g} s) must come after its start ({self.start:g} s)")
        if not (isinstance(self.frequency, (int, float)) and math.isfinite(self.frequency) and self.frequency > 0.0):
            raise ValueError(f"wrench frequency must be a positive number of Hz, got {self.frequency!r}")

    @property
    def active(self) -> bool:
        """Whether the force or the torque is nonzero."""
        return any(v != 0.0 for v in (*self.force, *self.torque))

    def scale(self, t: float) -> float:
        """The factor on the amplitudes at time ``t`` (s): 0 outside the window, 1 or the sine inside."""
        if t < self.start or (self.stop is not None and t >= self.stop):
            return 0.0
        if self.shape is WrenchShape.STEP:
            return 1.0
        return math.sin(2.0 * math.pi * self.frequency * (t - self.start))


@dataclass(frozen=True)
class Faults:
    """The plant's faults and loads (all off: the paper's vehicle). The controllers are not told."""

    payload: Payload = field(default_factory=Payload, metadata={"help": "an added point mass, optionally picked up"})
    rotor: RotorFault = field(default_factory=RotorFault, metadata={"help": "loss of rotor efficiency"})
    wrench: ExternalWrench = field(default_factory=ExternalWrench, metadata={
        "help": "a step or sinusoidal external force and torque"})

    def __post_init__(self) -> None:
        for name, kind in (("payload", Payload), ("rotor", RotorFault), ("wrench", ExternalWrench)):
            if not isinstance(getattr(self, name), kind):
                raise ValueError(f"faults.{name} must be a {kind.__name__}, got {getattr(self, name)!r}")

    @property
    def active(self) -> bool:
        """Whether any fault or load is on."""
        return self.payload.active or self.rotor.active or self.wrench.active
