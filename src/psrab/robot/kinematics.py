"""Batched forward kinematics of the arm, read off the MuJoCo model: tip position and Jacobians.

The chain (world -> link1 ... link7 -> hand -> tip site) is taken from the compiled ``MjModel``
(body offsets, joint axes, the tip site), so it is exactly the simulator's kinematics, evaluated in
numpy over any leading batch axes at once: ``q`` of shape (..., 7) gives frames of shape (..., 7, 3).
That is what lets one call serve a whole batch of environments (see ``psrab.envs.batched``).
Small batches go through MuJoCo's own ``mj_kinematics``/``mj_jacSite`` instead (a few microseconds a
configuration, where numpy's per-call overhead would dominate); both paths agree to machine precision.
"""

from __future__ import annotations

import itertools

import mujoco
import numpy as np

from psrab.robot.panda import ARM_DOF, ARM_JOINTS, TIP_SITE

SMALL_BATCH = 16
"""Batches of at most this many configurations take the MuJoCo path, larger ones the numpy path."""


def _quat_to_matrix(quat: np.ndarray) -> np.ndarray:
    matrix = np.zeros(9)
    mujoco.mju_quat2Mat(matrix, quat)
    return matrix.reshape(3, 3)


class ArmKinematics:
    """Forward kinematics of the 7 arm joints up to the tip site (the tool centre point).

    Args:
        model: a compiled model holding the bodies of ``psrab/robot/panda.xml``.
    """

    def __init__(self, model: mujoco.MjModel):
        joint_ids = [model.joint(name).id for name in ARM_JOINTS]
        bodies = [int(model.jnt_bodyid[j]) for j in joint_ids]
        for parent, child in itertools.pairwise(bodies):
            if model.body_parentid[child] != parent:
                raise ValueError("the arm joints do not form a serial chain in the model")
        if model.body_parentid[bodies[0]] != model.body("link0").id:
            raise ValueError("joint1 must sit on link0")
        if np.any(model.body_pos[model.body("link0").id]) or model.body_parentid[model.body("link0").id] != 0:
            raise ValueError("link0 must be the world-fixed robot base at the origin")
        if np.any(model.jnt_pos[joint_ids]):
            raise ValueError("arm joints must sit at their body origins")
        self.body_ids = np.array(bodies)
        """Model body ids of link1 .. link7, shape (7,)."""
        self._offsets = model.body_pos[bodies].copy()  # (7, 3), in the parent body frame
        self._rotations = np.stack([_quat_to_matrix(model.body_quat[b]) for b in bodies])  # (7, 3, 3)
        self._axes = model.jnt_axis[joint_ids].copy()  # (7, 3), in the joint's body frame
        site = model.site(TIP_SITE)
        chain = [int(site.bodyid[0])]
        while chain[-1] != bodies[-1]:
            chain.append(int(model.body_parentid[chain[-1]]))
            if chain[-1] == 0:
                raise ValueError("the tip site does not hang below link7")
        # Fixed transform link7 -> tip site, composed through the bodies between them (the hand).
        rotation, position = np.eye(3), site.pos.copy()
        for body in chain[:-1]:
            position = model.body_pos[body] + _quat_to_matrix(model.body_quat[body]) @ position
            rotation = _quat_to_matrix(model.body_quat[body]) @ rotation
        self._tip_in_link7 = position
        self._model, self._data, self._site = model, mujoco.MjData(model), site.id
        self._qpos_adr = model.jnt_qposadr[joint_ids]
        self._dof_adr = model.jnt_dofadr[joint_ids]

    def joint_frames(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """World positions and rotations of the link1 .. link7 frames.

        Args:
            q: joint positions (rad), shape (..., 7).
        Returns:
            origins (..., 7, 3) in m and rotations (..., 7, 3, 3), frame k after joint k's rotation.
        """
        q = np.asarray(q, dtype=float)
        batch = q.shape[:-1]
        local = self._rotations @ _axis_rotations(self._axes, q)  # (..., 7, 3, 3), joint k in its parent
        origins = np.empty((*batch, ARM_DOF, 3))
        rotations = np.empty((*batch, ARM_DOF, 3, 3))
        origins[..., 0, :] = self._offsets[0]
        rotations[..., 0, :, :] = local[..., 0, :, :]
        for k in range(1, ARM_DOF):
            origins[..., k, :] = origins[..., k - 1, :] + rotations[..., k - 1, :, :] @ self._offsets[k]
            rotations[..., k, :, :] = rotations[..., k - 1, :, :] @ local[..., k, :, :]
        return origins, rotations

    def tip_position(self, q: np.ndarray) -> np.ndarray:
        """Tip (TCP) position in the world frame (m), shape (..., 3), for q of shape (..., 7)."""
        origins, rotations = self.joint_frames(q)
        return origins[..., -1, :] + rotations[..., -1, :, :] @ self._tip_in_link7

    def point_jacobian(
        self, origins: np.ndarray, rotations: np.ndarray, points: np.ndarray, link: int | np.ndarray
    ) -> np.ndarray:
        """Linear-velocity Jacobian of world points moving with a link, w.r.t. the 7 arm joints.

        Args:
            origins, rotations: output of :meth:`joint_frames`, shapes (..., 7, 3) and (..., 7, 3, 3).
            points: world points (m), shape (..., 3).
            link: index 0..6 of the link (link1..link7) each point is attached to; scalar or shape (...).
        Returns:
            Jacobian (m/rad), shape (..., 3, 7); columns of joints beyond ``link`` are zero.
        """
        world_axes = np.einsum("...kij,kj->...ki", rotations, self._axes)  # (..., 7, 3)
        columns = np.cross(world_axes, points[..., None, :] - origins)  # (..., 7, 3)
        moves = np.arange(ARM_DOF) <= np.asarray(link)[..., None]  # (..., 7)
        return np.swapaxes(columns * moves[..., None], -1, -2)

    def tip_jacobian(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Tip position and its linear-velocity Jacobian J_v.

        Args:
            q: joint positions (rad), shape (..., 7).
        Returns:
            tip position (..., 3) in m and J_v (..., 3, 7) in m/rad, so that tip velocity = J_v qd.
        """
        q = np.asarray(q, dtype=float)
        if q[..., 0].size <= SMALL_BATCH:
            return self._tip_jacobian_mujoco(q)
        origins, rotations = self.joint_frames(q)
        tip = origins[..., -1, :] + rotations[..., -1, :, :] @ self._tip_in_link7
        return tip, self.point_jacobian(origins, rotations, tip, ARM_DOF - 1)

    def _tip_jacobian_mujoco(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        model, data = self._model, self._data
        flat = q.reshape(-1, ARM_DOF)
        tips, jacobians = np.empty((len(flat), 3)), np.empty((len(flat), 3, ARM_DOF))
        jacp = np.zeros((3, model.nv))
        for i, qi in enumerate(flat):
            data.qpos[self._qpos_adr] = qi
            mujoco.mj_kinematics(model, data)
            mujoco.mj_comPos(model, data)
            mujoco.mj_jacSite(model, data, jacp, None, self._site)
            tips[i] = data.site_xpos[self._site]
            jacobians[i] = jacp[:, self._dof_adr]
        return tips.reshape(*q.shape[:-1], 3), jacobians.reshape(*q.shape[:-1], 3, ARM_DOF)


def _axis_rotations(axes: np.ndarray, angles: np.ndarray) -> np.ndarray:
    """Rodrigues rotations about unit ``axes`` (7, 3) by ``angles`` (rad, shape (..., 7)): (..., 7, 3, 3)."""
    c, s = np.cos(angles)[..., None, None], np.sin(angles)[..., None, None]
    x, y, z = axes.T
    zero = np.zeros_like(x)
    cross = np.stack([np.stack([zero, -z, y], -1), np.stack([z, zero, -x], -1), np.stack([-y, x, zero], -1)], -2)
    return c * np.eye(3) + s * cross + (1 - c) * (axes[:, :, None] * axes[:, None, :])
