"""Measure, on the real env, what fraction of a commanded joint velocity an arm's controller delivers."""

from __future__ import annotations

from collections.abc import Callable

import gymnasium as gym
import numpy as np

from psrab.bias.arm import MjDataReadout
from psrab.robot.arm import ArmDescription


def _joint_positions_after(
    make_env: Callable[[], gym.Env], arm: ArmDescription, action: np.ndarray, steps: int, seed: int
) -> np.ndarray:
    """The arm's q (n,) after ``steps`` steps of ``action`` from a reset with ``seed``, in a fresh env (closed)."""
    env = make_env()
    try:
        env.reset(seed=seed)
        for _ in range(steps):
            env.step(action)
        return MjDataReadout(arm, env.unwrapped).q()
    finally:
        env.close()


def delivered_fraction(
    make_env: Callable[[], gym.Env],
    arm: ArmDescription,
    control_period: float,
    speed: float = 0.1,
    steps: int = 5,
    seed: int = 0,
) -> np.ndarray:
    """Per arm joint i, the joint's velocity over the commanded one: from the same reset, ``steps`` steps of
    ``speed`` action units on joint i alone against ``steps`` steps of a zero action (which cancels what the
    controller does at rest, such as a sag under gravity).

    Args:
        make_env: builds the env (a fresh one per rollout, each reset with ``seed``, each closed after it).
        arm: the arm's description (its ``action_slice`` finds the joints' entries of the action, its
            ``action_scale`` converts action units to rad/s).
        control_period: seconds per env step.
        speed: the commanded speed in action units (small: the servos' fraction is that of small motions).
    Returns:
        fraction, shape (n,): (q_i(commanded) - q_i(zero)) / (speed * action_scale_i * steps * control_period).
    """
    probe = make_env()
    try:
        shape = probe.action_space.shape
    finally:
        probe.close()
    entries = arm.action_indices(shape[-1])
    zero = np.zeros(shape)
    rest = _joint_positions_after(make_env, arm, zero, steps, seed)
    fraction = np.empty(arm.dof)
    for i in range(arm.dof):
        action = zero.copy()
        action[entries.start + i] = speed
        moved = _joint_positions_after(make_env, arm, action, steps, seed)[i] - rest[i]
        fraction[i] = moved / (speed * arm.action_scale[i] * steps * control_period)
    return fraction
