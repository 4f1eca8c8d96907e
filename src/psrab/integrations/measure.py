"""Measure, on the real env, what fraction of a commanded joint velocity an arm's controller delivers."""

from __future__ import annotations

from collections.abc import Callable

import gymnasium as gym
import numpy as np

from psrab.bias.arm import ArmDescription


def _joint_positions_after(
    make_env: Callable[[], gym.Env], arm: ArmDescription, action: np.ndarray, steps: int, seed: int
):
    env = make_env()
    env.reset(seed=seed)
    for _ in range(steps):
        env.step(action)
    q = arm.state(env.unwrapped).q()
    env.close()
    return q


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
        make_env: builds the env (a fresh one per rollout, each reset with ``seed``).
        arm: the arm's description (its ``action_scale`` converts action units to rad/s).
        control_period: seconds per env step.
        speed: the commanded speed in action units (small: the servos' fraction is that of small motions).
    Returns:
        fraction, shape (n,): (q_i(commanded) - q_i(zero)) / (speed * action_scale_i * steps * control_period).
    """
    zero = np.zeros(make_env().action_space.shape)
    rest = _joint_positions_after(make_env, arm, zero, steps, seed)
    fraction = np.empty(arm.dof)
    for i in range(arm.dof):
        action = zero.copy()
        action[arm.action_slice.start + i] = speed
        moved = _joint_positions_after(make_env, arm, action, steps, seed)[i] - rest[i]
        fraction[i] = moved / (speed * arm.action_scale[i] * steps * control_period)
    return fraction
