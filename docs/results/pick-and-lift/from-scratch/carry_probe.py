"""Where a from-scratch TD3 pick-and-lift agent carries the lifted cube, and what its critic says of the target.

For a run folder (``config.json``, ``policy.npz``, ``checkpoint.npz``) it plays greedy episodes on the validation
seeds. Over the episodes whose grasped cube rises at least ``LIFT`` above where it rested, it prints:

- **where the carry goes**: the grasped cube's horizontal position at its closest approach to the lift target (the
  carry's end), fitted by least squares, on each axis, to the target's and the cube's starting positions (a slope
  on each, and an offset): a slope of 1 on the target carries the cube to it, 0 ignores it. Beside the fit, the
  spread (std over the episodes) of the carry's ends against that of the targets;
- **the critic along the carry**: in the greedy episodes' grasped, lifted states farther than ``SUCCESS_DISTANCE``
  from the target, ``Q1(s, pi(s))`` against ``Q1(s, a)`` where ``a`` is the actor's action with its arm command
  replaced by that of a resolved-rate law (``psrab.envs.scripted.JacobianReacher``) that moves the cube straight to
  the target, and the share of those states where the critic prefers it;
- **the critic against the distance to the target in the replay buffer**: the buffer's grasped transitions, binned by
  the cube's distance from the target (read off their observations), with each bin's count, mean reward and median
  ``Q1(s, pi(s))``;
- **whether the target is in reach**: each such episode replayed to its first lifted step, then carried on by that
  law with the gripper closed to the episode's end: the share that succeed, and the cube's closest approach.

Usage: ``python carry_probe.py RUN_DIR [EPISODES]`` (CPU; about a second per episode).
"""

from __future__ import annotations

import itertools
import sys

import jax.numpy as jnp
import numpy as np
from diagnosis import load_agent, network, replay  # this folder's diagnosis of the same agents

from psrab.envs.pick_and_lift import SUCCESS_DISTANCE
from psrab.envs.scripted import CLOSE, JacobianReacher
from psrab.learn.networks import actor_apply
from psrab.learn.td3 import critic_apply
from psrab.run.env_from_config import make_env
from psrab.run.seeds import VALIDATION_SEED

LIFT = 0.05
"""Rise (m) of the grasped cube's centre above its resting height that counts as a lift."""
BINS = (0.0, SUCCESS_DISTANCE, 0.1, 0.2, 0.3, np.inf)
"""Edges (m) of the cube-to-target distance bins of the buffer's grasped transitions."""
GRIPPER = 7
"""Index of the gripper command in the action."""
CARRIER = JacobianReacher(gain=8.0, max_speed=0.5)
"""The law that carries the cube to the target: about 40% of the remaining distance per control step."""


def carry_action(env, actor_action: np.ndarray) -> np.ndarray:
    """``actor_action`` (act_dim,) with its arm command replaced by ``CARRIER``'s, which moves the tip (and the
    attached cube with it) by the cube's offset from the target; the gripper closed."""
    sim = env.unwrapped.sim
    cube, target = cube_position(env), sim.layout["target"][0]
    action = actor_action.copy()
    action[:GRIPPER] = CARRIER.action(sim.tip[0], sim.jacobian[0], sim.tip[0] + target - cube, sim.robot)[:GRIPPER]
    action[GRIPPER] = CLOSE
    return action


def cube_position(env) -> np.ndarray:
    """The cube centre's position (3,) in m in the env's current state."""
    sim = env.unwrapped.sim
    return np.array(sim.qpos[0, sim.task._cube_qpos : sim.task._cube_qpos + 3])


