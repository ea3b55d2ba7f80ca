"""The space of plausible readings of the paper: one declared table of dimensions, and a point's four flights.

Each ``Dimension`` names the sentence, equation or table of the paper it interprets, its plausible values (a
list) or range, and today's value (``CascadeOptions()``, the flight defaults, Tables 3-7 as printed), and maps
onto an existing option: a ``CascadeOptions`` field, a ``MamdaniOptions`` field, a ``FlightConfig`` field, the
disturbance's fields, or Table 7's rates through a critic file (``controller.critic_params``, the hook tuned
critics enter by). One reading applies to all four cases; nothing is chosen per case.

Two spaces: ``text`` holds the choices the text leaves open (every row of docs/reproduction.md's table, the
quantities the text constrains but does not state); ``stretch`` adds two scale factors with only a weak
textual reason (Table 7 read on another time unit, the fuzzy critics' output on another scale than the PD
critics'), to say what it would take, not what the paper says.

``reading(point)`` gives a ``Reading``; ``Reading.configs()`` the four ``FlightConfig`` of the paper's cases.
At ``default_point()`` they are exactly ``sims.experiments.reproduce``'s (no critic file is written when both
scales are 1), so the default reading flies today's bits.
"""

from __future__ import annotations

import math
import os
import tempfile
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Mapping

from acnfc.cascade import AttitudeOutput, CascadeOptions, ErrorRate, LoopGains, PositionOutput, Seed, ThrustOutput, \
    YJacobian
from acnfc.critics import Aggregation, Critic, Defuzzification, FuzzyAnd, Implication, MamdaniOptions, \
    OutputUniverse
from acnfc.learning import LearningRateMode, LearningRateSchedule
from acnfc.tables import LEARNING_RATES, Axis
from sims.config.tree import ACNFCController, FlightConfig, Start
from sims.effects.disturbance import WhiteNoiseRollMoment
from sims.trajectory import Spiral

__all__ = ["CASES", "DIMENSIONS", "Dimension", "EXCLUDED", "Reading", "SPACES", "default_point", "distance_from_default",
           "dimensions_of", "reading"]

#: The paper's four cases: (critic, disturbed), in Table 10's order of columns (nominal, then disturbed).
CASES: tuple[tuple[Critic, bool], ...] = (
    (Critic.PD, False), (Critic.FUZZY, False), (Critic.PD, True), (Critic.FUZZY, True),
)


@dataclass(frozen=True)
class Dimension:
    """One open choice: a categorical (``values``) or a float in [low, high] (log-spaced if ``log``).

    Attributes:
        name: the parameter's name in the study.
        option: the option it sets (``cascade.seed``, ``mamdani.aggregation``, ``flight.start``, ...).
        interprets: the paper's sentence, equation or table it reads.
        why: why these values are plausible (what the text says, or leaves open).
        default: today's value (the reproduction's).
        values: the choices of a categorical dimension (strings or floats, as Optuna stores them).
        low, high: the range of a float dimension.
        log: search the range on a log scale.
        unit: the unit of a float dimension.
        space: ``text`` or ``stretch``: the smallest space holding it.
    """

    name: str
    option: str
    interprets: str
    why: str
    default: Any
    values: tuple[Any, ...] = ()
    low: float = math.nan
    high: float = math.nan
    log: bool = False
    unit: str = ""
    space: str = "text"

    def __post_init__(self) -> None:
        if self.space not in SPACES:
            raise ValueError(f"dimension {self.name}: space must be one of {SPACES}, got {self.space!r}")
        if self.values:
            if self.default not in self.values:
                raise ValueError(f"dimension {self.name}: default {self.default!r} is not one of {self.values}")
        elif not (math.isfinite(self.low) and math.isfinite(self.high) and self.low < self.high
                  and self.low <= self.default <= self.high and (not self.log or self.low > 0.0)):
            raise ValueError(f"dimension {self.name}: needs values, or low < high with the default between")

    @property
    def categorical(self) -> bool:
        return bool(self.values)

    def distance(self, value: Any) -> float:
        """How far ``value`` is from today's: 0 or 1 for a choice, the fraction of the range (log range if
        ``log``) for a float."""
        if self.categorical:
            return 0.0 if value == self.default else 1.0
        u = math.log if self.log else float
        return abs(u(value) - u(self.default)) / (u(self.high) - u(self.low))

    def shown(self) -> str:
        """The plausible values as a table cell."""
        if self.categorical:
            return ", ".join(str(v) for v in self.values)
        return f"{self.low:g} to {self.high:g}{' ' + self.unit if self.unit else ''}{' (log)' if self.log else ''}"

    def to_json(self) -> dict:
        return {"name": self.name, "option": self.option, "interprets": self.interprets, "default": self.default,
                "values": list(self.values), "low": None if self.categorical else self.low,
                "high": None if self.categorical else self.high, "log": self.log, "unit": self.unit,
                "space": self.space}


