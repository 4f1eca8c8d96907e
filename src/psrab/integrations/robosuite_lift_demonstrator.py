"""A scripted controller of robosuite's ``Lift`` under JOINT_VELOCITY: the demonstrations of a TD3 run on
``robosuite:Lift/ROBOT`` (``td3.demo_episodes``, ``psrab.run.demonstrations``).

Each step it reads the robot's grip site (position p, rotation R, Jacobians J_v and J_w over the arm's joints, from
MuJoCo's ``mj_jacSite``) and the cube's position c from the simulator, picks a target x and a gripper command g:

- the cube not yet under the hand (|c_xy - p_xy| > ``align_tolerance``): x = c + (0, 0, ``approach_height``), g open;
- above it: x = c, g closed once |c - p| < ``grasp_tolerance``, else open;
- the cube grasped (robosuite's ``_check_grasp``): x = p + (0, 0, ``lift_height``) until the cube is
  ``lift_height`` above the table, then x = p; g closed,

and moves the hand at the twist (v, w): v = clip(k (x - p), +-``max_tip_speed``) m/s, w = ``orientation_gain``
(z x (-e_z)) rad/s, which turns the hand's z axis (R's third column) down onto the world's -z; the joint velocities
are the damped least-squares solution qd = J^T (J J^T + lambda^2 I)^-1 (v, w), J = (J_v; J_w) (6, n), and the action
is qd / u (u the arm controller's ``output_max``, rad/s per action unit) clipped to [-1, 1], then g (robosuite's -1
open, +1 closed). The cube is small against the opening of robosuite's grippers, so the hand's yaw is not aligned
with it.

With robosuite 1.5.2's Panda at a 200-step horizon it lifted the cube in 20 of 20 seeded episodes with psrab's bias
towards the upright pose and in 10 of 10 without, in 34-41 steps; its test runs 8 seeds each at a 100-step horizon
(``tests/integrations/test_robosuite_lift_demonstrator.py``).
"""

from __future__ import annotations

from typing import Any

import mujoco
import numpy as np

from psrab.envs.scripted import damped_least_squares


class ScriptedLift:
    """The controller (see the module docstring); ``controller(suite_env)`` is the action (n + 1,) of one robosuite
    ``Lift`` env (``env.unwrapped`` of a ``RobosuiteTask``), its arm's joint entries then the gripper's.

    Args:
        gain: k, 1/s.
        max_tip_speed: the largest tip speed per axis, m/s.
        orientation_gain: rad/s per unit of the hand's tilt from pointing down.
        damping: lambda of the damped least squares.
        approach_height: m above the cube where the hand lines up with it.
        align_tolerance: m, horizontal distance under which the hand descends.
        grasp_tolerance: m, distance to the cube under which the gripper closes.
        lift_height: m, how far the cube is lifted above the table.
    """

    def __init__(
        self,
        gain: float = 5.0,
        max_tip_speed: float = 0.3,
        orientation_gain: float = 2.0,
        damping: float = 0.05,
        approach_height: float = 0.06,
        align_tolerance: float = 0.01,
        grasp_tolerance: float = 0.012,
        lift_height: float = 0.12,
    ):
        self.gain, self.max_tip_speed, self.orientation_gain = gain, max_tip_speed, orientation_gain
        self.damping, self.approach_height, self.align_tolerance = damping, approach_height, align_tolerance
        self.grasp_tolerance, self.lift_height = grasp_tolerance, lift_height

    def target(self, suite_env: Any, tip: np.ndarray, cube: np.ndarray) -> tuple[np.ndarray, float]:
        """``(x, g)``: the target position (3,) m and the gripper command of this step."""
        robot = suite_env.robots[0]
        if suite_env._check_grasp(gripper=robot.gripper, object_geoms=suite_env.cube):
            lifted = cube[2] >= suite_env.table_offset[2] + self.lift_height
            return tip if lifted else tip + np.array([0.0, 0.0, self.lift_height]), 1.0
        if np.linalg.norm(cube[:2] - tip[:2]) > self.align_tolerance:
            return cube + np.array([0.0, 0.0, self.approach_height]), -1.0
        return cube, 1.0 if np.linalg.norm(cube - tip) < self.grasp_tolerance else -1.0

    def __call__(self, suite_env: Any) -> np.ndarray:
        model, data = suite_env.sim.model._model, suite_env.sim.data._data
        robot = suite_env.robots[0]
        site, dofs = robot.eef_site_id["right"], list(robot._ref_joint_vel_indexes)
        tip, cube = data.site_xpos[site].copy(), data.xpos[suite_env.cube_body_id].copy()
        target, grip = self.target(suite_env, tip, cube)
        jacobian_v, jacobian_w = np.zeros((3, model.nv)), np.zeros((3, model.nv))
        mujoco.mj_jacSite(model, data, jacobian_v, jacobian_w, site)
        jacobian = np.vstack([jacobian_v[:, dofs], jacobian_w[:, dofs]])
        hand_z = data.site_xmat[site].reshape(3, 3)[:, 2]
        twist = np.concatenate(
            [
                np.clip(self.gain * (target - tip), -self.max_tip_speed, self.max_tip_speed),
                self.orientation_gain * np.cross(hand_z, [0.0, 0.0, -1.0]),
            ]
        )
        qd = damped_least_squares(jacobian, twist, self.damping)
        speed = robot.part_controllers["right"].output_max  # rad/s of action 1 (JOINT_VELOCITY, input_max 1)
        return np.append(np.clip(qd / speed, -1.0, 1.0), grip)


def batched(controller: ScriptedLift) -> Any:
    """The controller over a ``SyncVectorEnv`` of robosuite tasks: ``(vector_env) -> actions (B, n + 1)``, one row
    per env from its robosuite env (``envs[i].unwrapped``)."""
    return lambda vector_env: np.stack([controller(env.unwrapped) for env in vector_env.envs])
