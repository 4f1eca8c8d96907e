"""Where a TD3 critic's overestimate comes from: its one-step Bellman residual ``Q1(s, a) - r - gamma Q1(s', pi(s'))``
on the replay buffer's transitions (the behaviour's actions) and along the greedy episodes (the actor's actions), by
the tip-to-cube distance.

A critic that is right about a policy has a residual near 0 along that policy's episodes. ``value_along.py`` shows
where the critic and the measured return part; this script shows at which steps the critic claims more than the
next state it sees supports. It reads a run folder with a checkpoint (``config.json``, ``checkpoint.npz``: the critic,
the actor and the replay buffer at the checkpoint), plays 50 greedy episodes from the table on the validation seeds,
biased as the run was, and bins the ungrasped transitions (the cube not grasped before or after the step) of both
by the distance d between the tip and the cube after the step. For such a step the reward is the approach term alone,
``r = 0.1 / d`` (capped at 10), so d is read off the reward.

Usage: ``python bellman_residual.py RUN_DIR`` (CPU; ~1 min).
"""

from __future__ import annotations

import sys

import jax.numpy as jnp
import numpy as np
from value_along import load_run  # beside this script

from psrab.learn.td3 import act, critic_apply
from psrab.run.seeds import VALIDATION_SEED

EPISODES = 50
BINS = ((0.0, 0.03), (0.03, 0.06), (0.06, 0.1), (0.1, 0.15), (0.15, 0.25), (0.25, np.inf))


def main(run_dir: str) -> None:
    config, env, parts, state = load_run(run_dir, EPISODES)
    grasped_column = env.unwrapped.sim.observation_layout["grasped"].start
    gamma = config.td3.gamma

    def q1(obs: np.ndarray, action: np.ndarray) -> np.ndarray:
        observed = jnp.asarray(obs, jnp.float32)
        return np.asarray(critic_apply(state.critics[0], observed, jnp.asarray(action), config.td3.critic_symlog))

    def greedy(obs: np.ndarray) -> np.ndarray:
        return np.asarray(act(state.actor, jnp.asarray(obs, jnp.float32)))

    def ungrasped(obs: np.ndarray, next_obs: np.ndarray) -> np.ndarray:
        return (obs[:, grasped_column] < 0.5) & (next_obs[:, grasped_column] < 0.5)

    played: dict[str, list[np.ndarray]] = {"q": [], "residual": [], "reward": []}
    obs, _ = env.reset(seed=[VALIDATION_SEED + i for i in range(EPISODES)])
    for _ in range(env.unwrapped.sim.task.episode_steps - 1):  # the last step has no next value to hold against
        action = greedy(obs)
        next_obs, reward, _, _, _ = env.step(action)
        keep = ungrasped(obs, next_obs)
        value = q1(obs, action)
        played["q"].append(value[keep])
        played["residual"].append((value - reward - gamma * q1(next_obs, greedy(next_obs)))[keep])
        played["reward"].append(reward[keep])
        obs = next_obs
    env.close()
    greedy_q, greedy_residual, greedy_reward = (np.concatenate(played[k]) for k in ("q", "residual", "reward"))

    buffer = parts["buffer"]
    size = int(buffer["size"])
    obs, action, reward, next_obs = (np.asarray(buffer[k][:size]) for k in ("obs", "action", "reward", "next_obs"))
    keep = ungrasped(obs, next_obs)
    obs, action, reward, next_obs = obs[keep], action[keep], reward[keep], next_obs[keep]
    buffer_q, buffer_q_greedy = q1(obs, action), q1(obs, greedy(obs))
    buffer_residual = buffer_q - reward - gamma * q1(next_obs, greedy(next_obs))

    print(f"{run_dir}: {size} buffer transitions ({keep.sum()} ungrasped), {greedy_q.size} greedy ungrasped steps")
    header = "| d (m) | buffer: transitions | Q1(s, a) | Q1(s, pi(s)) | residual | greedy: steps | Q1(s, pi(s))"
    print(header + " | residual |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|")
    buffer_d, greedy_d = 0.1 / np.maximum(reward, 1e-6), 0.1 / np.maximum(greedy_reward, 1e-6)
    for low, high in BINS:
        b = (buffer_d >= low) & (buffer_d < high)
        g = (greedy_d >= low) & (greedy_d < high)
        cells = [f"{low:.2f}-{high:.2f}", str(b.sum())]
        cells += [f"{x[b].mean():.1f}" if b.any() else "-" for x in (buffer_q, buffer_q_greedy)]
        cells += [f"{buffer_residual[b].mean():+.2f}" if b.any() else "-", str(g.sum())]
        cells += [f"{greedy_q[g].mean():.1f}" if g.any() else "-"]
        cells += [f"{greedy_residual[g].mean():+.2f}" if g.any() else "-"]
        print("| " + " | ".join(cells) + " |")
    print(f"all: buffer residual {buffer_residual.mean():+.2f}, greedy residual {greedy_residual.mean():+.2f}")


if __name__ == "__main__":
    main(sys.argv[1])
