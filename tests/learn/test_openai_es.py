"""OpenAI-ES (Salimans et al. 2017) as psrab uses it: seeds, mirrored gradient, update, population rollouts."""

from __future__ import annotations

from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from toy_envs import PointReach, point_reach_vector_env

from psrab.learn.networks import actor_apply, num_mlp_params, unflatten_mlp
from psrab.learn.observation_norm import MIN_STD, ObservationMoments, fold_into_first_layer
from psrab.learn.openai_es import (
    ESConfig,
    ESState,
    acting_params,
    ask,
    es_gradient,
    es_init,
    es_state_from_arrays,
    es_state_to_arrays,
    offspring_params,
    pair_noise,
    policy_layer_sizes,
    state_digest,
    tell,
)
from psrab.learn.population import evaluate_population, population_act

TINY = ESConfig(population_size=4, hidden_sizes=(5,))


def test_ask_is_mirrored_and_noise_comes_from_seeds() -> None:
    state = es_init(jax.random.PRNGKey(0), 4, 2, TINY, base_seed=11)
    specs = ask(state, TINY)
    np.testing.assert_array_equal(specs.pair, [0, 0, 1, 1])
    np.testing.assert_array_equal(specs.sign, [1, -1, 1, -1])
    pop = np.asarray(offspring_params(state, specs, TINY))
    theta = np.asarray(state.theta)
    np.testing.assert_allclose(pop[0] + pop[1], 2 * theta, atol=1e-6)
    np.testing.assert_allclose(pop[2] + pop[3], 2 * theta, atol=1e-6)
    noise = np.asarray(pair_noise(11, 0, [0, 1], theta.size))
    sigma_noise = np.float32(TINY.sigma) * noise  # float32, each operation rounded on its own
    np.testing.assert_array_equal(pop[[0, 2]], theta + sigma_noise)  # exactly theta +- sigma eps
    np.testing.assert_array_equal(pop[[1, 3]], theta - sigma_noise)
    np.testing.assert_array_equal(pair_noise(11, 0, [1, 0], theta.size), noise[::-1])  # any order, any part
    assert abs(noise.std() - 1) < 0.2 and not np.allclose(noise[0], noise[1])
    # a worker given one spec regenerates the same parameters
    np.testing.assert_array_equal(np.asarray(offspring_params(state, specs.select([3]), TINY))[0], pop[3])
    assert not np.allclose(pair_noise(11, 1, [0], theta.size), noise[0])  # new generation, new noise
    assert not np.allclose(pair_noise(12, 0, [0], theta.size), noise[0])  # other base seed, other noise


def test_mirrored_gradient_and_update_hand_computed() -> None:
    config = ESConfig(population_size=4, sigma=0.05, learning_rate=0.01, momentum=0.9, weight_decay=1e-3)
    theta = jnp.asarray([1.0, -2.0, 0.5])
    velocity = jnp.asarray([0.2, 0.0, -0.1])
    state = ESState(theta, velocity, generation=0, base_seed=5)
    specs = ask(state, config)
    pop = np.asarray(offspring_params(state, specs, config))
    eps0, eps1 = (pop[0] - theta) / 0.05, (pop[2] - theta) / 0.05
    fitness = [3.0, 1.0, 0.0, 2.0]  # centered ranks 0.5, -1/6, -0.5, 1/6
    # g = 1/(4 * 0.05) * (0.5 eps0 - (-1/6) eps0 + (-0.5) eps1 - (1/6) eps1) = 10/3 (eps0 - eps1)
    expected_g = 10 / 3 * (eps0 - eps1)
    g = es_gradient(state, specs, [0.5, -1 / 6, -0.5, 1 / 6], 0.05)
    np.testing.assert_allclose(g, expected_g, rtol=1e-4, atol=1e-5)
    new = tell(state, specs, fitness, config)
    expected_v = 0.9 * np.asarray(velocity) + 0.1 * expected_g  # the authors' update: decay on the weights
    np.testing.assert_allclose(new.velocity, expected_v, rtol=1e-4, atol=1e-5)
    np.testing.assert_allclose(new.theta, (1 - 1e-3) * np.asarray(theta) + 0.01 * expected_v, rtol=1e-5, atol=1e-6)
    assert new.generation == 1 and new.base_seed == 5
    with pytest.raises(ValueError, match="generation"):
        tell(new, specs, fitness, config)  # stale specs


