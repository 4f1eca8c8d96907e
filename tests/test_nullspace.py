"""The nullspace projector: J N = 0, N symmetric and idempotent, finite at singular poses; each Jacobian's
projection the same alone and in a batch."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from psrab.bias.nullspace import (
    MAX_DAMPING,
    SINGULAR_THRESHOLD,
    damped_pinv,
    damping,
    nullspace_projector,
    project_onto_nullspace,
)
from psrab.robot import PANDA
from psrab.robot.kinematics import ArmKinematics

Q_MIN, Q_MAX = PANDA.q_min, PANDA.q_max
KINEMATICS = ArmKinematics(PANDA.load_model(), PANDA)
joint_positions = arrays(np.float64, 7, elements=st.floats(0, 1)).map(lambda u: Q_MIN + u * (Q_MAX - Q_MIN))
# Straight-arm poses: joint 4 at its limit closest to stretched, the wrist folded straight too.
singular_poses = st.tuples(st.floats(-2.8, 2.8), st.floats(-1.7, 1.7), st.floats(-2.8, 2.8), st.floats(-2.8, 2.8)).map(
    lambda v: np.array([v[0], v[1], v[2], -0.0698, v[3], 0.0, 0.0])
)


def smallest_singular_value(J: np.ndarray) -> float:
    return float(np.linalg.svd(J, compute_uv=False)[-1])


def check_projector(J: np.ndarray) -> None:
    N = nullspace_projector(J)
    assert np.all(np.isfinite(N))
    np.testing.assert_allclose(N, N.T, atol=1e-12)
    eigenvalues = np.linalg.eigvalsh(N)
    assert eigenvalues.min() > -1e-9 and eigenvalues.max() < 1 + 1e-9
    assert np.linalg.norm(J @ N, 2) <= MAX_DAMPING / 2 + 1e-9
    if smallest_singular_value(J) >= np.sqrt(3) * SINGULAR_THRESHOLD:  # mu >= sigma_min^2 / 3: undamped
        assert damping(J) == 0
        np.testing.assert_allclose(J @ N, 0, atol=1e-10)
        np.testing.assert_allclose(N @ N, N, atol=1e-10)
        np.testing.assert_allclose(damped_pinv(J), np.linalg.pinv(J), atol=1e-6)
        assert np.isclose(np.trace(N), 4)  # 7 joints - 3 tip directions


@settings(max_examples=150, deadline=None)
@given(joint_positions)
def test_projector_properties_over_the_joint_range(q):
    check_projector(KINEMATICS.tip_jacobian(q)[1])


@settings(max_examples=80, deadline=None)
@given(singular_poses)
def test_projector_properties_at_straight_arm_poses(q):
    check_projector(KINEMATICS.tip_jacobian(q)[1])


def test_exactly_singular_jacobian_stays_finite_and_projects():
    J = KINEMATICS.tip_jacobian(np.array([0.3, 0.2, -0.4, -1.5, 0.5, 1.2, 0.1]))[1]
    J[2] = J[0]  # rank 2: exactly singular
    N = nullspace_projector(J)
    assert np.all(np.isfinite(N))
    np.testing.assert_allclose(N, N.T, atol=1e-12)
    # The direction the tip cannot move along anyway stays in the nullspace; ker J is kept exactly.
    kernel = np.linalg.svd(J)[2][3:]
    np.testing.assert_allclose(N @ kernel.T, kernel.T, atol=1e-10)
    np.testing.assert_allclose(J @ N, 0, atol=MAX_DAMPING)


def test_batched_projector_equals_one_at_a_time():
    q = np.random.default_rng(0).uniform(Q_MIN, Q_MAX, (5, 3, 7))
    J = KINEMATICS.tip_jacobian(q)[1]
    N = nullspace_projector(J)
    assert N.shape == (5, 3, 7, 7)
    np.testing.assert_allclose(N[2, 1], nullspace_projector(J[2, 1]), atol=1e-14)


def test_projection_is_bit_identical_alone_and_in_any_batch():
    """One Jacobian runs on Python floats, a batch on arrays: the same IEEE operations, the same bits."""
    rng = np.random.default_rng(1)
    J, v = KINEMATICS.tip_jacobian(rng.uniform(Q_MIN, Q_MAX, (64, 7)))[1], rng.normal(size=(64, 7))
    J[:8, 2] = J[:8, 0] + 1e-3 * rng.normal(size=(8, 7))  # nearly rank 2: damped
    batch = project_onto_nullspace(J, v)
    assert np.count_nonzero(damping(J)) >= 8
    alone = np.array([project_onto_nullspace(J[i], v[i]) for i in range(64)])
    assert np.array_equal(alone, batch)
    assert np.array_equal(project_onto_nullspace(J[10:13], v[10:13]), batch[10:13])
    np.testing.assert_allclose(batch, np.einsum("bij,bj->bi", nullspace_projector(J), v), atol=1e-12)


@settings(max_examples=100, deadline=None)
@given(joint_positions)
def test_damping_follows_the_smallest_singular_value(q):
    """lambda^2 = clip(1 - mu / threshold^2, 0, 1) max_damping^2 with sigma_min^2 / 3 <= mu <= sigma_min^2."""
    J = KINEMATICS.tip_jacobian(q)[1]
    sigma_squared = np.linalg.svd(J, compute_uv=False) ** 2
    mu = 1.0 / np.sum(1.0 / sigma_squared)
    assert sigma_squared[-1] / 3 <= mu * (1 + 1e-9) and mu <= sigma_squared[-1] * (1 + 1e-9)
    expected = np.clip(1.0 - mu / SINGULAR_THRESHOLD**2, 0.0, 1.0) * MAX_DAMPING**2
    np.testing.assert_allclose(damping(J), expected, rtol=1e-9, atol=1e-18)


def test_a_jacobian_of_the_wrong_shape_is_refused():
    with pytest.raises(ValueError, match=r"\(\.\.\., 3, n\), got shape \(6, 7\)"):
        project_onto_nullspace(np.ones((6, 7)), np.ones(7))


def test_nan_jacobian_is_refused():
    with pytest.raises(ValueError, match="NaN or inf"):
        nullspace_projector(np.full((3, 7), np.nan))