#: The spaces, smallest first: each holds the dimensions of its own and of every space before it.
SPACES = ("text", "stretch")

_NOISE = WhiteNoiseRollMoment()
_GAINS = LoopGains()

#: Every dimension, in the order of the docs' table. Today's values are read from the option declarations
#: (``CascadeOptions()``, ``LoopGains()``, ``WhiteNoiseRollMoment()``), not typed again.
DIMENSIONS: tuple[Dimension, ...] = (
    Dimension("seed", "cascade.seed", "Eq. 18 (and Eq. 10): update rules for a_i, b_i, c_i, no initial values",
              "zero consequents is the literal reading; a PD law (pole placement) is what a working start needs",
              CascadeOptions().seed.value, values=tuple(s.value for s in Seed)),
    Dimension("position_omega", "cascade.gains.position[0]", "Eq. 18's initial a_i, b_i of x, y (not stated)",
              "seed's natural frequency of the x/y loops; slower than the attitude loop, faster than the spiral "
              "(0.5 rad/s)", _GAINS.position[0], low=1.0, high=4.0, unit="rad/s"),
    Dimension("position_zeta", "cascade.gains.position[1]", "Eq. 18's initial a_i, b_i of x, y (not stated)",
              "seed's damping, from lightly damped to overdamped", _GAINS.position[1], low=0.5, high=1.2),
    Dimension("altitude_omega", "cascade.gains.altitude[0]", "Eq. 18's initial a_i, b_i of z (not stated)",
              "seed's natural frequency of the z loop", _GAINS.altitude[0], low=4.0, high=15.0, unit="rad/s"),
    Dimension("altitude_zeta", "cascade.gains.altitude[1]", "Eq. 18's initial a_i, b_i of z (not stated)",
              "seed's damping of the z loop", _GAINS.altitude[1], low=0.5, high=1.2),
    Dimension("attitude_omega", "cascade.gains.attitude[0]", "Eq. 18's initial a_i, b_i of phi, theta (not stated)",
              "seed's natural frequency of the attitude loops, 2.5-20x the position loop's",
              _GAINS.attitude[0], low=10.0, high=40.0, unit="rad/s"),
    Dimension("attitude_zeta", "cascade.gains.attitude[1]", "Eq. 18's initial a_i, b_i of phi, theta (not stated)",
              "seed's damping of the attitude loops", _GAINS.attitude[1], low=0.5, high=1.2),
    Dimension("tilt_limit", "cascade.tilt_limit", "Fig. 2: x -> theta_d, y -> phi_d, no limit drawn",
              "without a limit the 5 m/s start-up error flips the vehicle; any limit below the vertical is a "
              "reading", CascadeOptions().tilt_limit, low=0.5, high=1.4, unit="rad"),
    Dimension("position_output", "cascade.position_output", "Fig. 2: the x, y networks give theta_d, phi_d",
              "angles as drawn, or accelerations turned into angles", CascadeOptions().position_output.value,
              values=tuple(v.value for v in PositionOutput)),
    Dimension("y_jacobian", "cascade.y_jacobian", "Section 2.2 after Eq. 17: the Jacobian is negative for y",
              "the paper's -1 whatever the output unit, or the sign of dy/df for the output chosen",
              CascadeOptions().y_jacobian.value, values=tuple(v.value for v in YJacobian)),
    Dimension("thrust_output", "cascade.thrust_output", "Fig. 2: the z network gives U1",
              "U1 in N, or an acceleration with gravity and tilt compensation", CascadeOptions().thrust_output.value,
              values=tuple(v.value for v in ThrustOutput)),
    Dimension("attitude_output", "cascade.attitude_output", "Fig. 2: the phi, theta, psi networks give U2..U4",
              "torques in N m, or angular accelerations scaled by Table 1's inertia",
              CascadeOptions().attitude_output.value, values=tuple(v.value for v in AttitudeOutput)),
    Dimension("position_learning", "cascade.position_learning", "Eq. 18 with Table 7's eta (x, y, z)",
              "an update per 0.01 s sample (Eq. 18 as a discrete step) or eta per second (a continuous law)",
              CascadeOptions().position_learning.value, values=tuple(v.value for v in LearningRateMode)),
    Dimension("attitude_learning", "cascade.attitude_learning", "Eq. 18 with Table 7's eta (phi, theta, psi)",
              "as position_learning, for the attitude networks", CascadeOptions().attitude_learning.value,
              values=tuple(v.value for v in LearningRateMode)),
    Dimension("error_rate", "cascade.error_rate", "Eq. 18's x2 = e_dot", "from the reference and measured "
              "rates, or by finite difference of e", CascadeOptions().error_rate.value,
              values=tuple(v.value for v in ErrorRate)),
    Dimension("yaw_rotation", "cascade.yaw_rotation", "Fig. 2: x -> theta_d, y -> phi_d in the world frame",
              "the x/y commands as drawn, or rotated into the yaw frame", CascadeOptions().yaw_rotation,
              values=(False, True)),
    Dimension("start", "flight.start", "Section 3 and Eq. 20: the spiral starts at the origin with velocity "
              "(0, 5, 1) m/s", "at rest at the origin, or on the reference with its velocity",
              FlightConfig().start.value, values=tuple(v.value for v in Start)),
    Dimension("and_operator", "mamdani.and_operator", "Section 2.2: 'the Mamdani fuzzy logic system'",
              "min (textbook, MATLAB's default) or product", MamdaniOptions().and_operator.value,
              values=tuple(v.value for v in FuzzyAnd)),
    Dimension("implication", "mamdani.implication", "Section 2.2: Mamdani", "min (clip) or product (scale)",
              MamdaniOptions().implication.value, values=tuple(v.value for v in Implication)),
    Dimension("aggregation", "mamdani.aggregation", "Section 2.2: Mamdani", "max (textbook, MATLAB's default), "
              "bounded sum or sum", MamdaniOptions().aggregation.value, values=tuple(v.value for v in Aggregation)),
    Dimension("defuzzification", "mamdani.defuzzification", "Section 2.2: Mamdani, Table 5's output sets",
              "continuous centroid, or MATLAB's sample-sum centroid", MamdaniOptions().defuzzification.value,
              values=tuple(v.value for v in Defuzzification)),
    Dimension("universe", "mamdani.universe", "Table 5 and Figs. 8-13: the output sets, no range stated",
              "each critic's covering universe with 401 samples, or one range for all: [-0.75, 0.75] at 101 or "
              "1001 samples, MATLAB-style [-1, 1] at 401", "covering",
              values=("covering", "0.75x101", "0.75x1001", "1x401")),
    Dimension("disturbance_std", "disturbance.std", "Fig. 18: white noise on m_x, no power stated",
              "1/4 to 4x the default (10 % of the hover roll authority); 4x makes the PD critic diverge",
              _NOISE.std, low=_NOISE.std / 4.0, high=_NOISE.std * 4.0, log=True, unit="N m"),
    Dimension("disturbance_hold", "disturbance.sample_time", "Fig. 18: Simulink's band-limited white noise, "
              "sample time not stated", "held per control period (0.01 s) or longer", _NOISE.sample_time,
              values=(0.01, 0.02, 0.05, 0.1)),
    Dimension("learning_rate_scale", "critic_params: Table 7 x s (both critics)", "Table 7: eta without the "
              "time unit of its update", "a weak reason: a Simulink block run at another rate than the 0.01 s "
              "solver step would scale every eta alike", 1.0, low=0.25, high=4.0, log=True, space="stretch"),
    Dimension("fuzzy_signal_scale", "critic_params: Table 7 x s (fuzzy critics)", "Table 5: the fuzzy critics' r "
              "on [-0.75, 0.75], no scale against the PD critics' r", "a weak reason: an output gain on the fuzzy "
              "critic (r enters Eq. 18 only as eta r, so it is a factor on the fuzzy runs' eta)", 1.0, low=0.5,
              high=8.0, log=True, space="stretch"),
)

