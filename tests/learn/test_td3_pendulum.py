"""TD3 + collector really learn: Gymnasium Pendulum-v1 within a few thousand steps on CPU."""

from __future__ import annotations

import jax
import numpy as np
import pytest
from toy_envs import pendulum_vector_env

from psrab.learn.replay import ReplayBuffer
from psrab.learn.td3 import TD3Config, TD3State, act, epsilon_schedule, td3_init, td3_update_steps
from psrab.learn.td3_collect import TD3Collector

HELD_OUT_SEEDS = list(range(1_000_000, 1_000_010))


def greedy_return(state: TD3State) -> float:
    """Mean undiscounted return of the greedy policy over 10 held-out Pendulum episodes (200 steps)."""
    env = pendulum_vector_env(len(HELD_OUT_SEEDS))
    obs, _ = env.reset(seed=HELD_OUT_SEEDS)
    total = np.zeros(len(HELD_OUT_SEEDS))
    while True:
        obs, reward, terminated, truncated, _ = env.step(np.asarray(act(state.actor, obs)))
        total += reward
        if np.all(terminated | truncated):
            return float(total.mean())


@pytest.mark.slow
@pytest.mark.filterwarnings("ignore:.*precision lowered.*")
def test_td3_learns_pendulum() -> None:
    # Paper TD3 except smaller nets and tau 0.005 (Fujimoto's default; 0.001 needs far more steps).
    config = TD3Config(hidden_sizes=(64, 64), tau=0.005, policy_delay=2, warmup_steps=1000, buffer_capacity=8000)
    workers, total_steps, seed = 4, 8000, 0
    buffer = ReplayBuffer(config.buffer_capacity, 3, 1)
    collector = TD3Collector(
        pendulum_vector_env(workers),
        buffer,
        config,
        seed=seed,
        warmup_steps=config.warmup_steps,
    )
    state = td3_init(jax.random.PRNGKey(seed), 3, 1, config)
    before = greedy_return(state)
    while collector.env_steps < total_steps:
        epsilon = epsilon_schedule(
            max(collector.env_steps - config.warmup_steps, 0),
            total_steps - config.warmup_steps,
            config.epsilon_start,
            config.epsilon_end,
        )
        collector.step(state.actor, epsilon)
        if buffer.size >= config.warmup_steps:  # one critic update per env step
            rng = np.random.default_rng([seed, collector.env_steps])
            state, _ = td3_update_steps(state, buffer.sample(rng, config.batch_size, num_batches=workers), config)
    after = greedy_return(state)
    print(f"Pendulum-v1 greedy return over 10 held-out episodes: {before:.1f} -> {after:.1f}")
    assert before < -900
    assert after > -400
