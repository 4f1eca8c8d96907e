"""Gymnasium-Robotics' Franka Kitchen (``FrankaKitchen-v1``): its Panda under position servos that integrate the
commanded velocity, described for the bias.

Kitchen's action is 9 velocities in +-1 (+-2 rad/s; 7 arm joints, then the two fingers), and its servos are given
``ctrl = q_observed + v dt`` (dt = 0.08 s). They deliver only part of the commanded speed:
:data:`DELIVERED_FRACTION` is measured per joint on the real env (``psrab.integrations.measure``;
``tests/integrations/test_kitchen.py`` checks it still holds), and the bias divides by it (``VelocityServo``).
What remains, measured: the servo's error is only ``v dt`` from the observed q at each step, so a joint under
gravity load delivers less, and at Kitchen's reset joint 2 rests on its lower limit (-1.768 < -1.7628 rad) where its
servo cannot lift it at these speeds (it delivers 0.005 of a small command; :data:`DELIVERED_FRACTION` takes 0.5 for
it, as joints 1, 3 and 4). The wrapper's delivery check (``psrab.bias.wrapper``) leaves joint 2 out of the nullspace
once it fails to follow: the tip then ends 1.3 cm from the unbiased run in 40 zero-action steps (L1 -15%), against
9.9 cm without the check (docs/integrations.md), still far from psrab's and robosuite's 0.1 cm. At a zero action the
arm sags under gravity, the same with and without the bias.
"""

from __future__ import annotations

from typing import Any

import mujoco
import numpy as np

from psrab.robot.arm import ArmDescription, VelocityServo
from psrab.robot.panda import PANDA

CONTROL_PERIOD = 0.08
"""Seconds per Kitchen step (frame_skip 40 x 2 ms)."""
DELIVERED_FRACTION = (0.505, 0.5, 0.5, 0.503, 0.616, 0.625, 0.622)
"""Measured velocity over commanded velocity per arm joint at the reset (``delivered_fraction(..., speed=0.1,
steps=5)``: 0.505, 0.005, 0.500, 0.503, 0.616, 0.625, 0.622), joint 2 (pinned at its limit) taken as 0.5."""


JOINT6_OFFSET = 1.57
"""Kitchen's joint 6 reads the Franka's joint 6 less this (rad): its model turns ``panda0_link6`` by
``euler='1.57 0 1.57'`` (``franka_assets/chain.xml``) where the Franka's kinematics turn it by pi/2 about x alone,
so its range is the Franka's [-0.0175, 3.7525] shifted down (-1.6573 to 2.1127). Fitted on 30 random poses: with
this offset every link of Kitchen's arm lies within 1e-5 m of psrab's Panda's; without it, 3 cm off (rms)."""
KITCHEN_UPRIGHT_POSE = PANDA.upright_pose - JOINT6_OFFSET * np.eye(PANDA.dof)[5]
"""The Franka's upright pose (PANDA.upright_pose) in Kitchen's joint conventions (rad)."""


def _model_data(env: Any) -> tuple[mujoco.MjModel, mujoco.MjData]:
    return env.model, env.data


KITCHEN_PANDA = ArmDescription(
    name="kitchen-panda",
    model_data=_model_data,
    arm_joints=tuple(f"robot:panda0_joint{i}" for i in range(1, 8)),
    tip="end_effector",
    control=VelocityServo(DELIVERED_FRACTION),
    action_scale=2.0,  # act_rng: +-1 action = +-2 rad/s
    action_slice=slice(0, 7),
    gripper_slice=slice(7, 9),
    upright_pose=KITCHEN_UPRIGHT_POSE,
)
"""Franka Kitchen's Panda."""


def describe(env: Any) -> ArmDescription | None:
    """Kitchen's Panda for a ``KitchenEnv`` (unwrapped), else None."""
    return KITCHEN_PANDA if type(env).__name__ == "KitchenEnv" else None
