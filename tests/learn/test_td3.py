"""TD3 (Fujimoto et al. 2018) as psrab uses it: target, schedule, delays, determinism, checkpoints."""

from __future__ import annotations

import dataclasses
import itertools
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from psrab.learn.replay import Batch
from psrab.learn.td3 import (
    TD3Config,
    act,
    epsilon_schedule,
    exploration_action,
    hold_start_probability,
    td3_init,
    td3_state_from_arrays,
    td3_state_to_arrays,
    td3_target,
    td3_update,
    td3_update_steps,
)

OBS, ACT = 3, 2
SMALL = TD3Config(hidden_sizes=(16, 16), warmup_steps=0, buffer_capacity=1000)


def _layer(w: list, b: list) -> dict:
    return {"W": jnp.asarray(w, jnp.float32), "b": jnp.asarray(b, jnp.float32)}


def test_target_hand_computed() -> None:
    # pi'(s) = tanh(relu(s)); Q1'(s, a) = relu(s + 2a + 3); Q2'(s, a) = relu(-s + a + 4) + 0.5
    actor = [_layer([[1.0]], [0.0]), _layer([[1.0]], [0.0])]
    q1 = [_layer([[1.0], [2.0]], [3.0]), _layer([[1.0]], [0.0])]
    q2 = [_layer([[-1.0], [1.0]], [4.0]), _layer([[1.0]], [0.5])]
    next_obs = jnp.asarray([[0.5], [2.0], [0.0]])
    # raw draws 3, 10, -20 -> 0.1 * draw = 0.3 (kept), 1.0 -> 0.5, -2.0 -> -0.5 (noise clip)
    noise = jnp.asarray([[3.0], [10.0], [-20.0]])

    def target(reward, terminated, horizon, rows=slice(None)):
        return td3_target(
            actor,
            (q1, q2),
            reward=jnp.asarray(reward),
            next_obs=next_obs[rows],
            terminated=jnp.asarray(terminated),
            horizon=jnp.asarray(horizon),
            noise=noise[rows],
            gamma=0.9,
            target_noise=0.1,
            target_noise_clip=0.5,
        )

    y = target([1.0, -1.0, 0.5], [0.0, 1.0, 0.0], [1.0, 1.0, 1.0])
    # row 0: a' = tanh(0.5) + 0.3 = 0.76211716; Q1 = 5.02423432, Q2 = 4.76211716 -> 1 + 0.9 * 4.76211716
    # row 1: terminal -> reward only (a' = min(tanh 2 + 0.5, 1) = 1 would give Q2 = 3.5)
    # row 2: a' = 0 - 0.5; Q1 = 2, Q2 = 4 -> 0.5 + 0.9 * 2
    np.testing.assert_allclose(y, [1 + 0.9 * 4.76211716, -1.0, 2.3], rtol=1e-6)
    # same row 1 not terminal: action clipped to 1, min(Q1 = 7, Q2 = 3.5)
    np.testing.assert_allclose(target([-1.0], [0.0], [1.0], slice(1, 2)), [-1.0 + 0.9 * 3.5], rtol=1e-6)
    # n-step transitions bootstrap with gamma^horizon: rows 0 and 2 spanning 3 and 2 env steps
    y_n_step = target([1.0, -1.0, 0.5], [0.0, 1.0, 0.0], [3.0, 5.0, 2.0])
    np.testing.assert_allclose(y_n_step, [1 + 0.729 * 4.76211716, -1.0, 0.5 + 0.81 * 2], rtol=1e-6)


def test_epsilon_schedule() -> None:
    assert epsilon_schedule(0, 100) == pytest.approx(0.9)
    assert epsilon_schedule(50, 100) == pytest.approx(0.55)
    assert epsilon_schedule(100, 100) == pytest.approx(0.2)
    assert epsilon_schedule(10_000, 100) == pytest.approx(0.2)
    assert epsilon_schedule(25, 100, start=1.0, end=0.0) == pytest.approx(0.75)
    with pytest.raises(ValueError, match="total_steps"):
        epsilon_schedule(0, 0)


