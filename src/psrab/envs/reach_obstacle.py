"""ReachObstacle: reach with a static sphere the agent cannot see (PSRAB paper, Fig. 6)."""

from __future__ import annotations

from typing import Any

import mujoco
import numpy as np

from psrab.envs.arm_env import ArmEnv
from psrab.envs.pick_and_lift import add_contact_sensor
from psrab.envs.reach import ReachTask
from psrab.envs.space_docs import document_spaces
from psrab.envs.task import StepReadings, TaskOutcome
from psrab.robot import Robot, get_robot

OBSTACLE_CENTRE = np.array([0.37, 0.11, 0.65])
OBSTACLE_RADIUS = 0.15
"""The authors' obstacle: a 0.3 m sphere ~(0.37, 0.11, 0.65) m from the base (m)."""
JOINT1_START_OFFSET = 1.2
"""Joint 1 starts turned by this much (rad) from RLBench's start pose, so the arm must pass the sphere."""


class ReachObstacleTask(ReachTask):
    """Reach (same reward, success and observation) with an unobserved obstacle sphere in the scene."""

    name = "reach-obstacle"

    def build_scene(self, spec: mujoco.MjSpec) -> None:
        super().build_scene(spec)
        spec.worldbody.add_geom(
            name="obstacle",
            type=mujoco.mjtGeom.mjGEOM_SPHERE,
            size=[OBSTACLE_RADIUS, 0, 0],
            pos=OBSTACLE_CENTRE,
            rgba=[0.3, 0.4, 0.9, 0.5],
            contype=1,
            conaffinity=3,
        )
        add_contact_sensor(spec, "obstacle_contact", self.robot.base_body, "obstacle", subtree=True)

    def bind(self, model: mujoco.MjModel) -> None:
        super().bind(model)
        self._obstacle_contact = model.sensor("obstacle_contact").adr[0]

    def initial_arm_pose(self, layout: dict[str, np.ndarray]) -> np.ndarray:
        pose = self.robot.start_pose.copy()
        pose[0] += JOINT1_START_OFFSET
        return pose

    def evaluate(self, readings: StepReadings) -> TaskOutcome:
        outcome = super().evaluate(readings)
        outcome.extra["obstacle_contact"] = readings.sensors[:, self._obstacle_contact] > 0
        return outcome


class ReachObstacleEnv(ArmEnv):
    """## Description
    Reach with a static sphere (0.3 m diameter, centre (0.37, 0.11, 0.65) m) in the workspace that the
    observation does not show (it is reach's) and the reward ignores (PSRAB, CoRL 2021, Fig. 6: with the
    obstacle objective L2 the arm "ducks" under it). Joint 1 starts turned +1.2 rad from the robot's start pose.

    {spaces}

    ## Rewards
    As reach: ``r = 0.1 min(1 / |p_tip - p_target|, 100)``.

    ## Starting State
    The robot's start pose (the Panda: RLBench's) with joint 1 turned +1.2 rad, at rest, hand open.

    ## Episode End
    As reach (40 steps). ``info["obstacle_contact"]`` tells whether any robot geom touched the sphere.

    ## Arguments
    ``robot`` (default ``"panda"``), ``render_mode``, ``width``/``height``, ``camera``, ``reference_pose``.
    """

    def __init__(self, robot: str | Robot = "panda", **kwargs: Any):
        super().__init__(ReachObstacleTask(get_robot(robot)), **kwargs)


ReachObstacleEnv.__doc__ = document_spaces(ReachObstacleEnv.__doc__, ReachObstacleTask)
