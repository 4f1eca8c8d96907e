"""What a from-scratch TD3 pick-and-lift agent does instead of lifting: its critic, its gripper output, the physics.

For a run folder (``config.json``, ``policy.npz``, ``checkpoint.npz``) it prints:

- the critic against the rewards: the median of ``Q1(s, pi(s))`` over the newest ``NEWEST`` transitions of the
  replay buffer, beside their mean reward / (1 - gamma) (the value of earning that reward for ever; for n-step
  transitions the reward per step of the same discounted sum), and the share
  of the actor's action entries there that are saturated (``|a| > 0.95``);

and it plays greedy episodes on the validation seeds and prints, over the steps where the tip is within ``NEAR``
of the ungrasped cube:

- the actor's gripper output before tanh (``a[7] = tanh(x)``; the gripper closes when ``a[7] > 0``): a median far
  below 0 with |x| >> 1 means tanh is saturated and the actor gradient (times ``1 - tanh(x)^2``) cannot reopen it;
- the critic: ``Q1(s, a)`` with the actor's action against the same action with the gripper closed (``a[7] = 1``),
  and ``dQ1/da[7]`` at the actor's action (what the actor would follow without the saturation);
- the physics and the reward: the episode replayed to its first such step, then the actor's arm commands with the
  gripper closed for ``CLOSE_STEPS`` steps: whether the cube is then grasped, the reward of that last step and the
  tip's distance from the cube's centre, beside the reward of the hovering step.

Usage: ``python diagnosis.py RUN_DIR [EPISODES]`` (CPU; ~1 min for 10 episodes).
"""

from __future__ import annotations

import sys

import jax
import jax.numpy as jnp
import numpy as np

from psrab.learn.networks import actor_apply, mlp_apply, unflatten_mlp
from psrab.learn.td3 import critic_apply
from psrab.run.checkpoint import load_checkpoint
from psrab.run.config import TrainConfig, read_run_config
from psrab.run.env_from_config import make_env
from psrab.run.policy import Policy
from psrab.run.seeds import VALIDATION_SEED

NEAR = 0.02
"""Tip-to-cube distance (m) below which a step counts as hovering at the cube."""
CLOSE_STEPS = 10
"""Control steps (0.5 s) with the gripper closed in the physics probe."""
GRIPPER = 7
"""Index of the gripper command in the action."""
NEWEST = 50_000
"""Transitions of the replay buffer (the newest) on which the critic is compared with the rewards."""


def network(arrays: dict[str, np.ndarray], prefix: str) -> list[dict[str, jax.Array]]:
    """The MLP stored under ``prefix`` (``td3.actor``, ``td3.critics.0``) in a checkpoint's arrays."""
    depth = prefix.count(".") + 1
    layers = sorted({int(k.split(".")[depth]) for k in arrays if k.startswith(f"{prefix}.")})
    return [{"W": jnp.asarray(arrays[f"{prefix}.{i}.W"]), "b": jnp.asarray(arrays[f"{prefix}.{i}.b"])} for i in layers]


def critic_against_rewards(arrays: dict[str, np.ndarray], gamma: float) -> None:
    """Print the critic's value of the newest buffer transitions beside what their rewards are worth."""
    size, position = int(arrays["buffer.size"]), int(arrays["buffer.position"])
    newest = (position - 1 - np.arange(min(NEWEST, size))) % len(arrays["buffer.reward"])
    obs = jnp.asarray(arrays["buffer.obs"][newest])
    action = actor_apply(network(arrays, "td3.actor"), obs)
    q = critic_apply(network(arrays, "td3.critics.0"), obs, action)
    # an n-step transition's reward sums `horizon` discounted rewards: per step, the constant reward of the same sum
    horizon = arrays["buffer.horizon"][newest] if "buffer.horizon" in arrays else 1.0
    reward = float(np.mean(arrays["buffer.reward"][newest] * (1 - gamma) / (1 - gamma**horizon)))
    print(
        f"  newest {len(newest)} transitions: Q1(s, pi(s)) median {float(jnp.median(q)):.1f}, max {float(q.max()):.0f};"
    )
    print(f"  their mean reward {reward:.2f} per step, / (1 - gamma) = {reward / (1 - gamma):.1f}")
    print(f"  share of the actor's action entries there with |a| > 0.95: {float(jnp.mean(jnp.abs(action) > 0.95)):.2f}")


def load_agent(run_dir: str) -> tuple[TrainConfig, list[dict[str, jax.Array]], dict[str, np.ndarray], list]:
    """A run folder's config, last actor (``policy.npz``), checkpoint arrays and first critic (``checkpoint.npz``)."""
    policy, _ = Policy.load(f"{run_dir}/policy.npz")
    arrays, _ = load_checkpoint(f"{run_dir}/checkpoint.npz")
    actor = unflatten_mlp(jnp.asarray(policy.flat), policy.layer_sizes)
    return read_run_config(run_dir), actor, arrays, network(arrays, "td3.critics.0")


