"""OpenAI evolution strategy (OpenAI-ES), Salimans et al. 2017, "Evolution Strategies as a Scalable
Alternative to Reinforcement Learning".

The black-box learner of "Policy search with redundant action bias" (CoRL 2021, eq. 5-6): an isotropic
Gaussian search distribution N(theta, sigma^2 I) over the flat parameters of a [400, 300] tanh policy,
fixed sigma 0.05; mirrored sampling (offspring pair k is theta + sigma eps_k and theta - sigma eps_k);
centered-rank fitness shaping u_i (:func:`psrab.learn.fitness.centered_ranks`); gradient estimate
``g = 1/(n sigma) sum_i u_i eps_i``; momentum SGD ascent ``v = 0.9 v + 0.1 g`` and
``theta = (1 - wd) theta + lr v`` with lr 1e-2 and weight decay wd 1e-3 applied to the weights directly
(the PSRAB authors' update);
each offspring evaluated on N episodes, all offspring of a generation on the same N task seeds;
fitness = undiscounted return, mean over those episodes.

Noise is never shipped: eps_k of generation t is regenerated from ``(base_seed, t, k)``
(:func:`pair_noise`), so distributed workers exchange :class:`OffspringSpecs` and fitness values only.
:func:`tell` is deterministic, so a worker that knows the specs and fitnesses can replay the update.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Sequence
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import numpy.typing as npt

from psrab.learn.fitness import centered_ranks
from psrab.learn.networks import Activation, MLPParams, actor_apply, flatten_mlp, mlp_init, unflatten_mlp
from psrab.learn.vector_env import ANY_INFO_KEYS, FINAL_INFO_KEYS, EpisodeInfoTracker, reset_ended


@dataclasses.dataclass(frozen=True)
class ESConfig:
    """Hyper-parameters of OpenAI-ES; defaults are the paper's / authors' (METHOD.md, OpenAI-ES)."""

    population_size: int = 128
    """Offspring per generation, n; even (mirrored pairs)."""
    sigma: float = 0.05
    """Fixed std of the search distribution (parameter units)."""
    learning_rate: float = 1e-2
    """Step size of momentum SGD."""
    momentum: float = 0.9
    """v <- momentum * v + (1 - momentum) * step."""
    weight_decay: float = 1e-3
    """Share of the weights decayed each generation: theta <- (1 - weight_decay) theta + lr v (authors)."""
    episodes_per_offspring: int = 4
    """N episodes per offspring, the same N task seeds for the whole generation (ours: 4)."""
    hidden_sizes: tuple[int, ...] = (400, 300)
    """Hidden layer widths of the policy."""
    hidden_activation: Activation = "tanh"
    """Hidden activation of the policy (output is always tanh)."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "hidden_sizes", tuple(int(n) for n in self.hidden_sizes))  # hashable
        if self.population_size < 2 or self.population_size % 2:
            raise ValueError(f"population_size must be even and >= 2, got {self.population_size}")
        if self.sigma <= 0:
            raise ValueError(f"sigma must be > 0, got {self.sigma}")
        if not 0.0 <= self.momentum < 1.0:
            raise ValueError(f"momentum must be in [0, 1), got {self.momentum}")
        if self.episodes_per_offspring < 1:
            raise ValueError(f"episodes_per_offspring must be >= 1, got {self.episodes_per_offspring}")


class ESState(NamedTuple):
    """Search distribution mean, optimiser state and counters."""

    theta: jax.Array
    """Mean of the search distribution, flat policy parameters ``(n_params,)`` float32."""
    velocity: jax.Array
    """Momentum buffer ``(n_params,)`` float32."""
    generation: int
    """Index t of the generation :func:`ask` samples next."""
    base_seed: int
    """Root of all offspring noise seeds."""


class OffspringSpecs(NamedTuple):
    """Which offspring to evaluate, as integers only.

    Offspring i is ``theta + sign[i] * sigma * pair_noise(base_seed, generation, pair[i])``.
    """

    generation: int
    """Generation t the offspring belong to."""
    pair: npt.NDArray[np.int32]
    """Mirrored-pair index k of each offspring, ``(P,)``."""
    sign: npt.NDArray[np.float32]
    """+1 or -1 for each offspring, ``(P,)``."""

    def select(self, indices: npt.ArrayLike) -> OffspringSpecs:
        """The sub-population at ``indices`` (e.g. one worker's share)."""
        idx = np.asarray(indices)
        return OffspringSpecs(self.generation, self.pair[idx], self.sign[idx])


def policy_layer_sizes(obs_dim: int, act_dim: int, config: ESConfig) -> tuple[int, ...]:
    """``(obs_dim, *hidden_sizes, act_dim)``, the layout of the flat parameter vector."""
    return (int(obs_dim), *config.hidden_sizes, int(act_dim))


