"""Multilayer perceptrons as plain JAX pytrees, and their flat-vector form.

Used by both learners of "Policy search with redundant action bias" (CoRL 2021): the TD3 actor and
twin critics ([400, 300] ReLU, Fujimoto et al. 2018) and the OpenAI-ES policy ([400, 300] tanh,
Salimans et al. 2017). An MLP is a list of layers, each a dict ``{"W": (in, out), "b": (out,)}``
of float32 arrays; that is a pytree, so ``jax.jit``, ``jax.grad``, ``optax`` and ``jax.vmap`` work on
it directly. ES searches over one flat float32 vector; :func:`flatten_mlp` and :func:`unflatten_mlp`
convert with a fixed, documented layout (layer by layer, ``W`` row-major then ``b``), so a flat vector
is meaningful without the pytree that produced it. :func:`pytree_to_arrays` and
:func:`pytree_from_arrays` turn any learner state pytree into named numpy arrays for ``.npz`` checkpoints.
"""

from __future__ import annotations

import itertools
from collections.abc import Mapping, Sequence
from typing import Literal, TypeVar

import jax
import jax.numpy as jnp
import numpy as np
import numpy.typing as npt

Layer = dict[str, jax.Array]
MLPParams = list[Layer]
Activation = Literal["relu", "tanh"]
T = TypeVar("T")

_ACTIVATIONS = {"relu": jax.nn.relu, "tanh": jnp.tanh}


def _check_activation(name: str, what: str) -> None:
    if name not in _ACTIVATIONS:
        raise ValueError(f"{what} must be one of {sorted(_ACTIVATIONS)}, got {name!r}")


def _check_layer_sizes(layer_sizes: Sequence[int]) -> tuple[int, ...]:
    sizes = tuple(int(n) for n in layer_sizes)
    if len(sizes) < 2 or any(n < 1 for n in sizes):
        raise ValueError(
            f"layer_sizes must hold at least an input and an output size, all >= 1, got {tuple(layer_sizes)}"
        )
    return sizes


def hidden_layer_sizes(hidden_sizes: Sequence[int], what: str = "hidden_sizes") -> tuple[int, ...]:
    """The hidden layer widths as a (hashable) tuple; refused unless there is at least one and all are >= 1
    (no hidden layer would make the policy and critics linear, which a config should say, not imply)."""
    sizes = tuple(int(n) for n in hidden_sizes)
    if not sizes or min(sizes) < 1:
        raise ValueError(f"{what} must be one or more layer widths >= 1, got {tuple(hidden_sizes)}")
    return sizes


def mlp_init(key: jax.Array, layer_sizes: Sequence[int], layer_norm: bool = False) -> MLPParams:
    """Initialise an MLP with fan-in uniform weights (PyTorch ``nn.Linear`` default, as TD3's code).

    Every weight and bias of a layer with fan-in ``m`` is drawn from ``U(-1/sqrt(m), 1/sqrt(m))``.

    Args:
        key: a ``jax.random.PRNGKey``; the same key gives the same parameters.
        layer_sizes: ``(input_dim, hidden_1, ..., output_dim)``, e.g. ``(27, 400, 300, 8)``.
        layer_norm: give every hidden layer a ``"gain"`` (out,) of ones: :func:`mlp_apply` then normalises the
            layer's pre-activations (Ba et al. 2016) and scales them by it. Drawn keys are the same either way.

    Returns:
        A list of ``len(layer_sizes) - 1`` dicts ``{"W": (in, out), "b": (out,)}`` (hidden ones with ``"gain"``
        where ``layer_norm``), float32.
    """
    sizes = _check_layer_sizes(layer_sizes)
    keys = jax.random.split(key, len(sizes) - 1)
    params: MLPParams = []
    for layer_key, fan_in, fan_out in zip(keys, sizes[:-1], sizes[1:], strict=True):
        w_key, b_key = jax.random.split(layer_key)
        bound = 1.0 / jnp.sqrt(jnp.float32(fan_in))
        params.append(
            {
                "W": jax.random.uniform(w_key, (fan_in, fan_out), jnp.float32, -bound, bound),
                "b": jax.random.uniform(b_key, (fan_out,), jnp.float32, -bound, bound),
            }
        )
    if layer_norm:
        for layer in params[:-1]:
            layer["gain"] = jnp.ones_like(layer["b"])
    return params


LAYER_NORM_EPSILON = 1e-5
"""Added to the variance of a layer's pre-activations before its square root (as PyTorch's ``LayerNorm``)."""


def _normalised(x: jax.Array) -> jax.Array:
    """``(x - mean) / sqrt(var + eps)`` over the last axis (layer normalisation without its gain and shift)."""
    mean = jnp.mean(x, axis=-1, keepdims=True)
    return (x - mean) * jax.lax.rsqrt(jnp.var(x, axis=-1, keepdims=True) + LAYER_NORM_EPSILON)


