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
fitness = undiscounted return, mean over those episodes. Optionally (``normalize_observations``, as Salimans et
al. 2017 do for MuJoCo) the policy sees observations normalised by the running moments of all observations of
earlier generations (:mod:`psrab.learn.observation_norm`); the normalisation is folded into the first layer of
every policy that runs (:func:`acting_params`).

Noise is never shipped: eps_k of generation t is regenerated from ``(base_seed, t, k)``
(:func:`pair_noise`), so distributed workers exchange :class:`OffspringSpecs` and fitness values only.
:func:`tell` is deterministic, so a worker that knows the specs and fitnesses can replay the update.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
from collections.abc import Sequence
from typing import NamedTuple, Protocol

import jax
import jax.numpy as jnp
import numpy as np
import numpy.typing as npt

from psrab.learn.fitness import centered_ranks
from psrab.learn.networks import Activation, flatten_mlp, hidden_layer_sizes, mlp_init
from psrab.learn.observation_norm import ObservationMoments, fold_into_first_layer
from psrab.learn.population import PopulationEvaluation, evaluate_population
from psrab.learn.vector_env import LockstepVectorEnv


@dataclasses.dataclass(frozen=True)
class ESConfig:
    """Hyper-parameters of OpenAI-ES; defaults are the paper's / authors' (docs/method.md, OpenAI-ES)."""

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
    normalize_observations: bool = False
    """Normalise observations by the running mean and std of all earlier generations' (Salimans et al. 2017;
    the PSRAB paper does not say; False: the env's fixed scaling only)."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "hidden_sizes", hidden_layer_sizes(self.hidden_sizes, "es.hidden_sizes"))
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
    observations: ObservationMoments | None = None
    """Moments of every observation seen so far, which normalise the policy's input; None: no normalisation."""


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
    observations = ObservationMoments.empty(obs_dim) if config.normalize_observations else None
    return ESState(theta, jnp.zeros_like(theta), 0, int(base_seed), observations)


@functools.partial(jax.jit, static_argnames=("n_params",))
def _pair_noise_batch(base_seed: jax.Array, generation: jax.Array, pairs: jax.Array, n_params: int) -> jax.Array:
    generation_key = jax.random.fold_in(jax.random.PRNGKey(base_seed), generation)
    return jax.vmap(lambda k: jax.random.normal(jax.random.fold_in(generation_key, k), (n_params,)))(pairs)


_kept_noise: dict[tuple[int, int, int], tuple[npt.NDArray[np.uint32], jax.Array]] = {}
"""``(base_seed, generation, n_params) -> (pairs, noise)``: the latest generation :func:`pair_noise` made."""


def pair_noise(base_seed: int, generation: int, pairs: npt.ArrayLike, n_params: int) -> jax.Array:
    """Standard-normal noise eps_k of pairs ``k`` in generation ``t``, regenerated from the integers.

    The key of pair k is ``fold_in(fold_in(PRNGKey(base_seed), t), k)`` (JAX threefry: the same numbers
    on every machine and backend). The latest result is kept, so asking again for the same noise or part of it
    (as the update does after the evaluation) costs no regeneration.

    Args:
        pairs: distinct pair indices, ``(K,)`` ints.
        n_params: length of theta.

    Returns:
        ``(K, n_params)`` float32, row i the noise of ``pairs[i]``.
    """
    pairs = np.asarray(pairs, np.uint32)
    key = (int(base_seed), int(generation), int(n_params))
    kept = _kept_noise.get(key)
    if kept is None or not np.isin(pairs, kept[0]).all():
        order = np.unique(pairs)
        noise = _pair_noise_batch(np.uint32(base_seed), np.uint32(generation), jnp.asarray(order), int(n_params))
        kept = (order, noise)
        _kept_noise.clear()
        _kept_noise[key] = kept
    kept_pairs, noise = kept
    rows = np.searchsorted(kept_pairs, pairs)
    return noise if np.array_equal(rows, np.arange(kept_pairs.size)) else noise[jnp.asarray(rows)]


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
    return _perturbed(state.theta, noise, jnp.asarray(inverse), jnp.asarray(specs.sign), config.sigma)


@functools.partial(jax.jit, static_argnames=("sigma",))
def _perturbed(theta: jax.Array, noise: jax.Array, rows: jax.Array, sign: jax.Array, sigma: float) -> jax.Array:
    """``theta + sign[i] * (sigma * noise[rows[i]])`` for each offspring i: ``(P, n_params)``.

    ``sigma * noise`` is rounded on its own, before the sum (the barrier keeps XLA from fusing the two into
    one multiply-add, which rounds differently), so mirrored offspring are exactly ``theta +- sigma eps``.
    """
    scaled = jax.lax.optimization_barrier(sigma * noise)
    return theta[None, :] + sign[:, None] * scaled[rows]


def acting_params(state: ESState, flat_params: jax.Array, layer_sizes: tuple[int, ...]) -> jax.Array:
    """Search-space parameters ``(..., n_params)`` (theta or offspring) as policies on raw observations: the
    state's observation normalisation folded into their first layer; unchanged without normalisation."""
    if state.observations is None:
        return flat_params
    return fold_into_first_layer(flat_params, layer_sizes, *state.observations.mean_std())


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


