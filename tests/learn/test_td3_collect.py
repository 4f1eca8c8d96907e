"""TD3 collection over a batched lockstep VectorEnv feeding one replay buffer."""

from __future__ import annotations

import dataclasses

import jax
import numpy as np
import pytest
from toy_envs import PointReach, point_reach_vector_env

from psrab.learn.replay import ReplayBuffer
from psrab.learn.td3 import TD3Config, act, td3_init
from psrab.learn.td3_collect import TD3Collector

B = 3
CONFIG = TD3Config(hidden_sizes=(8,), warmup_steps=10_000, buffer_capacity=10_000)
NO_NOISE = dataclasses.replace(CONFIG, exploration_noise=0.0)
"""Greedy actions after the warm-up, but for the share epsilon of random ones."""


def _target_of_seed(seed: int) -> np.ndarray:
    env = PointReach()
    obs, _ = env.reset(seed=seed)
    return obs[2:]


def test_truncated_episodes_fill_buffer_and_reset_with_next_seeds() -> None:
    buffer = ReplayBuffer(1000, 4, 2)
    collector = TD3Collector(
        point_reach_vector_env(B), buffer, CONFIG, seed=0, warmup_steps=10_000, first_episode_seed=50
    )
    state = td3_init(jax.random.PRNGKey(0), 4, 2, CONFIG)
    for _ in range(24):
        assert collector.step(state.actor, 0.9).returns.size == 0
    done = collector.step(state.actor, 0.9)
    assert collector.env_steps == buffer.size == 25 * B
    np.testing.assert_array_equal(done.seeds, [50, 51, 52])
    np.testing.assert_array_equal(done.lengths, [25, 25, 25])
    data = buffer.state_dict()
    rewards = np.asarray(data["reward"]).reshape(25, B)  # row t * B + b: step t of worker b
    np.testing.assert_allclose(done.returns, rewards.sum(axis=0), rtol=1e-5)
    assert not np.asarray(data["terminated"]).any()  # truncation is never terminal
    for b in range(B):
        np.testing.assert_allclose(np.asarray(data["obs"])[b, 2:], _target_of_seed(50 + b), rtol=1e-6)
    last_next_obs = np.asarray(data["next_obs"])[-B:]
    np.testing.assert_allclose(done.final_info["secondary_loss"], 0.5 * (last_next_obs[:, :2] ** 2).sum(1), rtol=1e-5)
    assert set(done.final_info) == {"is_success", "secondary_loss"} and set(done.any_info) == {"is_success"}
    actions = np.asarray(data["action"])
    assert np.abs(actions).max() <= 1.0 and actions.std() > 0.4  # warm-up: uniform random
    collector.step(state.actor, 0.9)  # the next episodes started from seeds 53, 54, 55
    for b in range(B):
        np.testing.assert_allclose(np.asarray(buffer.state_dict()["obs"])[25 * B + b, 2:], _target_of_seed(53 + b))


def test_terminations_partial_resets_and_greedy_actions() -> None:
    buffer = ReplayBuffer(1000, 4, 2)
    collector = TD3Collector(point_reach_vector_env(B, reach_radius=0.6), buffer, NO_NOISE, seed=1, warmup_steps=0)
    state = td3_init(jax.random.PRNGKey(3), 4, 2, CONFIG)
    lengths, ended_terminated = [], 0
    for _ in range(60):
        done = collector.step(state.actor, 0.0)
        lengths.extend(done.lengths.tolist())
        ended_terminated += int(np.sum(done.lengths < 25))
    data = buffer.state_dict()
    assert 0 < ended_terminated < len(lengths)  # some reach the target, some time out: partial resets ran
    assert int(np.asarray(data["terminated"]).sum()) == ended_terminated
    np.testing.assert_allclose(data["action"], act(state.actor, data["obs"]), atol=1e-6)  # epsilon 0, no noise
    terminal_next = np.asarray(data["next_obs"])[np.asarray(data["terminated"]) == 1]
    assert np.all(np.linalg.norm(terminal_next[:, :2] - terminal_next[:, 2:], axis=1) < 0.6)


