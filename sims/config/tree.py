"""One flight as one typed tree: ``FlightConfig`` (trajectory, controller, disturbance, plant, realism, ...).

Every field is declared once, with its unit, default and help text (``sims.config.options.option`` or a field's
``metadata``); the command-line flags of every flight command, the keys of scenario and config files, the
metrics file's description and docs/configuration.md all derive from this tree through ``sims.config.options``.

    >>> from sims.config.tree import FlightConfig, ACNFCController
    >>> from sims.trajectory import Circle
    >>> config = FlightConfig(trajectory=Circle(radius=2.0), controller=ACNFCController(), duration=20.0)

Choices between kinds are unions of small dataclasses with a tag (``controller = "pid"``), never a string
beside unrelated fields: ``ACNFCController`` (critic + ``CascadeOptions``), ``BaselineController`` (a
``Baseline``), or ``UserController`` (a ``package.module:attribute`` a user wrote).
"""

from __future__ import annotations

import enum
import importlib
import inspect
import math
from dataclasses import dataclass, fields, is_dataclass
from typing import Any, Callable

from acnfc.baselines import Baseline
from acnfc.cascade import CascadeOptions
from acnfc.critics import MamdaniOptions, OutputUniverse
from acnfc.critics import Critic
from acnfc.interface import Controller
from models.params import QuadrotorParams
from models.validation import check_enum_fields
from models.vehicle import BUILTIN_VEHICLES, DEFAULT_VEHICLE, VehicleSpec, load_vehicle
from sims.effects.disturbance import WhiteNoiseRollMoment
from sims.plant.faults import Faults
from sims.config.limits import DivergenceLimits
from sims.config.options import NONE, Choice, ConfigError, option, register_choice
from sims.plant import PlantOptions
from sims.effects.realism import Realism
from sims.trajectory import TRAJECTORIES, Spiral, load_trajectory_object

__all__ = [
    "ACNFCController",
    "BaselineController",
    "FlightConfig",
    "MAX_DURATION_S",
    "Start",
    "UserController",
    "UserTrajectory",
    "VARIANTS",
    "load_object",
]

#: The longest flight one run may ask for: an hour, ~360,000 periods (~100 MB of result arrays).
MAX_DURATION_S = 3600.0


class Start(enum.Enum):
    """Where the vehicle starts."""

    REST = "rest"  # hovering at rest at the reference's start (plus FlightConfig.start_offset)
    ON_REFERENCE = "on-reference"  # at the start with the reference's velocity and yaw


#: The smooth start of a trajectory when ``FlightConfig.smooth_start`` is None, s: none for the paper's spiral
#: (its case starts with the vehicle at rest 5.1 m/s behind the reference) and for a hover (which does not
#: move) and for waypoints (already rest to rest); 2 s for every other trajectory, so that a vehicle at rest is not handed a velocity step.
DEFAULT_SMOOTH_START_S: dict[str, float] = {"spiral": 0.0, "hover": 0.0, "waypoints": 0.0}

#: The ACNFC cascade's named option sets (presets of ``CascadeOptions``): ``--variant NAME``.
VARIANTS: dict[str, Callable[[], CascadeOptions]] = {
    "reproduction": CascadeOptions,
    "literal": CascadeOptions.literal,
    "robust": CascadeOptions.robust,
    "flight": CascadeOptions.flight,
}


def load_object(spec: str, what: str) -> Any:
    """The attribute ``spec = "package.module:attribute"`` names; ``ConfigError`` naming what is wrong."""
    module_name, _, attribute = spec.partition(":")
    if not module_name or not attribute:
        raise ConfigError(f"{what} {spec!r} must look like package.module:attribute")
    try:
        module = importlib.import_module(module_name)
    except ImportError as error:
        raise ConfigError(f"{what} {spec!r}: cannot import {module_name}: {error}") from None
    try:
        target: Any = module
        for part in attribute.split("."):
            target = getattr(target, part)
    except AttributeError:
        raise ConfigError(f"{what} {spec!r}: {module_name} has no attribute {attribute!r}") from None
    return target


