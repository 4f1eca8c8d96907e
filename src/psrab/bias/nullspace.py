"""The nullspace projector of the tip's linear-velocity Jacobian (PSRAB, CoRL 2021, eq. 9-10).

``N = I - J+ J`` with ``J+ = J^T (J J^T + lambda^2 I)^-1`` for ``J = J_v`` of shape (..., 3, n). The damping
``lambda^2`` is zero while ``mu = 1 / trace((J J^T)^-1)`` stays above ``threshold^2`` (so J+ is then exactly the
Moore-Penrose pseudo-inverse) and rises smoothly to ``max_damping^2`` at a singular pose (so J+ stays finite):
the adaptive damping of Maciejewski & Klein (1988), with ``mu`` in place of the smallest squared singular value
``sigma_min^2``. ``mu = 1 / sum_i 1 / sigma_i^2`` lies in ``[sigma_min^2 / 3, sigma_min^2]`` and equals
``sigma_min^2`` to first order as the pose nears a singularity, so there is no damping wherever
``sigma_min >= sqrt(3) threshold``.

The projection the bias uses (:func:`project_onto_nullspace`) is written with ``+ - * /`` on the matrices'
entries: the 3 x 3 inverse is the adjugate over the determinant, ``mu`` is ``det(G) / trace(adj G)``. The same
formulas run on Python floats for one Jacobian (a few microseconds, no array overhead) and on numpy arrays over a
batch, and IEEE arithmetic rounds them alike, so each Jacobian's projection is bit-identical alone and in any
batch.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, NamedTuple

import numpy as np

SINGULAR_THRESHOLD = 0.02
"""Value of sqrt(mu) (m/rad; mu = 1 / trace((J J^T)^-1)) below which the pseudo-inverse is damped."""
MAX_DAMPING = 0.02
"""Damping lambda (m/rad) at an exactly singular pose."""

Entries = list[list[Any]]
"""A matrix as nested lists of entries, each a float or an array over the batch (all of one shape)."""


def matrix_entries(J: np.ndarray) -> Entries:
    """J (..., 3, n) as 3 rows of n entries: Python floats for one matrix, arrays of shape (...) for a batch."""
    if J.ndim == 2:
        return J.tolist()
    return [[J[..., i, k] for k in range(J.shape[-1])] for i in range(3)]


def vector_entries(v: np.ndarray) -> list[Any]:
    """v (..., n) as its n entries: Python floats for one vector, arrays of shape (...) for a batch."""
    return v.tolist() if v.ndim == 1 else [v[..., k] for k in range(v.shape[-1])]


def _dot(a: list[Any], b: list[Any]) -> Any:
    total = a[0] * b[0]
    for x, y in zip(a[1:], b[1:], strict=True):
        total = total + x * y
    return total


def entries_to_array(entries: list[Any]) -> np.ndarray:
    """n entries (floats, or arrays of shape (...)) as one array (..., n)."""
    return np.stack(entries, axis=-1) if isinstance(entries[0], np.ndarray) else np.array(entries, dtype=float)


class EntryOps(NamedTuple):
    """The elementwise operations beyond ``+ - * /`` on entries: on Python floats for one matrix or vector, on
    arrays for a batch (the same IEEE results either way)."""

    minimum: Callable[[Any, Any], Any]
    maximum: Callable[[Any, Any], Any]
    select: Callable[[Any, Any, Any], Any]
    """``select(condition, a, b)``: a where the condition holds, else b."""
    fraction: Callable[[Any, Any], Any]
    """``fraction(a, b)``: a / b where b > a, else 1."""


_FLOAT_OPS = EntryOps(min, max, lambda condition, a, b: a if condition else b, lambda a, b: a / b if b > a else 1.0)
_ARRAY_OPS = EntryOps(np.minimum, np.maximum, np.where, lambda a, b: np.divide(a, b, out=np.ones_like(b), where=b > a))


def entry_ops(entry: Any) -> EntryOps:
    """The operations for entries like ``entry`` (a float, or an array over the batch)."""
    return _ARRAY_OPS if isinstance(entry, np.ndarray) else _FLOAT_OPS


def _clip_unit(x: Any) -> Any:
    ops = entry_ops(x)
    return ops.minimum(ops.maximum(x, 0.0), 1.0)


def _damped_inverse_gram(rows: Entries, threshold: float, max_damping: float) -> tuple[list[Any], Any, Any]:
    """Of G = J J^T for J given by its 3 ``rows``: the adjugate of G + lambda^2 I as its 6 upper entries
    (00, 01, 02, 11, 12, 22), its determinant, and lambda^2."""
    r0, r1, r2 = rows
    g00, g01, g02, g11, g12, g22 = _dot(r0, r0), _dot(r0, r1), _dot(r0, r2), _dot(r1, r1), _dot(r1, r2), _dot(r2, r2)
    c00, c11, c22 = g11 * g22 - g12 * g12, g00 * g22 - g02 * g02, g00 * g11 - g01 * g01
    c01, c02, c12 = g02 * g12 - g01 * g22, g01 * g12 - g02 * g11, g01 * g02 - g00 * g12
    det = g00 * c00 + g01 * c01 + g02 * c02
    trace_adjugate = c00 + c11 + c22  # 0 only for rank <= 1, where det is 0 too: mu = 0
    mu = det / (trace_adjugate + (trace_adjugate == 0))
    t = _clip_unit(1.0 - mu / threshold**2) * max_damping**2
    # adj(G + t I) = adj G + t (trace(G) I - G) + t^2 I;  det(G + t I) = det G + t trace(adj G) + t^2 trace G + t^3
    trace = g00 + g11 + g22
    adjugate = [
        c00 + t * (g11 + g22) + t * t,
        c01 - t * g01,
        c02 - t * g02,
        c11 + t * (g00 + g22) + t * t,
        c12 - t * g12,
        c22 + t * (g00 + g11) + t * t,
    ]
    return adjugate, det + t * (trace_adjugate + t * (trace + t)), t


def _check_jacobian(J: np.ndarray) -> np.ndarray:
    J = np.asarray(J, dtype=float)
    if J.ndim < 2 or J.shape[-2] != 3:
        raise ValueError(f"a tip Jacobian J_v must have shape (..., 3, n), got shape {J.shape}")
    if not np.isfinite(J).all():
        raise ValueError("the Jacobian holds NaN or inf entries")
    return J


def _inverse_gram(J: np.ndarray, threshold: float, max_damping: float) -> np.ndarray:
    """(J J^T + lambda^2 I)^-1, shape (..., 3, 3)."""
    (a00, a01, a02, a11, a12, a22), det, _ = _damped_inverse_gram(matrix_entries(J), threshold, max_damping)
    rows = [[a00, a01, a02], [a01, a11, a12], [a02, a12, a22]]
    return np.moveaxis(np.array(rows, dtype=float), (0, 1), (-2, -1)) / np.asarray(det)[..., None, None]


def damping(J: np.ndarray, threshold: float = SINGULAR_THRESHOLD, max_damping: float = MAX_DAMPING) -> np.ndarray:
    """The squared damping lambda^2 for each Jacobian: shape (...) for J of shape (..., 3, n)."""
    return np.asarray(_damped_inverse_gram(matrix_entries(_check_jacobian(J)), threshold, max_damping)[2], dtype=float)


def damped_pinv(J: np.ndarray, threshold: float = SINGULAR_THRESHOLD, max_damping: float = MAX_DAMPING) -> np.ndarray:
    """Damped pseudo-inverse of J (..., 3, n): shape (..., n, 3); the plain one away from singularities."""
    J = _check_jacobian(J)
    return np.swapaxes(J, -1, -2) @ _inverse_gram(J, threshold, max_damping)


def nullspace_projector(
    J: np.ndarray, threshold: float = SINGULAR_THRESHOLD, max_damping: float = MAX_DAMPING
) -> np.ndarray:
    """Nullspace projector N = I - J+ J of J (..., 3, n): shape (..., n, n), symmetric.

    Away from singularities N is the orthogonal projector onto ker J (J N = 0, N N = N); near them
    its eigenvalues lie in [0, 1] and ``|J N| <= max_damping / 2``.
    """
    J = _check_jacobian(J)
    return np.eye(J.shape[-1]) - damped_pinv(J, threshold, max_damping) @ J


def checked_entries(J: np.ndarray, v: np.ndarray) -> tuple[Entries, list[Any]]:
    """J (..., 3, n) and vectors v (..., n), checked and broadcast to one batch shape, as their entries (the
    input of :func:`projection_entries`)."""
    J = _check_jacobian(J)
    v = np.asarray(v, dtype=float)
    if J.shape[:-2] != v.shape[:-1]:
        batch = np.broadcast_shapes(J.shape[:-2], v.shape[:-1])
        J, v = np.broadcast_to(J, (*batch, *J.shape[-2:])), np.broadcast_to(v, (*batch, J.shape[-1]))
    return matrix_entries(J), vector_entries(v)


def projection_entries(rows: Entries, vector: list[Any], threshold: float, max_damping: float) -> list[Any]:
    """The n entries of N v, v - J^T (J J^T + lambda^2 I)^-1 J v, for J given by its 3 ``rows`` and v by its entries
    (floats for one, arrays for a batch; see :func:`checked_entries`)."""
    (a00, a01, a02, a11, a12, a22), det, _ = _damped_inverse_gram(rows, threshold, max_damping)
    Jv = [_dot(row, vector) for row in rows]
    x = [_dot(adjugate_row, Jv) / det for adjugate_row in ([a00, a01, a02], [a01, a11, a12], [a02, a12, a22])]
    return [vk - (rows[0][k] * x[0] + rows[1][k] * x[1] + rows[2][k] * x[2]) for k, vk in enumerate(vector)]


def project_onto_nullspace(
    J: np.ndarray, v: np.ndarray, threshold: float = SINGULAR_THRESHOLD, max_damping: float = MAX_DAMPING
) -> np.ndarray:
    """N v for J (..., 3, n) and vectors v (..., n), without forming N: v - J^T (J J^T + lambda^2 I)^-1 J v.

    Returns:
        shape ``broadcast(J.shape[:-2], v.shape[:-1]) + (n,)``; each vector's result is the same in any batch.
    """
    rows, vector = checked_entries(J, v)
    return entries_to_array(projection_entries(rows, vector, threshold, max_damping))
