"""Tip position and the tip's linear- and angular-velocity Jacobians from MuJoCo, over any batch of configurations.

Each configuration goes through MuJoCo's own ``mj_kinematics`` and ``mj_jacSite`` on a private
``MjData`` (a few microseconds each), so the numbers are exactly the simulator's and do not depend on
how configurations are batched: env i of a batch gets bit-for-bit what a single env gets.
"""

from __future__ import annotations

from collections.abc import Sequence

import mujoco
import numpy as np

from psrab.robot.description import Robot


def as_slice(indices: Sequence[int] | np.ndarray) -> slice | np.ndarray:
    """Consecutive indices as a slice (cheaper to index with on every step), others as an index array."""
    indices = np.asarray(indices, dtype=int)
    start = int(indices[0])
    consecutive = np.array_equal(indices, np.arange(start, start + len(indices)))
    return slice(start, start + len(indices)) if consecutive else indices


class ArmKinematics:
    """Kinematics of a robot's n arm joints up to its tip site (the tool centre point).

    Args:
        model: a compiled model holding the robot (``robot.load_model()``, with or without task objects).
        robot: the arm's description.
    """

    def __init__(self, model: mujoco.MjModel, robot: Robot):
        joints = [model.joint(name).id for name in robot.arm_joints]
        self.dof = robot.dof
        self._model, self._data = model, mujoco.MjData(model)
        self._site = model.site(robot.tip_site).id
        self._qpos = as_slice(model.jnt_qposadr[joints])
        self._dofs = as_slice(model.jnt_dofadr[joints])

    def tip_jacobian(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Tip position and its linear-velocity Jacobian J_v.

        Args:
            q: arm joint positions (rad), shape (..., n); other joints (fingers, objects) sit at qpos0.
        Returns:
            tip position (..., 3) in m and J_v (..., 3, n) in m/rad, so that tip velocity = J_v qd.
        """
        tip, linear, _ = self._jacobians(q, rotational=False)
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
        tip, linear, angular = self._jacobians(q, rotational=True)
        assert angular is not None
        return tip, linear, angular

    def _jacobians(self, q: np.ndarray, rotational: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        q = np.asarray(q, dtype=float)
        n = self.dof
        if q.shape[-1:] != (n,):
            raise ValueError(f"joint positions must have shape (..., {n}), got shape {q.shape}")
        model, data, site, qpos = self._model, self._data, self._site, self._qpos
        flat = q.reshape(-1, n)
        tips, linear = np.empty((len(flat), 3)), np.empty((len(flat), 3, model.nv))
        angular = np.empty((len(flat), 3, model.nv)) if rotational else None
        for i, qi in enumerate(flat):  # per env: as few Python steps as can be
            data.qpos[qpos] = qi
            mujoco.mj_kinematics(model, data)
            mujoco.mj_comPos(model, data)
            mujoco.mj_jacSite(model, data, linear[i], None if angular is None else angular[i], site)
            tips[i] = data.site_xpos[site]
        batch, dofs = q.shape[:-1], self._dofs
        rotation = None if angular is None else angular[:, :, dofs].reshape(*batch, 3, n)
        return tips.reshape(*batch, 3), linear[:, :, dofs].reshape(*batch, 3, n), rotation

    def tip_position(self, q: np.ndarray) -> np.ndarray:
        """Tip (TCP) position in the world frame (m), shape (..., 3), for q of shape (..., n)."""
        return self.tip_jacobian(q)[0]