# ------------------------------------------------------------------------------------------ controllers
@dataclass(frozen=True)
class ACNFCController:
    """The paper's controller: six ACNFCs in Fig. 2's cascade, with PD or fuzzy critics."""

    critic: Critic = option(Critic.FUZZY, help="the ACNFC's critics: Table 3 PD or Tables 4-6 fuzzy",
                            flags=("--critic",))
    cascade: CascadeOptions = option(default_factory=CascadeOptions, presets=VARIANTS, flags=("--variant",),
                                     help="the cascade's open choices; a preset name (reproduction, the default: "
                                          "best match to Tables 8-10; literal: the text read literally; robust"
                                          + ("; flight" if "flight" in VARIANTS else "") + ") sets them all")
    critic_params: str = option("", flags=("--critic-params",),
                                help="critic file (TOML, written by python -m sims.tune) replacing the paper's "
                                     "Tables 3-7 for the axes it holds, and the dead-zone and leakage it tuned; "
                                     "refused by a flight longer than its training horizon if a learning rate "
                                     "starts after it; empty: the paper's tables")

    def __post_init__(self) -> None:
        check_enum_fields(self)
        if not isinstance(self.cascade, CascadeOptions):
            raise ValueError(f"cascade must be a CascadeOptions, got {self.cascade!r}")
        if not isinstance(self.critic_params, str):
            raise ValueError(f"critic_params must be a file path (str), got {self.critic_params!r}")
        limit = None
        if self.critic_params:
            # A malformed file is refused when the configuration is made, not mid-campaign; so is one whose
            # schedule cannot be checked against its training flights.
            from acnfc.critic_file import late_breakpoint, training_horizon_s

            tuned = self.tuned_critic()
            horizon = training_horizon_s(tuned)
            if horizon is None:
                self._refuse_for(tuned, math.inf)  # refused only if it lists training flights without a horizon
            elif late_breakpoint(tuned) is not None:
                limit = horizon
        # Kept so that a flight's configuration checks its duration without reading the file again (a study
        # makes one per flight); not a field: the file is the configuration.
        object.__setattr__(self, "_longest_flight_s", limit)

    def _refuse_for(self, tuned: Any, duration_s: float) -> None:
        from acnfc.critic_file import check_duration

        try:
            check_duration(tuned, duration_s)
        except ValueError as error:
            raise ValueError(f"critic_params: {self.critic_params}: {error}") from None

    def check_duration(self, duration_s: float) -> None:
        """Refuse a flight of ``duration_s`` that outlives the training horizon of the critic file's schedule.

        Raises:
          ValueError: one line starting "critic_params:", naming the file, the breakpoint and the horizon
            (``acnfc.critic_file.check_duration``).
        """
        limit = getattr(self, "_longest_flight_s", None)
        if limit is not None and duration_s > limit:
            self._refuse_for(self.tuned_critic(), duration_s)

    def tuned_critic(self) -> Any:
        """The ``acnfc.tuning.CriticParameters`` of ``critic_params`` (None when empty).

        Raises:
          ValueError: one line starting "critic_params:" for an unreadable or malformed file, or one that
            tunes the other critic.
        """
        if not self.critic_params:
            return None
        from acnfc.critic_file import read_critic_file

        try:
            params = read_critic_file(self.critic_params)
        except ValueError as error:
            raise ValueError(f"critic_params: {error}") from None
        if params.critic is not self.critic:
            raise ValueError(f"critic_params: {self.critic_params} holds a {params.critic.value} critic, but "
                             f"critic is {self.critic.value}; pass --critic {params.critic.value}")
        try:
            params.options_for(self.cascade)
        except ValueError as error:
            raise ValueError(f"critic_params: {self.critic_params}: {error}") from None
        return params

    @property
    def name(self) -> str:
        """``acnfc-fuzzy`` or ``acnfc-pd``."""
        return f"acnfc-{self.critic.value}"

    @property
    def label(self) -> str:
        """For titles: ``ACNFC, fuzzy critics``."""
        return f"ACNFC, {self.critic.value} critics"

    def build(self, params: QuadrotorParams, control_period: float) -> Controller:
        """The controller for the vehicle ``params`` (what the controller assumes), stepped every period."""
        from acnfc.cascade import ACNFCCascade

        tuned = self.tuned_critic()
        if tuned is None:
            return ACNFCCascade(self.critic, self.cascade, params=params, control_period=control_period)
        # The file's learning options (the flight preset's dead-zone and leakage, tuned with the critic) set on
        # the cascade, its tables and rates handed to it.
        return ACNFCCascade(self.critic, tuned.options_for(self.cascade), params=params,
                            control_period=control_period, **tuned.cascade_arguments())


