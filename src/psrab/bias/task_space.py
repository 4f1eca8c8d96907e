"""Task spaces: which velocities of the hand the bias must leave unchanged (ours, beyond the paper's position).

The bias lies in the nullspace of the task Jacobian, the rows of the tip's velocity Jacobians that the task needs:

- ``position`` (the paper's, 3 rows): J_v, the tip's linear velocity (m/rad);
- ``position-yaw`` (4 rows): J_v and row 2 of J_w, the hand's angular velocity about the world's vertical axis
  (its yaw rate, rad/rad), so the bias may tilt the hand but not turn it about the vertical;
- ``pose`` (6 rows): J_v and J_w, the whole orientation held; a 7-DoF arm keeps a 1-D nullspace (its elbow's
  self-motion), the form robotics libraries use (mjctrl, robosuite's IK).

J_w is the world-frame angular-velocity Jacobian of the tip site (``ArmKinematics.tip_jacobians``). The rows keep
their units (m/rad for J_v, rad/rad for J_w): the exact nullspace does not depend on how rows are scaled, only the
damping near a singular pose does (see ``psrab.bias.nullspace``).
"""

from __future__ import annotations

from typing import Literal

import numpy as np

TaskSpace = Literal["position", "position-yaw", "pose"]
TASK_SPACES: tuple[TaskSpace, ...] = ("position", "position-yaw", "pose")
"""The task spaces, the paper's first."""
TASK_ROWS: dict[TaskSpace, int] = {"position": 3, "position-yaw": 4, "pose": 6}
"""Rows of each task space's Jacobian."""
_ANGULAR_ROWS: dict[TaskSpace, slice] = {"position": slice(0, 0), "position-yaw": slice(2, 3), "pose": slice(0, 3)}
"""The rows of J_w each task space stacks below J_v."""


def check_task_space(task_space: str) -> TaskSpace:
    """``task_space`` itself when it names a task space; else a ValueError naming the choices."""
    if task_space not in TASK_SPACES:
        raise ValueError(f"unknown task space {task_space!r}; choose one of {list(TASK_SPACES)}")
    return task_space  # type: ignore[return-value]


def task_jacobian(linear: np.ndarray, angular: np.ndarray | None, task_space: str) -> np.ndarray:
    """The task Jacobian of ``task_space``: J_v (..., 3, n) with the rows of J_w (..., 3, n) the task needs below.

    Returns:
        shape (..., k, n), k = ``TASK_ROWS[task_space]``: ``linear`` itself for ``position`` (J_w may then be None).
    """
    rows = _ANGULAR_ROWS[check_task_space(task_space)]
    if rows.stop == 0:
        return linear
    if angular is None:
        raise ValueError(f"task space {task_space!r} needs the angular-velocity Jacobian J_w, got None")
    return np.concatenate([linear, angular[..., rows, :]], axis=-2)
