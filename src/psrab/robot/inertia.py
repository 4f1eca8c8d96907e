"""The arm's block of the joint-space inertia matrix M(q), read from MuJoCo."""

from __future__ import annotations

from collections.abc import Sequence

import mujoco
import numpy as np


def joint_inertia(model: mujoco.MjModel, data: mujoco.MjData, dofs: Sequence[int] | np.ndarray) -> np.ndarray:
    """The rows and columns ``dofs`` (n dof addresses) of M(q) (armature included), shape (n, n), kg m^2, for the
    ``data`` whose composite inertia is computed (``mj_makeM`` after ``mj_kinematics`` and ``mj_comPos``, or
    ``mj_fwdPosition``). Column by column with ``mj_mulM`` (M e_k): the same call in MuJoCo 3 and 4."""
    dofs = np.asarray(dofs, dtype=int)
    unit, column = np.zeros(model.nv), np.zeros(model.nv)
    mass = np.empty((len(dofs), len(dofs)))
    for k, dof in enumerate(dofs):
        unit[dof] = 1.0
        mujoco.mj_mulM(model, data, column, unit)
        mass[:, k] = column[dofs]
        unit[dof] = 0.0
    return mass
