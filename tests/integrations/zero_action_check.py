"""The issue's check of the bias on a third-party env: a zero policy action plus the bias for 40 control steps,
against the same steps without the bias and with the bias unprojected (so that the check can fail)."""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import gymnasium as gym
import numpy as np

import psrab
from psrab.bias.arm import MjDataReadout
from psrab.robot.arm import ArmDescription

STEPS = 40


class Unprojected(MjDataReadout):
    """A readout whose task rows are zero, so the bias's projector is the identity: the same posture step as the
    arm's control level without the nullspace projection (-alpha grad L as a velocity, divided by the servos'
    delivered fraction, or as a torque k M (-alpha grad L - qd))."""

    def task_rows(self, task_space: str) -> np.ndarray:
        return np.zeros_like(super().task_rows(task_space))


class ZeroActionCheck(NamedTuple):
    tip_offset: float
    """Distance (m) between the tips after 40 steps with the bias and 40 without."""
    unprojected_tip_offset: float
    """The same with the bias unprojected."""
    l1_drop: float
    """1 - L1(with the bias) / L1(without), after the 40 steps."""


def _rollout(
    make_env: Callable[[], gym.Env],
    arm: ArmDescription,
    q_ref: np.ndarray,
    bias: str | None,
    seed: int,
    delivery_check: bool,
) -> tuple[np.ndarray, float]:
    """The tip (3,) and L1 after the steps: ``bias`` None (none), ``"projected"`` or ``"unprojected"``."""
    env = make_env()
    if bias is not None:
        env = psrab.wrap(env, "reference", reference_pose=q_ref, arm=arm, delivery_check=delivery_check)
        if bias == "unprojected":
            env.bias.readout = Unprojected(arm, env.unwrapped)
    env.reset(seed=seed)
    zero = np.zeros(env.action_space.shape)
    for _ in range(STEPS):
        env.step(zero)
    readout = MjDataReadout(arm, env.unwrapped)
    tip, _, _ = readout.tip_jacobians()
    q = readout.q()
    env.close()
    return tip, 0.5 * float(np.sum((q - q_ref) ** 2))


def zero_action_check(
    make_env: Callable[[], gym.Env],
    arm: ArmDescription,
    q_ref: np.ndarray,
    seed: int = 0,
    delivery_check: bool = True,
) -> ZeroActionCheck:
    """Run the three rollouts from the same seed and compare them (the biased ones with the wrapper's delivery
    check, or without)."""
    plain_tip, plain_l1 = _rollout(make_env, arm, q_ref, None, seed, delivery_check)
    tip, l1 = _rollout(make_env, arm, q_ref, "projected", seed, delivery_check)
    loose_tip, _ = _rollout(make_env, arm, q_ref, "unprojected", seed, delivery_check)
    return ZeroActionCheck(
        float(np.linalg.norm(tip - plain_tip)), float(np.linalg.norm(loose_tip - plain_tip)), 1 - l1 / plain_l1
    )
