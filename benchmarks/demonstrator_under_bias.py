"""How fast the bias may be (its step size alpha, or a cap) decides what a pick-and-lift policy can do; measured on
the scripted controller.

The demonstrations of ``td3.demo_episodes`` come from the scripted controller run through the biased env, so
a bias the controller cannot overcome leaves the agent without demonstrations of those layouts. The bias's
joint velocity ``qd_0 = -alpha N grad L1`` grows with the distance ``|q - q_ref|`` (rad) from the reference
pose, while the policy's action is limited to +-1 rad/s per joint: cubes near the base need poses far from
the upright reference. Rows: no bias; the reference-pose bias (upright, or ``--reference-pose``) at several
alphas; and at alpha 1 capped at several speeds (``bias.max_speed``). Each row runs the same episodes (task
seeds 1000 + i), with the demonstrations' action noise. Columns: success, success by the cube's distance from
the base, L1 at the end, and the 90th percentile of the executed bias's largest joint entry (rad/s).

    python benchmarks/demonstrator_under_bias.py [--episodes 200] [--alphas 1 0.5 0.25] [--max-speeds 0.5 0.3]
        [--noise 0.1]
        [--reference-pose -0.3 -0.82 0.0 -2.15 -1.0 1.75 0.75]   # Fig. 5's inclined pose
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import numpy as np

from psrab.learn.vector_env import reset_ended
from psrab.report.cube_distance import bin_labels, distances_from_base, means_by_distance
from psrab.run.config import preset, replace
from psrab.run.demonstrations import CONTROLLERS, perturb_joint_actions
from psrab.run.environment import make_env

BATCH = 50


def scripted_episodes(
    alpha: float | None,
    episodes: int,
    noise: float,
    reference_pose: tuple[float, ...] = (),
    max_speed: float | None = None,
) -> dict[str, np.ndarray]:
    """Per-episode success, cube distance (m), final L1 and the steps' largest bias entries (rad/s), for the
    scripted pick-and-lift controller under the reference-pose bias at ``alpha`` (None: no bias), capped at
    ``max_speed`` rad/s (None: no cap); the reference pose (rad, 7 values) defaults to the upright one."""
    config = preset("quick", "td3", "pick-and-lift")
    objective = "none" if alpha is None else "reference"
    bias = dataclasses.replace(
        config.bias, objective=objective, step_size=alpha or 1.0, reference_pose=reference_pose, max_speed=max_speed
    )
    env = make_env(replace(config, num_envs=BATCH, nthread=0, bias=bias), BATCH)
    sim, controller, rng = env.unwrapped.sim, CONTROLLERS["pick-and-lift"](), np.random.default_rng(0)
    joints = sim.robot.dof
    success, distance, l1, largest_bias = [], [], [], []
    for first in range(0, episodes, BATCH):
        reset_ended(env, np.ones(BATCH, bool), 1000 + first + np.arange(BATCH))
        distance.append(distances_from_base(sim))
        done, truncated = np.zeros(BATCH, bool), np.zeros(BATCH, bool)
        while not truncated.all():
            action = perturb_joint_actions(controller(env.unwrapped), noise, rng, joints)
            _, _, _, truncated, info = env.step(action)
            done |= np.asarray(info["is_success"], bool)
            if "bias" in info:
                largest_bias.append(np.abs(info["bias"][:, :joints]).max(axis=1) * sim.robot.action_scale)
        success.append(done)
        l1.append(np.asarray(info["l1"]))
    env.close()
    return {
        "success": np.concatenate(success)[:episodes],
        "distance": np.concatenate(distance)[:episodes],
        "l1": np.concatenate(l1)[:episodes],
        "largest_bias": np.concatenate(largest_bias) if largest_bias else np.zeros(0),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=200)
    parser.add_argument("--alphas", type=float, nargs="+", default=[1.0, 0.5, 0.25])
    parser.add_argument("--noise", type=float, default=preset("quick", "td3", "pick-and-lift").td3.demo_noise)
    parser.add_argument("--reference-pose", type=float, nargs=7, default=(), help="q_ref (rad); default: upright")
    parser.add_argument("--max-speeds", type=float, nargs="*", default=[0.5, 0.3], help="caps (rad/s) at alpha 1")
    args = parser.parse_args()
    pose = f"q_ref {list(args.reference_pose)}" if args.reference_pose else "the upright q_ref"
    print(f"scripted pick-and-lift, {args.episodes} episodes per row, action noise {args.noise}, {pose}")
    columns = ["bias", "success", *bin_labels(), "L1 at the end", "largest bias entry, p90 (rad/s)", "wall time (s)"]
    print("| " + " | ".join(columns) + " |")
    print("|---|---:|" + "---:|" * len(bin_labels()) + "---:|---:|---:|")
    rows_wanted = [(None, None), *((alpha, None) for alpha in args.alphas), *((1.0, cap) for cap in args.max_speeds)]
    for alpha, cap in rows_wanted:
        start = time.perf_counter()
        rows = scripted_episodes(alpha, args.episodes, args.noise, tuple(args.reference_pose), cap)
        bins = means_by_distance(rows["distance"], rows["success"])
        label = "none" if alpha is None else f"reference, alpha {alpha:g}"
        label += "" if cap is None else f", cap {cap:g} rad/s"
        largest = "-" if alpha is None else f"{np.percentile(rows['largest_bias'], 90):.2f}"
        print(
            f"| {label} | {rows['success'].mean():.2f} | "
            + " | ".join(f"{rate:.2f} (n={count})" for count, rate in bins)
            + f" | {rows['l1'].mean():.2f} | {largest} | {time.perf_counter() - start:.0f} |"
        )


if __name__ == "__main__":
    main()
