"""Running observation normalisation for OpenAI-ES (Salimans et al. 2017 normalise MuJoCo observations).

The policy sees ``(obs - mean) / std`` of every observation the offspring saw in earlier generations. ES
searches in the parameters of that normalised policy; to run or ship one, the normalisation is folded into its
first layer (:func:`fold_into_first_layer`), so the result is a plain MLP on raw observations and everything
that runs policies (evaluation, Ray workers, ``policy.npz``, videos) stays as it is.

Why (measured, ``docs/results/es-reach``): psrab observes the reach target in metres, a 0.5 x 0.7 x 0.5 m box,
while the robot terms are scaled to about [-1, 1]; an ES policy then barely responds to where the target is
(it "puts the gripper in the center of the boundary", as the PSRAB paper says of its own ES). Normalised, the
target weighs as much as any other input: reach success 0.58 after 25600 episodes (seed 0) instead of 0.10.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import numpy.typing as npt

MIN_STD = 0.1
"""Floor of the normalising std (ours): an input that hardly varies (the start pose) is not blown up."""


class ObservationMoments(NamedTuple):
    """Count, sum and sum of squares of observations, float64 (exact to add in any grouping of episodes)."""

    count: float
    """Observations counted."""
    total: npt.NDArray[np.float64]
    """Their sum, ``(obs_dim,)``."""
    total_squares: npt.NDArray[np.float64]
    """Their sum of squares, ``(obs_dim,)``."""

    @classmethod
    def empty(cls, obs_dim: int) -> ObservationMoments:
        """No observations yet: :meth:`mean_std` is then the identity (0, 1)."""
        return cls(0.0, np.zeros(obs_dim), np.zeros(obs_dim))

    def __add__(self, other: ObservationMoments) -> ObservationMoments:  # type: ignore[override]
        return ObservationMoments(
            self.count + other.count, self.total + other.total, self.total_squares + other.total_squares
        )

    def mean_std(self) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
        """Mean and std ``(obs_dim,)`` each; std at least :data:`MIN_STD`; (0, 1) before any observation."""
        if self.count == 0:
            return np.zeros_like(self.total), np.ones_like(self.total)
        mean = self.total / self.count
        variance = np.maximum(self.total_squares / self.count - mean**2, MIN_STD**2)
        return mean, np.sqrt(variance)


def episode_moments(
    observation_sums: npt.ArrayLike, observation_square_sums: npt.ArrayLike, lengths: npt.ArrayLike
) -> ObservationMoments:
    """Moments of many episodes from their per-episode sums ``(..., obs_dim)`` and ``lengths`` ``(...)``, added
    in row-major order of the episodes (so the result does not depend on how the episodes were batched)."""
    sums = np.asarray(observation_sums, np.float64)
    squares = np.asarray(observation_square_sums, np.float64)
    obs_dim = sums.shape[-1]
    return ObservationMoments(
        float(np.sum(lengths)), sums.reshape(-1, obs_dim).sum(axis=0), squares.reshape(-1, obs_dim).sum(axis=0)
    )


def fold_into_first_layer(
    flat_params: jax.Array, layer_sizes: tuple[int, ...], mean: npt.ArrayLike, std: npt.ArrayLike
) -> jax.Array:
    """Flat MLPs ``(..., n_params)`` that act on raw observations as ``flat_params`` act on ``(obs - mean) / std``.

    First layer ``y = ((x - mean) / std) W + b`` becomes ``x W' + b'`` with ``W' = W / std[:, None]`` and
    ``b' = b - (mean / std) W`` (layout of :func:`psrab.learn.networks.flatten_mlp`: ``W`` (in, out) row-major,
    then ``b``). Later layers are unchanged.
    """
    n_in, n_out = int(layer_sizes[0]), int(layer_sizes[1])
    flat = jnp.asarray(flat_params, jnp.float32)
    W = flat[..., : n_in * n_out].reshape(*flat.shape[:-1], n_in, n_out)
    b = flat[..., n_in * n_out : n_in * n_out + n_out]
    inverse_std = jnp.asarray(1.0 / np.asarray(std, np.float64), jnp.float32)
    shift = jnp.asarray(np.asarray(mean, np.float64) / np.asarray(std, np.float64), jnp.float32)
    W_folded = W * inverse_std[:, None]
    b_folded = b - jnp.einsum("i,...io->...o", shift, W)
    head = jnp.concatenate([W_folded.reshape(*flat.shape[:-1], n_in * n_out), b_folded], axis=-1)
    return jnp.concatenate([head, flat[..., n_in * n_out + n_out :]], axis=-1)