def test_equal_pair_returns_give_no_gradient() -> None:
    state = ESState(jnp.zeros(6), jnp.zeros(6), 0, 1)
    specs = ask(state, TINY)
    # each mirrored pair scores the same: ties share ranks, so the pair cancels exactly
    new = tell(state, specs, [1.0, 1.0, 2.0, 2.0], TINY)
    np.testing.assert_allclose(new.theta, 0.0, atol=1e-7)


def test_sphere_improves() -> None:
    config = ESConfig(population_size=32)  # paper sigma, lr, momentum, weight decay
    target = np.linspace(-1, 1, 10).astype(np.float32)
    state = ESState(jnp.zeros(10), jnp.zeros(10), 0, 3)
    start = np.linalg.norm(target)
    for _ in range(60):
        specs = ask(state, config)
        pop = np.asarray(offspring_params(state, specs, config))
        state = tell(state, specs, -((pop - target) ** 2).sum(axis=1), config)
    assert np.linalg.norm(np.asarray(state.theta) - target) < 0.2 * start


def test_population_act_matches_per_policy() -> None:
    sizes = (4, 6, 2)
    flats = jax.random.normal(jax.random.PRNGKey(0), (5, 4 * 6 + 6 + 6 * 2 + 2))
    obs = jax.random.normal(jax.random.PRNGKey(1), (5, 4))
    out = population_act(flats, obs, sizes)
    assert out.shape == (5, 2)
    for p in range(5):
        np.testing.assert_allclose(out[p], actor_apply(unflatten_mlp(flats[p], sizes), obs[p], "tanh"), atol=1e-6)


def _reference_rollout(flat: jax.Array, sizes: tuple[int, ...], seed: int) -> tuple[float, int, dict]:
    env = PointReach(reach_radius=0.6)
    obs, _ = env.reset(seed=seed)
    total, any_success = 0.0, False
    for step in range(1, 1000):
        action = np.asarray(population_act(flat[None], jnp.asarray(obs[None]), sizes))[0]
        obs, reward, terminated, truncated, info = env.step(action)
        total += reward
        any_success |= info["is_success"]
        if terminated or truncated:
            return (
                total,
                step,
                {"is_success": info["is_success"], "secondary_loss": info["secondary_loss"], "any": any_success},
            )
    raise AssertionError("episode did not end")


@pytest.mark.filterwarnings("ignore:.*precision lowered.*")
def test_evaluate_population_chunks_masks_and_info() -> None:
    config = ESConfig(population_size=4, hidden_sizes=(6,))
    sizes = policy_layer_sizes(4, 2, config)
    state = es_init(jax.random.PRNGKey(2), 4, 2, config, base_seed=0)
    pop = offspring_params(state, ask(state, config), config)[:3]  # P = 3
    seeds = [7, 8]  # N = 2 -> 6 episodes in chunks of 4 (last one padded)
    result = evaluate_population(point_reach_vector_env(4, reach_radius=0.6), pop, seeds, sizes)
    assert result.fitness.shape == (3,) and result.returns.shape == (3, 2)
    for p in range(3):
        for n, seed in enumerate(seeds):
            ret, length, info = _reference_rollout(pop[p], sizes, seed)
            assert result.returns[p, n] == pytest.approx(ret, rel=1e-5)
            assert result.lengths[p, n] == length
            assert result.final_info["is_success"][p, n] == float(info["is_success"])
            assert result.final_info["secondary_loss"][p, n] == pytest.approx(info["secondary_loss"], rel=1e-5)
            assert result.any_info["is_success"][p, n] == float(info["any"])
    assert (result.lengths < 25).any() and (result.lengths == 25).any()  # early ends were masked
    np.testing.assert_allclose(result.fitness, result.returns.mean(axis=1))
    # identical offspring on the shared task seeds score identically
    same = evaluate_population(point_reach_vector_env(3), jnp.stack([pop[0]] * 3), seeds, sizes)
    np.testing.assert_array_equal(same.returns, np.repeat(same.returns[:1], 3, axis=0))


