"""Confidence intervals and tests between conditions, over seeds (the unit of replication).

Each run (one seed) gives one number per metric: the mean of its final greedy episodes. The episodes of
one run share its policy, so they are not independent replications of the experiment; the seeds are, and
episodes are never pooled as if independent.

Intervals are 95% percentile bootstrap intervals over seeds (Efron and Tibshirani 1993, ch. 13; the per-run
form of rliable's interval estimates, Agarwal et al. 2021): the seeds' values are resampled with replacement
:data:`BOOTSTRAP_RESAMPLES` times from a fixed random seed (reports are deterministic) and the 2.5% and 97.5%
quantiles of the resampled means are taken. Such an interval lies within the range of the seeds' values, so an
interval on a rate stays within [0, 1] and copes with per-seed rates of exactly 0 or 1, where a Student-t
interval leaves [0, 1] ("0.830 [0.442, 1.218]"). With 3-5 seeds it has few distinct resamples and is narrower
than the spread a new seed could show: read it as the seeds' spread, not as a guarantee of coverage.

Conditions are compared with Welch's t-test (unequal variances, Welch-Satterthwaite degrees of freedom,
``scipy.stats``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import stats

BOOTSTRAP_RESAMPLES = 10_000
"""Resamples of the seeds per interval."""
BOOTSTRAP_SEED = 0
"""Seed of the resampling, so a report is the same every time it is written."""
INTERVAL_TEXT = (
    f"95% percentile bootstrap interval over the seeds, {BOOTSTRAP_RESAMPLES} resamples; it lies within the "
    "range of the seeds' values, so a rate's stays within [0, 1]"
)
"""How the report names its intervals."""


@dataclass(frozen=True)
class Estimate:
    """A mean over ``n`` seeds with its 95% percentile bootstrap interval (NaN where n < 2)."""

    mean: float
    low: float
    high: float
    n: int

    def __str__(self) -> str:
        if self.n == 0:
            return "n/a"
        if self.n == 1:
            return f"{self.mean:.3f}"
        return f"{self.mean:.3f} [{self.low:.3f}, {self.high:.3f}]"


@dataclass(frozen=True)
class WelchTest:
    """Welch's two-sided t-test of equal means: statistic, degrees of freedom, p-value (NaN if undefined)."""

    t: float
    df: float
    p_value: float


def _finite(values: np.ndarray) -> np.ndarray:
    values = np.asarray(values, dtype=float)
    return values[np.isfinite(values)]


def seed_estimate(per_seed: np.ndarray) -> Estimate:
    """Mean and 95% percentile bootstrap interval of per-seed values (one per run; non-finite ones are left out).

    The interval's ends are resampled means (order statistics of the bootstrap distribution, no interpolation),
    so they lie within [min, max] of the values (up to the rounding of a mean) and a rate's within [0, 1].
    """
    values = _finite(per_seed)
    if values.size == 0:
        return Estimate(math.nan, math.nan, math.nan, 0)
    mean = float(values.mean())
    if values.size == 1:
        return Estimate(mean, math.nan, math.nan, 1)
    picks = np.random.default_rng(BOOTSTRAP_SEED).integers(0, values.size, (BOOTSTRAP_RESAMPLES, values.size))
    means = values[picks].mean(axis=1)
    low, high = np.quantile(means, (0.025, 0.975), method="inverted_cdf")
    return Estimate(mean, float(low), float(high), int(values.size))


def welch_test(a: np.ndarray, b: np.ndarray) -> WelchTest:
    """Welch's t-test between per-seed values ``a`` and ``b`` (each needs >= 2 finite values, not all equal)."""
    a, b = _finite(a), _finite(b)
    if a.size < 2 or b.size < 2 or (a.var() == 0 and b.var() == 0):
        return WelchTest(math.nan, math.nan, math.nan)
    result = stats.ttest_ind(a, b, equal_var=False)
    return WelchTest(float(result.statistic), float(result.df), float(result.pvalue))