def tell(
    state: ESState,
    specs: OffspringSpecs,
    fitness: npt.ArrayLike,
    config: ESConfig,
    observations: ObservationMoments | None = None,
) -> ESState:
    """One OpenAI-ES generation update from the offspring's fitness (higher is better).

    Centered ranks ``u`` of ``fitness``; ``g`` from :func:`es_gradient`; momentum SGD ascent with weight
    decay on the weights (PSRAB authors): ``v <- m v + (1 - m) g``, ``theta <- (1 - wd) theta + lr v``;
    generation + 1; the generation's ``observations`` added to the state's moments (if it normalises).

    Args:
        specs: from :func:`ask` for this generation (or any subset that was evaluated).
        fitness: ``(P,)`` aligned with ``specs``.
        observations: moments of the observations of this generation's episodes
            (:func:`psrab.learn.observation_norm.episode_moments` of the evaluation).
    """
    if specs.generation != state.generation:
        raise ValueError(f"specs are for generation {specs.generation}, state is at {state.generation}")
    utilities = centered_ranks(fitness)
    g = es_gradient(state, specs, utilities, config.sigma)
    velocity = config.momentum * state.velocity + (1.0 - config.momentum) * g
    theta = (1.0 - config.weight_decay) * state.theta + config.learning_rate * velocity
    seen = state.observations
    if seen is not None and observations is not None:
        seen = seen + observations
    return ESState(theta, velocity, state.generation + 1, state.base_seed, seen)


def es_state_to_arrays(state: ESState) -> dict[str, np.ndarray]:
    """``{"theta", "velocity", "generation", "base_seed"}`` as numpy arrays, for ``np.savez``; with observation
    normalisation also ``"observation_count"``, ``"observation_total"``, ``"observation_total_squares"``."""
    arrays = {
        "theta": np.asarray(state.theta),
        "velocity": np.asarray(state.velocity),
        "generation": np.asarray(state.generation, np.int64),
        "base_seed": np.asarray(state.base_seed, np.int64),
    }
    if state.observations is not None:
        arrays["observation_count"] = np.asarray(state.observations.count, np.float64)
        arrays["observation_total"] = state.observations.total
        arrays["observation_total_squares"] = state.observations.total_squares
    return arrays


def es_state_from_arrays(arrays: dict[str, npt.ArrayLike]) -> ESState:
    """Inverse of :func:`es_state_to_arrays`."""
    theta = jnp.asarray(arrays["theta"], jnp.float32)
    velocity = jnp.asarray(arrays["velocity"], jnp.float32)
    if theta.ndim != 1 or velocity.shape != theta.shape:
        raise ValueError(f"theta and velocity must both have shape (n_params,), got {theta.shape}, {velocity.shape}")
    observations = None
    if "observation_count" in arrays:
        observations = ObservationMoments(
            float(np.asarray(arrays["observation_count"])),
            np.asarray(arrays["observation_total"], np.float64),
            np.asarray(arrays["observation_total_squares"], np.float64),
        )
    generation, base_seed = int(np.asarray(arrays["generation"])), int(np.asarray(arrays["base_seed"]))
    return ESState(theta, velocity, generation, base_seed, observations)


def state_digest(state: ESState) -> str:
    """Hex digest of every array :func:`es_state_to_arrays` stores (theta, velocity, generation, base seed and the
    observation moments), names and shapes included: equal digests = bit-identical states."""
    digest = hashlib.blake2b(digest_size=16)
    for name, value in sorted(es_state_to_arrays(state).items()):
        array = np.ascontiguousarray(value)
        digest.update(f"{name}:{array.dtype.str}:{array.shape};".encode())
        digest.update(array.tobytes())
    return digest.hexdigest()


def evaluate_offspring(
    env: LockstepVectorEnv, state: ESState, specs: OffspringSpecs, task_seeds: Sequence[int], config: ESConfig
) -> PopulationEvaluation:
    """Run the offspring ``specs`` of ``state`` on the N ``task_seeds`` over the batched ``env``."""
    obs_dim, act_dim = int(env.single_observation_space.shape[0]), int(env.single_action_space.shape[0])
    layer_sizes = policy_layer_sizes(obs_dim, act_dim, config)
    return evaluate_population(
        env,
        acting_params(state, offspring_params(state, specs, config), layer_sizes),
        task_seeds,
        layer_sizes,
        hidden_activation=config.hidden_activation,
    )


class OffspringEvaluator(Protocol):
    """Where a generation's offspring are evaluated: :class:`LocalEvaluator` (this process) or
    ``psrab.scale.ray.RayESEvaluator`` (Ray actors, each holding a replica of the state)."""

    def evaluate(self, state: ESState, specs: OffspringSpecs, task_seeds: list[int]) -> PopulationEvaluation:
        """The offspring ``specs`` of ``state``, each on the N ``task_seeds``."""
        ...

    def sync(self, state: ESState) -> None:
        """``state`` is the learner's state from now on (after :func:`tell`, or restored from a checkpoint)."""
        ...


class LocalEvaluator:
    """Evaluates offspring in this process over one batched env (:func:`evaluate_offspring`)."""

    def __init__(self, env: LockstepVectorEnv, config: ESConfig) -> None:
        self.env, self.config = env, config

    def evaluate(self, state: ESState, specs: OffspringSpecs, task_seeds: list[int]) -> PopulationEvaluation:
        return evaluate_offspring(self.env, state, specs, task_seeds, self.config)

    def sync(self, state: ESState) -> None:
        """Nothing to do: the state is passed to every :meth:`evaluate`."""
