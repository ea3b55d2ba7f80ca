"""Critics: PD (Table 3) and Mamdani fuzzy (Tables 4-6) with their open choices."""

import itertools
import math
import re
from fractions import Fraction

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from acnfc import (
    FUZZY_CRITIC_TABLES,
    PD_CRITIC_GAINS,
    Aggregation,
    Axis,
    Defuzzification,
    FuzzyAnd,
    FuzzyCritic,
    Implication,
    MamdaniOptions,
    MFKind,
    OutputUniverse,
    PDCritic,
)
from acnfc.critics import FuzzyCriticTable, PDCriticGains
from acnfc.membership import FuzzyPartition, InputPartitions

AXES = list(Axis)
# 401 trapezoid samples against 40001: measured 5.2e-6 * half-width at worst over a 17 x 17 grid
# of inputs spanning +-4 input units (the plain sample sum is 1.9e-3 off: first order).
DENSE_TOLERANCE = 2e-5
CRITICS = {axis: FuzzyCritic(FUZZY_CRITIC_TABLES[axis]) for axis in AXES}


def input_scale(axis: Axis) -> tuple[float, float]:
    """The centre of the P sets of e and e_dot (Table 4): a natural unit for each input."""
    inputs = FUZZY_CRITIC_TABLES[axis].inputs
    return inputs.error.sets[-1].center, inputs.error_rate.sets[-1].center


def test_pd_critic_is_k1_e_plus_k2_e_dot() -> None:
    critic = PDCritic(PD_CRITIC_GAINS[Axis.Z])
    assert critic(0.2, -0.5) == 1.0 * 0.2 + 0.3 * -0.5
    np.testing.assert_allclose(critic.evaluate([0.2, 1.0], [-0.5, 0.0]), [0.05, 1.0])


def test_default_universe_holds_the_outer_sigmoid_sets() -> None:
    # Outer centre + 6/|sigma|, where the sigmoid is at 0.9975.
    assert CRITICS[Axis.X].universe == OutputUniverse(0.75, 401)
    assert CRITICS[Axis.PSI].universe.half_width == pytest.approx(0.1 + 6 / 90, rel=1e-15)
    grid = CRITICS[Axis.X].universe.grid()
    np.testing.assert_array_equal(grid, -grid[::-1])  # exact mirror: r(0, 0) = 0 exactly
    assert grid[200] == 0.0 and grid.size == 401


@pytest.mark.parametrize("axis", AXES)
def test_fuzzy_critic_is_zero_at_the_origin_exactly(axis: Axis) -> None:
    assert CRITICS[axis](0.0, 0.0) == 0.0


@settings(max_examples=100, deadline=None)
@given(
    axis=st.sampled_from(AXES),
    a=st.floats(-4.0, 4.0, allow_nan=False),
    b=st.floats(-4.0, 4.0, allow_nan=False),
)
def test_fuzzy_critic_is_odd_exactly(axis: Axis, a: float, b: float) -> None:
    s_e, s_d = input_scale(axis)
    e, e_dot = a * s_e, b * s_d
    # Exact: mirrored inputs give exactly mirrored memberships and levels, and the centroid is
    # summed over mirrored sample pairs.
    assert CRITICS[axis](-e, -e_dot) == -CRITICS[axis](e, e_dot)


@pytest.mark.parametrize("axis", AXES)
def test_fuzzy_critic_is_monotone_along_the_axes_and_bounded(axis: Axis) -> None:
    critic = CRITICS[axis]
    s_e, s_d = input_scale(axis)
    u = np.linspace(-6.0, 6.0, 481)
    along_e = np.array([critic(v * s_e, 0.0) for v in u])
    along_e_dot = np.array([critic(0.0, v * s_d) for v in u])
    for values in (along_e, along_e_dot):
        assert np.all(np.diff(values) >= 0.0)
        assert values[-1] > 0.1 * critic.universe.half_width  # not flat
    corners = [critic(a * s_e, b * s_d) for a, b in itertools.product([-50, -3, 3, 50], repeat=2)]
    assert max(abs(r) for r in corners) <= critic.universe.half_width


def closed_form_membership(kind: MFKind, c: float, sigma: float, x: np.ndarray) -> np.ndarray:
    if kind is MFKind.SIGMOID:
        return 1.0 / (1.0 + np.exp(np.clip(-sigma * (x - c), -700, 700)))  # Eq. 11
    return np.exp(-((x - c) ** 2) / (2 * sigma**2))  # Eq. 12


