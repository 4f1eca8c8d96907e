"""Centered-rank fitness shaping (Salimans et al. 2017), as used by psrab's OpenAI-ES."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from psrab.learn.fitness import centered_ranks


def test_hand_computed_values() -> None:
    # ranks 2, 0, 3, 1 of 4 -> rank / 3 - 0.5
    np.testing.assert_allclose(centered_ranks([3.0, -1.0, 10.0, 2.0]), [1 / 6, -0.5, 0.5, -1 / 6], atol=1e-7)


def test_ties_share_the_mean_rank() -> None:
    # ranks 0, 1.5, 1.5, 3 -> -0.5, 0, 0, 0.5
    np.testing.assert_allclose(centered_ranks([1.0, 2.0, 2.0, 5.0]), [-0.5, 0.0, 0.0, 0.5], atol=1e-7)
    np.testing.assert_array_equal(centered_ranks([7.0, 7.0, 7.0]), [0.0, 0.0, 0.0])


def test_single_value_and_dtype() -> None:
    out = centered_ranks([42.0])
    assert out.dtype == np.float32
    np.testing.assert_array_equal(out, [0.0])


@pytest.mark.parametrize("bad", [[1.0, np.nan], [[1.0, 2.0]], []])
def test_rejects_bad_input(bad: list) -> None:
    with pytest.raises(ValueError, match="fitness"):
        centered_ranks(bad)


fitness_lists = st.lists(
    st.one_of(st.integers(-3, 3).map(float), st.floats(-1e6, 1e6, allow_nan=False)), min_size=2, max_size=40
)


@given(fitness_lists)
def test_properties(values: list[float]) -> None:
    x = np.asarray(values)
    u = centered_ranks(x)
    assert u.shape == x.shape
    assert abs(float(u.sum())) < 1e-5
    assert u.min() >= -0.5 and u.max() <= 0.5
    assert np.isclose(u[np.argmin(x)], -0.5) or np.sum(x == x.min()) > 1
    i, j = np.meshgrid(np.arange(x.size), np.arange(x.size), indexing="ij")
    assert np.all(u[i][x[i] < x[j]] < u[j][x[i] < x[j]])  # strict order preserved
    assert np.all(u[i][x[i] == x[j]] == u[j][x[i] == x[j]])  # ties equal


@given(fitness_lists, st.randoms())
def test_permutation_equivariant(values: list[float], random) -> None:
    x = np.asarray(values)
    perm = np.arange(x.size)
    random.shuffle(perm)
    np.testing.assert_array_equal(centered_ranks(x)[perm], centered_ranks(x[perm]))
