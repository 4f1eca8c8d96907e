"""An arm's tip position and its linear- and angular-velocity Jacobians (and its block of the mass matrix), computed
by MuJoCo on a private ``MjData``: the one kinematics code of psrab's simulator and of the bias on someone else's env.

Each configuration goes through MuJoCo's own ``mj_kinematics``, ``mj_comPos`` and ``mj_jacSite`` (``mj_jacBody`` for
a tip body) on the private data (a few microseconds each), so the numbers are exactly the simulator's, the env's
``MjData`` is never written, and they do not depend on how configurations are batched: env i of a batch gets
bit-for-bit what a single env gets. Two ways in: :meth:`ArmKinematics.tip_jacobians` for a batch of arm
configurations q, the model's other joints at ``qpos0`` (psrab's simulator, whose fingers and objects do not move
the tip); :meth:`ArmKinematics.state_jacobians` for one whole ``qpos`` (someone else's env, read by
``psrab.bias.arm.MjDataReadout``, where any other joint, a mobile base or a mount, may move the arm).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Literal

import mujoco
import numpy as np

from psrab.robot.arm import ArmDescription
from psrab.robot.description import Robot
from psrab.robot.inertia import joint_inertia


def as_slice(indices: Sequence[int] | np.ndarray) -> slice | np.ndarray:
    """Consecutive indices as a slice (cheaper to index with on every step), others as an index array."""
    indices = np.asarray(indices, dtype=int)
    start = int(indices[0])
    consecutive = np.array_equal(indices, np.arange(start, start + len(indices)))
    return slice(start, start + len(indices)) if consecutive else indices


def body_ancestry(model: mujoco.MjModel) -> np.ndarray:
    """``above[b, a]``, (nbody, nbody) bool: body a is body b or a body b hangs from (its parent, its parent's
    parent, ...), the world body (0) excluded, so that no body hangs from the world."""
    above = np.zeros((model.nbody, model.nbody), dtype=bool)
    for body in range(1, model.nbody):
        ancestor = body
        while ancestor != 0:
            above[body, ancestor] = True
            ancestor = model.body_parentid[ancestor]
    return above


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


def _tip(model: mujoco.MjModel, arm: str, tip: str) -> tuple[Literal["site", "body"], int]:
    """The tip's kind and id: the site named ``tip``, else the body."""
    site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, tip)
    if site >= 0:
        return "site", site
    body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, tip)
    if body < 0:
        raise ValueError(
            f"arm {arm!r}: the model has no site or body {tip!r} for the tip; its sites are "
            f"{_names(model, 'site', model.nsite)}, its bodies {_names(model, 'body', model.nbody)}"
        )
    return "body", body