def test_exploration_action() -> None:
    state = td3_init(jax.random.PRNGKey(0), OBS, ACT, SMALL)
    obs = jax.random.normal(jax.random.PRNGKey(1), (4000, OBS))
    greedy = np.asarray(act(state.actor, obs))
    key = jax.random.PRNGKey(2)
    np.testing.assert_allclose(exploration_action(state.actor, obs, key, 0.0, 0.0)[0], greedy, atol=1e-6)
    uniform, drew_random = map(np.asarray, exploration_action(state.actor, obs, key, 1.0, 0.0))
    assert np.all(np.abs(uniform) <= 1.0) and drew_random.all()
    assert abs(uniform.mean()) < 0.05 and abs(uniform.std() - 1 / np.sqrt(3)) < 0.02  # U(-1, 1)
    half, drew_random = map(np.asarray, exploration_action(state.actor, obs, key, 0.5, 0.0))
    random_rows = np.any(np.abs(half - greedy) > 1e-6, axis=1)
    assert abs(random_rows.mean() - 0.5) < 0.04  # a share epsilon of whole rows is random
    np.testing.assert_array_equal(drew_random, random_rows)  # and the flags name them
    noisy = np.asarray(exploration_action(state.actor, obs, key, 0.0, 0.4)[0])
    assert np.all(np.abs(noisy) <= 1.0)
    inner = np.abs(greedy) < 0.3  # away from the clip: noise is N(0, 0.4)
    assert abs(np.std((noisy - greedy)[inner]) - 0.4) < 0.03


def _batch(key: jax.Array, size: int = 32) -> Batch:
    k = jax.random.split(key, 4)
    return Batch(
        obs=np.asarray(jax.random.normal(k[0], (size, OBS))),
        action=np.asarray(jax.random.uniform(k[1], (size, ACT), minval=-1, maxval=1)),
        reward=np.asarray(jax.random.normal(k[2], (size,))),
        next_obs=np.asarray(jax.random.normal(k[3], (size, OBS))),
        terminated=np.zeros(size, np.float32),
        horizon=np.ones(size, np.float32),
    )


def _flat(tree) -> np.ndarray:
    return np.concatenate([np.ravel(x) for x in jax.tree_util.tree_leaves(tree)])


@given(st.floats(0.0, 1.0), st.integers(1, 100))
def test_hold_start_probability_keeps_the_share_of_random_steps(epsilon: float, hold: int) -> None:
    p = hold_start_probability(epsilon, hold)
    assert 0.0 <= p <= epsilon  # a hold never starts more often than a per-step draw
    share = p * hold / (p * hold + 1.0 - p)  # steps inside holds over all steps, in the long run
    assert share == pytest.approx(epsilon, abs=1e-12)
    assert hold_start_probability(epsilon, 1) == epsilon


def test_policy_delay_and_polyak() -> None:
    config = TD3Config(hidden_sizes=(16, 16), policy_delay=3, tau=0.5, warmup_steps=0, buffer_capacity=100)
    state = td3_init(jax.random.PRNGKey(0), OBS, ACT, config)
    np.testing.assert_array_equal(_flat(state.actor), _flat(state.actor_target))
    history = [state]
    for i in range(3):
        state, metrics = td3_update(state, _batch(jax.random.PRNGKey(10 + i)), config)
        history.append(state)
        assert bool(metrics["actor_updated"]) == (i == 2)
        assert np.isnan(metrics["actor_loss"]) == (i != 2)
    for before, after in itertools.pairwise(history):  # critics learn every step
        assert not np.allclose(_flat(before.critics), _flat(after.critics))
    for s in history[1:3]:  # steps 1, 2: actor and targets untouched
        np.testing.assert_array_equal(_flat(s.actor), _flat(history[0].actor))
        np.testing.assert_array_equal(_flat(s.actor_target), _flat(history[0].actor_target))
        np.testing.assert_array_equal(_flat(s.critics_target), _flat(history[0].critics_target))
    final, previous = history[3], history[2]
    assert int(final.step) == 3
    assert not np.allclose(_flat(final.actor), _flat(previous.actor))
    np.testing.assert_allclose(
        _flat(final.actor_target), 0.5 * _flat(final.actor) + 0.5 * _flat(previous.actor_target), atol=1e-6
    )
    np.testing.assert_allclose(
        _flat(final.critics_target),
        0.5 * _flat(final.critics) + 0.5 * _flat(previous.critics_target),
        atol=1e-6,
    )


def _train(seed: int, updates: int = 5) -> np.ndarray:
    state = td3_init(jax.random.PRNGKey(seed), OBS, ACT, SMALL)
    for i in range(updates):
        state, _ = td3_update(state, _batch(jax.random.PRNGKey(100 + i)), SMALL)
    return _flat(state)


def test_same_seed_same_params() -> None:
    np.testing.assert_array_equal(_train(0), _train(0))
    assert not np.allclose(_train(0), _train(1))


