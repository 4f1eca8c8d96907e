"""Seed-level statistics of the report, against hand-computed examples and properties."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from psrab.report.stats import seed_estimate, welch_test


def test_bootstrap_interval_by_hand():
    # Two seeds: the resampled means are 0 (1/4), 0.5 (1/2) and 1 (1/4), so the 2.5% and 97.5% quantiles are 0, 1.
    estimate = seed_estimate(np.array([0.0, np.nan, 1.0]))  # a NaN (a run without the key) is left out
    assert (estimate.n, estimate.mean, estimate.low, estimate.high) == (2, 0.5, 0.0, 1.0)
    assert str(seed_estimate(np.array([1.0, 1.0, 1.0]))) == "1.000 [1.000, 1.000]"
    single = seed_estimate(np.array([0.7]))
    assert single.n == 1 and math.isnan(single.low) and str(single) == "0.700"
    assert seed_estimate(np.array([0.3, 0.9])) == seed_estimate(np.array([0.3, 0.9]))  # seeded: the same each time


def test_a_rate_interval_stays_in_zero_one_where_a_t_interval_leaves_it():
    # The published "0.830 [0.442, 1.218]" kind: per-seed rates near 1 with one low seed.
    estimate = seed_estimate(np.array([0.99, 1.0, 0.5]))
    assert 0.5 <= estimate.low <= estimate.mean <= estimate.high <= 1.0


@given(st.lists(st.one_of(st.sampled_from([0.0, 1.0]), st.floats(0.0, 1.0, allow_nan=False)), min_size=2, max_size=12))
@settings(max_examples=300, deadline=None)
def test_every_rate_interval_lies_in_zero_one_and_holds_the_mean(rates):
    estimate = seed_estimate(np.array(rates))
    assert 0.0 <= estimate.low <= estimate.mean <= estimate.high <= 1.0
    assert min(rates) - 1e-15 <= estimate.low and estimate.high <= max(rates) + 1e-15  # resampled means' rounding


def test_welch_test_by_hand():
    a, b = np.array([1.0, 2.0, 3.0]), np.array([4.0, 5.0, 6.0, 7.0])
    # s_a^2 / n_a = 1/3, s_b^2 / n_b = (5/3) / 4 = 5/12; se^2 = 3/4; t = (2 - 5.5) / sqrt(3/4) = -4.041452
    # df = (3/4)^2 / ((1/3)^2 / 2 + (5/12)^2 / 3) = 0.5625 / 0.113426 = 4.959184
    test = welch_test(a, b)
    assert test.t == pytest.approx(-4.041452, abs=1e-6)
    assert test.df == pytest.approx(4.959184, abs=1e-6)
    assert test.p_value == pytest.approx(0.01011, abs=2e-4)  # two-sided, t distribution with 4.96 df
    # Pooling 100 episodes per seed as if independent would claim far more certainty than 3-4 seeds allow.
    assert welch_test(np.repeat(a, 100), np.repeat(b, 100)).p_value < 1e-50


def test_undefined_tests_are_nan_not_zero():
    assert math.isnan(welch_test(np.array([1.0]), np.array([2.0, 3.0])).p_value)  # one seed
    assert math.isnan(welch_test(np.array([1.0, 1.0]), np.array([1.0, 1.0])).p_value)  # no variance anywhere