class ArmKinematics:
    """Kinematics of an arm's n joints up to its tip, on a private ``MjData`` of ``model`` (see the module docstring).

    Args:
        model: a compiled model holding the arm (``robot.load_model()``, with or without task objects, or someone
            else's env's model).
        arm: psrab's ``Robot`` (the tip: its tip site) or an ``ArmDescription`` (the tip: a site, else a body's frame
            origin).

    Raises:
        ValueError: naming the arm and a joint the model lacks or that is not a hinge or slide, or the tip it lacks.
    """

    def __init__(self, model: mujoco.MjModel, arm: Robot | ArmDescription):
        tip = arm.tip_site if isinstance(arm, Robot) else arm.tip
        self.joint_ids = [_joint_id(model, arm.name, joint) for joint in arm.arm_joints]
        """The arm's joint ids in ``model``, base to tip."""
        self.dof = len(self.joint_ids)
        self._model, self._data = model, mujoco.MjData(model)
        self._kind, self._tip = _tip(model, arm.name, tip)
        self.qpos_index = as_slice(model.jnt_qposadr[self.joint_ids])
        """Where the arm's joint positions lie in ``qpos`` (a slice where consecutive)."""
        self.dof_index = as_slice(model.jnt_dofadr[self.joint_ids])
        """Where the arm's joint velocities lie in ``qvel`` (a slice where consecutive)."""

    def tip_jacobian(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Tip position and its linear-velocity Jacobian J_v.

        Args:
            q: arm joint positions (rad), shape (..., n); other joints (fingers, objects) sit at qpos0.
        Returns:
            tip position (..., 3) in m and J_v (..., 3, n) in m/rad, so that tip velocity = J_v qd.
        """
        tip, linear, _ = self._arm_jacobians(q, rotational=False)
        return tip, linear

    def tip_jacobians(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Tip position, its linear-velocity Jacobian J_v and its angular-velocity Jacobian J_w.

        Args:
            q: arm joint positions (rad), shape (..., n); other joints (fingers, objects) sit at qpos0.
        Returns:
            tip position (..., 3) in m, J_v (..., 3, n) in m/rad (tip velocity = J_v qd) and J_w (..., 3, n) in
            rad/rad (the tip frame's angular velocity in the world frame = J_w qd; row 2 is the rate about world z,
            the hand's yaw rate). J_v is bit for bit that of :meth:`tip_jacobian`.
        """
        tip, linear, angular = self._arm_jacobians(q, rotational=True)
        assert angular is not None
        return tip, linear, angular

    def tip_position(self, q: np.ndarray) -> np.ndarray:
        """Tip (TCP) position in the world frame (m), shape (..., 3), for q of shape (..., n)."""
        return self.tip_jacobian(q)[0]

    def state_jacobians(self, qpos: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`tip_jacobians` at one whole state: ``qpos`` (nq,) of the model, every joint where it is.

        Returns:
            tip position (3,) in m, J_v (3, n) in m/rad and J_w (3, n) in rad/rad (world frame).
        """
        qpos = self._check_qpos(qpos)
        tip, linear, angular = self._jacobians(qpos[None], slice(None), rotational=True)
        assert angular is not None
        return tip[0], linear[0], angular[0]

    def mass_matrix(self, qpos: np.ndarray) -> np.ndarray:
        """The arm's block of the joint-space inertia matrix M(q) (armature included), shape (n, n), kg m^2, at the
        whole state ``qpos`` (nq,)."""
        model, data = self._model, self._data
        data.qpos[:] = self._check_qpos(qpos)
        mujoco.mj_kinematics(model, data)  # what M needs of the forward pass (mj_fwdPosition also collides)
        mujoco.mj_comPos(model, data)
        mujoco.mj_makeM(model, data)
        return joint_inertia(model, data, model.jnt_dofadr[self.joint_ids])

    def gravity_stiffness(self, qpos: np.ndarray, step: float = 1e-6) -> np.ndarray:
        """G = d g / d q (n, n), N m/rad: how the gravity torque g at the arm's joints (MuJoCo's ``qfrc_bias`` at rest)
        changes with the arm's joint positions, by central differences of ``step`` rad at the whole state ``qpos``
        (nq,), the other joints where they are."""
        model, data = self._model, self._data
        qpos = self._check_qpos(qpos)
        joints = np.arange(model.nq)[self.qpos_index]
        dofs = model.jnt_dofadr[self.joint_ids]
        torque = np.zeros(model.nv)
        stiffness = np.empty((self.dof, self.dof))
        data.qvel[:] = 0.0
        for column, joint in enumerate(joints):
            sides = []
            for offset in (step, -step):
                data.qpos[:] = qpos
                data.qpos[joint] += offset
                mujoco.mj_kinematics(model, data)
                mujoco.mj_comPos(model, data)
                mujoco.mj_comVel(model, data)
                mujoco.mj_rne(model, data, 0, torque)
                sides.append(torque[dofs].copy())
            stiffness[:, column] = (sides[0] - sides[1]) / (2 * step)
        return stiffness

    def _check_qpos(self, qpos: np.ndarray) -> np.ndarray:
        qpos = np.asarray(qpos, dtype=float)
        if qpos.shape != (self._model.nq,):
            raise ValueError(f"qpos must have shape ({self._model.nq},) (the model's nq), got shape {qpos.shape}")
        return qpos

    def _arm_jacobians(self, q: np.ndarray, rotational: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        q = np.asarray(q, dtype=float)
        n = self.dof
        if q.shape[-1:] != (n,):
            raise ValueError(f"joint positions must have shape (..., {n}), got shape {q.shape}")
        self._data.qpos[:] = self._model.qpos0  # the other joints, whatever state_jacobians left there
        tips, linear, angular = self._jacobians(q.reshape(-1, n), self.qpos_index, rotational)
        batch = q.shape[:-1]
        rotation = None if angular is None else angular.reshape(*batch, 3, n)
        return tips.reshape(*batch, 3), linear.reshape(*batch, 3, n), rotation

    def _jacobians(
        self, rows: np.ndarray, entries: slice | np.ndarray, rotational: bool
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        """Tip (m, 3), J_v (m, 3, n) and J_w (m, 3, n) or None, with each of the m ``rows`` written to ``qpos[entries]``
        of the private data in turn."""
        model, data, tip = self._model, self._data, self._tip
        jacobian, positions = (
            (mujoco.mj_jacSite, data.site_xpos) if self._kind == "site" else (mujoco.mj_jacBody, data.xpos)
        )
        tips, linear = np.empty((len(rows), 3)), np.empty((len(rows), 3, model.nv))
        angular = np.empty((len(rows), 3, model.nv)) if rotational else None
        for i, row in enumerate(rows):  # per env: as few Python steps as can be
            data.qpos[entries] = row
            mujoco.mj_kinematics(model, data)
            mujoco.mj_comPos(model, data)
            jacobian(model, data, linear[i], None if angular is None else angular[i], tip)
            tips[i] = positions[tip]
        dofs = self.dof_index
        return tips, linear[:, :, dofs], None if angular is None else angular[:, :, dofs]