def test_update_steps_equals_sequential_updates() -> None:
    state = td3_init(jax.random.PRNGKey(0), OBS, ACT, SMALL)
    batches = [_batch(jax.random.PRNGKey(i)) for i in range(4)]
    sequential = state
    for b in batches:
        sequential, _ = td3_update(sequential, b, SMALL)
    stacked = Batch(*(np.stack(fields) for fields in zip(*batches, strict=True)))
    scanned, metrics = td3_update_steps(state, stacked, SMALL)
    assert metrics["critic_loss"].shape == (4,)
    np.testing.assert_allclose(_flat(scanned), _flat(sequential), rtol=1e-5, atol=1e-6)


def test_checkpoint_round_trip_through_npz(tmp_path: Path) -> None:
    state = td3_init(jax.random.PRNGKey(0), OBS, ACT, SMALL)
    for i in range(3):
        state, _ = td3_update(state, _batch(jax.random.PRNGKey(i)), SMALL)
    arrays = td3_state_to_arrays(state)
    assert "actor.0.W" in arrays and "step" in arrays and "key" in arrays
    np.savez(tmp_path / "td3.npz", **arrays)
    with np.load(tmp_path / "td3.npz", allow_pickle=False) as data:
        restored = td3_state_from_arrays(dict(data), OBS, ACT, SMALL)
    np.testing.assert_array_equal(_flat(restored), _flat(state))
    batch = _batch(jax.random.PRNGKey(99))
    np.testing.assert_array_equal(
        _flat(td3_update(restored, batch, SMALL)[0]), _flat(td3_update(state, batch, SMALL)[0])
    )
    with pytest.raises(ValueError, match="shape"):
        td3_state_from_arrays(arrays, OBS + 1, ACT, SMALL)


def test_config_validation() -> None:
    with pytest.raises(ValueError, match="policy_delay"):
        TD3Config(policy_delay=0)
    with pytest.raises(ValueError, match="tau"):
        TD3Config(tau=0.0)
    with pytest.raises(ValueError, match="random_action_hold must be >= 1 env step, got 0"):
        TD3Config(random_action_hold=0)
    with pytest.raises(ValueError, match=r"batch_size 256 exceeds buffer_capacity 200: .* never update"):
        TD3Config(batch_size=256, buffer_capacity=200)
    from_list = TD3Config(hidden_sizes=[16, 16])  # e.g. from a CLI: stored as a tuple, hashable for jit
    assert from_list.hidden_sizes == (16, 16)
    assert hash(from_list) == hash(TD3Config(hidden_sizes=(16, 16)))


def test_behaviour_cloning_loss_hand_computed() -> None:
    # Actor pi(s) = tanh(s) (one linear layer); critic Q1(s, a) = relu(c a + 5): it prefers a > 0 for c = 1. Both
    # twins are that critic (the actor reads Q1).
    from psrab.learn.td3 import _actor_loss

    config = TD3Config(demo_episodes=1, bc_weight=2.0)
    actor = [_layer([[1.0]], [0.0])]
    obs = jnp.asarray([[0.5], [-1.0]])
    demos = Batch(
        obs=np.asarray([[0.2], [0.4]], np.float32),
        action=np.asarray([[0.9], [-0.9]], np.float32),
        reward=np.zeros(2, np.float32),
        next_obs=np.zeros((2, 1), np.float32),
        terminated=np.zeros(2, np.float32),
        horizon=np.ones(2, np.float32),
    )
    for c in (1.0, -1.0):
        critic = [_layer([[0.0], [c]], [5.0]), _layer([[1.0]], [0.0])]
        q = 5.0 + c * np.tanh([0.5, -1.0])
        # Q-filter: the demonstrated action is copied only where the critic rates it above the actor's.
        better = 5.0 + c * np.array([0.9, -0.9]) > 5.0 + c * np.tanh([0.2, 0.4])
        cloning = np.mean(better * (np.tanh([0.2, 0.4]) - [0.9, -0.9]) ** 2)
        expected = -np.mean(q) / np.mean(np.abs(q)) + 2.0 * cloning
        assert better.tolist() == ([True, False] if c > 0 else [False, True])
        np.testing.assert_allclose(_actor_loss(actor, (critic, critic), obs, demos, config), expected, rtol=1e-5)
    np.testing.assert_allclose(_actor_loss(actor, (critic, critic), obs, None, config), -np.mean(q), rtol=1e-5)
    unfiltered = dataclasses.replace(config, bc_q_filter=False)  # every demonstration is copied
    cloning = np.mean((np.tanh([0.2, 0.4]) - [0.9, -0.9]) ** 2)
    expected = -np.mean(q) / np.mean(np.abs(q)) + 2.0 * cloning
    np.testing.assert_allclose(_actor_loss(actor, (critic, critic), obs, demos, unfiltered), expected, rtol=1e-5)