def dense_grid_mamdani(axis: Axis, e: float, e_dot: float, half_width: float, samples: int, rule: str = "trapezoid") -> float:
    """Textbook min / min / max Mamdani with a centroid over `samples` points, from scratch.

    rule "trapezoid": numpy's trapezoid quadrature of the centroid integrals; "sum": plain sums.
    """
    table = FUZZY_CRITIC_TABLES[axis]
    mu_e = [closed_form_membership(m.kind, m.center, m.sigma, np.array(e)) for m in table.inputs.error.sets]
    mu_d = [closed_form_membership(m.kind, m.center, m.sigma, np.array(e_dot)) for m in table.inputs.error_rate.sets]
    y = np.linspace(-half_width, half_width, samples)
    aggregate = np.zeros_like(y)
    by_title = {m.title: m for m in table.output.sets}
    for j, row in enumerate(table.rules):
        for k, title in enumerate(row):
            strength = min(float(mu_e[j]), float(mu_d[k]))
            m = by_title[title]
            aggregate = np.maximum(aggregate, np.minimum(strength, closed_form_membership(m.kind, m.center, m.sigma, y)))
    if rule == "trapezoid":
        return float(np.trapezoid(y * aggregate, y) / np.trapezoid(aggregate, y))
    return float(np.sum(y * aggregate) / np.sum(aggregate))


@pytest.mark.parametrize("axis", AXES)
def test_centroid_matches_an_independent_dense_grid_computation(axis: Axis) -> None:
    critic = CRITICS[axis]
    width = critic.universe.half_width
    s_e, s_d = input_scale(axis)
    sample_sum = FuzzyCritic(FUZZY_CRITIC_TABLES[axis], MamdaniOptions(defuzzification=Defuzzification.CENTROID_SAMPLE_SUM))
    points = [(0.3, 0.0), (0.0, -0.7), (1.0, 1.0), (-2.0, 0.5), (0.6, -1.4), (5.0, 5.0)]
    for a, b in points:
        e, e_dot = a * s_e, b * s_d
        r = critic(e, e_dot)
        # Same 401 samples: only rounding separates the two (folded vs plain sums).
        assert r == pytest.approx(dense_grid_mamdani(axis, e, e_dot, width, 401), rel=1e-12, abs=1e-15)
        assert sample_sum(e, e_dot) == pytest.approx(dense_grid_mamdani(axis, e, e_dot, width, 401, "sum"), rel=1e-12, abs=1e-15)
        # 100x denser: the 401-sample trapezoid centroid is within TOL of the limit.
        assert r == pytest.approx(dense_grid_mamdani(axis, e, e_dot, width, 40001), abs=DENSE_TOLERANCE * width)


def all_options() -> list[MamdaniOptions]:
    return [
        MamdaniOptions(and_operator=a, implication=i, aggregation=g, defuzzification=d)
        for a, i, g, d in itertools.product(FuzzyAnd, Implication, Aggregation, Defuzzification)
    ]


@pytest.mark.parametrize("options", all_options(), ids=lambda o: f"{o.and_operator.name}-{o.implication.name}-{o.aggregation.name}-{o.defuzzification.name}")
def test_fast_path_matches_the_plain_reference_for_every_option(options: MamdaniOptions) -> None:
    """Kernel (folded sums, levels per set) against the literal numpy evaluation.

    Tolerance 1e-12 relative: the two sum in different orders.
    """
    rng = np.random.default_rng(5)
    for axis in (Axis.X, Axis.PSI):
        critic = FuzzyCritic(FUZZY_CRITIC_TABLES[axis], options)
        s_e, s_d = input_scale(axis)
        e = rng.normal(scale=2 * s_e, size=12)
        e_dot = rng.normal(scale=2 * s_d, size=12)
        reference = critic.evaluate(e, e_dot)
        fast = np.array([critic(a, b) for a, b in zip(e, e_dot)])
        np.testing.assert_allclose(fast, reference, rtol=1e-12, atol=1e-15 * critic.universe.half_width)
        assert critic(0.0, 0.0) == 0.0
        assert [critic(-a, -b) for a, b in zip(e, e_dot)] == [-r for r in fast]  # exactly odd


def test_product_and_sum_options_change_r() -> None:
    default = CRITICS[Axis.X](0.4, 0.3)
    for options in all_options()[1:]:
        assert FuzzyCritic(FUZZY_CRITIC_TABLES[Axis.X], options)(0.4, 0.3) != default