def main(run_dir: str, episodes: int) -> None:
    config, actor, arrays, critic = load_agent(run_dir)
    env = make_env(config, None, shaped=False)
    print(f"{run_dir}:")
    critic_by_distance(arrays, critic)

    def greedy(obs: np.ndarray) -> np.ndarray:
        return np.asarray(actor_apply(actor, jnp.asarray(obs, jnp.float32)), np.float64)

    def q1(obs: np.ndarray, action: np.ndarray) -> float:
        return float(critic_apply(critic, jnp.asarray(obs, jnp.float32), jnp.asarray(action, jnp.float32)))

    ends, targets, starts, q_actor, q_carry, carried = [], [], [], [], [], []
    for episode in range(episodes):
        seed = VALIDATION_SEED + episode
        obs, _ = env.reset(seed=seed)
        start, target = cube_position(env), np.array(env.unwrapped.sim.layout["target"][0])
        actions: list[np.ndarray] = []
        closest, end, first_lift = np.inf, None, None
        for _ in range(100):
            action = greedy(obs)
            cube = cube_position(env)
            lifted = bool(env.unwrapped.sim.attached[0]) and cube[2] - start[2] >= LIFT
            if lifted:
                first_lift = len(actions) if first_lift is None else first_lift
                distance = float(np.linalg.norm(cube - target))
                if distance < closest:
                    closest, end = distance, cube[:2]
                if distance > SUCCESS_DISTANCE:
                    q_actor.append(q1(obs, action))
                    q_carry.append(q1(obs, carry_action(env, action)))
            actions.append(action)
            obs, *_ = env.step(action)
        if first_lift is None:
            continue
        ends.append(end)
        targets.append(target[:2])
        starts.append(start[:2])
        carried.append(carry_from(env, seed, actions[:first_lift], greedy))
    print(f"  {len(ends)} of {episodes} greedy episodes lift the grasped cube >= {LIFT} m")
    if not ends:
        return
    ends, targets, starts = np.array(ends), np.array(targets), np.array(starts)
    for axis, name in enumerate("xy"):  # the carry's end on each axis, fitted to the target's and the start's
        features = np.stack([targets[:, axis], starts[:, axis], np.ones(len(ends))], axis=1)
        (target_slope, start_slope, offset), *_ = np.linalg.lstsq(features, ends[:, axis], rcond=None)
        print(
            f"  {name}: the carry's end (closest approach) = {target_slope:.2f} target + {start_slope:.2f} start "
            f"{offset:+.2f} m; std over the episodes {ends[:, axis].std() * 100:.1f} cm, the targets' "
            f"{targets[:, axis].std() * 100:.1f} cm"
        )
    miss = np.median(np.linalg.norm(ends - targets, axis=1))
    print(f"  horizontal miss at the closest approach: {miss:.2f} m (median)")
    q_actor, q_carry = np.array(q_actor), np.array(q_carry)
    print(
        f"  {len(q_actor)} lifted states > {SUCCESS_DISTANCE} m from the target: Q1(s, pi(s)) median "
        f"{np.median(q_actor):.1f}, with the carry to the target {np.median(q_carry):.1f}; the critic prefers the "
        f"carry in {np.mean(q_carry > q_actor):.2f}"
    )
    success, closest = np.array(carried).T
    print(
        f"  carried from the first lifted step by the law: success in {int(success.sum())} of {len(success)}, "
        f"closest approach {np.median(closest):.3f} m (median)"
    )


def critic_by_distance(arrays: dict[str, np.ndarray], critic) -> None:
    """Print the buffer's grasped transitions by the cube's distance from the target: count, mean reward, and the
    median of ``Q1(s, pi(s))``. Observations end with the cube's pose (7), the target (3) and the grasped flag."""
    size = int(arrays["buffer.size"])
    obs, reward = arrays["buffer.obs"][:size], arrays["buffer.reward"][:size]
    grasped = obs[:, -1] > 0.5
    distance = np.linalg.norm(obs[:, -11:-8] - obs[:, -4:-1], axis=1)
    action = actor_apply(network(arrays, "td3.actor"), jnp.asarray(obs[grasped]))
    q = np.asarray(critic_apply(critic, jnp.asarray(obs[grasped]), action))
    print(f"  replay buffer: {grasped.sum()} of {size} transitions grasped; by the cube's distance from the target:")
    print("  | distance (m) | transitions | mean reward | Q1(s, pi(s)) median |")
    print("  |---|---:|---:|---:|")
    for low, high in itertools.pairwise(BINS):
        inside = (distance[grasped] >= low) & (distance[grasped] < high)
        if inside.any():
            rewards = reward[grasped][inside]
            print(f"  | {low:.2f}-{high:.2f} | {inside.sum()} | {rewards.mean():.2f} | {np.median(q[inside]):.1f} |")


def carry_from(env, seed: int, actions: list[np.ndarray], greedy) -> tuple[float, float]:
    """Replay ``actions`` from a reset with ``seed``, then carry the cube with ``CARRIER`` to the episode's end:
    (1.0 if any step succeeds else 0.0, the grasped cube's closest approach (m) to the target)."""
    obs = replay(env, seed, actions)
    success, closest = False, np.inf
    for _ in range(100 - len(actions)):
        obs, _, _, _, info = env.step(carry_action(env, greedy(obs)))
        success |= bool(info["is_success"])
        if info["grasped"]:
            closest = min(closest, float(np.linalg.norm(info["cube_position"] - env.unwrapped.sim.layout["target"][0])))
    return float(success), closest


if __name__ == "__main__":
    main(sys.argv[1], int(sys.argv[2]) if len(sys.argv) > 2 else 10)
