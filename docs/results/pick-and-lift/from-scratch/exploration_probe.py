"""Which exploration puts a lift in the replay buffer: branch a hovering from-scratch agent into exploring episodes.

For a run folder (``config.json``, ``policy.npz``) this first prints what its greedy episodes do with the cube
(the step of the first grasp, the share of steps grasped, the grasped cube's highest rise and its closest approach
to the lift target, the share of steps touching the table). It then plays greedy episodes on the validation seeds to
the first step where the tip hovers within ``NEAR`` of the ungrasped cube, continues each of them ``BRANCHES`` times
to the episode's end under each exploration scheme of ``SCHEMES``, and prints, per scheme, the share of branches that:

- grasp the cube at some step, and hold it for at least ``HELD`` consecutive steps;
- lift it: the grasped cube's centre at least ``LIFT`` above where it rested;
- come within ``NEAR_TARGET`` of the lift target while grasped, and succeed (``is_success`` at some step).

The schemes, each at the share of random actions ``EPSILON`` (a recipe run's at about 0.9M of its 2M steps):

- ``greedy``: no exploration, the actor's own action (one branch: it is deterministic);
- ``per-step``: the recipe's exploration (``psrab.learn.td3.exploration_action``): each step, with probability
  epsilon a uniform random action, else the greedy action plus N(0, 0.4) noise, clipped to [-1, 1];
- ``held-K``: as ``per-step``, but a random action, once drawn, is kept for K steps, as ``td3.random_action_hold``
  K does (temporally extended epsilon-greedy, Dabney et al. 2021, at a fixed duration; the share of random steps
  stays epsilon);
- ``gripper-closed``: ``per-step`` with the gripper command forced closed (not a learner's scheme: it shows what
  the arm's exploration does with a cube that stays grasped).

Usage: ``python exploration_probe.py RUN_DIR [EPISODES] [--greedy-only]`` (CPU; about a minute per episode, a second
with ``--greedy-only``, which prints the greedy episodes' summary alone).
"""

from __future__ import annotations

import sys

import jax.numpy as jnp
import numpy as np
from diagnosis import hovering, replay  # this folder's diagnosis of the same agents

from psrab.learn.networks import actor_apply, unflatten_mlp
from psrab.learn.td3 import hold_start_probability
from psrab.run.config import read_run_config
from psrab.run.env_from_config import make_env
from psrab.run.policy import Policy
from psrab.run.seeds import VALIDATION_SEED

EPSILON = 0.3
"""Share of uniform random actions while exploring."""
NOISE = 0.4
"""Std of the Gaussian exploration noise on the greedy action (``td3.exploration_noise``)."""
BRANCHES = 20
"""Exploring continuations of each hovering episode, per scheme."""
HELD = 10
"""Consecutive grasped steps (0.5 s) that count as holding the cube."""
LIFT = 0.05
"""Rise (m) of the grasped cube's centre above its resting height that counts as a lift."""
NEAR_TARGET = 0.10
"""Distance (m) of the grasped cube from the lift target that counts as near it (success: 0.05)."""
GRIPPER = 7
"""Index of the gripper command in the action."""
SCHEMES = ("greedy", "per-step", "held-5", "held-10", "gripper-closed")


def explore(scheme: str, greedy: np.ndarray, rng: np.random.Generator, hold: dict[str, object]) -> np.ndarray:
    """The exploring action under ``scheme`` for the greedy action ``greedy`` (act_dim,); ``hold`` carries a
    held-K scheme's random action and the steps it has left."""
    if scheme == "greedy":
        return greedy
    if scheme.startswith("held-"):
        steps = int(scheme.split("-")[1])
        if hold.get("left", 0) > 0:
            hold["left"] = int(hold["left"]) - 1
            return np.asarray(hold["action"])
        if rng.random() < hold_start_probability(EPSILON, steps):
            hold["action"], hold["left"] = rng.uniform(-1, 1, greedy.shape), steps - 1
            return np.asarray(hold["action"])
        return np.clip(greedy + NOISE * rng.standard_normal(greedy.shape), -1, 1)
    if rng.random() < EPSILON:
        action = rng.uniform(-1, 1, greedy.shape)
    else:
        action = np.clip(greedy + NOISE * rng.standard_normal(greedy.shape), -1, 1)
    if scheme == "gripper-closed":
        action[GRIPPER] = 1.0
    return action


