"""Tip position and the tip's linear-velocity Jacobian from MuJoCo, over any batch of configurations.

Each configuration goes through MuJoCo's own ``mj_kinematics`` and ``mj_jacSite`` on a private
``MjData`` (a few microseconds each), so the numbers are exactly the simulator's and do not depend on
how configurations are batched: env i of a batch gets bit-for-bit what a single env gets.
"""

from __future__ import annotations

import mujoco
import numpy as np

from psrab.robot.panda import ARM_DOF, ARM_JOINTS, TIP_SITE


class ArmKinematics:
    """Kinematics of the 7 arm joints up to the tip site (the tool centre point).

    Args:
        model: a compiled model holding the bodies of ``psrab/robot/panda.xml``.
    """

    def __init__(self, model: mujoco.MjModel):
        joints = [model.joint(name).id for name in ARM_JOINTS]
        self._model, self._data = model, mujoco.MjData(model)
        self._site = model.site(TIP_SITE).id
        self._qpos_adr = model.jnt_qposadr[joints]
        self._dof_adr = model.jnt_dofadr[joints]

    def tip_jacobian(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Tip position and its linear-velocity Jacobian J_v.

        Args:
            q: arm joint positions (rad), shape (..., 7); other joints (fingers, objects) sit at qpos0.
        Returns:
            tip position (..., 3) in m and J_v (..., 3, 7) in m/rad, so that tip velocity = J_v qd.
        """
        q = np.asarray(q, dtype=float)
        if q.shape[-1:] != (ARM_DOF,):
            raise ValueError(f"joint positions must have shape (..., {ARM_DOF}), got shape {q.shape}")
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

    def tip_position(self, q: np.ndarray) -> np.ndarray:
        """Tip (TCP) position in the world frame (m), shape (..., 3), for q of shape (..., 7)."""
        return self.tip_jacobian(q)[0]
