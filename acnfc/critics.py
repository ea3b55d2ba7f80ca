"""Critics: the reinforcement signal r(e, e_dot) that drives learning (section 2.2, Eq. 13).

A PD critic r = k1 e + k2 e_dot (Table 3) and a Mamdani fuzzy critic (Tables 4-6). The paper
does not state the Mamdani operators or the output universe; `MamdaniOptions` makes each a
parameter, with the textbook choice as default (min AND, min implication, max aggregation,
centroid over a symmetric sampled universe wide enough to hold the outer sigmoid sets).

Each critic has `__call__(e, e_dot) -> float` (the fast path the controller uses) and
`evaluate(e, e_dot) -> array` (a plain vectorised numpy reference, used for figures and tests).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import Enum
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from acnfc.membership import FuzzyPartition, InputPartitions, MFKind
from models.validation import check_enum_fields

FloatArray = NDArray[np.float64]


class Critic(Enum):
    """Which critic generates the reinforcement signal."""

    PD = "pd"  # r = k1 e + k2 e_dot, Table 3
    FUZZY = "fuzzy"  # Mamdani, Tables 4-6


class FuzzyAnd(Enum):
    """The t-norm combining the two antecedents of a critic rule."""

    MIN = "min"  # textbook Mamdani (default)
    PRODUCT = "product"


class Implication(Enum):
    """How a rule's strength shapes its output set."""

    MIN = "min"  # clip the output set at the strength (textbook Mamdani, default)
    PRODUCT = "product"  # scale the output set by the strength (Larsen)


class Aggregation(Enum):
    """How the implied output sets of the rules combine into one set."""

    MAX = "max"  # textbook Mamdani (default)
    BOUNDED_SUM = "bounded_sum"  # min(1, sum): an s-norm, the result stays a fuzzy set
    SUM = "sum"  # plain sum, not clipped: overlapping rules reinforce each other


class Defuzzification(Enum):
    """How the aggregated output set becomes one number r."""

    CENTROID = "centroid"
    """sum_y q y A(y) / sum_y q A(y) with trapezoid weights q (1/2 at the universe ends): the
    continuous centroid over [-H, H], accurate to second order in the sample spacing (default)."""
    CENTROID_SAMPLE_SUM = "centroid_sample_sum"
    """sum_y y A(y) / sum_y A(y), every sample weighted alike, as MATLAB's defuzz does. The open
    outer sets are still on at +-H, so this differs from the continuous centroid to first order
    (0.4 % at 401 samples, Table 5, x)."""


