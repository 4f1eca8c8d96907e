"""Reach: bring the tip to a target sphere in RLBench's reach_target box (PSRAB paper, sec. 5)."""

from __future__ import annotations

from typing import Any

import mujoco
import numpy as np

from psrab.envs.arm_env import ArmEnv
from psrab.envs.space_docs import document_spaces
from psrab.envs.task import StepReadings, Task, TaskOutcome, add_marker, distance_reward, in_cylinder
from psrab.robot import Robot, get_robot
from psrab.robot.description import ObservationPart

TARGET_LOW = np.array([0.27, -0.35, 0.05])
TARGET_HIGH = np.array([0.77, 0.35, 0.5])
"""RLBench's 0.5 x 0.7 x 0.5 m target box in front of the base (m); its floor is lifted 5 cm off the
table so that a target never lies where the fingers would have to touch the table to reach it."""
SUCCESS_RADIUS = 0.05
SUCCESS_HALF_HEIGHT = 0.04


class ReachTask(Task):
    """Reward r_d(tip, target); success: tip within the target's cylinder (r 0.05 m, +-0.04 m)."""

    name = "reach"
    episode_steps = 40
    observation_parts = (ObservationPart("target", 3, "target position in m"),)

    def build_scene(self, spec: mujoco.MjSpec) -> None:
        add_marker(spec, "target", 0.025)

    def bind(self, model: mujoco.MjModel) -> None:
        self._target_marker = model.body("target").mocapid[0]

    def sample(self, rng: np.random.Generator) -> dict[str, np.ndarray]:
        return {"target": rng.uniform(TARGET_LOW, TARGET_HIGH)}

    def initial_arm_pose(self, layout: dict[str, np.ndarray]) -> np.ndarray:
        return self.robot.start_pose.copy()

    def evaluate(self, readings: StepReadings) -> TaskOutcome:
        target = readings.layout["target"]
        reward = distance_reward(readings.tip, target)
        return TaskOutcome(
            observation=target,
            reward=reward,
            terms={"reward_distance": reward},
            success=in_cylinder(readings.tip, target, SUCCESS_RADIUS, SUCCESS_HALF_HEIGHT),
            extra={"target_distance": np.linalg.norm(readings.tip - target, axis=-1)},
        )

    def show(self, data: mujoco.MjData, layout: dict[str, np.ndarray]) -> None:
        data.mocap_pos[self._target_marker] = layout["target"]


class ReachEnv(ArmEnv):
    """## Description
    The robot (default the Panda) reaches for a target sphere (5 cm) placed uniformly in RLBench's reach_target
    box in front of the robot: x 0.27..0.77 m, y -0.35..0.35 m, z 0.05..0.5 m above the table. PSRAB, CoRL 2021,
    sec. 5 (RLBench ``reach_target``).

    {spaces}

    ## Rewards
    ``r = 0.1 min(1 / |p_tip - p_target|, 100)`` (paper eq. 13), at most 10 a step; ``info`` carries
    ``reward_distance``.

    ## Starting State
    The robot's start pose at rest (the Panda: RLBench's [0, 0.1745, 0, -0.8029, 0, 1.2217, 0.7854] rad), hand
    open.

    ## Episode End
    Never terminates; truncated after 40 control steps (2 s at 20 Hz), or early with
    ``info["sim_unstable"]`` if the simulation diverges. ``is_success``: tip inside a cylinder of
    radius 0.05 m and height +-0.04 m around the target.

    ## Arguments
    ``robot`` (a name in ``psrab.robot.ROBOTS`` or a ``Robot``; default ``"panda"``), ``render_mode`` ("rgb_array"
    or "human"), ``width``/``height`` of rendered frames,
    ``reference_pose`` (the q_ref of the L1 reported in ``info["secondary_loss"]``).
    """

    def __init__(self, robot: str | Robot = "panda", **kwargs: Any):
        super().__init__(ReachTask(get_robot(robot)), **kwargs)


ReachEnv.__doc__ = document_spaces(ReachEnv.__doc__, ReachTask)