def es_init(key: jax.Array, obs_dim: int, act_dim: int, config: ESConfig, base_seed: int) -> ESState:
    """Fresh state: theta from a fan-in uniform MLP init, zero velocity, generation 0.

    Args:
        key: ``jax.random.PRNGKey`` for the initial policy.
        obs_dim, act_dim: policy input and output sizes.
        config: hyper-parameters.
        base_seed: int in [0, 2**32), root of the offspring noise seeds.
    """
    if not 0 <= base_seed < 2**32:
        raise ValueError(f"base_seed must be in [0, 2**32), got {base_seed}")
    theta = flatten_mlp(mlp_init(key, policy_layer_sizes(obs_dim, act_dim, config)))
    return ESState(theta=theta, velocity=jnp.zeros_like(theta), generation=0, base_seed=int(base_seed))


def _generation_key(base_seed: int, generation: int) -> jax.Array:
    return jax.random.fold_in(jax.random.PRNGKey(base_seed), generation)


@functools.partial(jax.jit, static_argnames=("n_params",))
def _pair_noise_batch(generation_key: jax.Array, pairs: jax.Array, n_params: int) -> jax.Array:
    return jax.vmap(lambda k: jax.random.normal(jax.random.fold_in(generation_key, k), (n_params,)))(pairs)


def pair_noise(base_seed: int, generation: int, pairs: npt.ArrayLike, n_params: int) -> jax.Array:
    """Standard-normal noise eps_k of pairs ``k`` in generation ``t``, regenerated from the integers.

    The key of pair k is ``fold_in(fold_in(PRNGKey(base_seed), t), k)`` (JAX threefry: the same numbers
    on every machine and backend).

    Args:
        pairs: pair indices, ``(K,)`` ints.
        n_params: length of theta.

    Returns:
        ``(K, n_params)`` float32.
    """
    return _pair_noise_batch(_generation_key(base_seed, generation), jnp.asarray(pairs, jnp.uint32), int(n_params))