#: The choices docs/reproduction.md lists that the space leaves out, and why: the text rules them out.
EXCLUDED: tuple[tuple[str, str], ...] = (
    ("reference_feedforward", "Fig. 2 draws no feed-forward of the reference; the paper's controller is the six "
     "networks alone (with it, x RMSE falls 6x for both critics, further from Table 8)"),
    ("tilt_limit = none", "no limit flips the vehicle at 0.07 s (docs/reproduction.md, section 2); 1.4 rad, the "
     "range's end, is the nearest reading that flies"),
    ("smooth_start", "eases the reference in, i.e. flies another reference than Eq. 20's"),
    ("the robust switches (leakage, dead-zone, projection, normalised learning, saturation freeze, jerk "
     "feed-forward, reference filter)", "robust adaptive control the paper does not use (docs/robust.md)"),
    ("gains.yaw", "psi stays at ~0 on this spiral (yaw held at 0): the yaw seed does not move the cells"),
    ("thrust_tilt_floor", "a guard of the tilt compensation (it acts only beyond 78 deg of tilt), no reading of the text"),
)

_BY_NAME = {d.name: d for d in DIMENSIONS}
if len(_BY_NAME) != len(DIMENSIONS):
    raise RuntimeError("two dimensions share a name")


def dimensions_of(space: str) -> tuple[Dimension, ...]:
    """The dimensions of ``space`` (``text`` or ``stretch``, which holds the text's too).

    Raises:
        ValueError: an unknown space, naming the spaces.
    """
    if space not in SPACES:
        raise ValueError(f"unknown space {space!r}; spaces: {', '.join(SPACES)}")
    allowed = SPACES[:SPACES.index(space) + 1]
    return tuple(d for d in DIMENSIONS if d.space in allowed)


