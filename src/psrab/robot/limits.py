"""What the secondary objectives need of an arm: its joint names, position limits and (if known) upright pose.

A psrab ``Robot`` has these same attributes, and so does :class:`ArmLimits`, which describes an arm psrab did not
build (a robosuite, Franka Kitchen or Gymnasium Pusher arm): the objectives that read only these
(``ReferencePose``, ``JointLimitAvoidance``) bind to either. Angles in rad.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np


def check_joint_positions(
    q: Sequence[float] | np.ndarray,
    arm_joints: Sequence[str],
    q_min: np.ndarray,
    q_max: np.ndarray,
    what: str = "joint positions",
) -> np.ndarray:
    """Return ``q`` as a float array of shape (..., n) after checking it is finite and within [q_min, q_max].

    Raises:
        ValueError: naming the offending joint and value and the allowed range.
    """
    q = np.asarray(q, dtype=float)
    n = len(arm_joints)
    if q.shape[-1:] != (n,):
        raise ValueError(f"{what} must have shape (..., {n}), got shape {q.shape}")
    if not np.all(np.isfinite(q)):
        raise ValueError(f"{what} must be finite, got {q}")
    outside = (q < q_min) | (q > q_max)
    if np.any(outside):
        index = tuple(np.argwhere(outside)[0])
        joint, value = index[-1], q[index]
        raise ValueError(
            f"{what}: {arm_joints[joint]} = {value:.4f} rad is outside its limits "
            f"[{q_min[joint]:.4f}, {q_max[joint]:.4f}] rad"
        )
    return q


@dataclass(frozen=True, eq=False)
class ArmLimits:
    """An arm as the objectives see it.

    Attributes:
        name: the arm's name (in error messages).
        arm_joints: joint names, base to tip; n of them.
        q_min, q_max: joint position limits (rad), shape (n,), q_min < q_max.
        upright_pose: the default reference pose q_ref of L1 (rad), shape (n,); None where psrab does not know the
            arm (then ``ReferencePose`` needs its q_ref).
    """

    name: str
    arm_joints: tuple[str, ...]
    q_min: np.ndarray
    q_max: np.ndarray
    upright_pose: np.ndarray | None = None

    def __post_init__(self) -> None:
        n = len(self.arm_joints)
        for what in ("q_min", "q_max"):
            values = np.array(getattr(self, what), dtype=float)
            if values.shape != (n,) or not np.all(np.isfinite(values)):
                raise ValueError(f"{what} of arm {self.name!r} must be {n} finite values (rad), got {values}")
            values.setflags(write=False)
            object.__setattr__(self, what, values)
        if np.any(self.q_min >= self.q_max):
            joint = int(np.argmax(self.q_min >= self.q_max))
            raise ValueError(
                f"arm {self.name!r}, joint {self.arm_joints[joint]!r}: limits [{self.q_min[joint]}, "
                f"{self.q_max[joint]}] rad are inverted or empty (need q_min < q_max)"
            )
        if self.upright_pose is not None:
            pose = self.check_joint_positions(np.array(self.upright_pose, dtype=float), "upright_pose")
            pose.setflags(write=False)
            object.__setattr__(self, "upright_pose", pose)

    @property
    def dof(self) -> int:
        """Number of arm joints n."""
        return len(self.arm_joints)

    def check_joint_positions(self, q: Sequence[float] | np.ndarray, what: str = "joint positions") -> np.ndarray:
        """``q`` (..., n) checked finite and within the limits (:func:`check_joint_positions`)."""
        return check_joint_positions(q, self.arm_joints, self.q_min, self.q_max, what)