def mlp_apply(
    params: MLPParams,
    x: jax.Array,
    hidden_activation: Activation = "relu",
    output_activation: Activation | None = None,
) -> jax.Array:
    """Evaluate an MLP.

    Args:
        params: as returned by :func:`mlp_init`.
        x: inputs, shape ``(..., input_dim)``; any leading batch axes.
        hidden_activation: ``"relu"`` (TD3) or ``"tanh"`` (ES), applied after every hidden layer (a layer with a
            ``"gain"`` is layer-normalised first: ``gain * (z - mean z) / sqrt(var z + eps)``, z its pre-activations).
        output_activation: ``None`` (linear output, critics) or ``"tanh"`` (actors: actions in [-1, 1]).

    Returns:
        Outputs, shape ``(..., output_dim)``.
    """
    _check_activation(hidden_activation, "hidden_activation")
    if output_activation is not None:
        _check_activation(output_activation, "output_activation")
    hidden = _ACTIVATIONS[hidden_activation]
    for layer in params[:-1]:
        x = x @ layer["W"] + layer["b"]
        if "gain" in layer:
            x = layer["gain"] * _normalised(x)
        x = hidden(x)
    x = x @ params[-1]["W"] + params[-1]["b"]
    if output_activation is not None:
        x = _ACTIVATIONS[output_activation](x)
    return x


def actor_apply(params: MLPParams, obs: jax.Array, hidden_activation: Activation = "relu") -> jax.Array:
    """Actor (tanh-output MLP): obs ``(..., obs_dim)`` -> actions ``(..., act_dim)`` in [-1, 1]."""
    return mlp_apply(params, obs, hidden_activation, output_activation="tanh")


def mlp_layer_sizes(params: MLPParams) -> tuple[int, ...]:
    """``(input_dim, hidden_1, ..., output_dim)`` of an MLP, read from its weight shapes."""
    return (int(params[0]["W"].shape[0]), *(int(layer["W"].shape[1]) for layer in params))


def num_mlp_params(layer_sizes: Sequence[int]) -> int:
    """Number of scalars in an MLP of these sizes (length of its flat vector)."""
    sizes = _check_layer_sizes(layer_sizes)
    return sum(n_in * n_out + n_out for n_in, n_out in itertools.pairwise(sizes))


def flatten_mlp(params: MLPParams) -> jax.Array:
    """Concatenate an MLP into one float32 vector of length :func:`num_mlp_params`.

    Layout: for each layer in order, ``W.ravel()`` (row-major, shape ``(in, out)``) then ``b``.
    """
    return jnp.concatenate([jnp.concatenate([layer["W"].ravel(), layer["b"]]) for layer in params]).astype(jnp.float32)


def unflatten_mlp(flat: jax.Array, layer_sizes: Sequence[int]) -> MLPParams:
    """Inverse of :func:`flatten_mlp`: a flat vector ``(num_mlp_params(layer_sizes),)`` -> MLP pytree.

    Pure slicing and reshaping, so it works under ``jit`` and ``vmap`` (``layer_sizes`` must be static).
    """
    sizes = _check_layer_sizes(layer_sizes)
    expected = num_mlp_params(sizes)
    if flat.shape != (expected,):
        raise ValueError(f"flat must have shape ({expected},) for layer_sizes {sizes}, got {flat.shape}")
    params: MLPParams = []
    offset = 0
    for n_in, n_out in itertools.pairwise(sizes):
        w = flat[offset : offset + n_in * n_out].reshape(n_in, n_out)
        offset += n_in * n_out
        b = flat[offset : offset + n_out]
        offset += n_out
        params.append({"W": w, "b": b})
    return params


def _path_name(path: tuple) -> str:
    parts = []
    for entry in path:
        if isinstance(entry, jax.tree_util.DictKey):
            parts.append(str(entry.key))
        elif isinstance(entry, jax.tree_util.SequenceKey):
            parts.append(str(entry.idx))
        elif isinstance(entry, jax.tree_util.GetAttrKey):
            parts.append(entry.name)
        else:
            parts.append(str(entry).strip(".[]'\""))
    return ".".join(parts)


def pytree_to_arrays(tree: object) -> dict[str, np.ndarray]:
    """Flatten any pytree of arrays into ``{"a.0.W": np.ndarray, ...}`` for ``np.savez`` (no pickle).

    Names join the path entries (dict keys, sequence indices, NamedTuple field names) with dots.
    """
    leaves, _ = jax.tree_util.tree_flatten_with_path(tree)
    arrays = {_path_name(path): np.asarray(leaf) for path, leaf in leaves}
    if len(arrays) != len(leaves):
        raise ValueError("pytree has leaves whose path names collide")
    return arrays


def pytree_from_arrays(arrays: Mapping[str, npt.ArrayLike], template: T) -> T:
    """Inverse of :func:`pytree_to_arrays`: fill the structure of ``template`` from named arrays.

    Each array must have the shape of the template's leaf; it is cast to the leaf's dtype. The template
    may hold ``jax.ShapeDtypeStruct`` leaves (from ``jax.eval_shape``).

    Raises:
        ValueError: on a missing, unexpected or wrongly shaped array.
    """
    leaves, treedef = jax.tree_util.tree_flatten_with_path(template)
    names = [_path_name(path) for path, _ in leaves]
    missing = sorted(set(names) - set(arrays))
    unexpected = sorted(set(arrays) - set(names))
    if missing or unexpected:
        raise ValueError(f"arrays do not match the template: missing {missing}, unexpected {unexpected}")
    new_leaves = []
    for name, (_, leaf) in zip(names, leaves, strict=True):
        value = np.asarray(arrays[name])
        shape = tuple(leaf.shape) if hasattr(leaf, "shape") else np.shape(leaf)
        if value.shape != shape:
            raise ValueError(f"array {name!r} must have shape {shape}, got {value.shape}")
        new_leaves.append(jnp.asarray(value, dtype=leaf.dtype if hasattr(leaf, "dtype") else None))
    return jax.tree_util.tree_unflatten(treedef, new_leaves)