def default_point(space: str = "stretch") -> dict[str, Any]:
    """Today's reading as a point of ``space``."""
    return {d.name: d.default for d in dimensions_of(space)}


def distance_from_default(point: Mapping[str, Any]) -> float:
    """Sum over the dimensions of ``Dimension.distance``: the number of choices changed, floats counted by the
    fraction of their range moved. Dimensions missing from ``point`` are at today's value."""
    return float(sum(_BY_NAME[name].distance(value) for name, value in point.items()))


def _universe(name: str) -> OutputUniverse | None:
    if name == "covering":
        return None
    width, samples = name.split("x")
    return OutputUniverse(float(width), int(samples))


@dataclass(frozen=True)
class Reading:
    """One reading of the paper: everything the four cases' flights take from a point.

    Attributes:
        cascade: the cascade options.
        start: where the vehicle starts.
        noise: the disturbed cases' roll moment.
        rate_scale: factor on Table 7's rates for each critic (1: the paper's, no critic file).
        point: the point it was built from.
    """

    cascade: CascadeOptions
    start: Start = Start.REST
    noise: WhiteNoiseRollMoment = WhiteNoiseRollMoment()
    rate_scale: Mapping[Critic, float] = field(default_factory=lambda: {Critic.PD: 1.0, Critic.FUZZY: 1.0})
    point: Mapping[str, Any] = field(default_factory=dict)

    def configs(self, folder: Path | None = None, *, trajectory: Any = None, seed: int = 0) -> list[FlightConfig]:
        """The four cases' flights (``CASES``' order), on ``trajectory`` (default Eq. 20's spiral) with ``seed``.

        A critic with a rate scale other than 1 flies Table 7 scaled through a critic file written in ``folder``
        (a new temporary folder if None; the caller removes it).
        """
        files: dict[Critic, str] = {}
        for critic, scale in self.rate_scale.items():
            if scale != 1.0:
                files[critic] = str(_rate_file(critic, scale, folder))
        configs = []
        for critic, disturbed in CASES:
            controller = ACNFCController(critic, self.cascade, critic_params=files.get(critic, ""))
            configs.append(FlightConfig(trajectory=trajectory if trajectory is not None else Spiral(),
                                        controller=controller, disturbance=self.noise if disturbed else None,
                                        start=self.start, seed=seed))
        return configs


