"""How fast the bias may be (its step size alpha, or a cap) and how the demonstrator steers the hand decide what a
pick-and-lift policy can do; measured on the scripted controller.

The demonstrations of ``td3.demo_episodes`` come from the scripted controller run through the biased env, so
a bias the controller cannot overcome leaves the agent without demonstrations of those layouts. The bias's
joint velocity ``qd_0 = -alpha N grad L1`` grows with the distance ``|q - q_ref|`` (rad) from the reference
pose, while the policy's action is limited to +-1 rad/s per joint: cubes near the base need poses far from
the upright reference. Rows: for each demonstrator (steering the hand's whole orientation, or its yaw alone with
the tilt steered at ``td3.demo_tilt_gain`` in the nullspace), no bias; the reference-pose bias (upright, or
``--reference-pose``) at several alphas; at alpha 1 capped at several speeds (``bias.max_speed``); and at alpha 1
in each task space of ``--task-spaces`` beyond the paper's position (``bias.task_space``: the bias then also
leaves the hand's yaw, or its whole orientation, to the demonstrator). Each row
runs the same episodes (the demonstrator's task seeds, ``psrab.run.seeds.DEMONSTRATOR_SEED + i``), with the
demonstrations' action noise. Columns: success, success by the cube's distance from the base, L1 at the end,
the hand's approach tilt at the grasp (median and quartiles, degrees; > 0: from the robot's right) and the 90th
percentile of the executed bias's largest joint entry (rad/s).

    python benchmarks/demonstrator_under_bias.py [--episodes 200] [--alphas 1 0.5] [--max-speeds 0.5 0.3]
        [--tilt-gains 3] [--noise 0.1] [--task-spaces position-yaw pose]
        [--reference-pose -0.3 -0.82 0.0 -2.15 -1.0 1.75 0.75]   # Fig. 5's inclined pose
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import numpy as np

from psrab.report.cube_distance import bin_labels, means_by_distance
from psrab.report.demonstrator import demonstrator_outcomes
from psrab.run.config import TrainConfig, preset, replace


def row_config(
    tilt_gain: float | None,
    alpha: float | None,
    cap: float | None,
    noise: float,
    reference_pose: tuple[float, ...],
    task_space: str = "position",
) -> TrainConfig:
    """The quick pick-and-lift config with the reference-pose bias at ``alpha`` (None: no bias), capped at ``cap``
    rad/s (None: no cap), in ``task_space``, the demonstrations' action noise and tilt gain (None: the whole
    orientation steered)."""
    config = preset("quick", "td3", "pick-and-lift")
    bias = dataclasses.replace(
        config.bias,
        objective="none" if alpha is None else "reference",
        step_size=alpha or 1.0,
        reference_pose=reference_pose,
        max_speed=cap,
        task_space=task_space,
    )
    return replace(config, bias=bias, td3=dataclasses.replace(config.td3, demo_noise=noise, demo_tilt_gain=tilt_gain))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=200)
    parser.add_argument("--alphas", type=float, nargs="+", default=[1.0, 0.5])
    parser.add_argument("--noise", type=float, default=preset("quick", "td3", "pick-and-lift").td3.demo_noise)
    parser.add_argument("--reference-pose", type=float, nargs=7, default=(), help="q_ref (rad); default: upright")
    parser.add_argument("--max-speeds", type=float, nargs="*", default=[0.5, 0.3], help="caps (rad/s) at alpha 1")
    parser.add_argument("--tilt-gains", type=float, nargs="*", default=[3.0], help="demonstrators steering yaw only")
    parser.add_argument(
        "--task-spaces", nargs="*", default=["position-yaw", "pose"], help="task spaces beyond position, at alpha 1"
    )
    args = parser.parse_args()
    pose = f"q_ref {list(args.reference_pose)}" if args.reference_pose else "the upright q_ref"
    print(f"scripted pick-and-lift, {args.episodes} episodes per row, action noise {args.noise}, {pose}")
    columns = ["demonstrator", "bias", "success", *bin_labels(), "L1 at the end", "tilt at the grasp (deg)"]
    columns += ["largest bias entry, p90 (rad/s)", "wall time (s)"]
    print("| " + " | ".join(columns) + " |")
    print("|---|---|---:|" + "---:|" * len(bin_labels()) + "---:|---:|---:|---:|")
    biases = [(None, None, "position"), *((alpha, None, "position") for alpha in args.alphas)]
    biases += [(1.0, cap, "position") for cap in args.max_speeds]
    biases += [(1.0, None, task_space) for task_space in args.task_spaces]
    for tilt_gain in (None, *args.tilt_gains):
        steering = "whole orientation" if tilt_gain is None else f"yaw; tilt gain {tilt_gain:g}"
        for alpha, cap, task_space in biases:
            start = time.perf_counter()
            config = row_config(tilt_gain, alpha, cap, args.noise, tuple(args.reference_pose), task_space)
            rows = demonstrator_outcomes(config, args.episodes)
            bins = means_by_distance(rows["distance"], rows["success"])
            label = "none" if alpha is None else f"reference, alpha {alpha:g}"
            label += "" if cap is None else f", cap {cap:g} rad/s"
            label += "" if task_space == "position" else f", task space {task_space}"
            largest = "-" if alpha is None else f"{np.percentile(rows['largest_bias'], 90):.2f}"
            quartiles = np.nanpercentile(rows["tilt"], [50, 25, 75])
            print(
                f"| {steering} | {label} | {rows['success'].mean():.2f} | "
                + " | ".join(f"{rate:.2f} (n={count})" for count, rate in bins)
                + f" | {rows['l1'].mean():.2f} | {quartiles[0]:+.0f} [{quartiles[1]:+.0f}, {quartiles[2]:+.0f}]"
                + f" | {largest} | {time.perf_counter() - start:.0f} |"
            )


if __name__ == "__main__":
    main()
