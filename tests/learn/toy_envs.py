"""Small Gymnasium tasks for the learner tests (no MuJoCo): quick to step, easy to learn."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode, SyncVectorEnv
from gymnasium.wrappers import RescaleAction


class PointReach(gym.Env):
    """A 2-D point moves by ``0.1 * action`` per step towards a target sampled in [-1, 1]^2.

    Observation: (position 2, target_offset + target_scale * target 2). Action: Box(-1, 1, (2,)). Reward:
    -distance after the move. Terminates when within ``reach_radius`` of the target (if > 0); truncates after
    ``max_steps``. ``info`` carries ``is_success`` (within 0.1) and ``secondary_loss`` (|position|^2 / 2).
    """

    def __init__(
        self, max_steps: int = 25, reach_radius: float = 0.0, target_scale: float = 1.0, target_offset: float = 0.0
    ) -> None:
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (4,), np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (2,), np.float32)
        self.max_steps = max_steps
        self.reach_radius = reach_radius
        self.target_scale, self.target_offset = target_scale, target_offset

    def _obs(self) -> np.ndarray:
        observed_target = self.target_offset + self.target_scale * self.target
        return np.concatenate([self.position, observed_target]).astype(np.float32)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        self.position = np.zeros(2)
        self.target = self.np_random.uniform(-1.0, 1.0, 2)
        self.steps = 0
        return self._obs(), {}

    def step(self, action):
        self.position = self.position + 0.1 * np.clip(np.asarray(action, np.float64), -1.0, 1.0)
        self.steps += 1
        distance = float(np.linalg.norm(self.position - self.target))
        terminated = distance < self.reach_radius
        truncated = self.steps >= self.max_steps
        info = {"is_success": distance < 0.1, "secondary_loss": 0.5 * float(self.position @ self.position)}
        return self._obs(), -distance, terminated, truncated, info


def point_reach_vector_env(num_envs: int, **kwargs: Any) -> SyncVectorEnv:
    """``num_envs`` :class:`PointReach` in a SyncVectorEnv with autoreset disabled."""
    return SyncVectorEnv([lambda: PointReach(**kwargs) for _ in range(num_envs)], autoreset_mode=AutoresetMode.DISABLED)


def pendulum_vector_env(num_envs: int) -> SyncVectorEnv:
    """``num_envs`` Pendulum-v1 with actions rescaled to [-1, 1], autoreset disabled."""
    return SyncVectorEnv(
        [lambda: RescaleAction(gym.make("Pendulum-v1"), -1.0, 1.0) for _ in range(num_envs)],
        autoreset_mode=AutoresetMode.DISABLED,
    )