def test_state_round_trip(tmp_path: Path) -> None:
    state = es_init(jax.random.PRNGKey(0), 4, 2, TINY, base_seed=9)
    specs = ask(state, TINY)
    state = tell(state, specs, [1.0, 2.0, 3.0, 0.0], TINY)
    np.savez(tmp_path / "es.npz", **es_state_to_arrays(state))
    with np.load(tmp_path / "es.npz", allow_pickle=False) as data:
        back = es_state_from_arrays(dict(data))
    np.testing.assert_array_equal(back.theta, state.theta)
    np.testing.assert_array_equal(back.velocity, state.velocity)
    assert (back.generation, back.base_seed) == (1, 9)
    assert back.observations is None


def test_state_round_trip_keeps_the_observation_moments(tmp_path: Path) -> None:
    config = ESConfig(population_size=4, hidden_sizes=(5,), normalize_observations=True)
    state = es_init(jax.random.PRNGKey(0), 4, 2, config, base_seed=9)
    result = evaluate_population(
        point_reach_vector_env(4), offspring_params(state, ask(state, config), config), [3], (4, 5, 2)
    )
    state = tell(state, ask(state, config), result.fitness, config, result.observation_moments())
    np.savez(tmp_path / "es.npz", **es_state_to_arrays(state))
    with np.load(tmp_path / "es.npz", allow_pickle=False) as data:
        back = es_state_from_arrays(dict(data))
    assert back.observations.count == state.observations.count == 4 * 25
    np.testing.assert_array_equal(back.observations.total, state.observations.total)
    np.testing.assert_array_equal(back.observations.total_squares, state.observations.total_squares)


def test_state_digest_covers_every_part_of_the_state() -> None:
    """Equal digests mean identical states: the observation moments count too (they change every action)."""
    config = ESConfig(population_size=4, hidden_sizes=(5,), normalize_observations=True)
    state = es_init(jax.random.PRNGKey(0), 4, 2, config, base_seed=9)
    digest = state_digest(state)
    assert digest == state_digest(es_state_from_arrays(es_state_to_arrays(state)))
    one_more = ObservationMoments(1.0, np.zeros(4), np.zeros(4))
    changed = [
        state._replace(observations=state.observations + one_more),
        state._replace(observations=state.observations + one_more._replace(count=0.0, total=np.full(4, 1e-300))),
        state._replace(observations=None),
        state._replace(theta=state.theta.at[0].add(1e-3)),
        state._replace(velocity=state.velocity.at[-1].add(1e-3)),
        state._replace(generation=1),
        state._replace(base_seed=10),
    ]
    digests = [state_digest(other) for other in changed]
    assert digest not in digests and len(set(digests)) == len(digests)


