"""How a critic's value changes along directions in action space: |Q(s, a + eps u) - Q(s, a)| against eps.

The critic-nullspace bias (``bias.critic``, ours; the proposal of "Policy search with redundant action bias", CoRL
2021, sec. 6) keeps the bias orthogonal to g = grad_a Q1(s, a), so Q changes along it only to second order: the mean
change grows as eps^2, a log-log slope of 2, where along a bias that ignores g it grows as eps, a slope of 1. The
values are computed in float64 (``jax.enable_x64``) so that small changes are not lost in float32 rounding of Q.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import numpy.typing as npt

from psrab.learn.networks import MLPParams
from psrab.learn.td3 import critic_apply


def value_changes(
    critic: MLPParams, obs: npt.ArrayLike, action: npt.ArrayLike, directions: npt.ArrayLike, scales: npt.ArrayLike
) -> np.ndarray:
    """|Q(s, a + eps u) - Q(s, a)| for each scale eps and each (s, a, u).

    Args:
        critic: one critic's parameters.
        obs: observations s (B, obs_dim); action: actions a (B, act_dim); directions: u (B, act_dim), in action units.
        scales: eps (S,), action units per unit of u.
    Returns:
        shape (S, B), in Q's units.
    """
    with jax.enable_x64(True):
        params = jax.tree_util.tree_map(lambda x: jnp.asarray(x, jnp.float64), critic)
        obs, action = jnp.asarray(obs, jnp.float64), jnp.asarray(action, jnp.float64)
        steps = jnp.asarray(scales, jnp.float64)[:, None, None] * jnp.asarray(directions, jnp.float64)[None]
        changed = critic_apply(params, jnp.broadcast_to(obs, steps.shape[:2] + obs.shape[-1:]), action + steps)
        return np.abs(np.asarray(changed - critic_apply(params, obs, action)[None]))


def log_log_slope(scales: npt.ArrayLike, changes: npt.ArrayLike) -> float:
    """The least-squares slope of log(mean over B of ``changes`` (S, B)) against log(``scales`` (S,)): 1 for a change
    of first order in eps, 2 for one of second order."""
    return float(np.polyfit(np.log(np.asarray(scales)), np.log(np.mean(np.asarray(changes), axis=1)), 1)[0])
