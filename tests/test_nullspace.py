"""The nullspace projector: J N = 0, N symmetric and idempotent, finite at singular poses; each Jacobian's
projection the same alone and in a batch. For the paper's 3-row J_v and for the 4- and 6-row task Jacobians
(position and yaw, the whole pose), with a row of another unit (a critic's gradient) stacked below."""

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
from psrab.bias.readout import TASK_SPACES, task_jacobian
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


def jacobian_of(q: np.ndarray, task_space: str) -> np.ndarray:
    """The task Jacobian (..., k, 7) of ``task_space`` at q (..., 7)."""
    _, linear, angular = KINEMATICS.tip_jacobians(q)
    return task_jacobian(linear, angular, task_space)


def check_projector(J: np.ndarray) -> None:
    k = J.shape[0]
    N = nullspace_projector(J)
    assert np.all(np.isfinite(N))
    np.testing.assert_allclose(N, N.T, atol=1e-12)
    eigenvalues = np.linalg.eigvalsh(N)
    assert eigenvalues.min() > -1e-9 and eigenvalues.max() < 1 + 1e-9
    assert np.linalg.norm(J @ N, 2) <= MAX_DAMPING / 2 + 1e-9
    v = np.random.default_rng(0).normal(size=7)
    assert np.linalg.norm(J @ project_onto_nullspace(J, v)) <= (MAX_DAMPING / 2 + 1e-9) * np.linalg.norm(v)
    if smallest_singular_value(J) >= np.sqrt(k) * SINGULAR_THRESHOLD:  # mu >= sigma_min^2 / k: undamped
        assert damping(J) == 0
        np.testing.assert_allclose(J @ N, 0, atol=1e-10)
        np.testing.assert_allclose(J @ project_onto_nullspace(J, v), 0, atol=1e-9)
        np.testing.assert_allclose(N @ N, N, atol=1e-10)
        np.testing.assert_allclose(damped_pinv(J), np.linalg.pinv(J), atol=1e-6)
        assert np.isclose(np.trace(N), 7 - k)  # 7 joints - k task directions


@settings(max_examples=150, deadline=None)
@given(joint_positions, st.sampled_from(TASK_SPACES))
def test_projector_properties_over_the_joint_range(q, task_space):
    check_projector(jacobian_of(q, task_space))


@settings(max_examples=80, deadline=None)
@given(singular_poses, st.sampled_from(TASK_SPACES))
def test_projector_properties_at_straight_arm_poses(q, task_space):
    check_projector(jacobian_of(q, task_space))


@settings(max_examples=80, deadline=None)
@given(joint_positions, st.sampled_from(["position", "position-yaw"]), st.integers(0, 2**32 - 1))
def test_projector_properties_with_a_row_of_another_unit_stacked_below(q, task_space, seed):
    """A critic's gradient over the joints as one more row (unit length, as the bias wrapper stacks it)."""
    row = np.random.default_rng(seed).normal(size=(1, 7))
    check_projector(np.concatenate([jacobian_of(q, task_space), row / np.linalg.norm(row)]))


THREE_ROW_PROJECTIONS = [
    "-0x1.877600e076965p-2 -0x1.6e4bcb211186ep-1 0x1.80d276ff8c316p-1 0x1.d10878566f200p-7 -0x1.6bfd10d73b3f5p-1 "
    "-0x1.c5927449f97e6p-2 -0x1.aec318da651d0p-3",
    "-0x1.4d8225c55ac1ap+0 -0x1.d11515ab3a580p-3 0x1.74e1d91e77921p-3 -0x1.8cfe861d6d643p+0 -0x1.41acaa881754bp+0 "
    "-0x1.c1aad8105128ep+0 0x1.bd343c62aee85p-2",
]
"""The paper's 3-row projections of the Jacobians below, as computed before the 4- and 6-row task spaces existed."""


def test_the_three_row_projection_is_unchanged_bit_for_bit():
    """The paper's J_v keeps its closed-form 3 x 3 solve, so published runs stay reproducible: an undamped and a
    damped projection give the bits they gave before other task spaces were added."""
    rng = np.random.default_rng(23)
    J, v = rng.normal(0, 0.3, (2, 3, 7)), rng.normal(size=(2, 7))
    J[1, 2] = J[1, 0] + 1e-3 * rng.normal(size=7)
    assert damping(J)[0] == 0 and damping(J)[1] > 0
    expected = np.array([[float.fromhex(x) for x in row.split()] for row in THREE_ROW_PROJECTIONS])
    assert np.array_equal(project_onto_nullspace(J, v), expected)
    assert np.array_equal(project_onto_nullspace(J[1], v[1]), expected[1])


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


