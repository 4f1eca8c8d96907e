"""Gymnasium-Robotics' Franka Kitchen (``FrankaKitchen-v1``): its Panda under position servos that integrate the
commanded velocity, described for the bias.

Kitchen's action is 9 velocities in +-1 (+-2 rad/s; 7 arm joints, then the two fingers), and its servos are given
``ctrl = q_observed + v dt`` (dt = 0.08 s; q_observed carries Kitchen's observation noise, +-1e-3 rad). Each joint's
position actuator (kp 870 N m/rad on joints 1-4, 120 on 5-7, no velocity gain, clipped to +-87 and +-12 N m) pulls
against the joint's damping (100 and 10 N m s/rad), the arm's inertia and gravity, so a joint delivers only part of
a commanded speed (0.50 and 0.62 over a period, measured), and less under load. The bias reads the servos from the
model (:func:`kitchen_servos`) as a ``psrab.robot.arm.PositionServo``: the action b that makes the joints move by the
bias velocity solves the servos' linear response, ``S(M, G) b = qd_0`` (inertia M and gravity stiffness G at the
current state, the velocity one period carries into the next included), with the tip's rows taken halfway through
the period (``psrab.bias.servo``), and the wrapper keeps the executed action within the servos' force range
(``|a_i + s b_i| <= F_i / (kp_i dt 2 rad/s) = 0.625``), where they are linear.

Measured (``benchmarks/kitchen_hold.py``): ``psrab.wrap(gym.make("FrankaKitchen-v1"))`` as the README writes it (L1 to
the Franka's upright pose), with a policy that holds the arm against gravity in both runs (:func:`holding_action`),
40 steps: the tip ends 0.09-0.27 cm from the unbiased run's from 5 seeds, L1 2.75 -> 1.30 (the unbiased run 2.74);
before (delivered fractions, no force range) 2.45 cm (3.74 cm without the delivery check, whose commanded velocity
did not count the holding command as holding). At a zero action the arm sags under gravity, in both runs, by
different amounts where the bias has moved it: the servos' linear response cannot make up for that.
"""

from __future__ import annotations

from typing import Any

import mujoco
import numpy as np

from psrab.robot.arm import ArmDescription, PositionServo
from psrab.robot.panda import PANDA

CONTROL_PERIOD = 0.08
"""Seconds per Kitchen step (frame_skip 40 x 2 ms)."""
JOINT6_OFFSET = 1.57
"""Kitchen's joint 6 reads the Franka's joint 6 less this (rad): its model turns ``panda0_link6`` by
``euler='1.57 0 1.57'`` (``franka_assets/chain.xml``) where the Franka's kinematics turn it by pi/2 about x alone,
so its range is the Franka's [-0.0175, 3.7525] shifted down (-1.6573 to 2.1127). Fitted on 30 random poses: with
this offset every link of Kitchen's arm lies within 1e-5 m of psrab's Panda's; without it, 3 cm off (rms)."""
KITCHEN_UPRIGHT_POSE = PANDA.upright_pose - JOINT6_OFFSET * np.eye(PANDA.dof)[5]
"""The Franka's upright pose (PANDA.upright_pose) in Kitchen's joint conventions (rad)."""


ARM_JOINTS = tuple(f"robot:panda0_joint{i}" for i in range(1, 8))
"""Kitchen's arm joints, base to tip."""


def _model_data(env: Any) -> tuple[mujoco.MjModel, mujoco.MjData]:
    return env.model, env.data


def kitchen_servos(model: mujoco.MjModel, joints: tuple[str, ...] = ARM_JOINTS) -> PositionServo:
    """The servos of ``joints`` as Kitchen's model builds them: for each joint its position actuator's kp
    (``gainprm[0]``, N m/rad), force range (N m; inf where not force-limited) and the joint's damping (N m s/rad),
    over :data:`CONTROL_PERIOD` (Kitchen: kp 870 and 120, F 87 and 12 N m, D 100 and 10 N m s/rad).

    Raises:
        ValueError: a joint driven by no actuator, by several, or by one that is not a plain position servo
            (``gainprm[0] = kp``, ``biasprm = (0, -kp, 0)``: no velocity gain).
    """
    stiffness, damping, force_limit = [], [], []
    for name in joints:
        joint = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
        if joint < 0:
            raise ValueError(f"Kitchen's model has no joint {name!r}")
        drives = [
            i
            for i in range(model.nu)
            if model.actuator_trntype[i] == mujoco.mjtTrn.mjTRN_JOINT and model.actuator_trnid[i, 0] == joint
        ]
        if len(drives) != 1:
            raise ValueError(f"joint {name!r}: Kitchen's servos need one actuator per arm joint, found {len(drives)}")
        actuator = drives[0]
        kp = float(model.actuator_gainprm[actuator, 0])
        if not (kp > 0 and np.allclose(model.actuator_biasprm[actuator, :3], (0.0, -kp, 0.0))):
            raise ValueError(
                f"joint {name!r}: expected a position servo (gain kp, bias (0, -kp, 0)), got gain {kp}, bias "
                f"{model.actuator_biasprm[actuator, :3]}"
            )
        limited = bool(model.actuator_forcelimited[actuator])
        stiffness.append(kp)
        damping.append(float(model.dof_damping[model.jnt_dofadr[joint]]))
        force_limit.append(float(np.max(np.abs(model.actuator_forcerange[actuator]))) if limited else np.inf)
    return PositionServo(tuple(stiffness), tuple(damping), tuple(force_limit), CONTROL_PERIOD)


def kitchen_panda(model: mujoco.MjModel) -> ArmDescription:
    """Franka Kitchen's Panda, its servos read from ``model`` (:func:`kitchen_servos`)."""
    return ArmDescription(
        name="kitchen-panda",
        model_data=_model_data,
        arm_joints=ARM_JOINTS,
        tip="end_effector",
        control=kitchen_servos(model),
        action_scale=2.0,  # act_rng: +-1 action = +-2 rad/s
        action_slice=slice(0, 7),
        gripper_slice=slice(7, 9),
        upright_pose=KITCHEN_UPRIGHT_POSE,
    )


def holding_action(env: Any, arm: ArmDescription) -> np.ndarray:
    """The action (9,) that holds Kitchen's arm where it is against gravity and its velocity terms: per arm joint
    ``v_i = qfrc_bias_i / (kp_i dt)`` (rad/s; the servo's offset ``v dt`` then pulls with exactly qfrc_bias), in
    action units ``v / 2``; fingers 0. ``env``: Kitchen (unwrapped or not), ``arm``: :func:`kitchen_panda`'s."""
    unwrapped = env.unwrapped
    servos = arm.control
    assert isinstance(servos, PositionServo)
    dofs = unwrapped.model.jnt_dofadr[
        [mujoco.mj_name2id(unwrapped.model, mujoco.mjtObj.mjOBJ_JOINT, j) for j in arm.arm_joints]
    ]
    action = np.zeros(unwrapped.action_space.shape)
    action[arm.action_slice] = (
        unwrapped.data.qfrc_bias[dofs] / (np.asarray(servos.stiffness) * servos.period) / arm.action_scale
    )
    return action


def describe(env: Any) -> ArmDescription | None:
    """Kitchen's Panda for a ``KitchenEnv`` (unwrapped), read from its model, else None."""
    return kitchen_panda(env.model) if type(env).__name__ == "KitchenEnv" else None
