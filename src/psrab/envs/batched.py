"""Many episodes of one task as a Gymnasium ``VectorEnv``, stepped together in native threads.

Used by the ES population and the parallel TD3 actors. All episodes of a task have the same length,
so a batch runs in lockstep; autoreset is disabled: after the episodes end, call ``reset`` (with
``options={"reset_mask": mask}`` to restart only some). Env i seeded with s_i follows exactly the
trajectory of a single env reset with ``seed=s_i`` and given the same actions.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from psrab.envs.registration import make_task
from psrab.envs.simulation import ArmSimulation, step_info
from psrab.envs.task import Task
from psrab.robot.description import Robot


class BatchedArmEnv(VectorEnv):
    """B episodes of one task on one robot.

    Args:
        task: a task name (``reach``, ``pick-and-lift``, ``reach-obstacle``) or a ``Task`` (which has its robot).
        num_envs: batch size B.
        nthread: physics threads (0: the calling thread).
        reference_pose: q_ref of the L1 reported in ``infos["secondary_loss"]`` (default the robot's upright pose).
        robot: the robot of a task given by name: a name in ``psrab.robot.ROBOTS`` or a ``Robot``.
    """

    metadata = {"autoreset_mode": AutoresetMode.DISABLED}

    def __init__(
        self,
        task: str | Task,
        num_envs: int,
        nthread: int = 1,
        reference_pose: np.ndarray | None = None,
        robot: str | Robot = "panda",
    ):
        self.task = make_task(task, robot) if isinstance(task, str) else task
        self.sim = ArmSimulation(self.task, num_envs=num_envs, nthread=nthread, reference_pose=reference_pose)
        self.num_envs = self.sim.num_envs
        self.single_observation_space = gym.spaces.Box(-np.inf, np.inf, (self.sim.observation_size,), np.float32)
        self.single_action_space = gym.spaces.Box(-1.0, 1.0, (self.task.robot.action_size,), np.float32)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.steps = np.zeros(self.num_envs, dtype=int)
        self._rngs = [seeding.np_random()[0] for _ in range(self.num_envs)]

    def reset(
        self, *, seed: int | list[int | None] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Reset all envs (or ``options["reset_mask"]``'s); ``seed``: one int (env i gets seed + i) or one per env."""
        mask = (
            np.ones(self.num_envs, dtype=bool) if not options or "reset_mask" not in options else options["reset_mask"]
        )
        mask = np.asarray(mask, dtype=bool)
        if mask.shape != (self.num_envs,):
            raise ValueError(f"reset_mask must have shape ({self.num_envs},), got {mask.shape}")
        index = np.flatnonzero(mask)
        if isinstance(seed, int):
            seed = [seed + i for i in range(self.num_envs)]
        if seed is not None:
            if len(seed) != self.num_envs:
                raise ValueError(f"need one seed per env ({self.num_envs}), got {len(seed)}")
            for i in index:
                self._rngs[i] = seeding.np_random(seed[i])[0]
        self.sim.reset([self.task.sample(self._rngs[i]) for i in index], mask)
        self.steps[index] = 0
        outcome = self.sim.initial_outcome()
        return self.sim.observe(outcome.observation), {"tip_position": self.sim.tip.copy()}

    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        outcome, readings = self.sim.step(actions)
        self.steps += 1
        infos = step_info(outcome, readings, slice(None))
        truncated = (self.steps >= self.task.episode_steps) | infos["sim_unstable"]
        terminated = np.zeros(self.num_envs, dtype=bool)
        return self.sim.observe(outcome.observation), outcome.reward.copy(), terminated, truncated, infos

    def close_extras(self, **kwargs: Any) -> None:
        self.sim.close()