def test_n_step_transitions_sum_the_one_step_rewards_of_the_same_steps() -> None:
    def run(n_step: int) -> dict[str, np.ndarray]:
        buffer = ReplayBuffer(1000, 4, 2)
        collector = TD3Collector(
            point_reach_vector_env(B, reach_radius=0.6), buffer, dataclasses.replace(CONFIG, n_step=n_step, gamma=0.9),
            seed=2, warmup_steps=10_000,
        )  # fmt: skip
        state = td3_init(jax.random.PRNGKey(0), 4, 2, CONFIG)
        for _ in range(60):
            collector.step(state.actor, 0.5)
        return {k: np.asarray(v) for k, v in buffer.state_dict().items() if np.ndim(v)}

    one, three = run(1), run(3)  # the same random actions: the writer draws nothing
    steps = {tuple(o): t for t, o in enumerate(one["obs"])}  # each observation is met once
    assert one["terminated"].sum() > 0 and three["horizon"].min() < 3  # episodes that end, early and at the limit
    assert len(one["obs"]) - len(three["obs"]) <= 2 * B  # all but the last two steps of unfinished episodes
    for obs, reward, next_obs, terminated, horizon in zip(
        three["obs"], three["reward"], three["next_obs"], three["terminated"], three["horizon"], strict=True
    ):
        t = steps[tuple(obs)]
        chain = [t + k * B for k in range(int(horizon))]  # the worker's next steps (lockstep rows t, t + B, ...)
        np.testing.assert_allclose(reward, sum(0.9**k * one["reward"][i] for k, i in enumerate(chain)), rtol=1e-5)
        np.testing.assert_array_equal(next_obs, one["next_obs"][chain[-1]])
        assert terminated == one["terminated"][chain[-1]]
        assert horizon == 3 or one["terminated"][chain[-1]] or steps.get(tuple(one["next_obs"][chain[-1]])) is None


def _greedy_run(epsilon: float, hold: int, steps: int) -> tuple[np.ndarray, np.ndarray]:
    """Actions (steps, B, act_dim) of a collector without noise, and whether each row was the greedy action."""
    buffer = ReplayBuffer(steps * B, 4, 2)
    config = dataclasses.replace(NO_NOISE, random_action_hold=hold)
    collector = TD3Collector(point_reach_vector_env(B), buffer, config, seed=4, warmup_steps=0)
    state = td3_init(jax.random.PRNGKey(5), 4, 2, CONFIG)
    for _ in range(steps):
        collector.step(state.actor, epsilon)
    data = buffer.state_dict()
    greedy = np.all(np.abs(np.asarray(data["action"]) - np.asarray(act(state.actor, data["obs"]))) < 1e-6, axis=1)
    return np.asarray(data["action"]).reshape(steps, B, 2), greedy.reshape(steps, B)


def test_random_actions_are_held_for_their_steps_and_end_with_the_episode() -> None:
    actions, greedy = _greedy_run(epsilon=1.0, hold=4, steps=50)  # two 25-step episodes, every step random
    assert not greedy.any()
    for episode in (actions[:25], actions[25:]):
        blocks = [episode[start : start + 4] for start in range(0, 25, 4)]  # 6 holds of 4 steps, then one cut at 1
        for block in blocks:
            np.testing.assert_array_equal(block, np.broadcast_to(block[0], block.shape))
        firsts = np.stack([block[0] for block in blocks])
        assert np.all(np.abs(np.diff(firsts, axis=0)) > 0)  # each hold draws a new action
    assert np.all(actions[25] != actions[24])  # the new episode starts a new hold


def test_held_random_actions_keep_the_share_epsilon() -> None:
    _, greedy = _greedy_run(epsilon=0.3, hold=5, steps=2000)
    # 0.3 in the long run, a little less where a hold is cut by an episode's end (25 steps)
    assert 0.25 < 1.0 - greedy.mean() < 0.31
    _, per_step = _greedy_run(epsilon=0.3, hold=1, steps=2000)
    assert abs((1.0 - per_step.mean()) - 0.3) < 0.02


def test_state_dict_round_trip() -> None:
    def make() -> TD3Collector:
        return TD3Collector(point_reach_vector_env(B), ReplayBuffer(100, 4, 2), CONFIG, seed=7, warmup_steps=100)

    first = make()
    state = td3_init(jax.random.PRNGKey(0), 4, 2, CONFIG)
    for _ in range(5):
        first.step(state.actor, 0.5)
    second = make()
    second.load_state_dict({k: np.asarray(v) for k, v in first.state_dict().items()})
    assert second.env_steps == 15
    # both restart all workers with seeds 3, 4, 5 and the same exploration key
    first.load_state_dict(first.state_dict())
    first.step(state.actor, 0.5)
    second.step(state.actor, 0.5)
    newest_first = {k: np.asarray(v)[-B:] for k, v in first.buffer.state_dict().items() if np.ndim(v)}
    newest_second = {k: np.asarray(v)[-B:] for k, v in second.buffer.state_dict().items() if np.ndim(v)}
    for name in ("obs", "action", "reward", "next_obs"):
        np.testing.assert_array_equal(newest_first[name], newest_second[name])
    for b in range(B):
        np.testing.assert_allclose(newest_second["obs"][b, 2:], _target_of_seed(3 + b), rtol=1e-6)


def test_rejects_bad_epsilon() -> None:
    collector = TD3Collector(point_reach_vector_env(B), ReplayBuffer(100, 4, 2), CONFIG, seed=0, warmup_steps=0)
    with pytest.raises(ValueError, match="epsilon"):
        collector.step(td3_init(jax.random.PRNGKey(0), 4, 2, CONFIG).actor, 1.5)
