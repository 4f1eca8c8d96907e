"""The unbiased twin of the bias wrapper: the same losses in ``info``, the policy's action unchanged."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from psrab.bias.objectives import SecondaryObjective
from psrab.bias.wrapper import RedundantActionBias
from psrab.robot.arm import ArmDescription


class ArmLosses(RedundantActionBias):
    """The unbiased twin of :class:`RedundantActionBias`: reports the same ``secondary_loss`` and ``l1`` and executes
    the policy's action unchanged. The unbiased agent of a comparison runs in it, so that both conditions report the
    same L1.

    Args:
        env, objective, reference_pose, arm: as :class:`RedundantActionBias` (``arm`` may be given positionally).
    """

    def __init__(
        self,
        env: gym.Env,
        arm: ArmDescription | None = None,
        objective: str | SecondaryObjective = "reference",
        reference_pose: np.ndarray | None = None,
    ):
        gym.utils.RecordConstructorArgs.__init__(  # first: the base class's record would stand otherwise
            self, arm=arm, objective=objective, reference_pose=reference_pose
        )
        super().__init__(env, objective, step_size=0.0, arm=arm, reference_pose=reference_pose)

    executes_bias = False

    def step(self, action: np.ndarray) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        return obs, reward, terminated, truncated, self.bias.report(info)