def main(run_dir: str, episodes: int) -> None:
    config, actor, arrays, critic = load_agent(run_dir)
    print(f"{run_dir}:")
    critic_against_rewards(arrays, config.td3.gamma)
    q_gradient = jax.grad(lambda a, s: critic_apply(critic, s, a))
    env = make_env(config, None, shaped=False)
    pre, q_actor, q_closed, gradient, probes = [], [], [], [], []
    for episode in range(episodes):
        seed = VALIDATION_SEED + episode
        obs, _ = env.reset(seed=seed)
        actions: list[np.ndarray] = []
        last_reward, probed = np.nan, False
        for _ in range(100):
            obs32 = jnp.asarray(obs, jnp.float32)
            x = np.asarray(mlp_apply(actor, obs32, "relu"))  # the output layer before tanh
            action = np.tanh(x)
            if hovering(env):
                if not probed:  # the physics probe at the episode's first hovering step
                    probed = True
                    probes.append((last_reward, *_grasps_when_closed(env, actor, seed, actions)))
                closed = action.copy()
                closed[GRIPPER] = 1.0
                pre.append(float(x[GRIPPER]))
                q_actor.append(float(critic_apply(critic, obs32, jnp.asarray(action, jnp.float32))))
                q_closed.append(float(critic_apply(critic, obs32, jnp.asarray(closed, jnp.float32))))
                gradient.append(float(q_gradient(jnp.asarray(action, jnp.float32), obs32)[GRIPPER]))
            actions.append(action)
            obs, last_reward, *_ = env.step(action)
    if not pre:
        print(f"  the tip never came within {NEAR} m of an ungrasped cube in {episodes} greedy episodes")
        return
    print(f"  {len(pre)} steps within {NEAR} m of the ungrasped cube in {episodes} greedy episodes")
    print(f"  gripper output before tanh: median {np.median(pre):.2f}, range [{min(pre):.2f}, {max(pre):.2f}]")
    print(f"  share of those steps closing (a[7] > 0): {np.mean(np.array(pre) > 0):.2f}")
    print(f"  Q1(s, pi(s)) median {np.median(q_actor):.1f}; with the gripper closed {np.median(q_closed):.1f}")
    print(f"  share where the critic prefers closing: {np.mean(np.array(q_closed) > np.array(q_actor)):.2f}")
    print(f"  dQ1/da[7] at pi(s): median {np.median(gradient):.3g}")
    hover_reward, grasped, held_reward, distance = np.array(probes).T
    print(f"  closing at the first such step for {CLOSE_STEPS} steps grasps in {int(grasped.sum())} of {len(probes)};")
    print(f"  reward of that hovering step: median {np.median(hover_reward):.2f}; of the last closed step where it")
    print(
        f"  grasped: median {np.median(held_reward[grasped > 0]):.2f}, the tip {np.median(distance[grasped > 0]):.3f} m"
        " from the cube's centre"
    )


def hovering(env) -> bool:
    """Whether the tip is within ``NEAR`` of the cube and the cube is not grasped (the env's current state)."""
    sim = env.unwrapped.sim
    cube = sim.qpos[0, sim.task._cube_qpos : sim.task._cube_qpos + 3]
    return bool(np.linalg.norm(sim.tip[0] - cube) < NEAR and not sim.attached[0])


def _grasps_when_closed(env, actor, seed: int, actions: list[np.ndarray]) -> tuple[float, float, float]:
    """Replay ``actions`` from a reset with ``seed``, then the actor's arm commands with the gripper closed for
    ``CLOSE_STEPS`` steps: (1.0 if the cube is then grasped else 0.0, that step's reward, the tip's distance (m) from
    the cube's centre). The env is left replayed to where the caller was."""
    obs = replay(env, seed, actions)
    for _ in range(CLOSE_STEPS):
        closed = np.tanh(np.asarray(mlp_apply(actor, jnp.asarray(obs, jnp.float32), "relu")))
        closed[GRIPPER] = 1.0
        obs, reward, _, _, info = env.step(closed)
    distance = float(np.linalg.norm(info["tip_position"] - info["cube_position"]))
    replay(env, seed, actions)
    return float(info["grasped"]), float(reward), distance


def replay(env, seed: int, actions: list[np.ndarray]) -> np.ndarray:
    """Reset with ``seed`` and step ``actions`` (the env is deterministic); the last observation."""
    obs, _ = env.reset(seed=seed)
    for action in actions:
        obs, *_ = env.step(action)
    return obs


if __name__ == "__main__":
    main(sys.argv[1], int(sys.argv[2]) if len(sys.argv) > 2 else 10)
