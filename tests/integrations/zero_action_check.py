"""The issue's check of the bias on a third-party env: a zero policy action plus the bias for 40 control steps,
against the same steps without the bias and with the bias unprojected (so that the check can fail)."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any, NamedTuple

import gymnasium as gym
import numpy as np

import psrab
from psrab.bias.arm import ArmDescription, ArmState
from psrab.bias.control import JointTorque, JointVelocity, VelocityServo

STEPS = 40


class Unprojected:
    """The same posture step as ``level`` without the nullspace projection: -alpha grad L as a velocity (divided by
    the servos' delivered fraction), or as a torque k M (-alpha grad L - qd)."""

    def __init__(self, level: Any):
        self.level = level

    def bias(
        self, state: ArmState, gradient: np.ndarray, step_size: float, action_scale: np.ndarray, **projector: float
    ) -> np.ndarray:
        velocity = -step_size * gradient
        if isinstance(self.level, JointTorque):
            state.tip_jacobian()  # forward-computes the positions for the mass matrix
            return self.level.velocity_gain * state.mass_matrix() @ (velocity - state.qd()) / action_scale
        if isinstance(self.level, VelocityServo):
            return velocity / (np.asarray(self.level.delivered_fraction) * action_scale)
        assert isinstance(self.level, JointVelocity)
        return velocity / action_scale


class ZeroActionCheck(NamedTuple):
    tip_offset: float
    """Distance (m) between the tips after 40 steps with the bias and 40 without."""
    unprojected_tip_offset: float
    """The same with the bias unprojected."""
    l1_drop: float
    """1 - L1(with the bias) / L1(without), after the 40 steps."""


def _rollout(make_env: Callable[[], gym.Env], arm: ArmDescription, q_ref: np.ndarray, biased: bool, seed: int):
    env = make_env()
    if biased:
        env = psrab.wrap(env, "reference", reference_pose=q_ref, arm=arm)
    env.reset(seed=seed)
    zero = np.zeros(env.action_space.shape)
    for _ in range(STEPS):
        env.step(zero)
    state = arm.state(env.unwrapped)
    tip, _ = state.tip_jacobian()
    q = state.q()
    env.close()
    return tip, 0.5 * float(np.sum((q - q_ref) ** 2))


def zero_action_check(
    make_env: Callable[[], gym.Env], arm: ArmDescription, q_ref: np.ndarray, seed: int = 0
) -> ZeroActionCheck:
    """Run the three rollouts from the same seed and compare them."""
    plain_tip, plain_l1 = _rollout(make_env, arm, q_ref, False, seed)
    tip, l1 = _rollout(make_env, arm, q_ref, True, seed)
    unprojected = dataclasses.replace(arm, control=Unprojected(arm.control))
    loose_tip, _ = _rollout(make_env, unprojected, q_ref, True, seed)
    return ZeroActionCheck(
        float(np.linalg.norm(tip - plain_tip)), float(np.linalg.norm(loose_tip - plain_tip)), 1 - l1 / plain_l1
    )