def _finite(value: float, name: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ValueError(f"{name} must be a finite number, got {value!r}")
    return float(value)


@dataclass(frozen=True)
class PDCriticGains:
    """Gains of a PD critic r = k1 e + k2 e_dot: one row of Table 3."""

    k1: float  # per unit of e
    k2: float  # per unit of e_dot

    def __post_init__(self) -> None:
        object.__setattr__(self, "k1", _finite(self.k1, "PD critic gain k1"))
        object.__setattr__(self, "k2", _finite(self.k2, "PD critic gain k2"))


@dataclass(frozen=True)
class PDCritic:
    """The PD critic, r = k1 e + k2 e_dot (section 2.2, Table 3)."""

    gains: PDCriticGains

    def __call__(self, e: float, e_dot: float) -> float:
        """r at one point."""
        _check_inputs(e, e_dot)
        return self.gains.k1 * e + self.gains.k2 * e_dot

    def evaluate(self, e: ArrayLike, e_dot: ArrayLike) -> FloatArray:
        """r over broadcast arrays of e and e_dot, shape of the broadcast."""
        return self.gains.k1 * np.asarray(e, dtype=np.float64) + self.gains.k2 * np.asarray(
            e_dot, dtype=np.float64
        )


@dataclass(frozen=True)
class OutputUniverse:
    """The sampled universe of the critic output r, symmetric about 0.

    Samples are 0 and +-half_width * k / n_half, k = 1..n_half, with n_half = (samples - 1) / 2;
    the negative samples are exact negatives of the positive ones, so a symmetric rule base gives
    r(0, 0) = 0 exactly.

    Attributes:
        half_width: the universe is [-half_width, half_width], in units of r.
        samples: number of samples, odd, >= 3.
    """

    half_width: float = field(default=0.75, metadata={"unit": "unit of r", "help": "the universe is [-H, H]"})
    samples: int = field(default=401, metadata={"unit": "", "help": "number of samples, odd, >= 3"})

    def __post_init__(self) -> None:
        width = _finite(self.half_width, "output universe half_width")
        if width <= 0.0:
            raise ValueError(f"output universe half_width must be > 0, got {width!r}")
        if (
            isinstance(self.samples, bool)
            or not isinstance(self.samples, (int, np.integer))
            or self.samples < 3
            or self.samples % 2 == 0
        ):
            raise ValueError(
                f"output universe samples must be an odd integer >= 3 (0 plus mirrored pairs), "
                f"got {self.samples!r}"
            )
        object.__setattr__(self, "half_width", width)
        object.__setattr__(self, "samples", int(self.samples))

    @classmethod
    def covering(cls, output: FuzzyPartition, samples: int = 401) -> "OutputUniverse":
        """The default universe for an output partition: wide enough to hold every set.

        half_width = max over sets of |c| + 6/|sigma| for a sigmoid (where it reaches 0.9975) and
        |c| + 3 sigma for a Gaussian (where it has fallen to 0.011). For Table 5 both give 0.75
        (x, y, z, phi, theta) and 0.1 + 6/90 = 1/6 (psi).
        """
        reach = [
            abs(mf.center) + (6.0 / abs(mf.sigma) if mf.kind is MFKind.SIGMOID else 3.0 * mf.sigma)
            for mf in output.sets
        ]
        return cls(max(reach), samples)

    def positive_samples(self) -> FloatArray:
        """The samples y_k > 0, (n_half,), increasing."""
        n_half = (self.samples - 1) // 2
        return self.half_width * (np.arange(1, n_half + 1, dtype=np.float64) / n_half)

    def grid(self) -> FloatArray:
        """All samples, (samples,), increasing, symmetric about the middle one, 0."""
        pos = self.positive_samples()
        return np.concatenate([-pos[::-1], [0.0], pos])


@dataclass(frozen=True)
class MamdaniOptions:
    """The inference choices of a Mamdani critic that the paper leaves open.

    Attributes:
        and_operator: t-norm of the two antecedents.
        implication: clipping (min) or scaling (product) of the output sets.
        aggregation: max, bounded sum or sum of the implied sets.
        defuzzification: centroid with trapezoid weights, or the plain sample sum.
        universe: sampled output universe for the centroid; None for
            `OutputUniverse.covering(output)` with 401 samples.
    """

    and_operator: FuzzyAnd = field(default=FuzzyAnd.MIN, metadata={"help": "t-norm of a rule's two antecedents"})
    implication: Implication = field(default=Implication.MIN, metadata={
        "help": "how a rule's strength shapes its output set: clip (min) or scale (product)"})
    aggregation: Aggregation = field(default=Aggregation.MAX, metadata={
        "help": "how the implied output sets combine"})
    defuzzification: Defuzzification = field(default=Defuzzification.CENTROID, metadata={
        "help": "centroid with trapezoid weights, or the plain sample sum"})
    universe: OutputUniverse | None = field(default=None, metadata={
        "help": "sampled output universe of the centroid; none: wide enough for every output set, 401 samples"})

    def __post_init__(self) -> None:
        check_enum_fields(self)
        if self.universe is not None and not isinstance(self.universe, OutputUniverse):
            raise ValueError("MamdaniOptions.universe must be an OutputUniverse or None")


@dataclass(frozen=True)
class FuzzyCriticTable:
    """The rule base of one Mamdani critic: input sets (Table 4), output sets (Table 5), rules (Table 6).

    Attributes:
        inputs: partitions of e and e_dot.
        output: partition of r.
        rules: output-set title for each pair of input sets; rules[j][k] is the consequent of
            "e is error set j and e_dot is error-rate set k", shape (n_error, n_rate).
        rules_source: name of the rule table in error messages.
    """

    inputs: InputPartitions
    output: FuzzyPartition
    rules: tuple[tuple[str, ...], ...]
    rules_source: str = "rule table"

    def __post_init__(self) -> None:
        if not isinstance(self.inputs, InputPartitions):
            raise ValueError(f"{self.rules_source}: inputs must be an InputPartitions")
        if not isinstance(self.output, FuzzyPartition):
            raise ValueError(f"{self.rules_source}: output must be a FuzzyPartition")
        error_titles = self.inputs.error.titles
        rate_titles = self.inputs.error_rate.titles
        rows = tuple(tuple(row) for row in self.rules)
        if len(rows) != len(error_titles):
            raise ValueError(
                f"{self.rules_source}: has {len(rows)} rows but {self.inputs.error.source} has "
                f"{len(error_titles)} error sets {error_titles}; give one row per error set"
            )
        for j, row in enumerate(rows):
            if len(row) != len(rate_titles):
                raise ValueError(
                    f"{self.rules_source}, row {j} (e is {error_titles[j]}): has {len(row)} "
                    f"entries but {self.inputs.error_rate.source} has {len(rate_titles)} "
                    f"error-rate sets {rate_titles}"
                )
            for k, title in enumerate(row):
                if title not in self.output.titles:
                    raise ValueError(
                        f"{self.rules_source}, entry (e is {error_titles[j]}, e_dot is "
                        f"{rate_titles[k]}): output set {title!r} is not in "
                        f"{self.output.source} {self.output.titles}"
                    )
        object.__setattr__(self, "rules", rows)

    @property
    def n_rules(self) -> int:
        """n_error * n_rate."""
        return len(self.inputs.error) * len(self.inputs.error_rate)

    @property
    def rule_outputs(self) -> tuple[int, ...]:
        """Output-set index of each rule, (n_rules,), error-major (rule j * n_rate + k)."""
        titles = self.output.titles
        return tuple(titles.index(title) for row in self.rules for title in row)


def _kernel_codes(options: MamdaniOptions) -> tuple[int, int, int, int]:
    """The kernel's integer codes of the AND, implication, aggregation and centroid choices."""
    from acnfc.kernels import fastpath as _fastpath  # here, not at the top: _fastpath starts numba, which --help must not wait for

    return (
        {FuzzyAnd.MIN: _fastpath.AND_MIN, FuzzyAnd.PRODUCT: _fastpath.AND_PRODUCT}[options.and_operator],
        {Implication.MIN: _fastpath.IMPLICATION_MIN,
         Implication.PRODUCT: _fastpath.IMPLICATION_PRODUCT}[options.implication],
        {Aggregation.MAX: _fastpath.AGGREGATION_MAX, Aggregation.BOUNDED_SUM: _fastpath.AGGREGATION_BOUNDED_SUM,
         Aggregation.SUM: _fastpath.AGGREGATION_SUM}[options.aggregation],
        {Defuzzification.CENTROID: _fastpath.CENTROID_TRAPEZOID,
         Defuzzification.CENTROID_SAMPLE_SUM: _fastpath.CENTROID_SAMPLE_SUM}[options.defuzzification],
    )


@dataclass(frozen=True)
class FuzzyCritic:
    """A Mamdani fuzzy critic r(e, e_dot) (section 2.2, Tables 4-6).

    Rules "if e is A_j and e_dot is B_k then r is C_jk" fire with strength AND(mu_Aj(e),
    mu_Bk(e_dot)); each shapes its output set by the implication; the shaped sets are aggregated
    and r is the centroid of the aggregate over the sampled universe:
        r = sum_y q y A(y) / sum_y q A(y),
    q the trapezoid weights (default) or 1 (`Defuzzification.CENTROID_SAMPLE_SUM`).

    Attributes:
        table: the rule base.
        options: the inference choices (defaults: min, min, max, covering universe).
        universe: the universe actually used (`options.universe` or the covering default).
    """

    table: FuzzyCriticTable
    options: MamdaniOptions = MamdaniOptions()
    universe: OutputUniverse = field(init=False)
    _params: Any = field(init=False, repr=False, compare=False)
    _layout: Any = field(init=False, repr=False, compare=False)
    _scratch_size: int = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not isinstance(self.table, FuzzyCriticTable):
            raise ValueError("FuzzyCritic.table must be a FuzzyCriticTable")
        if not isinstance(self.options, MamdaniOptions):
            raise ValueError("FuzzyCritic.options must be a MamdaniOptions")
        from acnfc.kernels import fastpath as _fastpath  # numba starts when the first critic is built, not on import (--help)

        universe = self.options.universe or OutputUniverse.covering(self.table.output)
        object.__setattr__(self, "universe", universe)
        output = self.table.output
        y_pos = universe.positive_samples()
        out_zero = output.memberships(0.0)  # (n_out,)
        out_pos = output.memberships(y_pos).T  # (n_half, n_out): sample-major for the kernel
        out_neg = output.memberships(-y_pos).T
        inputs = self.table.inputs
        params = np.concatenate(
            [
                _fastpath.encode_partition(inputs.error),
                _fastpath.encode_partition(inputs.error_rate),
                y_pos,
                out_zero,
                out_pos.ravel(),
                out_neg.ravel(),
            ]
        )
        layout = [
            len(inputs.error),
            len(inputs.error_rate),
            len(output),
            y_pos.size,
            *_kernel_codes(self.options),
            *self.table.rule_outputs,
        ]
        params_buffer = _fastpath.buffer(params)
        layout_buffer = _fastpath.buffer(layout, integer=True)
        if isinstance(params_buffer, np.ndarray):
            params_buffer.flags.writeable = False
            layout_buffer.flags.writeable = False
        object.__setattr__(self, "_params", params_buffer)
        object.__setattr__(self, "_layout", layout_buffer)
        object.__setattr__(
            self,
            "_scratch_size",
            len(inputs.error) + len(inputs.error_rate) + self.table.n_rules + len(output),
        )

    def kernel_arguments(self) -> tuple[Any, Any, Any]:
        """(params, layout, scratch) for `_fastpath.fuzzy_critic_signal`; scratch is new each call."""
        from acnfc.kernels import fastpath as _fastpath  # loaded already: __post_init__ imported it

        return self._params, self._layout, _fastpath.buffer(np.zeros(self._scratch_size))

    def __call__(self, e: float, e_dot: float) -> float:
        """r at one point (fast path).

        Raises:
            ValueError: for non-finite inputs, or if no rule fires (the input partitions do
                not cover the point).
        """
        from acnfc.kernels import fastpath as _fastpath  # loaded already: __post_init__ imported it

        _check_inputs(e, e_dot)
        r = _fastpath.fuzzy_critic_signal(float(e), float(e_dot), *self.kernel_arguments())
        if r != r:
            raise self.no_rule_fires(e, e_dot)
        return r

    def no_rule_fires(self, e: float, e_dot: float) -> ValueError:
        """The error raised when the aggregate output set is empty at (e, e_dot)."""
        return ValueError(
            f"fuzzy critic ({self.table.rules_source}): no rule fires at e={e!r}, e_dot={e_dot!r} "
            f"(all memberships are 0 there); widen {self.table.inputs.error.source} or "
            f"{self.table.inputs.error_rate.source}"
        )

    def evaluate(self, e: ArrayLike, e_dot: ArrayLike) -> FloatArray:
        """r over broadcast arrays of e and e_dot: the plain numpy reference of the fast path.

        Literal textbook Mamdani: every rule's implied set on the whole sampled universe,
        aggregated, then sum(q y A) / sum(q A). Memory is n_rules * size * samples floats.

        Args:
            e, e_dot: inputs, broadcastable to a common shape S.

        Returns:
            r, shape S.

        Raises:
            ValueError: if an input is not finite, or no rule fires at some input.
        """
        e_arr, e_dot_arr = np.broadcast_arrays(
            np.asarray(e, dtype=np.float64), np.asarray(e_dot, dtype=np.float64)
        )
        if not (np.all(np.isfinite(e_arr)) and np.all(np.isfinite(e_dot_arr))):
            raise ValueError("critic inputs e and e_dot must be finite")
        inputs = self.table.inputs
        mu_error = inputs.error.memberships(e_arr)  # (n_error, *S)
        mu_rate = inputs.error_rate.memberships(e_dot_arr)  # (n_rate, *S)
        if self.options.and_operator is FuzzyAnd.MIN:
            strengths = np.minimum(mu_error[:, None], mu_rate[None, :])
        else:
            strengths = mu_error[:, None] * mu_rate[None, :]
        strengths = strengths.reshape((self.table.n_rules,) + e_arr.shape)  # (n_rules, *S)
        y = self.universe.grid()  # (samples,)
        out = self.table.output.memberships(y)[list(self.table.rule_outputs)]  # (n_rules, samples)
        out = out.reshape((self.table.n_rules,) + (1,) * e_arr.ndim + (y.size,))
        level = strengths[..., None]  # (n_rules, *S, 1)
        if self.options.implication is Implication.MIN:
            implied = np.minimum(level, out)
        else:
            implied = level * out  # (n_rules, *S, samples)
        if self.options.aggregation is Aggregation.MAX:
            aggregate = implied.max(axis=0)
        elif self.options.aggregation is Aggregation.BOUNDED_SUM:
            aggregate = np.minimum(1.0, implied.sum(axis=0))
        else:
            aggregate = implied.sum(axis=0)  # (*S, samples)
        weights = np.ones_like(y)
        if self.options.defuzzification is Defuzzification.CENTROID:
            weights[0] = weights[-1] = 0.5
        den = aggregate @ weights
        if np.any(den <= 0.0):
            raise ValueError(
                f"fuzzy critic ({self.table.rules_source}): no rule fires at some input; widen "
                f"the input partitions"
            )
        centroid: FloatArray = (aggregate @ (weights * y)) / den
        return centroid


def _check_inputs(e: float, e_dot: float) -> None:
    if not (math.isfinite(e) and math.isfinite(e_dot)):
        raise ValueError(f"critic inputs must be finite, got e={e!r}, e_dot={e_dot!r}")
