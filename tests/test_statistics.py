"""The statistics helpers against closed forms on hand-made data, and the committed benchmark documents
regenerated from their committed rows with them."""

from __future__ import annotations

import math
import re
import warnings
from pathlib import Path

import numpy as np
import pytest

from sims.experiments.statistics import Interval, bootstrap_interval, mean_interval, paired_t, wilson

DOCS = Path(__file__).resolve().parents[1] / "docs" / "benchmark"
Z95 = 1.959963984540054  # the two-sided 95 % normal quantile
T975_4 = 2.7764451051977987  # the Student t 97.5 % quantile at 4 degrees of freedom (tables give 2.776)
T975_2 = 0.95 / math.sqrt(2 * 0.975 * 0.025)  # at 2 degrees of freedom it has a closed form: (2q - 1) / sqrt(2q(1-q))


# ------------------------------------------------------------------------------------------------ Wilson
def _wilson_closed_form(k: int, n: int, z: float = Z95) -> tuple[float, float]:
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return centre - half, centre + half


@pytest.mark.parametrize("k, n", [(0, 30), (1, 30), (7, 30), (30, 30), (3, 7), (0, 1), (1, 1), (50, 1440),
                                  (329, 1440)])
def test_wilson_is_the_score_interval_without_continuity_correction(k, n):
    interval = wilson(k, n)
    low, high = _wilson_closed_form(k, n)
    assert interval.value == k / n
    assert interval.low == pytest.approx(max(0.0, low), rel=1e-14, abs=1e-15)
    assert interval.high == pytest.approx(min(1.0, high), rel=1e-14, abs=1e-15)
    assert (interval.low == 0.0) == (k == 0) and (interval.high == 1.0) == (k == n)


def test_wilson_gives_newcombes_published_intervals():
    # Newcombe (1998), Statistics in Medicine 17:857, Table I, method 3 (score, no continuity correction);
    # with the correction (method 4) 81/263 would be 0.2535 to 0.3682.
    for (k, n), expected in {(81, 263): (0.2553, 0.3662), (15, 148): (0.0624, 0.1605), (0, 20): (0.0, 0.1611),
                             (1, 29): (0.0061, 0.1718)}.items():
        interval = wilson(k, n)
        assert (round(interval.low, 4), round(interval.high, 4)) == expected, (k, n)


def test_wilson_at_other_levels_and_of_nothing():
    z90 = 1.6448536269514722
    low, high = _wilson_closed_form(4, 20, z90)
    assert (wilson(4, 20, 0.90).low, wilson(4, 20, 0.90).high) == pytest.approx((low, high), rel=1e-14)
    assert all(math.isnan(v) for v in (wilson(0, 0).value, wilson(0, 0).low, wilson(0, 0).high))


# ------------------------------------------------------------------------------------------ t intervals
def test_mean_interval_is_the_student_t_interval():
    interval = mean_interval([1.0, 2.0, 3.0, 4.0, 5.0])  # mean 3, s = sqrt(2.5), n = 5
    half = T975_4 * math.sqrt(2.5) / math.sqrt(5)
    assert interval.value == 3.0
    assert (interval.low, interval.high) == pytest.approx((3.0 - half, 3.0 + half), rel=1e-14)
    t95_4 = 2.131846786326649  # the 90 % interval's quantile
    narrow = mean_interval([1.0, 2.0, 3.0, 4.0, 5.0], 0.90)
    assert narrow.high - 3.0 == pytest.approx(t95_4 * math.sqrt(2.5) / math.sqrt(5), rel=1e-14)


def test_mean_interval_of_few_or_equal_values():
    assert mean_interval(np.array([0.25] * 6)) == Interval(0.25, 0.25, 0.25)  # no spread
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # seeds that flew alike but for rounding: scipy's warning stays inside
        alike = mean_interval([0.1] * 6)
    assert alike.low == pytest.approx(0.1, abs=1e-15) and alike.high == pytest.approx(0.1, abs=1e-15)
    one = mean_interval([2.5])
    assert one.value == 2.5 and math.isnan(one.low) and math.isnan(one.high)
    assert math.isnan(mean_interval([]).value)
    # A value without bounds is shown as such, not as "[nan, nan]".
    assert one.text() == "2.5000 [n/a]" and one.text(2, unbounded="n/a (1 run)") == "2.50 [n/a (1 run)]"
    assert mean_interval([]).text() == "-"


def test_paired_t_interval_and_p_in_closed_form():
    interval, p = paired_t([1.0, 2.0, 4.0], [0.0, 0.0, 1.0])  # differences 1, 2, 3: mean 2, s 1, n 3
    half = T975_2 / math.sqrt(3)
    assert interval.value == 2.0
    assert (interval.low, interval.high) == pytest.approx((2.0 - half, 2.0 + half), rel=1e-14)
    t = 2.0 * math.sqrt(3)  # with 2 degrees of freedom the t CDF is 1/2 + t / (2 sqrt(2 + t^2))
    assert p == pytest.approx(1.0 - t / math.sqrt(2.0 + t * t), rel=1e-12)