@pytest.mark.parametrize("task_space", ["position-yaw", "pose"])
def test_exactly_singular_task_jacobian_stays_finite_within_the_damping_bound(task_space):
    J = jacobian_of(np.array([0.3, 0.2, -0.4, -1.5, 0.5, 1.2, 0.1]), task_space)
    J[-1] = J[0]  # rank k - 1: exactly singular
    N = nullspace_projector(J)
    assert np.all(np.isfinite(N)) and damping(J) == MAX_DAMPING**2
    np.testing.assert_allclose(N, N.T, atol=1e-12)
    assert np.linalg.norm(J @ N, 2) <= MAX_DAMPING / 2 + 1e-9
    kernel = np.linalg.svd(J)[2][len(J) - 1 :]
    np.testing.assert_allclose(N @ kernel.T, kernel.T, atol=1e-10)


def test_batched_projector_equals_one_at_a_time():
    q = np.random.default_rng(0).uniform(Q_MIN, Q_MAX, (5, 3, 7))
    J = KINEMATICS.tip_jacobian(q)[1]
    N = nullspace_projector(J)
    assert N.shape == (5, 3, 7, 7)
    np.testing.assert_allclose(N[2, 1], nullspace_projector(J[2, 1]), atol=1e-14)


@pytest.mark.parametrize("rows", [3, 4, 5, 6])
def test_projection_is_bit_identical_alone_and_in_any_batch(rows):
    """One Jacobian runs on Python floats, a batch on arrays: the same IEEE operations, the same bits."""
    rng = np.random.default_rng(1)
    q = rng.uniform(Q_MIN, Q_MAX, (64, 7))
    J, v = (
        jacobian_of(q, {3: "position", 4: "position-yaw", 5: "position-yaw", 6: "pose"}[rows]),
        rng.normal(size=(64, 7)),
    )
    if rows == 5:  # a critic's row below position and yaw
        J = np.concatenate([J, rng.normal(size=(64, 1, 7))], axis=1)
    J[:8, 2] = J[:8, 0] + 1e-3 * rng.normal(size=(8, 7))  # nearly rank deficient: damped
    batch = project_onto_nullspace(J, v)
    assert np.count_nonzero(damping(J)) >= 8
    alone = np.array([project_onto_nullspace(J[i], v[i]) for i in range(64)])
    assert np.array_equal(alone, batch)
    assert np.array_equal(project_onto_nullspace(J[10:13], v[10:13]), batch[10:13])
    np.testing.assert_allclose(batch, np.einsum("bij,bj->bi", nullspace_projector(J), v), atol=1e-12)


@settings(max_examples=100, deadline=None)
@given(joint_positions, st.sampled_from(TASK_SPACES))
def test_damping_follows_the_smallest_singular_value(q, task_space):
    """lambda^2 = clip(1 - mu / threshold^2, 0, 1) max_damping^2 with sigma_min^2 / k <= mu <= sigma_min^2."""
    J = jacobian_of(q, task_space)
    sigma_squared = np.linalg.svd(J, compute_uv=False) ** 2
    mu = 1.0 / np.sum(1.0 / sigma_squared)
    assert sigma_squared[-1] / len(J) <= mu * (1 + 1e-9) and mu <= sigma_squared[-1] * (1 + 1e-9)
    expected = np.clip(1.0 - mu / SINGULAR_THRESHOLD**2, 0.0, 1.0) * MAX_DAMPING**2
    np.testing.assert_allclose(damping(J), expected, rtol=1e-9, atol=1e-18)


def test_a_jacobian_of_the_wrong_shape_is_refused():
    with pytest.raises(
        ValueError, match=r"\(\.\.\., k, n\) with 1 <= k < n rows \(a nullspace left\), got shape \(7, 7\)"
    ):
        project_onto_nullspace(np.ones((7, 7)), np.ones(7))
    with pytest.raises(ValueError, match=r"got shape \(7,\)"):
        project_onto_nullspace(np.ones(7), np.ones(7))


def test_nan_jacobian_is_refused():
    with pytest.raises(ValueError, match="NaN or inf"):
        nullspace_projector(np.full((3, 7), np.nan))