@dataclass(frozen=True)
class BaselineController:
    """One of the baseline controllers (``acnfc.baselines``); docs/baselines.md gives the designs."""

    baseline: Baseline = option(Baseline.PID, implied=True, help="which baseline")
    design: str = option("", flags=("--design",),
                         help="design file (TOML, written by python -m sims.tune --controller LAW) of the "
                              "baseline's law, flown in place of its shipped design; empty: the name's design "
                              "(<law>-tuned: controllers/<law>-tuned.toml)")

    def __post_init__(self) -> None:
        check_enum_fields(self)
        if not isinstance(self.design, str):
            raise ValueError(f"design must be a file path (str), got {self.design!r}")
        if self.design:  # a malformed file is refused when the configuration is made, not mid-campaign
            self.check()

    def check(self, control_period: float | None = None) -> None:
        """Reads the design file (``design``, or a ``<law>-tuned`` name's ``controllers/<law>-tuned.toml``) and
        builds the controller once for Table 1's vehicle: a ``ValueError`` starting "design:" if it cannot be
        flown. Every command runs this before it flies or writes anything (a default instance, as the option
        schema makes, reads no file)."""
        from acnfc.baselines import TUNED, law_of

        if not (self.design or self.baseline.value in TUNED):
            return
        from acnfc.baselines.designs import build_design, read_design_file, tuned_path

        law = law_of(self.baseline)
        if law == "rl":
            raise ValueError("design: the rl policy is trained, not designed: it takes no design file")
        try:
            file = read_design_file(self.design or tuned_path(law), law)
            if law != "mpc":  # the MPC's build solves its condensed QP's set-up (~0.1 s); the point was checked
                period = control_period if control_period is not None else PlantOptions().control_period
                build_design(law, file.point, QuadrotorParams(), period)
        except ValueError as error:
            hint = "" if self.design else f" (write it with python -m sims.tune --controller {law})"
            raise ValueError(f"design: {error}{hint}") from None

    @property
    def name(self) -> str:
        return self.baseline.value

    @property
    def label(self) -> str:
        return self.baseline.value

    def build(self, params: QuadrotorParams, control_period: float) -> Controller:
        from acnfc.baselines import make_baseline

        return make_baseline(self.baseline, params=params, control_period=control_period, design=self.design)


@dataclass(frozen=True)
class UserController:
    """A controller a user wrote: ``package.module:attribute`` naming a ``Controller`` instance, or a class or
    factory called as ``Factory(params=QuadrotorParams, control_period=float)`` (docs/configuration.md)."""

    spec: str = option("", implied=True, help="package.module:attribute")

    def __post_init__(self) -> None:
        if ":" not in self.spec:
            raise ValueError(f"a user controller is given as package.module:attribute, got {self.spec!r}")

    @property
    def name(self) -> str:
        return self.spec

    @property
    def label(self) -> str:
        return self.spec

    def build(self, params: QuadrotorParams, control_period: float) -> Controller:
        target = load_object(self.spec, "controller")
        if isinstance(target, Controller) and not inspect.isclass(target):
            return target
        if not callable(target):
            raise ConfigError(f"controller {self.spec!r} is neither a Controller nor a class or factory")
        try:
            controller = target(params=params, control_period=control_period)
        except TypeError as error:
            raise ConfigError(f"controller {self.spec!r} must accept params= and control_period=: {error}") from None
        if not isinstance(controller, Controller):
            raise ConfigError(f"controller {self.spec!r} gave {type(controller).__name__}, which lacks the Controller "
                              f"interface (name, reset(), step(t, state, reference)) of acnfc/interface.py")
        return controller

    def check(self, control_period: float | None = None) -> None:
        """Loads and builds the controller once, for Table 1's vehicle at ``control_period`` s (default the plant's):
        ``ConfigError`` naming the controller if it cannot be imported, found or built. Every command runs this
        before it flies or writes anything."""
        period = control_period if control_period is not None else PlantOptions().control_period
        self.build(QuadrotorParams(), period)


ControllerChoice = ACNFCController | BaselineController | UserController


def _controller_tag(value: Any) -> str:
    if isinstance(value, ACNFCController):
        return "acnfc"
    if isinstance(value, BaselineController):
        return value.baseline.value
    if isinstance(value, UserController):
        return value.spec
    raise ConfigError(f"controller must be an ACNFCController, BaselineController or UserController, got {value!r}")


CONTROLLER_CHOICE = Choice(
    {"acnfc": ACNFCController, **{b.value: (lambda b=b: BaselineController(b)) for b in Baseline}},
    tag_of=_controller_tag, user=lambda spec: UserController(spec))


