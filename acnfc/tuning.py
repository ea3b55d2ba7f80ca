"""A parameterisation of the critics in which every candidate is valid by construction.

The paper's critics (Tables 3-7) are hand numbers; a search over them needs a space whose every point is a
valid, sensible critic, so that no sampled candidate is wasted or silently broken. The building blocks:

* ``SymmetricInput``: the N / Z / P partition of one critic input (Table 4's shape): sigmoid N at -c with
  slope -s, Gaussian Z at 0 with width w, sigmoid P at +c with slope s. Ordered (-c < 0 < c) and mirror
  symmetric by construction; coverage: with w >= c / 2 the largest membership is >= exp(-2) = 0.135 at
  every point of the line (``MIN_COVERAGE``), so some rule always fires.
* ``SymmetricOutput``: the NB / NS / Z / PS / PB partition of r (Table 5's shape), ordered
  (-a < -b < 0 < b < a) and mirror symmetric.
* ``OddRules``: Table 6's 3 x 3 rule matrix, kept symmetric (as the paper's is) and odd
  (r(-e, -e_dot) = -r(e, e_dot)), which with symmetry forces Z on the anti-diagonal, and monotone
  (r does not decrease with e or e_dot). Two levels remain free: r(P, Z) = r(Z, P) and r(P, P).
* Learning-rate schedules (Table 7, the eta of Eq. 18) are ``acnfc.learning.LearningRateSchedule``, which
  already refuses unordered breakpoints and negative rates. The x/y breakpoints are searched relative to the
  training horizon T, the longest training flight (``breakpoints_within``: 0 < t1 < t2 <= T / 2), so the last
  rate, the one that acts after the flights it was tuned on end, was flown for at least half of every training
  flight; ``build`` takes T from the study's split. The start point is therefore not Table 7's schedule exactly:
  its rates switch at T / 4 and T / 2 (5 s and 10 s of 20 s flights), not at the paper's 10 s and 20 s, whose
  last rate (t2 = T) would never be flown in training. Points of the earlier forms (breakpoints in seconds,
  ``LEGACY_BREAKPOINTS``; fractions of the whole horizon, ``HORIZON_BREAKPOINTS``) still build as they did.

Each class raises ``ValueError`` for a hand-built invalid value. ``FUZZY_SPACE`` and ``PD_SPACE`` declare the
search spaces as data (``Parameter`` rows: name, range, log scale, integer); ``build_fuzzy`` / ``build_pd``
turn one point of a space into a ``CriticParameters`` (per-axis tables, gains, schedules for
``acnfc.cascade.ACNFCCascade``'s hook). Every point inside the declared ranges builds; the property tests
(tests/test_tuning_space.py) check that with hypothesis.

Tying, to keep a 200-trial budget meaningful: x and y share their parameters, and so do phi and theta
(the vehicle is symmetric about z, Table 1's I_x = I_y); each parameter is a multiplier of, or a
dimensionless shape of, each axis's own paper value, so the point of all ones (and the paper's shape
ratios) is the paper's critic (its x/y breakpoints aside: T / 4 and T / 2). psi is kept at the paper's
values: every trajectory of the study holds yaw constant, so nothing in the objective could tune it.

``LEARNING_SPACE`` adds two of the flight preset's learning switches (the flight preset's robustness
parameters may be tuned with the critics): the dead-zone on the critic signal r (``CascadeOptions.critic_dead_zone``, in
standard deviations of r under the noise floor) and the leakage toward the seed (``CascadeOptions.leakage``,
1/s). Both shape what the critic's r does to Eq. 18 — the dead-zone is the last stage of r itself — so they are
tuned with the critic and carried in its file (``CriticParameters.learning_options``); a point without them
leaves the cascade's values as they are.

``FUZZY_SLOPE_SPACE`` (``--space slopes``) puts both critics on one scale: the fuzzy critic's slopes at zero error,
dr/de and dr/dė at (0, 0), are searched as multipliers of Table 3's PD gains k1 and k2 over the PD space's own
range, so both critics search the same near-zero-error behaviour; the fuzzy critic adds, per group, where its r
saturates (Table 5's outer centre, the slopes kept); ``FUZZY_GAIN_SPACE`` (``--space gains``) is the same without
the saturation, the PD space's dimensions exactly. Why: the earlier spaces were multipliers of each critic's own
paper values, and the paper's fuzzy attitude critic is 18 times flatter at zero than its PD critic (dr/de 0.028
against k1 = 0.5), so no fuzzy candidate could reach the attitude gains the PD study found best.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from types import MappingProxyType
from typing import Any, Mapping

from acnfc.critics import Critic, FuzzyCriticTable, PDCriticGains
from acnfc.learning import LearningRateSchedule
from acnfc.membership import FuzzyPartition, InputPartitions, MembershipFunction, MFKind
from acnfc.tables import CRITIC_INPUTS, CRITIC_OUTPUTS, CRITIC_RULES, LEARNING_RATES, PD_CRITIC_GAINS, Axis

__all__ = [
    "CriticParameters", "FUZZY_GAIN_SPACE", "FUZZY_SCALING_SPACE", "FUZZY_SLOPE_SPACE", "FUZZY_SPACE", "GROUPS",
    "HALF_SPAN_BREAKPOINTS", "HORIZON_BREAKPOINTS", "LEARNING_OPTIONS", "LEARNING_SPACE", "LEGACY_BREAKPOINTS",
    "MIN_COVERAGE", "MIN_WIDTH_RATIO", "OddRules", "PD_SPACE", "Parameter", "SPACES", "SymmetricInput",
    "SymmetricOutput", "breakpoints_within", "build", "build_fuzzy", "build_pd", "check_learning_options",
    "critic_slopes", "horizon_breakpoints", "paper_point", "space_of",
]

#: The narrowest Gaussian Z set relative to the sigmoid centres, w / c: the Z set then still has
#: membership exp(-1 / (2 * 0.5^2)) = exp(-2) at +-c, where the P and N sets reach 1/2.
MIN_WIDTH_RATIO = 0.5
#: The smallest value of max_j mu_j(x) over the whole line that ``SymmetricInput`` guarantees.
MIN_COVERAGE = math.exp(-2.0)

_OUTPUT_TITLES = ("NB", "NS", "Z", "PS", "PB")  # rule level -2..2, Table 5's titles

#: The ``CascadeOptions`` fields a critic file may set, with the name of their dimension in ``LEARNING_SPACE``.
LEARNING_OPTIONS: Mapping[str, str] = MappingProxyType({"critic_dead_zone": "dead_zone", "leakage": "leakage"})


def check_learning_options(options: Mapping[str, Any], where: str) -> dict[str, float]:
    """``options`` as floats, each a ``LEARNING_OPTIONS`` field with a finite value >= 0.

    Raises:
        ValueError: naming the field as ``where`` + its name (``cascade.`` in a critic file).
    """
    for name, value in options.items():
        if name not in LEARNING_OPTIONS:
            raise ValueError(f"{where}{name}: a critic file sets only {', '.join(LEARNING_OPTIONS)}")
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value < 0:
            raise ValueError(f"{where}{name} must be a finite number >= 0, got {value!r}")
    return {name: float(value) for name, value in options.items()}


def _positive(value: float, what: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0.0:
        raise ValueError(f"{what} must be a positive finite number, got {value!r}")
    return float(value)


@dataclass(frozen=True)
class SymmetricInput:
    """The N / Z / P partition of one critic input, Table 4's shape: mirror symmetric, ordered, covering.

    Attributes:
        center: c > 0, where the sigmoid N and P sets cross 1/2, in the unit of the input (m, m/s, rad, ...).
        width_ratio: w / c >= ``MIN_WIDTH_RATIO``, the Gaussian Z set's width relative to c (the paper: 1).
        steepness: s c > 0, the sigmoid slope times c, dimensionless (the paper: 3 for every input).
    """

    center: float
    width_ratio: float = 1.0
    steepness: float = 3.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "center", _positive(self.center, "SymmetricInput.center"))
        object.__setattr__(self, "width_ratio", _positive(self.width_ratio, "SymmetricInput.width_ratio"))
        object.__setattr__(self, "steepness", _positive(self.steepness, "SymmetricInput.steepness"))
        if self.width_ratio < MIN_WIDTH_RATIO:
            raise ValueError(
                f"SymmetricInput.width_ratio must be >= {MIN_WIDTH_RATIO} (w >= c/2 keeps every point covered "
                f"with membership >= {MIN_COVERAGE:.3f}), got {self.width_ratio!r}")

    def partition(self, source: str) -> FuzzyPartition:
        """The three sets (N, Z, P) as Table 4 prints them: (title, type, c, sigma)."""
        c, s = self.center, self.steepness / self.center
        return FuzzyPartition(source, (
            MembershipFunction("N", MFKind.SIGMOID, -c, -s),
            MembershipFunction("Z", MFKind.GAUSSIAN, 0.0, self.width_ratio * c),
            MembershipFunction("P", MFKind.SIGMOID, c, s),
        ))

    @classmethod
    def of(cls, partition: FuzzyPartition) -> "SymmetricInput":
        """The shape of a Table 4 partition (N, Z, P; symmetric), e.g. to read the paper's values.

        Raises:
            ValueError: if the partition does not have this shape.
        """
        sets = partition.sets
        if (len(sets) != 3 or [mf.kind for mf in sets] != [MFKind.SIGMOID, MFKind.GAUSSIAN, MFKind.SIGMOID]
                or sets[0].center != -sets[2].center or sets[0].sigma != -sets[2].sigma or sets[1].center != 0.0):
            raise ValueError(f"{partition.source}: not a symmetric N (sigmoid) / Z (Gaussian) / P (sigmoid) partition")
        c = sets[2].center
        return cls(c, sets[1].sigma / c, sets[2].sigma * c)


@dataclass(frozen=True)
class SymmetricOutput:
    """The NB / NS / Z / PS / PB partition of the critic output r, Table 5's shape: symmetric and ordered.

    NB and PB are sigmoids at -+a with slope -+s; NS, Z, PS Gaussians at -b, 0, b of width w.

    Attributes:
        scale: a > 0, the centre of the outer (sigmoid) sets, in units of r (the paper: 0.45; 0.1 for psi).
        inner_ratio: b / a in (0, 1): NS and PS lie strictly between Z and the outer sets (the paper: 2/3).
        width_ratio: w / a > 0, the Gaussian widths relative to a (the paper: 1/3).
        steepness: s a > 0, the outer slopes times a (the paper: 9).
    """

    scale: float
    inner_ratio: float = 2.0 / 3.0
    width_ratio: float = 1.0 / 3.0
    steepness: float = 9.0

    def __post_init__(self) -> None:
        for name in ("scale", "inner_ratio", "width_ratio", "steepness"):
            object.__setattr__(self, name, _positive(getattr(self, name), f"SymmetricOutput.{name}"))
        if not self.inner_ratio < 1.0:
            raise ValueError(f"SymmetricOutput.inner_ratio b/a must be < 1 (NS, PS between Z and NB, PB), "
                             f"got {self.inner_ratio!r}")

    def partition(self, source: str) -> FuzzyPartition:
        """The five sets NB, NS, Z, PS, PB as Table 5 prints them."""
        a = self.scale
        b, w, s = self.inner_ratio * a, self.width_ratio * a, self.steepness / a
        return FuzzyPartition(source, (
            MembershipFunction("NB", MFKind.SIGMOID, -a, -s),
            MembershipFunction("NS", MFKind.GAUSSIAN, -b, w),
            MembershipFunction("Z", MFKind.GAUSSIAN, 0.0, w),
            MembershipFunction("PS", MFKind.GAUSSIAN, b, w),
            MembershipFunction("PB", MFKind.SIGMOID, a, s),
        ))


@dataclass(frozen=True)
class OddRules:
    """Table 6's rule matrix, symmetric, odd and monotone; two consequent levels are free.

    Levels -2..2 name NB, NS, Z, PS, PB. r(P, Z) = r(Z, P) = ``pz`` and r(P, P) = ``pp`` (and their
    negatives for N); the diagonal's centre and the anti-diagonal are Z (forced by oddness and symmetry).
    The paper's Table 6 is pz = 1 (PS), pp = 2 (PB).

    Attributes:
        pz: 1 or 2; 0 would make r blind to e alone, and monotonicity needs pz > 0 for a critic that rewards
            reducing the error.
        pp: pz <= pp <= 2 (monotone in e_dot along e = P).
    """

    pz: int = 1
    pp: int = 2

    def __post_init__(self) -> None:
        for name in ("pz", "pp"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int):
                raise ValueError(f"OddRules.{name} must be an integer level (1 = PS, 2 = PB), got {value!r}")
        if not 1 <= self.pz <= 2:
            raise ValueError(f"OddRules.pz must be 1 (PS) or 2 (PB), got {self.pz!r}")
        if not self.pz <= self.pp <= 2:
            raise ValueError(f"OddRules.pp must be between pz = {self.pz} and 2 (monotone rules), got {self.pp!r}")

    def matrix(self) -> tuple[tuple[str, ...], ...]:
        """rules[j][k] for e in (N, Z, P), e_dot in (N, Z, P), as ``FuzzyCriticTable.rules``."""
        levels = ((-self.pp, -self.pz, 0), (-self.pz, 0, self.pz), (0, self.pz, self.pp))
        return tuple(tuple(_OUTPUT_TITLES[level + 2] for level in row) for row in levels)


@dataclass(frozen=True)
class CriticParameters:
    """Per-axis replacements of the paper's critic tables, as ``ACNFCCascade`` takes them.

    Attributes:
        critic: which critic the values are for (a fuzzy file does not tune a PD critic and vice versa).
        critic_tables: Tables 4-6 per axis (fuzzy only); missing axes keep the paper's.
        pd_gains: Table 3 per axis (PD only); missing axes keep the paper's.
        learning_rates: Table 7 per axis; missing axes keep the paper's.
        learning_options: ``CascadeOptions`` fields (``LEARNING_OPTIONS``) set on the cascade the critic flies
            in; empty: the cascade's own.
        point: the raw values of the search space the tables were built from (empty if hand-built).
        provenance: where the values come from (study, trial, budget, split, objective, code version, date),
            and ``training_horizon_s``, the longest training flight (s): a flight longer than that is refused
            when a learning-rate breakpoint lies after it (``acnfc.critic_file.check_duration``).
    """

    critic: Critic
    critic_tables: Mapping[Axis, FuzzyCriticTable] = field(default_factory=dict)
    pd_gains: Mapping[Axis, PDCriticGains] = field(default_factory=dict)
    learning_rates: Mapping[Axis, LearningRateSchedule] = field(default_factory=dict)
    learning_options: Mapping[str, float] = field(default_factory=dict)
    point: Mapping[str, float] = field(default_factory=dict)
    provenance: Mapping[str, object] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not isinstance(self.critic, Critic):
            raise ValueError(f"CriticParameters.critic must be Critic.FUZZY or Critic.PD, got {self.critic!r}")
        for name, kind in (("critic_tables", FuzzyCriticTable), ("pd_gains", PDCriticGains),
                           ("learning_rates", LearningRateSchedule)):
            mapping = getattr(self, name)
            for axis, value in mapping.items():
                if not isinstance(axis, Axis) or not isinstance(value, kind):
                    raise ValueError(f"CriticParameters.{name} maps an Axis to a {kind.__name__}, got "
                                     f"{axis!r}: {type(value).__name__}")
            object.__setattr__(self, name, MappingProxyType(dict(mapping)))
        if self.critic is Critic.PD and self.critic_tables:
            raise ValueError("CriticParameters: a PD critic has no fuzzy rule tables (critic_tables must be empty)")
        if self.critic is Critic.FUZZY and self.pd_gains:
            raise ValueError("CriticParameters: a fuzzy critic has no PD gains (pd_gains must be empty)")
        options = check_learning_options(self.learning_options, "CriticParameters.learning_options.")
        object.__setattr__(self, "learning_options", MappingProxyType(options))
        object.__setattr__(self, "point", MappingProxyType(dict(self.point)))
        object.__setattr__(self, "provenance", MappingProxyType(dict(self.provenance)))

    def options_for(self, cascade: Any) -> Any:
        """``cascade`` (a ``CascadeOptions``) with ``learning_options`` set.

        Raises:
            ValueError: where ``cascade`` has a switch off (at ``CascadeOptions()``'s value) that the file sets
                to something else: the tuned value belongs to a preset with that switch (``flight``).
        """
        defaults = type(cascade)()
        for name, value in self.learning_options.items():
            off = getattr(defaults, name)
            if getattr(cascade, name) == off and value != off:
                raise ValueError(f"it sets {name} = {value:g}, which the cascade preset has off; fly it with a "
                                 f"preset that has it (--variant flight)")
        return replace(cascade, **self.learning_options) if self.learning_options else cascade

    def cascade_arguments(self) -> dict:
        """The keyword arguments of ``ACNFCCascade`` that carry these values."""
        return {"critic_tables": self.critic_tables or None, "pd_gains": self.pd_gains or None,
                "learning_rates": self.learning_rates or None}


# ------------------------------------------------------------------------------------------ search space
@dataclass(frozen=True)
class Parameter:
    """One dimension of a search space: a float (log or linear) or an integer in [low, high].

    ``paper`` is the value that reproduces the paper's tables (the study's first, enqueued trial).
    """

    name: str
    low: float
    high: float
    paper: float
    log: bool = False
    integer: bool = False
    help: str = ""

    def __post_init__(self) -> None:
        if not (math.isfinite(self.low) and math.isfinite(self.high) and self.low < self.high):
            raise ValueError(f"parameter {self.name}: needs finite low < high, got [{self.low}, {self.high}]")
        if self.log and self.low <= 0.0:
            raise ValueError(f"parameter {self.name}: a log-scale range must be positive, got low = {self.low}")
        if not self.low <= self.paper <= self.high:
            raise ValueError(f"parameter {self.name}: the paper's value {self.paper} is outside [{self.low}, {self.high}]")


#: Groups of axes tuned as one (symmetric vehicle), each with the axis whose paper values the others follow.
GROUPS: Mapping[str, tuple[Axis, ...]] = MappingProxyType({
    "xy": (Axis.X, Axis.Y), "z": (Axis.Z,), "att": (Axis.PHI, Axis.THETA)})

_SCALE = 4.0  # centres and gains move within [1/4, 4] of the paper's
_RATE = 10.0  # learning rates within [1/10, 10] of Table 7's


#: The x/y breakpoints as the first studies searched them, in seconds whatever the training flights' length: a
#: point of this form (a committed study's, the paper files') still builds, but no space searches it any more,
#: since t2 = t1 + gap could lie after the training flights end (21.75 s on 20 s flights), its rate never flown.
LEGACY_BREAKPOINTS: tuple[Parameter, ...] = (
    Parameter("xy_break1_s", 0.5, 15.0, 10.0, help="t1, s (Table 7: 10 s)"),
    Parameter("xy_gap_s", 0.5, 15.0, 10.0, help="t2 - t1 > 0, s (Table 7: 10 s): breakpoints ordered"),
)
#: The x/y breakpoints as fractions of the whole training horizon T, as the equal-effort studies searched them
#: (``horizon_breakpoints``: t1 < t2 <= T). Every rate is flown in training, but the last one possibly only briefly
#: (from 17.2 s of 20 s flights in the PD study) before it acts for the rest of a longer flight; a point of this form
#: still builds (the committed studies' and tuned files'), but no space searches it any more.
HORIZON_BREAKPOINTS: tuple[Parameter, ...] = (
    Parameter("xy_break1_frac", 0.025, 0.75, 0.5,
              help="t1 / T, T the training horizon (Table 7: 10 s of 20 s flights)"),
    Parameter("xy_break2_frac", 0.025, 1.0, 1.0,
              help="(t2 - t1) / (T - t1): t1 < t2 <= T (Table 7: t2 = 20 s of 20 s flights)"),
)
#: The x/y breakpoints the spaces search (``breakpoints_within``): t2 within the first half of the training horizon
#: T, t1 a fraction of t2. The last rate (t >= t2), the one that acts for the rest of a flight longer than T, is
#: then flown for at least T / 2 of every training flight. The start point is Table 7's rates at t1 = T / 4,
#: t2 = T / 2 (5 s and 10 s of 20 s flights), not the paper's 10 s and 20 s: t2 = T is outside this space.
HALF_SPAN_BREAKPOINTS: tuple[Parameter, ...] = (
    Parameter("xy_break1_ratio", 0.05, 0.95, 0.5, help="t1 / t2: 0 < t1 < t2 (start: t1 = T/4; Table 7: 10 s of 20 s)"),
    Parameter("xy_break2_half", 0.05, 1.0, 1.0,
              help="t2 / (T/2), T the training horizon: t2 <= T/2, so the last x/y rate is flown for >= T/2 of "
                   "every training flight (start: t2 = T/2; Table 7's t2 = T is outside the space)"),
)
#: The forms a point may give its x/y breakpoints in, the searched one first (``_form``).
_BREAKPOINT_FORMS: tuple[tuple[Parameter, ...], ...] = (HALF_SPAN_BREAKPOINTS, HORIZON_BREAKPOINTS, LEGACY_BREAKPOINTS)
_BREAKPOINT_NAMES = tuple(p.name for p in HALF_SPAN_BREAKPOINTS)


def _schedule_parameters(group: str) -> list[Parameter]:
    if group == "xy":  # Table 7's x/y row: three rates switching at t1 and t2
        return [
            Parameter("xy_rate0", 1 / _RATE, _RATE, 1.0, log=True, help="x/y eta for t < t1, times Table 7's 0.1"),
            Parameter("xy_rate1", 1 / _RATE, _RATE, 1.0, log=True, help="x/y eta for t1 <= t < t2, times 0.25"),
            Parameter("xy_rate2", 1 / _RATE, _RATE, 1.0, log=True, help="x/y eta for t >= t2, times 1.0"),
            # Relative to the training horizon T (the longest training flight), so that 0 < t1 < t2 <= T / 2 by
            # construction, whatever the split's length: the rate that acts after T was flown for >= T / 2.
            *HALF_SPAN_BREAKPOINTS,
        ]
    return [Parameter(f"{group}_rate", 1 / _RATE, _RATE, 1.0, log=True, help=f"{group} eta, times Table 7's")]


def breakpoints_within(horizon_s: float, break1_ratio: float, break2_half: float) -> tuple[float, float]:
    """(t1, t2), s: the x/y breakpoints of Table 7's schedule in the searched space (``HALF_SPAN_BREAKPOINTS``).

    t2 = break2_half T / 2, clipped to T / 2 against rounding, and t1 = break1_ratio t2, so that
    0 < t1 < t2 <= T / 2 for every point of the space (0 < break1_ratio < 1, 0 < break2_half <= 1): the last
    segment, t >= t2, covers at least half of every training flight of length T.
    """
    horizon_s = _positive(horizon_s, "the training horizon (s)")
    t2 = min(0.5 * horizon_s, break2_half * (0.5 * horizon_s))
    return break1_ratio * t2, t2


def horizon_breakpoints(horizon_s: float, break1_frac: float, break2_frac: float) -> tuple[float, float]:
    """(t1, t2), s: the x/y breakpoints of a point in the earlier form (``HORIZON_BREAKPOINTS``), fractions of T.

    t1 = break1_frac T and t2 = t1 + break2_frac (T - t1), clipped to T against rounding, so that
    0 < t1 < t2 <= T (break1_frac < 1, break2_frac > 0).
    """
    horizon_s = _positive(horizon_s, "the training horizon (s)")
    t1 = break1_frac * horizon_s
    return t1, min(horizon_s, t1 + break2_frac * (horizon_s - t1))


def _fuzzy_space() -> tuple[Parameter, ...]:
    rows: list[Parameter] = []
    for group in GROUPS:
        for var, what in (("e", "e"), ("de", "e_dot")):
            rows += [
                Parameter(f"{group}_{var}_center", 1 / _SCALE, _SCALE, 1.0, log=True,
                          help=f"Table 4 {what} sigmoid centre c, times the paper's"),
                Parameter(f"{group}_{var}_width", MIN_WIDTH_RATIO, 2.0, 1.0,
                          help=f"Table 4 {what} Gaussian width / c (coverage needs >= {MIN_WIDTH_RATIO})"),
                Parameter(f"{group}_{var}_steep", 1.0, 12.0, 3.0, help=f"Table 4 {what} sigmoid slope times c"),
            ]
        rows += [
            Parameter(f"{group}_out_inner", 0.2, 0.9, 2 / 3, help="Table 5 PS centre / PB centre"),
            Parameter(f"{group}_out_width", 0.1, 0.6, 1 / 3, help="Table 5 Gaussian width / PB centre"),
            Parameter(f"{group}_out_steep", 3.0, 20.0, 9.0, help="Table 5 PB slope times its centre"),
            Parameter(f"{group}_rule_pz", 1, 2, 1, integer=True, help="Table 6 r(P, Z) = r(Z, P): 1 PS, 2 PB"),
            Parameter(f"{group}_rule_pp_step", 0, 1, 1, integer=True,
                      help="Table 6 r(P, P) = min(2, r(P, Z) + step): monotone"),
        ]
        rows += _schedule_parameters(group)
    return tuple(rows)


def _pd_space() -> tuple[Parameter, ...]:
    rows: list[Parameter] = []
    for group in GROUPS:
        rows += [
            Parameter(f"{group}_k1", 1 / _SCALE, _SCALE, 1.0, log=True, help="Table 3 k1, times the paper's"),
            Parameter(f"{group}_k2", 1 / _SCALE, _SCALE, 1.0, log=True, help="Table 3 k2, times the paper's"),
        ]
        rows += _schedule_parameters(group)
    return tuple(rows)


def _learning_space() -> tuple[Parameter, ...]:
    # "paper" here is the flight preset's hand value: the study flies that preset, so trial 0 (all paper
    # values) is the hand-tuned critic in it exactly.
    return (
        Parameter("dead_zone", 0.0, 4.0, 2.0, help="dead-zone half-width on r, standard deviations of r under "
                                                   "the noise floor (CascadeOptions.critic_dead_zone; flight: 2)"),
        Parameter("leakage", 0.0, 1.0, 0.2, help="leakage toward the seed, 1/s (CascadeOptions.leakage; "
                                                 "flight: 0.2)"),
    )


#: The fuzzy critic's search space (Tables 4-7), 40 dimensions.
FUZZY_SPACE: tuple[Parameter, ...] = _fuzzy_space()
#: The PD critic's search space (Tables 3 and 7), the same learning-rate dimensions, 13 in all.
PD_SPACE: tuple[Parameter, ...] = _pd_space()
#: The flight preset's dead-zone and leakage, added to either critic's space with ``learning=True``.
LEARNING_SPACE: tuple[Parameter, ...] = _learning_space()


#: The fuzzy critic's inputs' scaling factors and Table 7 alone, 13 dimensions as ``PD_SPACE``: the classic
#: first knobs of a Mamdani controller (each input's universe scaled, Table 4's shapes, Table 5 and Table 6
#: kept). Scaling an input's centre c scales its whole partition (width and slope are relative to c), so
#: the critic's slope near zero error, dr/de, goes as 1/c: what a PD critic's k1 and k2 are.
FUZZY_SCALING_SPACE: tuple[Parameter, ...] = tuple(
    p for p in FUZZY_SPACE if p.name.endswith("_center") or "_rate" in p.name or "_break" in p.name)


def _slope_space() -> tuple[Parameter, ...]:
    rows: list[Parameter] = []
    for group in GROUPS:
        rows += [
            Parameter(f"{group}_k1", 1 / _SCALE, _SCALE, 1.0, log=True,
                      help="fuzzy dr/de at zero error, times Table 3's k1 (the PD critic's k1 range)"),
            Parameter(f"{group}_k2", 1 / _SCALE, _SCALE, 1.0, log=True,
                      help="fuzzy dr/de_dot at zero error, times Table 3's k2 (the PD critic's k2 range)"),
            Parameter(f"{group}_out_scale", 1 / _SCALE, _SCALE, 1.0, log=True,
                      help="Table 5's outer centre (where r saturates), times the paper's; the slopes kept"),
        ]
        rows += _schedule_parameters(group)
    return tuple(rows)


#: The fuzzy critic's slopes at zero error on the PD critic's scale (multipliers of Table 3's k1, k2, the PD
#: space's range), where r saturates, and Table 7: 16 dimensions, the PD space's 13 and a saturation per group.
FUZZY_SLOPE_SPACE: tuple[Parameter, ...] = _slope_space()
#: ``FUZZY_SLOPE_SPACE`` with Table 5's saturation kept: the PD space's 13 dimensions exactly (names, ranges,
#: reference), so the two searches differ only in the critic they build.
FUZZY_GAIN_SPACE: tuple[Parameter, ...] = tuple(p for p in FUZZY_SLOPE_SPACE if not p.name.endswith("_out_scale"))

#: The spaces a study may search: ``full`` (Tables 4-7), ``scaling`` (the fuzzy critic's scaling factors) or
#: ``slopes`` (``FUZZY_SLOPE_SPACE``) or ``gains`` (``FUZZY_GAIN_SPACE``); for the PD critic all are ``PD_SPACE``:
#: its gains are its slopes.
SPACES = ("full", "scaling", "slopes", "gains")


def space_of(critic: Critic, learning: bool = False, space: str = "full") -> tuple[Parameter, ...]:
    """The search space of a critic (``space``: one of ``SPACES``), with ``LEARNING_SPACE`` when ``learning``."""
    if space not in SPACES:
        raise ValueError(f"unknown search space {space!r}; spaces: {', '.join(SPACES)}")
    if critic is Critic.FUZZY:
        base = {"full": FUZZY_SPACE, "scaling": FUZZY_SCALING_SPACE, "slopes": FUZZY_SLOPE_SPACE,
                "gains": FUZZY_GAIN_SPACE}[space]
    else:
        base = PD_SPACE
    return base + (LEARNING_SPACE if learning else ())


def paper_point(critic: Critic, learning: bool = False, space: str = "full") -> dict[str, float]:
    """The point of all paper values, the studies' start: the paper's tables in ``full`` and ``scaling`` (and
    the flight preset's learning values); in ``slopes`` and ``gains``, Tables 4-6's shapes with Table 3's slopes at
    zero error. In every space Table 7's rates, but the x/y breakpoints at T / 4 and T / 2 (``HALF_SPAN_BREAKPOINTS``),
    not Table 7's 10 s and 20 s of 20 s flights."""
    return {p.name: (int(p.paper) if p.integer else p.paper) for p in space_of(critic, learning, space)}


def _check_point(space: tuple[Parameter, ...], point: Mapping[str, float]) -> None:
    space = _in_form(space, point) + LEARNING_SPACE  # the learning rows are optional: absent, the cascade's own
    names = {p.name for p in space}
    unknown = sorted(set(point) - names)
    if unknown:
        raise ValueError(f"unknown critic parameter(s) {unknown}; the space has {sorted(names)}")
    for p in space:
        if p.name not in point:
            if p in LEARNING_SPACE:
                continue
            raise ValueError(f"critic parameter {p.name} is missing ({p.help})")
        value = point[p.name]
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise ValueError(f"critic parameter {p.name} must be a finite number, got {value!r}")
        if not p.low <= value <= p.high:
            raise ValueError(f"critic parameter {p.name} = {value!r} is outside [{p.low:g}, {p.high:g}] ({p.help})")
        if p.integer and value != int(value):
            raise ValueError(f"critic parameter {p.name} must be an integer, got {value!r}")


def _form(point: Mapping[str, float]) -> tuple[Parameter, ...]:
    """The breakpoint rows ``point`` gives its x/y breakpoints in: the searched form (``HALF_SPAN_BREAKPOINTS``)
    unless it names only an earlier form's rows (``HORIZON_BREAKPOINTS``, ``LEGACY_BREAKPOINTS``). A point that
    names rows of two forms is then refused for the other form's names (unknown parameters)."""
    for rows in _BREAKPOINT_FORMS:
        if any(p.name in point for p in rows):
            return rows
    return HALF_SPAN_BREAKPOINTS


def _in_form(space: tuple[Parameter, ...], point: Mapping[str, float]) -> tuple[Parameter, ...]:
    """``space`` with its breakpoint rows in the form ``point`` gives them (searched, fractions of T, or seconds)."""
    form = _form(point)
    if form is HALF_SPAN_BREAKPOINTS:
        return space
    rows: list[Parameter] = []
    for p in space:
        if p.name == _BREAKPOINT_NAMES[0]:
            rows += form
        elif p.name not in _BREAKPOINT_NAMES:
            rows.append(p)
    return tuple(rows)


def _horizon(point: Mapping[str, float], horizon_s: float | None,
             provenance: Mapping[str, object] | None) -> float | None:
    """The training horizon a point's breakpoints are relative to: ``horizon_s``, else the provenance's."""
    if horizon_s is None and provenance:
        horizon_s = provenance.get("training_horizon_s")  # type: ignore[assignment]
    form = _form(point)
    if horizon_s is None and form is not LEGACY_BREAKPOINTS and any(p.name in point for p in form):
        raise ValueError(f"critic parameters {' and '.join(p.name for p in form)} are relative to the training "
                         f"horizon: give horizon_s (the longest training flight, s)")
    return None if horizon_s is None else _positive(horizon_s, "the training horizon (s)")


def _xy_breakpoints(point: Mapping[str, float], horizon_s: float | None) -> tuple[float, float]:
    """(t1, t2), s, of ``point`` in whichever form it gives them (``_form``)."""
    form = _form(point)
    if form is LEGACY_BREAKPOINTS:
        t1 = float(point["xy_break1_s"])
        return t1, t1 + float(point["xy_gap_s"])
    assert horizon_s is not None  # _horizon refused the point otherwise
    within = breakpoints_within if form is HALF_SPAN_BREAKPOINTS else horizon_breakpoints
    return within(horizon_s, *(float(point[p.name]) for p in form))


def _schedules(point: Mapping[str, float], horizon_s: float | None) -> dict[Axis, LearningRateSchedule]:
    out: dict[Axis, LearningRateSchedule] = {}
    for group, axes in GROUPS.items():
        for axis in axes:
            paper = LEARNING_RATES[axis]
            if group == "xy":
                rates = tuple(r * float(point[f"xy_rate{i}"]) for i, r in enumerate(paper.rates))
                out[axis] = LearningRateSchedule(rates, _xy_breakpoints(point, horizon_s))
            else:
                out[axis] = LearningRateSchedule(tuple(r * float(point[f"{group}_rate"]) for r in paper.rates),
                                                 paper.breakpoints_s)
    return out


def _learning_options(point: Mapping[str, float]) -> dict[str, float]:
    return {option: float(point[name]) for option, name in LEARNING_OPTIONS.items() if name in point}


def critic_slopes(table: FuzzyCriticTable) -> tuple[float, float]:
    """(dr/de, dr/de_dot) of a fuzzy critic at (0, 0), by central differences (as docs/reproduction.md measures
    them), with the default Mamdani options (the covering output universe)."""
    from acnfc.critics import FuzzyCritic  # builds numba kernels: not at import (--help)

    critic = FuzzyCritic(table)
    he, hd = 1e-4 * table.inputs.error.sets[2].center, 1e-4 * table.inputs.error_rate.sets[2].center
    return ((critic(he, 0.0) - critic(-he, 0.0)) / (2 * he), (critic(0.0, hd) - critic(0.0, -hd)) / (2 * hd))


_PAPER_SLOPES: dict[Axis, tuple[float, float]] = {}


def _slope_tables(point: Mapping[str, float]) -> dict[Axis, FuzzyCriticTable]:
    """Tables 4-6's shapes per axis, the input centres set so that r's slopes at (0, 0) are the point's.

    Exact scalings, no search: with every input set relative to its centre c, r(e; c) = r(e / c; 1), so dr/de
    goes as 1 / c; with every output set (and the covering universe) relative to the outer centre a, r goes as a.
    """
    tables: dict[Axis, FuzzyCriticTable] = {}
    for group, axes in GROUPS.items():
        scale = float(point.get(f"{group}_out_scale", 1.0))
        for axis in axes:
            paper_inputs = CRITIC_INPUTS[axis]
            if axis not in _PAPER_SLOPES:  # the paper's tables' slopes, computed once per process
                paper = FuzzyCriticTable(paper_inputs, CRITIC_OUTPUTS[axis], CRITIC_RULES)
                _PAPER_SLOPES[axis] = critic_slopes(paper)
            partitions = []
            for var, what, paper_partition, paper_slope, gain in (
                    ("k1", "e", paper_inputs.error, _PAPER_SLOPES[axis][0], PD_CRITIC_GAINS[axis].k1),
                    ("k2", "e_dot", paper_inputs.error_rate, _PAPER_SLOPES[axis][1], PD_CRITIC_GAINS[axis].k2)):
                base = SymmetricInput.of(paper_partition)
                target = gain * float(point[f"{group}_{var}"])
                shape = replace(base, center=base.center * paper_slope * scale / target)
                partitions.append(shape.partition(f"tuned {axis.value} critic, input {what}"))
            output = SymmetricOutput(CRITIC_OUTPUTS[axis].sets[-1].center * scale)
            tables[axis] = FuzzyCriticTable(
                inputs=InputPartitions(*partitions), output=output.partition(f"tuned {axis.value} critic, output r"),
                rules=CRITIC_RULES, rules_source=f"tuned {axis.value} critic rules")
    return tables


def build_fuzzy(point: Mapping[str, float], provenance: Mapping[str, object] | None = None, *,
                horizon_s: float | None = None) -> CriticParameters:
    """The fuzzy critics of one point of ``FUZZY_SPACE``, of ``FUZZY_SCALING_SPACE`` (whose absent shape
    parameters are the paper's), of ``FUZZY_SLOPE_SPACE`` or of ``FUZZY_GAIN_SPACE``, either with or without
    ``LEARNING_SPACE``'s dimensions.

    ``horizon_s`` is the training horizon T (the longest training flight, s) the x/y breakpoints are relative
    to (``breakpoints_within``; ``horizon_breakpoints`` for a point of the earlier fractions form); None: the
    provenance's ``training_horizon_s``. A point with the breakpoints in seconds (``LEGACY_BREAKPOINTS``) needs none.

    Raises:
        ValueError: for a missing, unknown or out-of-range parameter (naming it), or breakpoints relative to no horizon.
    """
    horizon = _horizon(point, horizon_s, provenance)
    given = set(point) - {p.name for p in LEARNING_SPACE}

    def names(space: tuple[Parameter, ...]) -> set[str]:
        return {p.name for p in _in_form(space, point)}

    if given in (names(FUZZY_SLOPE_SPACE), names(FUZZY_GAIN_SPACE)):
        _check_point(FUZZY_SLOPE_SPACE if "xy_out_scale" in given else FUZZY_GAIN_SPACE, point)
        return CriticParameters(Critic.FUZZY, critic_tables=_slope_tables(point),
                                learning_rates=_schedules(point, horizon), learning_options=_learning_options(point),
                                point=dict(point), provenance=dict(provenance or {}))
    if given == names(FUZZY_SCALING_SPACE):  # a point of the scaling space: Tables 4-6's shapes kept
        shapes = {name: value for name, value in paper_point(Critic.FUZZY).items() if name not in _BREAKPOINT_NAMES}
        point = {**shapes, **point}
    _check_point(FUZZY_SPACE, point)
    tables: dict[Axis, FuzzyCriticTable] = {}
    for group, axes in GROUPS.items():
        pz = int(point[f"{group}_rule_pz"])
        rules = OddRules(pz, min(2, pz + int(point[f"{group}_rule_pp_step"]))).matrix()
        for axis in axes:
            paper_inputs = CRITIC_INPUTS[axis]
            partitions = []
            for var, paper_partition in (("e", paper_inputs.error), ("de", paper_inputs.error_rate)):
                base = SymmetricInput.of(paper_partition)
                shape = SymmetricInput(base.center * float(point[f"{group}_{var}_center"]),
                                       float(point[f"{group}_{var}_width"]), float(point[f"{group}_{var}_steep"]))
                what = "e" if var == "e" else "e_dot"
                partitions.append(shape.partition(f"tuned {axis.value} critic, input {what}"))
            output = SymmetricOutput(CRITIC_OUTPUTS[axis].sets[-1].center, float(point[f"{group}_out_inner"]),
                                     float(point[f"{group}_out_width"]), float(point[f"{group}_out_steep"]))
            tables[axis] = FuzzyCriticTable(
                inputs=InputPartitions(*partitions),
                output=output.partition(f"tuned {axis.value} critic, output r"),
                rules=rules, rules_source=f"tuned {axis.value} critic rules")
    return CriticParameters(Critic.FUZZY, critic_tables=tables, learning_rates=_schedules(point, horizon),
                            learning_options=_learning_options(point), point=dict(point),
                            provenance=dict(provenance or {}))


def build_pd(point: Mapping[str, float], provenance: Mapping[str, object] | None = None, *,
             horizon_s: float | None = None) -> CriticParameters:
    """The PD critics of one point of ``PD_SPACE`` (``horizon_s`` as ``build_fuzzy``'s).

    Raises:
        ValueError: for a missing, unknown or out-of-range parameter (naming it), or breakpoints relative to no horizon.
    """
    horizon = _horizon(point, horizon_s, provenance)
    _check_point(PD_SPACE, point)
    gains = {axis: PDCriticGains(PD_CRITIC_GAINS[axis].k1 * float(point[f"{group}_k1"]),
                                 PD_CRITIC_GAINS[axis].k2 * float(point[f"{group}_k2"]))
             for group, axes in GROUPS.items() for axis in axes}
    return CriticParameters(Critic.PD, pd_gains=gains, learning_rates=_schedules(point, horizon),
                            learning_options=_learning_options(point), point=dict(point),
                            provenance=dict(provenance or {}))


def build(critic: Critic, point: Mapping[str, float], provenance: Mapping[str, object] | None = None, *,
          horizon_s: float | None = None) -> CriticParameters:
    """``build_fuzzy`` or ``build_pd``."""
    return (build_fuzzy if critic is Critic.FUZZY else build_pd)(point, provenance, horizon_s=horizon_s)


# The paper's Table 6 must be what OddRules() gives, and every paper table of a tuned group must have the
# symmetric shape; checked once at import so that the "all ones is the paper" claim cannot drift.
assert OddRules().matrix() == CRITIC_RULES
