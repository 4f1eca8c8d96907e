"""Confidence intervals and tests for comparing conditions from per-episode results (no SciPy needed).

With hundreds of episodes per condition, the normal approximation is accurate: 95% intervals are
mean +- 1.96 standard errors; the difference of two means is tested with Welch's z statistic (unequal
variances), two-sided; shares (success, contact) use the same machinery on 0/1 outcomes, which is the
two-proportion test with unpooled variance.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

Z_95 = 1.959963984540054


@dataclass(frozen=True)
class Estimate:
    """A mean with its 95% confidence interval, over ``n`` finite samples."""

    mean: float
    low: float
    high: float
    n: int

    def __str__(self) -> str:
        if self.n == 0:
            return "n/a"
        return f"{self.mean:.3f} [{self.low:.3f}, {self.high:.3f}]"


def estimate(samples: np.ndarray) -> Estimate:
    """Mean and normal-approximation 95% interval of the finite entries of ``samples``."""
    values = np.asarray(samples, dtype=float)
    values = values[np.isfinite(values)]
    if values.size == 0:
        return Estimate(math.nan, math.nan, math.nan, 0)
    mean = float(values.mean())
    half = Z_95 * float(values.std(ddof=1)) / math.sqrt(values.size) if values.size > 1 else math.nan
    return Estimate(mean, mean - half, mean + half, int(values.size))


def welch_p_value(a: np.ndarray, b: np.ndarray) -> float:
    """Two-sided p-value that the means of ``a`` and ``b`` are equal (Welch z, normal approximation)."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    a, b = a[np.isfinite(a)], b[np.isfinite(b)]
    if a.size < 2 or b.size < 2:
        return math.nan
    variance = a.var(ddof=1) / a.size + b.var(ddof=1) / b.size
    difference = a.mean() - b.mean()
    if variance == 0:
        return 1.0 if difference == 0 else 0.0
    return math.erfc(abs(difference) / math.sqrt(2 * variance))