def test_wider_universe_gives_larger_saturated_signal() -> None:
    narrow = FuzzyCritic(FUZZY_CRITIC_TABLES[Axis.Z], MamdaniOptions(universe=OutputUniverse(0.6)))
    wide = FuzzyCritic(FUZZY_CRITIC_TABLES[Axis.Z], MamdaniOptions(universe=OutputUniverse(1.5)))
    assert narrow(10.0, 10.0) < CRITICS[Axis.Z](10.0, 10.0) < wide(10.0, 10.0)


def test_non_finite_inputs_are_refused() -> None:
    for bad in (math.nan, math.inf, -math.inf):
        with pytest.raises(ValueError, match="finite"):
            CRITICS[Axis.X](bad, 0.0)
        with pytest.raises(ValueError, match="finite"):
            PDCritic(PD_CRITIC_GAINS[Axis.X])(0.0, bad)
        with pytest.raises(ValueError, match="finite"):
            CRITICS[Axis.X].evaluate([0.0, bad], 0.0)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [({"half_width": 0.0}, "must be > 0"), ({"half_width": 1.0, "samples": 400}, "odd integer"), ({"half_width": 1.0, "samples": 1}, "odd integer")],
)
def test_bad_universes_are_refused(kwargs: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        OutputUniverse(**kwargs)


def test_bad_options_are_refused() -> None:
    with pytest.raises(ValueError, match="FuzzyAnd.MIN"):
        MamdaniOptions(and_operator="min")  # type: ignore[arg-type]


# --- the constructors' checks and conversions, and a critic whose rules may not fire (mutation audit) ---

def narrow_table(rules=(("N", "Z"), ("Z", "P"))) -> FuzzyCriticTable:
    """Two narrow Gaussian sets per input (at +-1, width 0.1): far from +-1 no rule fires."""
    def partition(source: str) -> FuzzyPartition:
        return FuzzyPartition.from_rows(source, [("N", "G", -1.0, 0.1), ("P", "G", 1.0, 0.1)])

    output = FuzzyPartition.from_rows("out", [("N", "G", -0.5, 0.2), ("Z", "G", 0.0, 0.2), ("P", "G", 0.5, 0.2)])
    return FuzzyCriticTable(InputPartitions(partition("in e"), partition("in e_dot")), output, rules, "narrow rules")


def test_pd_gains_become_floats_and_bad_gains_are_named() -> None:
    gains = PDCriticGains(2, 3)
    assert (gains.k1, gains.k2) == (2.0, 3.0) and type(gains.k1) is float and type(gains.k2) is float
    for bad in (math.nan, math.inf, True, "1"):
        with pytest.raises(ValueError, match=rf"^PD critic gain k1 must be a finite number, got {re.escape(repr(bad))}$"):
            PDCriticGains(bad, 1.0)  # type: ignore[arg-type]
        with pytest.raises(ValueError, match=rf"^PD critic gain k2 must be a finite number, got {re.escape(repr(bad))}$"):
            PDCriticGains(1.0, bad)  # type: ignore[arg-type]


def test_evaluate_computes_in_float64_whatever_the_input_type() -> None:
    e, e_dot = np.float32([0.3, -1.7]), np.float32([0.7, 2.9])
    pd = PDCritic(PDCriticGains(0.7, 0.3))  # k1 * a float32 array would stay float32 and round
    r = pd.evaluate(e, e_dot)
    assert r.dtype == np.float64
    assert r.tolist() == [pd(float(a), float(b)) for a, b in zip(e, e_dot)]
    assert pd.evaluate(e.astype(np.float64), e_dot).tolist() == r.tolist()
    # Exact rationals are numbers too: converted once to float64, not kept as Python objects.
    critic = CRITICS[Axis.X]
    thirds = [Fraction(1, 3), Fraction(-7, 3)]
    for first, second in ((thirds, [0.5, 0.25]), ([0.5, 0.25], thirds)):
        fuzzy = critic.evaluate(first, second)
        assert fuzzy.dtype == np.float64
        np.testing.assert_allclose(fuzzy, [critic(float(a), float(b)) for a, b in zip(first, second)], rtol=1e-12)
        assert pd.evaluate(first, second).dtype == np.float64


def test_universe_conversions_and_the_smallest_universe() -> None:
    universe = OutputUniverse(1, np.int64(3))
    assert type(universe.half_width) is float and type(universe.samples) is int
    assert universe.grid().tolist() == [-1.0, 0.0, 1.0]
    assert OutputUniverse.covering(FUZZY_CRITIC_TABLES[Axis.X].output, 11).samples == 11
    with pytest.raises(ValueError, match=r"^output universe half_width must be a finite number, got nan$"):
        OutputUniverse(math.nan)
    with pytest.raises(ValueError, match="odd integer >= 3"):
        OutputUniverse(1.0, 401.0)  # type: ignore[arg-type]


def test_wrong_types_are_refused_with_their_messages() -> None:
    with pytest.raises(ValueError, match=r"^MamdaniOptions.universe must be an OutputUniverse or None$"):
        MamdaniOptions(universe=0.75)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=r"^FuzzyCritic.table must be a FuzzyCriticTable$"):
        FuzzyCritic(FUZZY_CRITIC_TABLES[Axis.X].rules)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=r"^FuzzyCritic.options must be a MamdaniOptions$"):
        FuzzyCritic(FUZZY_CRITIC_TABLES[Axis.X], "min")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=r"^critic inputs e and e_dot must be finite$"):
        CRITICS[Axis.X].evaluate(math.nan, 0.0)


