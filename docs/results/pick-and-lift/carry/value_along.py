"""Where along an episode a TD3 agent's critic is honest: Q1(s_t, pi(s_t)) against the measured discounted return
from step t on, G_t = sum_{k >= t} gamma^(k - t) r_k.

The critic check (``validation.critic_check``) compares the two at the first state only. This script compares them
at several steps of the same greedy episodes, so that a critic that is wrong at the start but right later (or the
reverse) can be told apart. It also plays the policy with Gaussian noise of the run's ``td3.target_noise`` on each
action (clipped to ``td3.target_noise_clip``): TD3's target smoothing has its critic value that noisy policy, not
the greedy one.

For a run folder (``config.json``, ``checkpoint.npz``: the final critic) it plays ``EPISODES`` episodes on the
validation seeds from the table, biased as the run was. G_t is cut at the time limit T, so it misses up to
gamma^(T - t) of the infinite sum the critic estimates (0.6% at t = 0, 13% at t = 60 at gamma 0.95 and T = 100);
the table stops at t = 40 (8%).

Usage: ``python value_along.py RUN_DIR [EPISODES]`` (CPU; ~30 s for 50 episodes).
"""

from __future__ import annotations

import sys
from dataclasses import replace
from pathlib import Path

import jax.numpy as jnp
import numpy as np
from gymnasium.vector import VectorEnv

from psrab.learn.td3 import TD3State, act, critic_apply, td3_state_from_arrays
from psrab.run.agents.protocol import CheckpointParts
from psrab.run.checkpoint import load_checkpoint, split_parts
from psrab.run.config import TrainConfig, read_run_config
from psrab.run.env_from_config import make_env
from psrab.run.seeds import VALIDATION_SEED

STEPS_SHOWN = (0, 10, 20, 30, 40)


def play(
    env: VectorEnv, config: TrainConfig, state: TD3State, noise: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Q1 (T, E), return-to-go G (T, E) and success at any step (E,) of the E episodes of the batched ``env`` (from
    the validation seeds), actions noised."""
    episodes = env.num_envs
    rng = np.random.default_rng(0)
    obs, _ = env.reset(seed=[VALIDATION_SEED + i for i in range(episodes)])
    values, rewards, success = [], [], np.zeros(episodes, bool)
    for _ in range(env.unwrapped.sim.task.episode_steps):
        observed = jnp.asarray(obs, jnp.float32)
        action = np.asarray(act(state.actor, observed))
        q1 = critic_apply(state.critics[0], observed, jnp.asarray(action), config.td3.critic_symlog)
        values.append(np.asarray(q1).reshape(-1))
        jitter = np.clip(
            rng.normal(0.0, noise, action.shape), -config.td3.target_noise_clip, config.td3.target_noise_clip
        )
        obs, reward, _, _, info = env.step(np.clip(action + jitter, -1.0, 1.0))
        rewards.append(reward)
        success |= info["is_success"]
    to_go, running = np.zeros((len(rewards), episodes)), np.zeros(episodes)
    for t in reversed(range(len(rewards))):
        running = rewards[t] + config.td3.gamma * running
        to_go[t] = running
    return np.array(values), to_go, success


def load_run(run_dir: str, episodes: int) -> tuple[TrainConfig, VectorEnv, CheckpointParts, TD3State]:
    """A TD3 run folder's config, a batched env of ``episodes`` workers biased as the run was, its checkpoint's parts
    (the TD3 state, the replay buffer, ...) and the TD3 state in them. Close the env when done."""
    config = replace(read_run_config(run_dir), nthread=0)
    env = make_env(config, episodes, shaped=False)
    obs_dim, act_dim = env.single_observation_space.shape[0], env.single_action_space.shape[0]
    arrays, _ = load_checkpoint(Path(run_dir) / "checkpoint.npz")
    parts = split_parts(arrays)
    return config, env, parts, td3_state_from_arrays(parts["td3"], obs_dim, act_dim, config.td3)


def main(run_dir: str, episodes: int = 50) -> None:
    config, env, _, state = load_run(run_dir, episodes)
    print(f"{run_dir} ({episodes} episodes from the table, validation seeds): mean Q1 / mean G_t (ratio)")
    for noise in (0.0, config.td3.target_noise):
        values, to_go, success = play(env, config, state, noise)
        cells = ", ".join(
            f"t={t}: {values[t].mean():.1f} / {to_go[t].mean():.1f} ({values[t].mean() / to_go[t].mean():.2f})"
            for t in STEPS_SHOWN
        )
        label = "greedy" if noise == 0.0 else f"noise {noise}"
        print(f"  {label} (success {success.mean():.2f}): {cells}")
    env.close()


if __name__ == "__main__":
    main(sys.argv[1], *(int(a) for a in sys.argv[2:3]))