# ----------------------------------------------------------------------------------------- trajectories
@dataclass(frozen=True)
class UserTrajectory:
    """A trajectory a user wrote, named ``package.module:attribute`` (loaded when flown)."""

    spec: str = option("", implied=True, help="package.module:attribute")
    kind = "user"

    def __post_init__(self) -> None:
        if ":" not in self.spec:
            raise ValueError(f"a user trajectory is given as package.module:attribute, got {self.spec!r}")

    def load(self) -> Any:
        """The trajectory object (``sims.trajectory.load_trajectory_object``)."""
        try:
            return load_trajectory_object(self.spec)
        except ValueError as error:
            raise ConfigError(str(error)) from None

    def __call__(self, t: float) -> Any:
        return self.load()(t)


def _trajectory_tag(value: Any) -> str:
    if isinstance(value, UserTrajectory):
        return value.spec
    kind = getattr(type(value), "kind", None)
    if kind in TRAJECTORIES and isinstance(value, TRAJECTORIES[kind]):
        return kind
    raise ConfigError(f"trajectory {value!r} is not a built-in; wrap a user's own as UserTrajectory('module:attr')")


TRAJECTORY_CHOICE = Choice(dict(TRAJECTORIES), tag_of=_trajectory_tag, user=lambda spec: UserTrajectory(spec))

DISTURBANCE_CHOICE = Choice({"none": None, "white-noise": WhiteNoiseRollMoment},
                            tag_of=lambda d: NONE if d is None else "white-noise")

register_choice(MamdaniOptions, "universe", Choice(
    {"none": None, "sampled": OutputUniverse}, tag_of=lambda u: NONE if u is None else "sampled", implicit=True))