def test_a_rule_table_is_checked_against_its_partitions() -> None:
    table = narrow_table([["N", "Z"], ["Z", "P"]])
    assert table.rules == (("N", "Z"), ("Z", "P")) and table.n_rules == 4
    assert table.rule_outputs == (0, 1, 1, 2)
    good = narrow_table()
    with pytest.raises(ValueError, match=r"^narrow rules: inputs must be an InputPartitions$"):
        FuzzyCriticTable(good.inputs.error, good.output, good.rules, "narrow rules")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=r"^narrow rules: output must be a FuzzyPartition$"):
        FuzzyCriticTable(good.inputs, good.output.sets, good.rules, "narrow rules")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=re.escape(
            "narrow rules: has 1 rows but in e has 2 error sets ('N', 'P'); give one row per error set")):
        narrow_table((("N", "Z"),))
    with pytest.raises(ValueError, match=re.escape(
            "narrow rules, row 1 (e is P): has 1 entries but in e_dot has 2 error-rate sets ('N', 'P')")):
        narrow_table((("N", "Z"), ("Z",)))
    with pytest.raises(ValueError, match=re.escape(
            "narrow rules, entry (e is P, e_dot is N): output set 'Q' is not in out ('N', 'Z', 'P')")):
        narrow_table((("N", "Z"), ("Q", "P")))


def test_where_no_rule_fires_both_paths_say_so_and_a_weak_rule_still_counts() -> None:
    critic = FuzzyCritic(narrow_table())
    with pytest.raises(ValueError, match=re.escape("no rule fires at e=50.0, e_dot=-1.0 (all memberships")):
        critic(50.0, -1.0)
    with pytest.raises(ValueError, match=r"^fuzzy critic \(narrow rules\): no rule fires at some input; widen"):
        critic.evaluate([1.0, 50.0], -1.0)
    # e = 1.4 is 4 widths from the P set: strength exp(-8), an aggregate far below 1, but not empty.
    weak = critic.evaluate(1.4, 1.0)
    assert np.isfinite(weak) and weak == pytest.approx(critic(1.4, 1.0), rel=1e-12)
    assert 0.3 < weak < 0.7  # the "P" output set, centred at 0.5


def test_kernel_arguments_fit_the_kernel_and_cannot_be_written() -> None:
    from acnfc.kernels import fastpath as _fastpath

    interpreted = getattr(_fastpath.fuzzy_critic_signal, "py_func", _fastpath.fuzzy_critic_signal)
    for critic in (CRITICS[Axis.X], FuzzyCritic(narrow_table())):
        params, layout, scratch = critic.kernel_arguments()
        # The interpreted kernel checks every index: a scratch one float short raises IndexError.
        assert interpreted(0.9, 1.1, params, layout, np.zeros(len(scratch))) == pytest.approx(critic(0.9, 1.1), rel=1e-12)
        with pytest.raises(IndexError):
            interpreted(0.9, 1.1, params, layout, np.zeros(len(scratch) - 1))
        if isinstance(params, np.ndarray):  # compiled: the tables are read-only arrays
            with pytest.raises(ValueError, match="read-only"):
                params[0] = 0.0
            with pytest.raises(ValueError, match="read-only"):
                layout[0] = 0
