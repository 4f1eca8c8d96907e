"""Centered-rank fitness shaping for evolution strategies.

OpenAI-ES (Salimans et al. 2017), as used in "Policy search with redundant action bias" (CoRL 2021,
eq. 5-6), replaces raw returns by their ranks mapped linearly onto [-0.5, 0.5] (Wierstra et al. 2014).
This makes the update invariant to monotone transformations of the fitness and insensitive to outliers.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt


def centered_ranks(fitness: npt.ArrayLike) -> npt.NDArray[np.float32]:
    """Map fitness values to centered ranks in [-0.5, 0.5].

    The smallest value gets -0.5, the largest +0.5, the rest are spaced evenly by rank:
    ``u_i = rank_i / (n - 1) - 0.5`` with ranks 0..n-1. Ties get the mean of the ranks they span,
    so equal fitness means equal utility whatever the order of the inputs (deterministic; mirrored
    pairs with equal returns contribute nothing to the gradient). The result sums to zero.

    Args:
        fitness: shape ``(n,)``, finite values (higher is better).

    Returns:
        Utilities, shape ``(n,)``, float32. For ``n == 1`` the single utility is 0.
    """
    x = np.asarray(fitness, dtype=np.float64)
    if x.ndim != 1 or x.size == 0:
        raise ValueError(f"fitness must have shape (n,) with n >= 1, got shape {x.shape}")
    if not np.all(np.isfinite(x)):
        bad = np.flatnonzero(~np.isfinite(x))
        raise ValueError(f"fitness must be finite, got non-finite values at indices {bad}")
    n = x.size
    if n == 1:
        return np.zeros(1, dtype=np.float32)
    order = np.argsort(x, kind="stable")
    sorted_x = x[order]
    # Average ranks over runs of equal values.
    _, first, counts = np.unique(sorted_x, return_index=True, return_counts=True)
    mean_rank_sorted = np.repeat(first + (counts - 1) / 2.0, counts)
    ranks = np.empty(n, dtype=np.float64)
    ranks[order] = mean_rank_sorted
    return (ranks / (n - 1) - 0.5).astype(np.float32)
