"""Gymnasium's MuJoCo arm envs: Pusher-v5 (a 7-joint PR2 arm under joint torques), described for the bias."""

from __future__ import annotations

from typing import Any

import mujoco

from psrab.robot.arm import ArmDescription, JointTorque

PUSHER_JOINTS = (
    "r_shoulder_pan_joint",
    "r_shoulder_lift_joint",
    "r_upper_arm_roll_joint",
    "r_elbow_flex_joint",
    "r_forearm_roll_joint",
    "r_wrist_flex_joint",
    "r_wrist_roll_joint",
)


def _model_data(env: Any) -> tuple[mujoco.MjModel, mujoco.MjData]:
    return env.model, env.data


PUSHER = ArmDescription(
    name="pusher",
    model_data=_model_data,
    arm_joints=PUSHER_JOINTS,
    tip="tips_arm",  # the body whose position Pusher's reward reads
    control=JointTorque(),
    action_scale=1.0,  # <motor gear="1">: 1 N m per action unit, the box +-2
    action_slice=slice(0, 7),
)
"""Pusher-v5's arm; psrab knows no upright pose of it, so L1 needs ``reference_pose``."""


def describe(env: Any) -> ArmDescription | None:
    """The arm of a Gymnasium MuJoCo env psrab knows (``env`` unwrapped), or None."""
    return PUSHER if type(env).__name__ == "PusherEnv" else None
