"""Joint position limits: the check every arm description (``Robot``, ``ArmDescription``) makes of a pose, and the
continuous joints. Angles in rad.

A continuous joint (a hinge that turns without end, such as joints 1, 3, 5 and 7 of a Kinova Gen3) has no limits:
q_min = -inf and q_max = +inf. Its positions q and q + 2 pi k are the same posture, so the distance between two of
them is the wrapped angle difference (:func:`wrapped_difference`)."""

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


def limited_joints(q_min: np.ndarray, q_max: np.ndarray) -> np.ndarray:
    """Which joints have limits, (n,) bool: False for a continuous joint (q_min = -inf, q_max = +inf)."""
    return np.isfinite(q_min) & np.isfinite(q_max)


def wrapped_difference(q: np.ndarray, q_ref: np.ndarray) -> np.ndarray:
    """The angle from ``q_ref`` to ``q`` (rad, broadcast shape) taken the short way round, in [-pi, pi]:
    ``atan2(sin(q - q_ref), cos(q - q_ref))``, 2 pi periodic in each entry."""
    difference = q - q_ref
    return np.arctan2(np.sin(difference), np.cos(difference))
