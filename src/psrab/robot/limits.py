"""Joint position limits: the check every arm description (``Robot``, ``ArmDescription``) makes of a pose. Angles in
rad."""

from __future__ import annotations

from collections.abc import Sequence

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
