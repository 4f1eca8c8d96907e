"""P policies acting at once on a batched lockstep env: OpenAI-ES's offspring, or one greedy policy in validation.

:func:`evaluate_population` runs every policy of a population on the same N task seeds and returns
returns, lengths and the info keys of :mod:`psrab.learn.vector_env`; OpenAI-ES (Salimans et al. 2017,
:mod:`psrab.learn.openai_es`) takes its fitness from it, and a training run's validation (TD3 or ES)
runs its greedy policy through it as a population of one.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Sequence

import jax
import jax.numpy as jnp
import numpy as np
import numpy.typing as npt

from psrab.learn.metrics import ANY_INFO_KEYS, FINAL_INFO_KEYS, SUM_INFO_KEYS
from psrab.learn.networks import Activation, MLPParams, actor_apply, unflatten_mlp
from psrab.learn.observation_norm import ObservationMoments, episode_moments
from psrab.learn.vector_env import EpisodeInfoTracker, LockstepVectorEnv, reset_ended


@functools.partial(jax.jit, static_argnames=("layer_sizes",))
def unflatten_population(flat_params_batch: jax.Array, layer_sizes: tuple[int, ...]) -> MLPParams:
    """P flat policies as one MLP pytree with a leading population axis (one jitted call).

    Args:
        flat_params_batch: ``(P, n_params)`` (layout of :func:`psrab.learn.networks.flatten_mlp`).
        layer_sizes: ``(obs_dim, *hidden, act_dim)`` (static).

    Returns:
        Layers ``{"W": (P, in, out), "b": (P, out)}``, the input to :func:`population_apply`.
    """
    return jax.vmap(lambda p: unflatten_mlp(p, layer_sizes))(flat_params_batch)


@functools.partial(jax.jit, static_argnames=("hidden_activation",))
def population_apply(population: MLPParams, obs: jax.Array, hidden_activation: Activation = "tanh") -> jax.Array:
    """Actions of P policies (from :func:`unflatten_population`) on their observations.

    Args:
        obs: ``(P, obs_dim)``, or ``(P, K, obs_dim)``: K observations for each policy, which then reads its
            weights once for all K (one matrix product per layer instead of K).

    Returns:
        ``(P, act_dim)`` or ``(P, K, act_dim)`` actions in [-1, 1]; ``[p]`` is policy p on ``obs[p]``.
    """
    return jax.vmap(lambda p, o: actor_apply(p, o, hidden_activation))(population, obs)


@jax.jit
def select_policies(population: MLPParams, members: jax.Array) -> MLPParams:
    """The policies ``members`` ``(G,)`` of a population, in that order (leading axis G)."""
    return jax.tree_util.tree_map(lambda leaf: leaf[members], population)


def population_act(
    flat_params_batch: jax.Array,
    obs: jax.Array,
    layer_sizes: tuple[int, ...],
    hidden_activation: Activation = "tanh",
) -> jax.Array:
    """Actions of P different policies on P observations: :func:`unflatten_population`, then
    :func:`population_apply`.

    Two jitted calls on purpose: fused into one, XLA:CPU slices the layers out of the flat rows inside the
    matrix products, about 10x slower for [400, 300] policies. To act many steps with the same policies
    (as :func:`evaluate_population` does), unflatten once and call :func:`population_apply` per step.

    Args:
        flat_params_batch: ``(P, n_params)``, row p the flat parameters of policy p (layout of
            :func:`psrab.learn.networks.flatten_mlp` for ``layer_sizes``).
        obs: ``(P, obs_dim)``, row p observed by policy p.
        layer_sizes: ``(obs_dim, *hidden, act_dim)``.
        hidden_activation: ``"tanh"`` (paper) or ``"relu"``.

    Returns:
        ``(P, act_dim)`` actions in [-1, 1].
    """
    population = unflatten_population(flat_params_batch, tuple(int(n) for n in layer_sizes))
    return population_apply(population, obs, hidden_activation)


@dataclasses.dataclass
class PopulationEvaluation:
    """Results of :func:`evaluate_population`; P offspring, N episodes each."""

    fitness: npt.NDArray[np.float64]
    """``(P,)`` mean undiscounted return over the N episodes."""
    returns: npt.NDArray[np.float64]
    """``(P, N)`` undiscounted return of each episode."""
    lengths: npt.NDArray[np.int64]
    """``(P, N)`` steps of each episode."""
    final_info: dict[str, npt.NDArray[np.float64]]
    """``(P, N)`` per present key: value at the episode's last step (NaN where unset)."""
    any_info: dict[str, npt.NDArray[np.float64]]
    """``(P, N)`` per present key: 1.0 where it was truthy at any step of the episode."""
    sum_info: dict[str, npt.NDArray[np.float64]]
    """``(P, N)`` per present key: its sum over the episode's steps (e.g. a Gymnasium env's ``reward_ctrl``)."""
    observation_sums: npt.NDArray[np.float64]
    """``(P, N, obs_dim)`` sum of the observations each episode acted on (``lengths`` of them)."""
    observation_square_sums: npt.NDArray[np.float64]
    """``(P, N, obs_dim)`` sum of their squares (with the sums: running observation normalisation)."""
    start_observations: npt.NDArray[np.float32] | None = None
    """``(P, N, obs_dim)`` each episode's first observation (after its reset), with a ``discount``; else None."""
    discounted_returns: npt.NDArray[np.float64] | None = None
    """``(P, N)`` each episode's discounted return ``sum_t discount^t r_t`` from its first step, with a ``discount``;
    else None."""

    def observation_moments(self) -> ObservationMoments:
        """Moments of all the observations of all the episodes (the same however they were batched)."""
        return episode_moments(self.observation_sums, self.observation_square_sums, self.lengths)


