"""A redundant arm inside someone else's MuJoCo env, read for the bias: :class:`MjDataReadout`.

The arm is described by a ``psrab.robot.arm.ArmDescription``: how to get the env's ``MjModel``
and ``MjData`` (asked again after every reset: robosuite builds new ones on reset), the arm's joints, the tip (a
site or a body), the arm's entries of the action and their units, the gripper's entries, and how an action reaches
the joints (its control level). Nothing of psrab's own table or tasks is assumed, and no third-party package is
imported here.

The state is read from the env's data but computed on a private ``MjData`` by ``psrab.robot.kinematics`` (the
kinematics psrab's simulator uses): the env's qpos is copied there and the kinematics (and, for torques, the mass
matrix) are recomputed, so the Jacobians are those of the current joint positions (after ``mj_step`` the env's own
``site_xpos`` is one substep old) and the env's data is never written.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import mujoco
import numpy as np

from psrab.bias.objectives import SecondaryObjective
from psrab.bias.readout import task_jacobian
from psrab.robot.arm import ArmDescription
from psrab.robot.kinematics import ArmKinematics


def with_model_limits(arm: ArmDescription, model: mujoco.MjModel, ids: list[int]) -> ArmDescription:
    """``arm`` with its joint limits: as given, or the ranges in ``model`` of its joints (``ids``, base to tip), -inf
    and +inf for a hinge without one (a continuous joint). The objectives bind to it.

    Raises:
        ValueError: a slide joint without limits (a continuous joint must be a hinge), naming it and what to give.
    """
    limited = model.jnt_limited[ids].astype(bool)
    q_min = np.where(limited, model.jnt_range[ids, 0], -np.inf) if arm.q_min is None else arm.q_min
    q_max = np.where(limited, model.jnt_range[ids, 1], np.inf) if arm.q_max is None else arm.q_max
    for joint, joint_id, lower in zip(arm.arm_joints, ids, q_min, strict=True):
        if not np.isfinite(lower) and model.jnt_type[joint_id] != mujoco.mjtJoint.mjJNT_HINGE:
            raise ValueError(
                f"arm {arm.name!r}: slide joint {joint!r} has no limits (only a hinge may turn without end): give "
                "its range in the model, or q_min, q_max"
            )
    return arm if arm.q_min is not None else dataclasses.replace(arm, q_min=q_min, q_max=q_max)


def _model_data(arm: ArmDescription, env: Any) -> tuple[mujoco.MjModel, mujoco.MjData]:
    model, data = arm.model_data(env)
    if not (isinstance(model, mujoco.MjModel) and isinstance(data, mujoco.MjData)):
        raise TypeError(f"arm {arm.name!r}: model_data must return (MjModel, MjData), got {type(model)}, {type(data)}")
    return model, data


class MjDataReadout:
    """The readout (``psrab.bias.readout``) of one env's arm: joint positions and velocities, the tip's J_v and J_w,
    and the arm's block of the joint-space mass matrix, each read or recomputed (``psrab.robot.kinematics``) from the
    env's current qpos and qvel.

    Args:
        arm: the arm's description.
        env: the env (unwrapped), handed to ``arm.model_data``.
    """

    batch_shape: tuple[int, ...] = ()
    env_l1: SecondaryObjective | None = None
    """The env reports no L1 of its own."""

    def __init__(self, arm: ArmDescription, env: Any):
        self.arm = arm
        self.model, self.data = _model_data(arm, env)
        self.kinematics = ArmKinematics(self.model, arm)
        self.robot = with_model_limits(arm, self.model, self.kinematics.joint_ids)

    def refresh(self, env: Any) -> None:
        """Find the arm in ``env``'s current model and data (checked: joints, tip). The arm's kinematics are built
        again only on a new model (robosuite's hard reset); on the model already read (every reset of Pusher's and
        psrab's envs) they stay, which spares a new private ``MjData`` and the name look-ups (~0.4 ms a reset)."""
        model, data = _model_data(self.arm, env)
        if model is not self.model:
            self.kinematics = ArmKinematics(model, self.arm)
        self.model, self.data = model, data

    def q(self) -> np.ndarray:
        """Arm joint positions (rad), shape (n,), a copy."""
        return self.data.qpos[self.kinematics.qpos_index].copy()

    def qd(self) -> np.ndarray:
        """Arm joint velocities (rad/s), shape (n,), a copy."""
        return self.data.qvel[self.kinematics.dof_index].copy()

    def loss(self, objective: SecondaryObjective) -> tuple[np.ndarray, np.ndarray]:
        """``objective`` at the arm's q: loss () and gradient (n,)."""
        return objective(self.q())

    def tip_jacobians(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """At the current state: the tip position (3,) in m, its linear-velocity Jacobian J_v (3, n) in m/rad and its
        angular-velocity Jacobian J_w (3, n) in rad/rad (world frame)."""
        return self.kinematics.state_jacobians(self.data.qpos)

    def task_rows(self, task_space: str) -> np.ndarray:
        """The task Jacobian (k, n) of ``task_space`` at the current q."""
        _, linear, angular = self.tip_jacobians()
        return task_jacobian(linear, angular, task_space)

    def mass_matrix(self) -> np.ndarray:
        """The arm's block of the joint-space inertia matrix M(q) (armature included), shape (n, n), kg m^2, at the
        current state."""
        return self.kinematics.mass_matrix(self.data.qpos)
