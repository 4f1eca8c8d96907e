"""The bias on Franka Kitchen as the README calls it, ``psrab.wrap(gym.make("FrankaKitchen-v1"))`` (L1 to the Franka's
upright pose), with a policy that holds the arm against gravity: 40 steps of that policy with the bias against the same
40 steps without it, from the same reset.

The policy is ``psrab.integrations.kitchen.holding_action``, ``v = qfrc_bias / (kp dt)`` per arm joint with kp read
from Kitchen's model, computed in each run from that run's state. Kitchen resets its arm to one pose whatever the seed
(the seed draws its observation noise, +-1e-3 rad per joint, which the servos integrate): so beside the 5 seeds at
Kitchen's reset, 5 more reset states where the seed also moves Kitchen's reset pose (``init_qpos``) by up to
``--offset`` rad per joint (uniform, kept 0.05 rad inside the joints' ranges), set before the reset in both runs.

Columns: the distance between the two runs' tips after the steps (cm); how far the tip of the run without the bias
moved (cm: how well the policy holds); L1 (0.5 |q - q_ref|^2, rad^2) at the start and after the steps without and
with the bias. ``--arm first-order`` runs the bias under the previous description (``VelocityServo`` with the
measured delivered fractions, no force range) for comparison.

    ~/.cache/psrab-venvs/kitchen/bin/python benchmarks/kitchen_hold.py [--seeds 5] [--steps 40] [--offset 0.2]
        [--arm model|first-order]
"""

from __future__ import annotations

import argparse
import dataclasses
from typing import NamedTuple

import gymnasium as gym
import gymnasium_robotics
import numpy as np

import psrab
from psrab.bias.arm import MjDataReadout
from psrab.integrations.kitchen import holding_action, kitchen_panda
from psrab.robot.arm import ArmDescription, VelocityServo

gym.register_envs(gymnasium_robotics)

SEEDS = 5
STEPS = 40
OFFSET = 0.2
"""The largest change (rad) of a joint's reset position in the moved reset states."""
TIP_LIMIT = 0.01
"""The most the tips may end apart (m)."""
FIRST_ORDER_FRACTION = (0.505, 0.5, 0.5, 0.503, 0.616, 0.625, 0.622)
"""The delivered fractions the bias divided by before the servos were modelled (measured at Kitchen's reset)."""


class Hold(NamedTuple):
    tip_offset: float
    """Distance (m) between the tips after the steps with the bias and without."""
    unbiased_drift: float
    """How far (m) the tip of the run without the bias moved over the steps."""
    l1_start: float
    l1_unbiased: float
    l1_biased: float
    """L1 (rad^2) at the reset and after the steps, without and with the bias."""


def first_order(arm: ArmDescription) -> ArmDescription:
    """``arm`` under the previous servo description: ``VelocityServo`` with :data:`FIRST_ORDER_FRACTION`."""
    return dataclasses.replace(arm, control=VelocityServo(FIRST_ORDER_FRACTION))


def move_reset_pose(env: gym.Env, seed: int, offset: float) -> None:
    """Move Kitchen's reset pose of the arm by a draw of up to ``offset`` rad per joint (none for 0)."""
    if offset == 0:
        return
    robot = env.unwrapped.robot_env
    low, high = env.unwrapped.model.jnt_range[:7].T
    moved = robot.init_qpos[:7] + np.random.default_rng(seed).uniform(-offset, offset, 7)
    robot.init_qpos[:7] = np.clip(moved, low + 0.05, high - 0.05)


def _run(
    seed: int, offset: float, steps: int, biased: bool, first: bool
) -> tuple[np.ndarray, np.ndarray, float, float]:
    """One run: tip at the reset and after the steps (3,) each, L1 at the reset and after."""
    env = gym.make("FrankaKitchen-v1")
    move_reset_pose(env, seed, offset)
    arm = kitchen_panda(env.unwrapped.model)
    if biased:
        env = psrab.wrap(env, arm=first_order(arm)) if first else psrab.wrap(env)
    env.reset(seed=seed)
    readout = MjDataReadout(arm, env.unwrapped)

    def l1() -> float:
        return 0.5 * float(np.sum((readout.q() - arm.upright_pose) ** 2))

    start, l1_start = readout.tip_jacobians()[0], l1()
    for _ in range(steps):
        env.step(holding_action(env, arm))
    end = readout.tip_jacobians()[0]
    env.close()
    return start, end, l1_start, l1()


def hold(seed: int, offset: float = 0.0, steps: int = STEPS, first: bool = False) -> Hold:
    """The two runs from the reset of ``seed`` (its pose moved by up to ``offset`` rad per joint), compared."""
    start, plain, l1_start, l1_plain = _run(seed, offset, steps, biased=False, first=first)
    _, biased, _, l1_biased = _run(seed, offset, steps, biased=True, first=first)
    return Hold(
        float(np.linalg.norm(biased - plain)), float(np.linalg.norm(plain - start)), l1_start, l1_plain, l1_biased
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seeds", type=int, default=SEEDS)
    parser.add_argument("--steps", type=int, default=STEPS)
    parser.add_argument("--offset", type=float, default=OFFSET)
    parser.add_argument("--arm", choices=("model", "first-order"), default="model")
    args = parser.parse_args()
    print(
        "| reset state | tip offset (cm) | unbiased tip drift (cm) | L1 start | L1 end, without | L1 end, with | pass |"
    )
    print("|---|---|---|---|---|---|---|")
    for offset in (0.0, args.offset):
        for seed in range(args.seeds):
            row = hold(seed, offset, args.steps, first=args.arm == "first-order")
            state = f"seed {seed}" + (f", pose moved <= {offset} rad" if offset else ", Kitchen's reset")
            passed = row.tip_offset <= TIP_LIMIT and row.l1_biased < row.l1_start
            print(
                f"| {state} | {100 * row.tip_offset:.2f} | {100 * row.unbiased_drift:.2f} | {row.l1_start:.2f} | "
                f"{row.l1_unbiased:.2f} | {row.l1_biased:.2f} | {'yes' if passed else 'no'} |"
            )


if __name__ == "__main__":
    main()