# ------------------------------------------------------------------------------------------------ flight
@dataclass(frozen=True)
class FlightConfig:
    """Everything that defines one flight: the same config and seed give the same result, bit for bit.

    The default is the paper's case: Eq. 20's spiral for 40 s, the ACNFC with fuzzy critics in the
    reproduction cascade, no disturbance, the full plant, no realism effect, starting at rest.
    """

    trajectory: Any = option(default_factory=Spiral, choice=TRAJECTORY_CHOICE, flags=("--trajectory",),
                             help="the reference to fly (docs/trajectories.md), or a user's package.module:attribute")
    smooth_start: float | None = option(None, unit="s", flags=("--smooth-start",),
                                        help="time warp that brings the reference's velocity and acceleration to "
                                             "zero at t = 0; none: the trajectory's default (0 for the spiral and "
                                             "hover, the paper's case, and for waypoints, rest to rest already; 2 s for the others)")
    controller: Any = option(default_factory=ACNFCController, choice=CONTROLLER_CHOICE, flags=("--controller",),
                             help="who flies: the paper's acnfc, a baseline, or a user's package.module:attribute")
    disturbance: WhiteNoiseRollMoment | None = option(None, choice=DISTURBANCE_CHOICE, flags=("--disturbance",),
                                                      help="none (Table 8) or the white-noise roll moment m_x "
                                                           "(Table 9)")
    # omit_default: the paper's vehicle flies what every flight flew before this key existed, and the committed
    # digests of flights' flat forms (study definitions, the benchmark's test set) stay valid.
    vehicle: str = option(DEFAULT_VEHICLE, flags=("--vehicle",), omit_default=True,
                          help="the vehicle flown, and the one every controller is designed for: a built-in ("
                               + ", ".join(BUILTIN_VEHICLES) + "; docs/vehicles.md) or a vehicle file NAME.toml")
    plant: PlantOptions = option(default_factory=PlantOptions, help="the plant's effects and steps")
    faults: Faults = option(default_factory=Faults, help="payload, rotor faults and an external wrench (all off; "
                                                         "the plant knows, the controller is not told)")
    realism: Realism = option(default_factory=Realism, help="sensor noise, delay, model error and wind (all off)")
    start: Start = option(Start.REST, flags=("--start",),
                          help="rest: hovering at the reference's start; on-reference: with its velocity")
    start_offset: tuple[float, float, float] = option((0.0, 0.0, 0.0), unit="m", flags=("--start-offset",),
                                                      help="added to the start position (a step response)")
    duration: float = option(40.0, unit="s", flags=("--duration",), help="flight time")
    seed: int = option(0, flags=("--seed",), help="seed of every random draw (disturbance, noise, gusts, model error)")
    limits: DivergenceLimits = option(default_factory=DivergenceLimits, help="when a flight counts as diverged")

    def __post_init__(self) -> None:
        check_enum_fields(self)
        _controller_tag(self.controller)
        if not isinstance(self.vehicle, str):
            raise ValueError(f"vehicle must be a built-in's name or a vehicle file's path (str), got {self.vehicle!r}")
        load_vehicle(self.vehicle)  # a bad name or file is refused here, in one line (models.vehicle.VehicleError)
        if not callable(self.trajectory):
            raise ValueError(f"trajectory must be callable as trajectory(t), got {self.trajectory!r}")
        for name, kind in (("plant", PlantOptions), ("faults", Faults), ("realism", Realism),
                           ("limits", DivergenceLimits)):
            if not isinstance(getattr(self, name), kind):
                raise ValueError(f"{name} must be a {kind.__name__}, got {getattr(self, name)!r}")
        if self.disturbance is not None and not isinstance(self.disturbance, WhiteNoiseRollMoment):
            raise ValueError(f"disturbance must be None or a WhiteNoiseRollMoment, got {self.disturbance!r}")
        if not (isinstance(self.duration, (int, float)) and math.isfinite(self.duration) and self.duration > 0.0):
            raise ValueError(f"duration must be a positive number of seconds, got {self.duration!r}")
        if self.duration < self.plant.control_period:
            raise ValueError(f"duration {self.duration:g} s is shorter than one control period "
                             f"({self.plant.control_period:g} s)")
        if self.duration > MAX_DURATION_S:
            raise ValueError(f"duration {self.duration:g} s is longer than {MAX_DURATION_S:g} s (one flight keeps "
                             f"every period in memory; fly several shorter flights instead)")
        if isinstance(self.controller, ACNFCController):
            try:  # a tuned schedule that outlives its training flights
                self.controller.check_duration(self.duration)
            except ValueError as error:
                raise ValueError(f"controller.{error}") from None
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or not 0 <= self.seed < 2**63:
            raise ValueError(f"seed must be a whole number from 0 to 2^63 - 1, got {self.seed!r}")
        smooth = self.smooth_start
        if smooth is not None and not (isinstance(smooth, (int, float)) and math.isfinite(smooth) and smooth >= 0.0):
            raise ValueError(f"smooth_start must be a non-negative number of seconds or None, got {smooth!r}")
        if len(self.start_offset) != 3 or not all(math.isfinite(v) for v in self.start_offset):
            raise ValueError(f"start_offset needs 3 finite m values, got {self.start_offset!r}")
        if not self.realism.wind.calm and not self.plant.drag:
            raise ValueError("wind acts through Eq. 4 drag; it needs plant.drag on")

    @property
    def vehicle_spec(self) -> VehicleSpec:
        """The vehicle ``vehicle`` names (``models.vehicle.load_vehicle``): what the plant flies and the controller
        is designed from (its ``params``)."""
        return load_vehicle(self.vehicle)

    @property
    def trajectory_name(self) -> str:
        """The trajectory's kind (``spiral``, ``figure-eight``, ...) or the user's spec."""
        return _trajectory_tag(self.trajectory)

    @property
    def smooth_start_s(self) -> float:
        """The smooth start in force, s (the field, or the trajectory's default when it is None)."""
        if self.smooth_start is not None:
            return float(self.smooth_start)
        return DEFAULT_SMOOTH_START_S.get(self.trajectory_name, 2.0)

    def replace(self, **changes: Any) -> FlightConfig:
        """A copy with some fields changed."""
        from dataclasses import replace

        return replace(self, **changes)


def tree_classes(root: type = FlightConfig) -> list[type]:
    """Every dataclass in the configuration tree (for tests and docs)."""
    from sims.config.options import _choice, _hints  # the tree walk shares the flattener's view of the types

    seen: list[type] = []

    def visit(cls: type) -> None:
        if cls in seen:
            return
        seen.append(cls)
        hints = _hints(cls)
        for f in fields(cls):
            choice = _choice(cls, f)
            if choice is not None:
                for make in choice.kinds.values():
                    if make is not None:
                        visit(type(make()))
                continue
            hint = hints[f.name]
            for candidate in (hint, *getattr(hint, "__args__", ())):
                if isinstance(candidate, type) and is_dataclass(candidate):
                    visit(candidate)

    visit(root)
    return seen
