"""The experiments' confidence intervals and tests, computed by ``scipy.stats``: Wilson intervals of rates,
Student t intervals of means and paired differences, percentile bootstrap intervals.

Every report that states an interval (the campaign summary, the benchmark leaderboard, the scripts in
``benchmarks/``) takes it from here, so that one definition holds everywhere.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np

__all__ = ["CONFIDENCE", "Interval", "bootstrap_interval", "mean_interval", "paired_t", "wilson"]

#: The confidence level of every interval the reports print.
CONFIDENCE = 0.95


@dataclass(frozen=True)
class Interval:
    """A mean (or rate, or other statistic) with its confidence interval; nan where it cannot be computed."""

    value: float
    low: float
    high: float

    def text(self, digits: int = 4, *, unbounded: str = "n/a") -> str:
        """``value [low, high]`` with at least ``digits`` decimals, more when the interval is narrower;
        ``value [unbounded]`` when there is a value but no interval (one sample), ``-`` when there is neither."""
        if math.isnan(self.value):
            return "-"
        if math.isnan(self.low) or math.isnan(self.high):
            return f"{fixed(self.value, digits)} [{unbounded}]"
        return f"{fixed(self.value, self.decimals(digits))} [{self.bounds(digits)}]"

    def bounds(self, digits: int = 4, separator: str = ", ", sign: bool = False) -> str:
        """``low, high`` with the decimals ``text`` uses."""
        decimals = self.decimals(digits)
        return f"{fixed(self.low, decimals, sign)}{separator}{fixed(self.high, decimals, sign)}"

    def decimals(self, digits: int = 4) -> int:
        """Enough decimals to tell the bounds apart (two significant digits of the half-width), at most 9."""
        width = 0.5 * (self.high - self.low)
        if not (math.isfinite(width) and width > 1e-9 * abs(self.value)):  # no spread: every seed flew the same
            return digits
        return min(9, max(digits, 1 - math.floor(math.log10(width))))


def fixed(value: float, decimals: int, sign: bool = False) -> str:
    """``value`` with ``decimals`` decimals, with its sign always shown when ``sign``."""
    return f"{value:+.{decimals}f}" if sign else f"{value:.{decimals}f}"


_NAN = Interval(math.nan, math.nan, math.nan)


def wilson(k: int, n: int, confidence: float = CONFIDENCE) -> Interval:
    """The rate k/n with its Wilson score interval (two-sided, no continuity correction); nan for n = 0.

    ``scipy.stats.binomtest(k, n).proportion_ci(confidence, method="wilson")``: with z the two-sided normal
    quantile, (p + z²/2n ± z sqrt(p(1-p)/n + z²/4n²)) / (1 + z²/n), the lower bound exactly 0 at k = 0 and
    the upper exactly 1 at k = n.
    """
    from scipy import stats

    if n == 0:
        return _NAN
    ci = stats.binomtest(k, n).proportion_ci(confidence, method="wilson")
    return Interval(k / n, float(ci.low), float(ci.high))


def mean_interval(values: Sequence[float] | np.ndarray, confidence: float = CONFIDENCE) -> Interval:
    """The mean with its Student t interval, mean ± t(n-1) s/sqrt(n) (``scipy.stats.ttest_1samp``).

    Nan bounds for one value, nan throughout for none; values all alike give the interval [mean, mean].
    """
    from scipy import stats

    x = np.asarray(values, dtype=float)
    if x.size == 0:
        return _NAN
    mean = float(np.mean(x))
    if x.size == 1:
        return Interval(mean, math.nan, math.nan)
    with warnings.catch_warnings():  # values all alike (seeds that flew the same): scipy warns, the bounds hold
        warnings.simplefilter("ignore", RuntimeWarning)
        ci = stats.ttest_1samp(x, 0.0).confidence_interval(confidence)
    return Interval(mean, float(ci.low), float(ci.high))


def paired_t(a: Sequence[float] | np.ndarray, b: Sequence[float] | np.ndarray,
             confidence: float = CONFIDENCE) -> tuple[Interval, float]:
    """The mean of a - b over pairs with its t interval, and the two-sided paired t-test's p
    (``scipy.stats.ttest_rel``): p is 1 when a and b are equal everywhere, nan for fewer than two pairs."""
    from scipy import stats

    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if a.shape != b.shape:
        raise ValueError(f"paired samples differ in length: {a.shape} and {b.shape}")
    if a.size < 2:
        return mean_interval(a - b, confidence), math.nan
    if not np.any(a != b):  # scipy's t is 0/0 here; no difference at all is p = 1
        return mean_interval(a - b, confidence), 1.0
    with warnings.catch_warnings():  # differences all alike: scipy warns, the interval and p still hold
        warnings.simplefilter("ignore", RuntimeWarning)
        result = stats.ttest_rel(a, b)
        ci = result.confidence_interval(confidence)
    return Interval(float(np.mean(a - b)), float(ci.low), float(ci.high)), float(result.pvalue)


def bootstrap_interval(samples: Sequence[np.ndarray], statistic: Callable[..., np.ndarray], *,
                       rng: np.random.Generator, resamples: int = 10000, paired: bool = True,
                       confidence: float = CONFIDENCE) -> Interval:
    """``statistic(*samples)`` with its percentile bootstrap interval (``scipy.stats.bootstrap``).

    ``statistic(*samples, axis=-1)`` must reduce along the last axis (it is called once on all resamples);
    ``paired`` resamples the samples' elements together (the same seeds of two controllers). The resamples
    are drawn from ``rng``, so a given Generator state gives the same interval. Needs two or more
    observations per sample.
    """
    from scipy import stats

    samples = tuple(np.asarray(s, dtype=float) for s in samples)
    result = stats.bootstrap(samples, statistic, n_resamples=resamples, paired=paired, vectorized=True,
                             confidence_level=confidence, method="percentile", rng=rng)
    ci = result.confidence_interval
    return Interval(float(statistic(*samples, axis=-1)), float(ci.low), float(ci.high))
