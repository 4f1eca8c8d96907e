"""The reward-shaping baseline: L1 as a reward penalty instead of a nullspace bias.

The paper argues that shaping the reward with the secondary loss interferes with the main task more
than the bias does, without measuring it; this wrapper makes the comparison runnable:
``r' = r - penalty * L1`` with L1 the env's reference-pose loss after the step (``info["l1"]``).
The unshaped reward stays in ``infos["task_reward"]``.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium.vector import VectorWrapper


class L1RewardPenalty(VectorWrapper):
    """Subtracts ``penalty * L1`` from every reward of a batched psrab env (L1 in rad^2).

    Args:
        env: a ``BatchedArmEnv`` (possibly wrapped).
        penalty: weight of L1 in the reward, >= 0.
    """

    def __init__(self, env: Any, penalty: float):
        if not (np.isfinite(penalty) and penalty >= 0):
            raise ValueError(f"the L1 penalty must be finite and >= 0, got {penalty}")
        super().__init__(env)
        self.penalty = float(penalty)

    def step(self, actions: np.ndarray) -> tuple[Any, Any, Any, Any, dict[str, Any]]:
        obs, rewards, terminated, truncated, infos = self.env.step(actions)
        infos["task_reward"] = rewards
        return obs, rewards - self.penalty * infos["l1"], terminated, truncated, infos