def ask(state: ESState, config: ESConfig) -> OffspringSpecs:
    """Offspring of generation ``state.generation``: pairs 0..n/2-1, each as (+1, -1), interleaved.

    Returns:
        :class:`OffspringSpecs` of length ``config.population_size``: offspring ``2k`` is ``+eps_k``,
        offspring ``2k + 1`` is ``-eps_k``.
    """
    n = config.population_size
    pair = np.repeat(np.arange(n // 2, dtype=np.int32), 2)
    sign = np.tile(np.array([1.0, -1.0], np.float32), n // 2)
    return OffspringSpecs(state.generation, pair, sign)


def offspring_params(state: ESState, specs: OffspringSpecs, config: ESConfig) -> jax.Array:
    """Flat parameters of the offspring in ``specs``: ``(P, n_params)`` float32."""
    if specs.generation != state.generation:
        raise ValueError(f"specs are for generation {specs.generation}, state is at {state.generation}")
    pairs, inverse = np.unique(specs.pair, return_inverse=True)
    noise = pair_noise(state.base_seed, specs.generation, pairs, state.theta.shape[0])  # each pair once
    if pairs.size < specs.pair.size:  # mirrored offspring share their pair's noise
        noise = noise[jnp.asarray(inverse)]
    return state.theta[None, :] + config.sigma * jnp.asarray(specs.sign)[:, None] * noise


def es_gradient(state: ESState, specs: OffspringSpecs, utilities: npt.ArrayLike, sigma: float) -> jax.Array:
    """Search-gradient estimate ``g = 1/(n sigma) sum_i u_i sign_i eps_{pair_i}``, shape ``(n_params,)``.

    Args:
        specs: the n evaluated offspring.
        utilities: shaped fitness u_i, ``(n,)`` (e.g. centered ranks), aligned with ``specs``.
        sigma: the search std the offspring were sampled with.
    """
    u = np.asarray(utilities, np.float64)
    if u.shape != specs.pair.shape:
        raise ValueError(f"utilities must have shape {specs.pair.shape}, got {u.shape}")
    pairs, inverse = np.unique(specs.pair, return_inverse=True)
    weights = np.zeros(pairs.size, np.float64)
    np.add.at(weights, inverse, u * specs.sign)  # mirrored: w_k = u_k+ - u_k-
    noise = pair_noise(state.base_seed, specs.generation, pairs, state.theta.shape[0])
    return (jnp.asarray(weights, jnp.float32) @ noise) / (u.size * sigma)


def tell(state: ESState, specs: OffspringSpecs, fitness: npt.ArrayLike, config: ESConfig) -> ESState:
    """One OpenAI-ES generation update from the offspring's fitness (higher is better).

    Centered ranks ``u`` of ``fitness``; ``g`` from :func:`es_gradient`; momentum SGD ascent with weight
    decay on the weights (PSRAB authors): ``v <- m v + (1 - m) g``, ``theta <- (1 - wd) theta + lr v``;
    generation + 1.

    Args:
        specs: from :func:`ask` for this generation (or any subset that was evaluated).
        fitness: ``(P,)`` aligned with ``specs``.
    """
    if specs.generation != state.generation:
        raise ValueError(f"specs are for generation {specs.generation}, state is at {state.generation}")
    utilities = centered_ranks(fitness)
    g = es_gradient(state, specs, utilities, config.sigma)
    velocity = config.momentum * state.velocity + (1.0 - config.momentum) * g
    theta = (1.0 - config.weight_decay) * state.theta + config.learning_rate * velocity
    return ESState(theta=theta, velocity=velocity, generation=state.generation + 1, base_seed=state.base_seed)


def es_state_to_arrays(state: ESState) -> dict[str, np.ndarray]:
    """``{"theta", "velocity", "generation", "base_seed"}`` as numpy arrays, for ``np.savez``."""
    return {
        "theta": np.asarray(state.theta),
        "velocity": np.asarray(state.velocity),
        "generation": np.asarray(state.generation, np.int64),
        "base_seed": np.asarray(state.base_seed, np.int64),
    }


def es_state_from_arrays(arrays: dict[str, npt.ArrayLike]) -> ESState:
    """Inverse of :func:`es_state_to_arrays`."""
    theta = jnp.asarray(arrays["theta"], jnp.float32)
    velocity = jnp.asarray(arrays["velocity"], jnp.float32)
    if theta.ndim != 1 or velocity.shape != theta.shape:
        raise ValueError(f"theta and velocity must both have shape (n_params,), got {theta.shape}, {velocity.shape}")
    return ESState(theta, velocity, int(np.asarray(arrays["generation"])), int(np.asarray(arrays["base_seed"])))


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
    """Actions of P policies (from :func:`unflatten_population`) on P observations ``(P, obs_dim)``.

    Returns:
        ``(P, act_dim)`` actions in [-1, 1]; row p is policy p on ``obs[p]``.
    """
    return jax.vmap(lambda p, o: actor_apply(p, o, hidden_activation))(population, obs)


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


def evaluate_population(
    env: Any,
    population_params: jax.Array,
    task_seeds: Sequence[int],
    layer_sizes: tuple[int, ...],
    *,
    hidden_activation: Activation = "tanh",
    max_steps: int = 100_000,
    final_info_keys: Sequence[str] = FINAL_INFO_KEYS,
    any_info_keys: Sequence[str] = ANY_INFO_KEYS,
) -> PopulationEvaluation:
    """Run every offspring on the same N task seeds over a batched lockstep env.

    The P * N episodes (row ``r`` = offspring ``r // N`` on ``task_seeds[r % N]``) run in chunks of
    ``B = env.num_envs``; the last chunk is padded (padding results are dropped). Within a chunk all
    B episodes start together and the chunk ends when every env has terminated or been truncated;
    rewards after an env's own end are masked out (an env that ended early is reset and its further
    steps ignored, so stepping it stays legal).

    Args:
        env: ``VectorEnv`` with autoreset disabled and Box(-1, 1) actions of size ``layer_sizes[-1]``.
        population_params: ``(P, n_params)`` flat policies (e.g. :func:`offspring_params`).
        task_seeds: N reset seeds, shared by all offspring.
        layer_sizes: policy layout, ``(obs_dim, *hidden, act_dim)``.
        hidden_activation: policy hidden activation.
        max_steps: guard against an env that never ends (ValueError beyond it).
        final_info_keys, any_info_keys: info keys to aggregate when the env provides them.

    Returns:
        :class:`PopulationEvaluation`; ``fitness`` is what :func:`tell` wants.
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
    final_info: dict[str, np.ndarray] = {}
    any_info: dict[str, np.ndarray] = {}

    population = unflatten_population(population_params, layer_sizes)  # once, not per step (population_act)
    for start in range(0, rows, num_envs):
        row = np.minimum(np.arange(start, start + num_envs), rows - 1)  # pad with the last row
        valid = np.arange(start, start + num_envs) < rows
        row_seeds = seeds[row % num_episodes]
        offspring = jnp.asarray(row // num_episodes)
        params = jax.tree_util.tree_map(lambda leaf, idx=offspring: leaf[idx], population)
        obs = reset_ended(env, np.ones(num_envs, bool), row_seeds)
        active = np.ones(num_envs, bool)
        chunk_return = np.zeros(num_envs)
        chunk_length = np.zeros(num_envs, np.int64)
        tracker = EpisodeInfoTracker(num_envs, final_info_keys, any_info_keys)
        for _ in range(max_steps):
            action = np.asarray(population_apply(params, jnp.asarray(obs, jnp.float32), hidden_activation))
            obs, reward, terminated, truncated, info = env.step(action)
            ended = np.asarray(terminated, bool) | np.asarray(truncated, bool)
            chunk_return += np.where(active, np.asarray(reward, np.float64), 0.0)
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
        chunk_final, chunk_any = tracker.take(valid)
        for key, values in chunk_final.items():
            final_info.setdefault(key, np.full(rows, np.nan))[out] = values
        for key, values in chunk_any.items():
            any_info.setdefault(key, np.zeros(rows))[out] = values

    shape = (num_pop, num_episodes)
    return PopulationEvaluation(
        fitness=returns.reshape(shape).mean(axis=1),
        returns=returns.reshape(shape),
        lengths=lengths.reshape(shape),
        final_info={key: v.reshape(shape) for key, v in final_info.items()},
        any_info={key: v.reshape(shape) for key, v in any_info.items()},
    )