def main(run_dir: str, episodes: int, greedy_only: bool = False) -> None:
    config = read_run_config(run_dir)
    policy, _ = Policy.load(f"{run_dir}/policy.npz")
    actor = unflatten_mlp(jnp.asarray(policy.flat), policy.layer_sizes)
    env = make_env(config, None, shaped=False)

    def greedy(obs: np.ndarray) -> np.ndarray:
        return np.asarray(actor_apply(actor, jnp.asarray(obs, jnp.float32)), np.float64)

    greedy_episodes(env, greedy, episodes)
    if greedy_only:
        return
    counts = {scheme: np.zeros(5) for scheme in SCHEMES}
    branches = {scheme: 1 if scheme == "greedy" else BRANCHES for scheme in SCHEMES}
    branched = 0
    for episode in range(episodes):
        seed = VALIDATION_SEED + episode
        obs, _ = env.reset(seed=seed)
        prefix: list[np.ndarray] = []
        while len(prefix) < 100 and not hovering(env):
            prefix.append(greedy(obs))
            obs, *_ = env.step(prefix[-1])
        if len(prefix) == 100:
            continue
        branched += 1
        for scheme in SCHEMES:
            for branch in range(branches[scheme]):
                rng = np.random.default_rng([seed, branch, SCHEMES.index(scheme)])
                obs = replay(env, seed, prefix)
                rest_z = cube_height(env)
                hold: dict[str, object] = {}
                run = longest = 0
                lifted = near = success = False
                for _ in range(100 - len(prefix)):
                    obs, _, _, _, info = env.step(explore(scheme, greedy(obs), rng, hold))
                    grasped = bool(info["grasped"])
                    run = run + 1 if grasped else 0
                    longest = max(longest, run)
                    if grasped:
                        lifted |= float(info["cube_position"][2]) - rest_z >= LIFT
                        near |= target_distance(info) <= NEAR_TARGET
                    success |= bool(info["is_success"])
                counts[scheme] += [longest > 0, longest >= HELD, lifted, near, success]
    print(f"{run_dir}: {branched} of {episodes} greedy episodes hover at the cube; {BRANCHES} exploring branches each")
    if not branched:
        return
    print(f"| scheme | grasp | hold >= {HELD} steps | lift >= {LIFT} m | within {NEAR_TARGET} m of target | success |")
    print("|---|---:|---:|---:|---:|---:|")
    for scheme, count in counts.items():
        shares = " | ".join(f"{c / max(branched * branches[scheme], 1):.3f}" for c in count)
        print(f"| {scheme} | {shares} |")


def cube_height(env) -> float:
    """Height (m) of the cube's centre in the env's current state."""
    sim = env.unwrapped.sim
    return float(sim.qpos[0, sim.task._cube_qpos + 2])


def target_distance(info: dict) -> float:
    """Distance (m) of the grasped cube from the lift target, read off the step's lift term ``0.1 / distance``
    (capped at 10, so any distance under 1 cm reads as 1 cm)."""
    return 0.1 / max(float(info["reward_lift"]), 1e-9)


def greedy_episodes(env, greedy, episodes: int) -> None:
    """Print, over ``episodes`` greedy episodes on the validation seeds, what the agent does with the cube."""
    first, held, rise, closest, offset, contact = [], [], [], [], [], []
    for episode in range(episodes):
        obs, _ = env.reset(seed=VALIDATION_SEED + episode)
        rest_z, target = cube_height(env), np.asarray(env.unwrapped.sim.layout["target"][0])
        grasped, heights, distances, offsets, touching = [], [rest_z], [np.inf], [np.full(3, np.nan)], []
        for _ in range(100):
            obs, _, _, _, info = env.step(greedy(obs))
            grasped.append(bool(info["grasped"]))
            touching.append(bool(info["table_contact"]))
            if grasped[-1]:
                heights.append(float(info["cube_position"][2]))
                distances.append(target_distance(info))
                offsets.append(np.asarray(info["cube_position"]) - target)
        first.append(grasped.index(True) if any(grasped) else np.nan)
        held.append(np.mean(grasped))
        rise.append(max(heights) - rest_z)
        closest.append(min(distances))
        offset.append(offsets[int(np.argmin(distances))])  # the grasped cube's offset from the target there
        contact.append(np.mean(touching))
    grasps = np.isfinite(first)
    print(f"greedy, {episodes} episodes: {grasps.sum()} grasp; touching the table {np.mean(contact):.2f} of the steps")
    if grasps.any():
        rise, closest, offset = np.array(rise)[grasps], np.array(closest)[grasps], np.array(offset)[grasps]
        print(
            f"  first grasp at step {np.nanmedian(first):.0f} (median), grasped {np.mean(held):.2f} of the steps; "
            f"in the episodes that grasp, the grasped cube's highest rise {np.median(rise) * 100:.1f} cm (median; max "
            f"{np.max(rise) * 100:.1f}), closest to the target {np.median(closest):.2f} m (median; min "
            f"{np.min(closest):.2f}), there {np.median(np.linalg.norm(offset[:, :2], axis=1)):.2f} m off it "
            f"horizontally and {np.median(offset[:, 2]):+.2f} m vertically (medians)"
        )


if __name__ == "__main__":
    arguments = [a for a in sys.argv[1:] if a != "--greedy-only"]
    main(arguments[0], int(arguments[1]) if len(arguments) > 1 else 10, "--greedy-only" in sys.argv)
