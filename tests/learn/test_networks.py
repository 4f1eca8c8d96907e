"""MLP pytrees, their flat form and the named-array checkpoint form."""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from psrab.learn.networks import (
    actor_apply,
    flatten_mlp,
    mlp_apply,
    mlp_init,
    mlp_layer_sizes,
    num_mlp_params,
    pytree_from_arrays,
    pytree_to_arrays,
    unflatten_mlp,
)

SIZES = (5, 7, 3, 2)


def test_init_shapes_bounds_and_determinism() -> None:
    params = mlp_init(jax.random.PRNGKey(0), SIZES)
    assert [p["W"].shape for p in params] == [(5, 7), (7, 3), (3, 2)]
    assert [p["b"].shape for p in params] == [(7,), (3,), (2,)]
    assert all(p["W"].dtype == jnp.float32 for p in params)
    for layer, fan_in in zip(params, SIZES[:-1], strict=True):
        bound = 1 / np.sqrt(fan_in)
        assert np.abs(layer["W"]).max() <= bound and np.abs(layer["b"]).max() <= bound
        assert np.abs(layer["W"]).max() > 0.5 * bound  # really spread, not near zero
    again = mlp_init(jax.random.PRNGKey(0), SIZES)
    other = mlp_init(jax.random.PRNGKey(1), SIZES)
    np.testing.assert_array_equal(flatten_mlp(params), flatten_mlp(again))
    assert not np.allclose(flatten_mlp(params), flatten_mlp(other))
    assert mlp_layer_sizes(params) == SIZES


def test_apply_matches_numpy() -> None:
    params = mlp_init(jax.random.PRNGKey(3), SIZES)
    x = np.random.default_rng(0).normal(size=(4, 5)).astype(np.float32)
    w = [np.asarray(p["W"]) for p in params]
    b = [np.asarray(p["b"]) for p in params]
    relu_hidden = np.maximum(np.maximum(x @ w[0] + b[0], 0) @ w[1] + b[1], 0)
    np.testing.assert_allclose(mlp_apply(params, x, "relu"), relu_hidden @ w[2] + b[2], rtol=1e-5, atol=1e-6)
    tanh_hidden = np.tanh(np.tanh(x @ w[0] + b[0]) @ w[1] + b[1])
    np.testing.assert_allclose(actor_apply(params, x, "tanh"), np.tanh(tanh_hidden @ w[2] + b[2]), rtol=1e-5, atol=1e-6)


def test_actor_output_bounded() -> None:
    params = mlp_init(jax.random.PRNGKey(0), SIZES)
    out = actor_apply(params, 1e3 * jnp.ones((3, 5)))
    assert out.shape == (3, 2)
    assert np.all(np.abs(out) <= 1.0)


def test_bad_activation_and_sizes() -> None:
    params = mlp_init(jax.random.PRNGKey(0), SIZES)
    with pytest.raises(ValueError, match="hidden_activation"):
        mlp_apply(params, jnp.ones(5), "sigmoid")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="layer_sizes"):
        mlp_init(jax.random.PRNGKey(0), (5,))


def test_flatten_layout_and_round_trip() -> None:
    params = mlp_init(jax.random.PRNGKey(0), SIZES)
    flat = flatten_mlp(params)
    assert flat.shape == (num_mlp_params(SIZES),) == (5 * 7 + 7 + 7 * 3 + 3 + 3 * 2 + 2,)
    assert flat.dtype == jnp.float32
    np.testing.assert_array_equal(flat[:35], np.asarray(params[0]["W"]).ravel())
    np.testing.assert_array_equal(flat[35:42], params[0]["b"])
    back = unflatten_mlp(flat, SIZES)
    for a, b in zip(params, back, strict=True):
        np.testing.assert_array_equal(a["W"], b["W"])
        np.testing.assert_array_equal(a["b"], b["b"])
    with pytest.raises(ValueError, match="shape"):
        unflatten_mlp(flat[:-1], SIZES)


def test_unflatten_under_vmap() -> None:
    flats = jnp.stack([flatten_mlp(mlp_init(jax.random.PRNGKey(i), SIZES)) for i in range(3)])
    x = jnp.ones((3, 5))
    out = jax.vmap(lambda f, o: actor_apply(unflatten_mlp(f, SIZES), o))(flats, x)
    for i in range(3):
        np.testing.assert_allclose(out[i], actor_apply(unflatten_mlp(flats[i], SIZES), x[i]), atol=1e-6)


class _Tree(NamedTuple):
    net: list
    count: jax.Array


def test_named_arrays_round_trip() -> None:
    tree = _Tree(net=mlp_init(jax.random.PRNGKey(0), (2, 3)), count=jnp.int32(7))
    arrays = pytree_to_arrays(tree)
    assert set(arrays) == {"net.0.W", "net.0.b", "count"}
    assert all(isinstance(v, np.ndarray) for v in arrays.values())
    back = pytree_from_arrays(arrays, tree)
    np.testing.assert_array_equal(back.net[0]["W"], tree.net[0]["W"])
    assert back.count.dtype == jnp.int32 and int(back.count) == 7
    with pytest.raises(ValueError, match="missing"):
        pytree_from_arrays({"count": arrays["count"]}, tree)
    with pytest.raises(ValueError, match="shape"):
        pytree_from_arrays({**arrays, "net.0.b": np.zeros(4)}, tree)
