"""The nullspace projector of the tip's linear-velocity Jacobian (PSRAB, CoRL 2021, eq. 9-10).

``N = I - J+ J`` with ``J+ = J^T (J J^T + lambda^2 I)^-1``. The damping ``lambda^2`` is zero while
the smallest singular value of J stays above ``threshold`` (so J+ is then exactly the Moore-Penrose
pseudo-inverse) and rises smoothly to ``max_damping^2`` at a singular pose (so J+ stays finite):
the adaptive damping of Maciejewski & Klein (1988). Everything is batched over leading axes, with
products written as elementwise products summed over short axes (not BLAS matmul, not einsum, whose
SIMD kernels round differently with memory alignment), so each matrix's result is the same in any batch.
"""

from __future__ import annotations

import numpy as np

SINGULAR_THRESHOLD = 0.02
"""Smallest singular value of J_v (m/rad) below which the pseudo-inverse is damped."""
MAX_DAMPING = 0.02
"""Damping lambda (m/rad) at an exactly singular pose."""


def _gram(J: np.ndarray) -> np.ndarray:
    """J J^T, shape (..., m, m)."""
    return np.sum(J[..., :, None, :] * J[..., None, :, :], axis=-1)


def _check_jacobian(J: np.ndarray) -> np.ndarray:
    J = np.asarray(J, dtype=float)
    if J.ndim < 2:
        raise ValueError(f"a Jacobian must have shape (..., m, n), got shape {J.shape}")
    if not np.all(np.isfinite(J)):
        raise ValueError("the Jacobian holds NaN or inf entries")
    return J


def _damping_squared(gram: np.ndarray, threshold: float, max_damping: float) -> np.ndarray:
    """lambda^2 (...) from the Gram matrices J J^T (..., m, m): 0 above ``threshold``, rising to max_damping^2."""
    sigma_min_squared = np.linalg.eigvalsh(gram)[..., 0]
    closeness = np.clip(1.0 - sigma_min_squared / threshold**2, 0.0, 1.0)
    return closeness * max_damping**2


def _damped_gram(J: np.ndarray, threshold: float, max_damping: float) -> np.ndarray:
    """J J^T + lambda^2 I, shape (..., m, m)."""
    gram = _gram(J)
    return gram + _damping_squared(gram, threshold, max_damping)[..., None, None] * np.eye(J.shape[-2])


def damping(J: np.ndarray, threshold: float = SINGULAR_THRESHOLD, max_damping: float = MAX_DAMPING) -> np.ndarray:
    """The squared damping lambda^2 for each Jacobian: shape (...) for J of shape (..., m, n)."""
    J = _check_jacobian(J)
    return _damping_squared(_gram(J), threshold, max_damping)


def damped_pinv(J: np.ndarray, threshold: float = SINGULAR_THRESHOLD, max_damping: float = MAX_DAMPING) -> np.ndarray:
    """Damped pseudo-inverse of J (..., m, n): shape (..., n, m); the plain one away from singularities."""
    J = _check_jacobian(J)
    return np.swapaxes(np.linalg.solve(_damped_gram(J, threshold, max_damping), J), -1, -2)


def nullspace_projector(
    J: np.ndarray, threshold: float = SINGULAR_THRESHOLD, max_damping: float = MAX_DAMPING
) -> np.ndarray:
    """Nullspace projector N = I - J+ J of J (..., m, n): shape (..., n, n), symmetric.

    Away from singularities N is the orthogonal projector onto ker J (J N = 0, N N = N); near them
    its eigenvalues lie in [0, 1] and ``|J N| <= max_damping / 2``.
    """
    J = _check_jacobian(J)
    solved = np.linalg.solve(_damped_gram(J, threshold, max_damping), J)  # (J J^T + lambda^2 I)^-1 J
    return np.eye(J.shape[-1]) - np.sum(J[..., :, :, None] * solved[..., :, None, :], axis=-3)


def project_onto_nullspace(
    J: np.ndarray, v: np.ndarray, threshold: float = SINGULAR_THRESHOLD, max_damping: float = MAX_DAMPING
) -> np.ndarray:
    """N v for J (..., m, n) and vectors v (..., n), without forming N: v - J^T (J J^T + lambda^2 I)^-1 J v."""
    J = _check_jacobian(J)
    v = np.asarray(v, dtype=float)
    Jv = np.sum(J * v[..., None, :], axis=-1)
    solved = np.linalg.solve(_damped_gram(J, threshold, max_damping), Jv[..., None])[..., 0]
    return v - np.sum(J * solved[..., :, None], axis=-2)