def test_observation_moments_are_those_of_the_episodes_the_population_ran() -> None:
    """Hand-computed: the mean and std over every observation the two policies acted on, from a replay."""
    sizes = (4, 5, 2)
    flats = jax.random.normal(jax.random.PRNGKey(3), (2, num_mlp_params(sizes))) * 0.5
    result = evaluate_population(point_reach_vector_env(3, target_offset=2.0), flats, [7, 8], sizes)
    seen = []
    for p in range(2):
        for seed in (7, 8):
            env = PointReach(target_offset=2.0)
            obs, _ = env.reset(seed=seed)
            for _ in range(env.max_steps):
                seen.append(obs)
                obs = env.step(np.asarray(actor_apply(unflatten_mlp(flats[p], sizes), obs, "tanh")))[0]
    seen = np.asarray(seen, np.float64)
    moments = result.observation_moments()
    assert moments.count == len(seen) == 100
    mean, std = moments.mean_std()
    np.testing.assert_allclose(mean, seen.mean(axis=0), rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(std, np.maximum(seen.std(axis=0), MIN_STD), rtol=1e-4, atol=1e-6)
    assert mean[2] > 1.0  # the target's offset is seen


def test_folding_the_normalisation_into_the_first_layer_gives_the_same_actions() -> None:
    sizes = (4, 6, 3, 2)
    flats = jax.random.normal(jax.random.PRNGKey(0), (3, num_mlp_params(sizes)))
    mean, std = np.array([0.5, -2.0, 10.0, 0.0]), np.array([0.1, 3.0, 0.5, 1.0])
    obs = np.random.default_rng(0).normal(size=(7, 4)) * std + mean
    folded = fold_into_first_layer(flats, sizes, mean, std)
    for p in range(3):
        raw = actor_apply(unflatten_mlp(folded[p], sizes), jnp.asarray(obs, jnp.float32), "tanh")
        normalised = actor_apply(unflatten_mlp(flats[p], sizes), jnp.asarray((obs - mean) / std, jnp.float32), "tanh")
        np.testing.assert_allclose(raw, normalised, atol=2e-5)
    np.testing.assert_array_equal(fold_into_first_layer(flats, sizes, np.zeros(4), np.ones(4)), flats)


def test_config_validation() -> None:
    with pytest.raises(ValueError, match="even"):
        ESConfig(population_size=5)
    with pytest.raises(ValueError, match="base_seed"):
        es_init(jax.random.PRNGKey(0), 4, 2, TINY, base_seed=-1)


@pytest.mark.slow
def test_es_learns_point_reach() -> None:
    config = ESConfig(population_size=32, hidden_sizes=(16,), episodes_per_offspring=4)  # paper sigma, lr
    sizes = policy_layer_sizes(4, 2, config)
    env = point_reach_vector_env(32, reach_radius=0.05)
    state = es_init(jax.random.PRNGKey(0), 4, 2, config, base_seed=1)
    held_out = list(range(1_000_000, 1_000_020))

    def mean_return() -> float:
        return float(evaluate_population(env, state.theta[None], held_out, sizes).fitness[0])

    before = mean_return()
    rng = np.random.default_rng(0)
    for _ in range(40):
        specs = ask(state, config)
        seeds = rng.integers(0, 2**31, config.episodes_per_offspring)
        result = evaluate_population(env, offspring_params(state, specs, config), seeds, sizes)
        state = tell(state, specs, result.fitness, config)
    after = mean_return()
    print(f"PointReach mean return over 20 held-out episodes: {before:.2f} -> {after:.2f}")
    assert before < -15
    assert after > -10


@pytest.mark.slow
def test_observation_normalisation_lets_es_see_a_badly_scaled_target() -> None:
    """The target observed as 5 + 0.05 x (as psrab's reach observes a target in metres, far from the robot terms'
    [-1, 1]): the same 40 generations get much closer with the running normalisation than without (measured:
    mean return -12.0 against -19.1; an untrained policy gets about -20)."""

    def after_training(normalize: bool) -> float:
        config = ESConfig(
            population_size=32, hidden_sizes=(16,), episodes_per_offspring=4, normalize_observations=normalize
        )
        sizes = policy_layer_sizes(4, 2, config)
        env = point_reach_vector_env(32, target_scale=0.05, target_offset=5.0)
        state = es_init(jax.random.PRNGKey(0), 4, 2, config, base_seed=1)
        rng = np.random.default_rng(0)
        for _ in range(40):
            specs = ask(state, config)
            seeds = rng.integers(0, 2**31, config.episodes_per_offspring)
            params = acting_params(state, offspring_params(state, specs, config), sizes)
            result = evaluate_population(env, params, seeds, sizes)
            state = tell(state, specs, result.fitness, config, result.observation_moments())
        policy = acting_params(state, state.theta, sizes)[None]
        return float(evaluate_population(env, policy, list(range(1_000_000, 1_000_020)), sizes).fitness[0])

    plain, normalised = after_training(False), after_training(True)
    print(f"badly scaled PointReach, mean return after 40 generations: plain {plain:.2f}, normalised {normalised:.2f}")
    assert normalised > plain + 4


def test_population_apply_reads_each_policy_once_for_several_observations() -> None:
    from psrab.learn.population import population_apply, unflatten_population

    sizes = (4, 6, 2)
    flats = jax.random.normal(jax.random.PRNGKey(0), (3, 4 * 6 + 6 + 6 * 2 + 2))
    obs = jax.random.normal(jax.random.PRNGKey(1), (3, 5, 4))  # 5 observations per policy
    out = population_apply(unflatten_population(flats, sizes), obs)
    assert out.shape == (3, 5, 2)
    for p in range(3):
        np.testing.assert_allclose(out[p], actor_apply(unflatten_mlp(flats[p], sizes), obs[p], "tanh"), atol=1e-6)