def evaluate_population(
    env: LockstepVectorEnv,
    population_params: jax.Array,
    task_seeds: Sequence[int],
    layer_sizes: tuple[int, ...],
    *,
    hidden_activation: Activation = "tanh",
    max_steps: int = 100_000,
    final_info_keys: Sequence[str] = FINAL_INFO_KEYS,
    any_info_keys: Sequence[str] = ANY_INFO_KEYS,
    sum_info_keys: Sequence[str] = SUM_INFO_KEYS,
    discount: float | None = None,
) -> PopulationEvaluation:
    """Run every offspring on the same N task seeds over a batched lockstep env.

    The P * N episodes (row ``r`` = offspring ``r // N`` on ``task_seeds[r % N]``) run in chunks of
    ``B = env.num_envs``; the last chunk is padded (padding results are dropped). Within a chunk all
    B episodes start together and the chunk ends when every env has terminated or been truncated;
    rewards after an env's own end are masked out (an env that ended early is reset and its further
    steps ignored, so stepping it stays legal).

    Args:
        env: ``VectorEnv`` with autoreset disabled and Box(-1, 1) actions of size ``layer_sizes[-1]``.
        population_params: ``(P, n_params)`` flat policies (e.g. :func:`psrab.learn.openai_es.offspring_params`).
        task_seeds: N reset seeds, shared by all offspring.
        layer_sizes: policy layout, ``(obs_dim, *hidden, act_dim)``.
        hidden_activation: policy hidden activation.
        max_steps: guard against an env that never ends (ValueError beyond it).
        final_info_keys, any_info_keys, sum_info_keys: info keys to aggregate when the env provides them.
        discount: also record each episode's first observation and its return discounted by this factor per step
            (``start_observations``, ``discounted_returns``), e.g. TD3's gamma to hold its critic against; None: not.

    Returns:
        :class:`PopulationEvaluation`; ``fitness`` is what :func:`psrab.learn.openai_es.tell` wants.
    """
    population_params = jnp.asarray(population_params, jnp.float32)
    seeds = np.asarray(task_seeds, dtype=np.int64)
    if population_params.ndim != 2 or seeds.ndim != 1 or seeds.size == 0:
        raise ValueError(
            f"need population_params (P, n_params) and task_seeds (N,), got {population_params.shape}, {seeds.shape}"
        )
    layer_sizes = tuple(int(n) for n in layer_sizes)
    num_pop, num_episodes = population_params.shape[0], seeds.size
    rows = num_pop * num_episodes
    num_envs = int(env.num_envs)
    returns = np.zeros(rows)
    lengths = np.zeros(rows, np.int64)
    observation_sums = np.zeros((rows, layer_sizes[0]))
    observation_square_sums = np.zeros((rows, layer_sizes[0]))
    final_info: dict[str, np.ndarray] = {}
    any_info: dict[str, np.ndarray] = {}
    sum_info: dict[str, np.ndarray] = {}
    start_observations = np.zeros((rows, layer_sizes[0]), np.float32)
    discounted_returns = np.zeros(rows)

    population = unflatten_population(population_params, layer_sizes)  # once, not per step (population_act)
    # Chunks start at multiples of B and offspring at multiples of N, so each chunk splits into runs of
    # `group` = gcd(B, N) consecutive rows of one offspring: each run's policy reads its weights once per step.
    group = math.gcd(num_envs, num_episodes)
    for start in range(0, rows, num_envs):
        row = np.minimum(np.arange(start, start + num_envs), rows - 1)  # pad with the last row
        valid = np.arange(start, start + num_envs) < rows
        row_seeds = seeds[row % num_episodes]
        members = row[::group] // num_episodes
        whole = np.array_equal(members, np.arange(num_pop))
        params = population if whole else select_policies(population, jnp.asarray(members))
        obs = reset_ended(env, np.ones(num_envs, bool), row_seeds)
        chunk_start = obs.copy()
        active = np.ones(num_envs, bool)
        chunk_return = np.zeros(num_envs)
        chunk_discounted, weight = np.zeros(num_envs), 1.0
        chunk_length = np.zeros(num_envs, np.int64)
        chunk_sums = np.zeros((num_envs, layer_sizes[0]))
        chunk_square_sums = np.zeros((num_envs, layer_sizes[0]))
        tracker = EpisodeInfoTracker(num_envs, final_info_keys, any_info_keys, sum_info_keys)
        for _ in range(max_steps):
            seen = np.where(active[:, None], np.asarray(obs, np.float64), 0.0)
            chunk_sums += seen
            chunk_square_sums += seen * seen
            grouped = np.asarray(obs, np.float32).reshape(num_envs // group, group, -1)
            action = np.asarray(population_apply(params, grouped, hidden_activation)).reshape(num_envs, -1)
            obs, reward, terminated, truncated, info = env.step(action)
            ended = np.asarray(terminated, bool) | np.asarray(truncated, bool)
            chunk_return += np.where(active, np.asarray(reward, np.float64), 0.0)
            if discount is not None:
                chunk_discounted += weight * np.where(active, np.asarray(reward, np.float64), 0.0)
                weight *= discount
            chunk_length += active
            tracker.update(info, active, active & ended)
            active &= ~ended
            if not active.any():
                break
            if ended.any():  # keep finished envs steppable; their results are masked
                obs = reset_ended(env, ended, row_seeds[ended])
        else:
            raise ValueError(f"episodes did not end within max_steps={max_steps}")
        out = row[valid]
        returns[out] = chunk_return[valid]
        lengths[out] = chunk_length[valid]
        observation_sums[out] = chunk_sums[valid]
        observation_square_sums[out] = chunk_square_sums[valid]
        start_observations[out] = chunk_start[valid]
        discounted_returns[out] = chunk_discounted[valid]
        for table, chunk, fill in zip(
            (final_info, any_info, sum_info), tracker.take(valid), (np.nan, 0.0, np.nan), strict=True
        ):
            for key, values in chunk.items():
                table.setdefault(key, np.full(rows, fill))[out] = values

    shape = (num_pop, num_episodes)
    return PopulationEvaluation(
        fitness=returns.reshape(shape).mean(axis=1),
        returns=returns.reshape(shape),
        lengths=lengths.reshape(shape),
        final_info={key: v.reshape(shape) for key, v in final_info.items()},
        any_info={key: v.reshape(shape) for key, v in any_info.items()},
        sum_info={key: v.reshape(shape) for key, v in sum_info.items()},
        observation_sums=observation_sums.reshape(*shape, -1),
        observation_square_sums=observation_square_sums.reshape(*shape, -1),
        start_observations=None if discount is None else start_observations.reshape(*shape, -1),
        discounted_returns=None if discount is None else discounted_returns.reshape(shape),
    )