def _rate_file(critic: Critic, scale: float, folder: Path | None) -> Path:
    """A critic file holding Table 7 with every rate times ``scale`` (the paper's tables otherwise)."""
    from acnfc.critic_file import write_critic_file
    from acnfc.tuning import CriticParameters

    schedules = {axis: LearningRateSchedule(tuple(r * scale for r in LEARNING_RATES[axis].rates),
                                            LEARNING_RATES[axis].breakpoints_s) for axis in Axis}
    params = CriticParameters(critic, learning_rates=schedules,
                              provenance={"source": f"sims.experiments.fit: Table 7 x {scale!r}"})
    folder = Path(tempfile.mkdtemp(prefix="fit-")) if folder is None else folder
    handle, name = tempfile.mkstemp(prefix=f"{critic.value}-", suffix=".toml", dir=folder)
    os.close(handle)
    return write_critic_file(params, name)


def reading(point: Mapping[str, Any]) -> Reading:
    """The reading at ``point`` (a value per dimension; a missing dimension keeps today's value).

    Raises:
        ValueError: an unknown dimension, or a value outside a dimension's values or range.
    """
    full = default_point()
    for name, value in point.items():
        dim = _BY_NAME.get(name)
        if dim is None:
            raise ValueError(f"unknown dimension {name!r}; dimensions: {', '.join(_BY_NAME)}")
        if dim.categorical and value not in dim.values:
            raise ValueError(f"dimension {name}: {value!r} is not one of {dim.values}")
        if not dim.categorical and not dim.low <= value <= dim.high:
            raise ValueError(f"dimension {name}: {value!r} is outside [{dim.low:g}, {dim.high:g}]")
        full[name] = value
    p = full
    gains = replace(_GAINS, position=(p["position_omega"], p["position_zeta"]),
                    altitude=(p["altitude_omega"], p["altitude_zeta"]),
                    attitude=(p["attitude_omega"], p["attitude_zeta"]))
    mamdani = MamdaniOptions(and_operator=FuzzyAnd(p["and_operator"]), implication=Implication(p["implication"]),
                             aggregation=Aggregation(p["aggregation"]),
                             defuzzification=Defuzzification(p["defuzzification"]), universe=_universe(p["universe"]))
    cascade = CascadeOptions().replace(
        seed=Seed(p["seed"]), position_output=PositionOutput(p["position_output"]),
        y_jacobian=YJacobian(p["y_jacobian"]), thrust_output=ThrustOutput(p["thrust_output"]),
        attitude_output=AttitudeOutput(p["attitude_output"]),
        position_learning=LearningRateMode(p["position_learning"]),
        attitude_learning=LearningRateMode(p["attitude_learning"]), error_rate=ErrorRate(p["error_rate"]),
        yaw_rotation=bool(p["yaw_rotation"]), tilt_limit=float(p["tilt_limit"]), gains=gains, mamdani=mamdani)
    noise = replace(_NOISE, std=float(p["disturbance_std"]), sample_time=float(p["disturbance_hold"]))
    scale = float(p["learning_rate_scale"])
    return Reading(cascade=cascade, start=Start(p["start"]), noise=noise,
                   rate_scale={Critic.PD: scale, Critic.FUZZY: scale * float(p["fuzzy_signal_scale"])},
                   point=dict(point))