def test_paired_t_of_equal_single_and_mismatched_samples():
    same, p = paired_t([0.3, 0.2, 0.1], [0.3, 0.2, 0.1])
    assert same == Interval(0.0, 0.0, 0.0) and p == 1.0
    shifted, p = paired_t([0.5, 0.5, 0.5], [0.25, 0.25, 0.25])  # one difference, many times
    assert shifted == Interval(0.25, 0.25, 0.25) and p == 0.0
    single, p = paired_t([1.0], [0.5])
    assert single.value == 0.5 and math.isnan(single.low) and math.isnan(p)
    with pytest.raises(ValueError, match="differ in length"):
        paired_t([1.0, 2.0], [1.0])


# -------------------------------------------------------------------------------------------- bootstrap
def _mean_difference(a, b, axis=-1):
    return a.mean(axis=axis) - b.mean(axis=axis)


def test_bootstrap_of_two_values_has_the_enumerable_percentiles():
    # Resamples of (1, 3) have means 1, 2, 2, 3 with chances 1/4, 1/2, 1/4: the 2.5 and 97.5 percentiles are 1, 3.
    interval = bootstrap_interval((np.array([1.0, 3.0]),), lambda x, axis=-1: x.mean(axis=axis),
                                  rng=np.random.default_rng(1), resamples=2000, paired=False)
    assert interval == Interval(2.0, 1.0, 3.0)


def test_bootstrap_pairs_resample_together():
    f, p = np.array([1.0, 3.0]), np.array([1.0, 3.0])
    paired = bootstrap_interval((f, p), _mean_difference, rng=np.random.default_rng(2), resamples=4000)
    assert paired == Interval(0.0, 0.0, 0.0)  # a resampled pair is always the same seed twice
    # Apart, mean(f*) - mean(p*) is -2 with chance 1/16 (> 2.5 %), +2 likewise.
    apart = bootstrap_interval((f, p), _mean_difference, rng=np.random.default_rng(2), resamples=4000, paired=False)
    assert apart == Interval(0.0, -2.0, 2.0)


def test_bootstrap_is_the_percentile_of_resampled_seeds_from_the_given_generator():
    rng = np.random.default_rng(5)
    pd = rng.uniform(0.05, 0.07, 12)
    fuzzy = pd - 0.01 + rng.normal(0.0, 0.003, 12)

    def change(a, b, axis=-1):
        return 100.0 * (a.mean(axis=axis) - b.mean(axis=axis)) / b.mean(axis=axis)

    interval = bootstrap_interval((fuzzy, pd), change, rng=np.random.default_rng(9), resamples=3000)
    picks = np.random.default_rng(9).integers(0, 12, size=(3000, 12))  # the same draws, by hand
    low, high = np.percentile(change(fuzzy[picks], pd[picks]), [2.5, 97.5])
    assert interval.value == pytest.approx(change(fuzzy, pd), rel=1e-15)
    assert (interval.low, interval.high) == pytest.approx((low, high), rel=1e-12)
    assert interval == bootstrap_interval((fuzzy, pd), change, rng=np.random.default_rng(9), resamples=3000)
    assert interval != bootstrap_interval((fuzzy, pd), change, rng=np.random.default_rng(10), resamples=3000)


# ---------------------------------------------------------------------- the committed benchmark documents
def test_the_committed_leaderboard_and_summary_regenerate_from_the_committed_rows():
    """docs/benchmark/leaderboard.md and summary.md, byte for byte, from docs/benchmark/runs.parquet."""
    from sims.experiments.benchmark import HEATMAP, Benchmark, leaderboard, leaderboard_markdown, read_rows
    from sims.experiments.summary import summarise, summary_markdown

    benchmark = Benchmark()  # the committed one: python -m sims.benchmark --out docs/benchmark
    rows = read_rows(DOCS)
    board = leaderboard(rows, benchmark)
    from sims.experiments import benchsets

    # the line the command prints under the title: the test set's use so far, as the ledger records it
    text = leaderboard_markdown(board, benchmark, command=benchmark.command("docs/benchmark"), heatmap=HEATMAP,
                                preamble=(benchsets.ledger_line(),))
    assert text == (DOCS / "leaderboard.md").read_text()

    committed = (DOCS / "summary.md").read_text()
    wall = float(re.search(r"This invocation: ([0-9.]+) s wall time", committed).group(1))  # of that run
    campaign = benchmark.campaign()
    assert summary_markdown(summarise(rows, campaign), campaign, wall_s=wall, figures=[]) == committed


def test_the_leaderboards_row_median_ratios_are_numpys_medians_row_by_row():
    # The bootstrap's all-rows-at-once ratio against np.median of each row's completed (finite) flights, bit for
    # bit, with diverged (NaN, inf) flights, rows where one side completed nothing, and no shared seed at all.
    from sims.experiments.leaderboard import _median_ratios

    rng = np.random.default_rng(7)
    own, best = rng.lognormal(size=(300, 7)), rng.lognormal(size=(300, 7))
    own[rng.random(own.shape) < 0.3], best[rng.random(best.shape) < 0.2] = np.nan, np.inf
    own[0], best[1] = np.nan, np.nan

    def one(o, b):
        o, b = o[np.isfinite(o)], b[np.isfinite(b)]
        if not len(b) or not np.median(b) > 0:
            return math.nan
        return float(np.median(o) / np.median(b)) if len(o) else math.inf

    expected = np.array([one(o, b) for o, b in zip(own, best)])
    got = _median_ratios(own, best)
    assert got[0] == math.inf and math.isnan(got[1])
    assert np.array_equal(got, expected, equal_nan=True)
    assert np.isnan(_median_ratios(np.zeros((2, 0)), np.zeros((2, 0)))).all()
