"""A redundant arm inside someone else's MuJoCo env, read for the bias: :class:`MjDataReadout`.

The arm is described by a ``psrab.robot.arm.ArmDescription`` (re-exported here): how to get the env's ``MjModel``
and ``MjData`` (asked again after every reset: robosuite builds new ones on reset), the arm's joints, the tip (a
site or a body), the arm's entries of the action and their units, the gripper's entries, and how an action reaches
the joints (its control level). Nothing of psrab's own table or tasks is assumed, and no third-party package is
imported here.

The state is read from the env's data but computed on a private ``MjData``: the env's qpos and qvel are copied,
and the kinematics (and, for torques, the mass matrix) are recomputed there, so the Jacobians are those of the
current joint positions (after ``mj_step`` the env's own ``site_xpos`` is one substep old) and the env's data is
never written.
"""

from __future__ import annotations

import dataclasses
from typing import Any, Literal

import mujoco
import numpy as np

from psrab.bias.objectives import SecondaryObjective
from psrab.bias.readout import task_jacobian
from psrab.robot.arm import ArmDescription
from psrab.robot.inertia import joint_inertia
from psrab.robot.kinematics import as_slice

__all__ = ["ArmDescription", "MjDataReadout"]


def _names(model: mujoco.MjModel, kind: str, count: int) -> list[str]:
    return [name for name in (getattr(model, kind)(i).name for i in range(count)) if name]


def _joint_id(model: mujoco.MjModel, arm: str, joint: str) -> int:
    joint_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, joint)
    if joint_id < 0:
        raise ValueError(
            f"arm {arm!r}: the model has no joint {joint!r}; its joints are {_names(model, 'joint', model.njnt)}"
        )
    if model.jnt_type[joint_id] not in (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE)):
        raise ValueError(f"arm {arm!r}: joint {joint!r} must be a hinge or slide joint (one DoF)")
    return joint_id


def with_model_limits(arm: ArmDescription, model: mujoco.MjModel) -> ArmDescription:
    """``arm`` with its joint limits: as given, or the joints' ranges in ``model`` (refused where a joint has none).
    The objectives bind to it."""
    if arm.q_min is not None:
        return arm
    ids = [_joint_id(model, arm.name, joint) for joint in arm.arm_joints]
    for joint, joint_id in zip(arm.arm_joints, ids, strict=True):
        if not model.jnt_limited[joint_id]:
            raise ValueError(f"arm {arm.name!r}: joint {joint!r} has no range in the model: give q_min, q_max")
    return dataclasses.replace(arm, q_min=model.jnt_range[ids, 0], q_max=model.jnt_range[ids, 1])


def _model_data(arm: ArmDescription, env: Any) -> tuple[mujoco.MjModel, mujoco.MjData]:
    model, data = arm.model_data(env)
    if not (isinstance(model, mujoco.MjModel) and isinstance(data, mujoco.MjData)):
        raise TypeError(f"arm {arm.name!r}: model_data must return (MjModel, MjData), got {type(model)}, {type(data)}")
    return model, data


class MjDataReadout:
    """The readout (``psrab.bias.readout``) of one env's arm: joint positions and velocities, the tip's J_v and J_w,
    and the arm's block of the joint-space mass matrix, each read or recomputed from the env's current qpos and qvel.

    Args:
        arm: the arm's description.
        env: the env (unwrapped), handed to ``arm.model_data``.
    """

    batch_shape: tuple[int, ...] = ()
    env_l1: SecondaryObjective | None = None
    """The env reports no L1 of its own."""

    def __init__(self, arm: ArmDescription, env: Any):
        self.arm = arm
        self.refresh(env)
        self.robot = with_model_limits(arm, self.model)

    def refresh(self, env: Any) -> None:
        """Find the arm in ``env``'s current model and data (checked: joints, tip)."""
        arm = self.arm
        model, data = _model_data(arm, env)
        ids = [_joint_id(model, arm.name, joint) for joint in arm.arm_joints]
        site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, arm.tip)
        body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, arm.tip)
        if site < 0 and body < 0:
            raise ValueError(
                f"arm {arm.name!r}: the model has no site or body {arm.tip!r} for the tip; its sites are "
                f"{_names(model, 'site', model.nsite)}, its bodies {_names(model, 'body', model.nbody)}"
            )
        self.model, self.data = model, data
        self._private = mujoco.MjData(model)
        self._qpos = as_slice(model.jnt_qposadr[ids])
        self._dofs = as_slice(model.jnt_dofadr[ids])
        self._dof_index = np.asarray(model.jnt_dofadr[ids])
        self._tip: tuple[Literal["site", "body"], int] = ("site", site) if site >= 0 else ("body", body)
        self._linear, self._angular = np.zeros((3, model.nv)), np.zeros((3, model.nv))

    def q(self) -> np.ndarray:
        """Arm joint positions (rad), shape (n,), a copy."""
        return self.data.qpos[self._qpos].copy()

    def qd(self) -> np.ndarray:
        """Arm joint velocities (rad/s), shape (n,), a copy."""
        return self.data.qvel[self._dofs].copy()

    def loss(self, objective: SecondaryObjective) -> tuple[np.ndarray, np.ndarray]:
        """``objective`` at the arm's q: loss () and gradient (n,)."""
        return objective(self.q())

    def _recompute(self) -> mujoco.MjData:
        """The private data at the env's current qpos and qvel, positions forward-computed (kinematics, com,
        composite inertia: ``mj_fwdPosition``)."""
        private = self._private
        private.qpos[:] = self.data.qpos
        private.qvel[:] = self.data.qvel
        mujoco.mj_fwdPosition(self.model, private)
        return private

    def tip_jacobians(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """At the current q: the tip position (3,) in m, its linear-velocity Jacobian J_v (3, n) in m/rad and its
        angular-velocity Jacobian J_w (3, n) in rad/rad (world frame)."""
        private = self._recompute()
        kind, index = self._tip
        if kind == "site":
            mujoco.mj_jacSite(self.model, private, self._linear, self._angular, index)
            tip = private.site_xpos[index].copy()
        else:
            mujoco.mj_jacBody(self.model, private, self._linear, self._angular, index)
            tip = private.xpos[index].copy()
        return tip, self._linear[:, self._dofs].copy(), self._angular[:, self._dofs].copy()

    def task_rows(self, task_space: str) -> np.ndarray:
        """The task Jacobian (k, n) of ``task_space`` at the current q."""
        _, linear, angular = self.tip_jacobians()
        return task_jacobian(linear, angular, task_space)

    def mass_matrix(self) -> np.ndarray:
        """The arm's block of the joint-space inertia matrix M(q) (armature included), shape (n, n), kg m^2, at the
        current q."""
        return joint_inertia(self.model, self._recompute(), self._dof_index)
