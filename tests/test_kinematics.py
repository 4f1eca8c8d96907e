"""Tip kinematics: our batched FK against MuJoCo's site, the DH table, and finite differences."""

from __future__ import annotations

import mujoco
import numpy as np
from finite_differences import central_difference
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from psrab.robot import PANDA
from psrab.robot.kinematics import ArmKinematics

Q_MIN, Q_MAX = PANDA.q_min, PANDA.q_max
joint_positions = arrays(np.float64, 7, elements=st.floats(0, 1)).map(lambda u: Q_MIN + u * (Q_MAX - Q_MIN))

MODEL = PANDA.load_model()
KINEMATICS = ArmKinematics(MODEL, PANDA)
DATA = mujoco.MjData(MODEL)
TIP = MODEL.site("tip").id


def simulator_tip(q: np.ndarray) -> np.ndarray:
    DATA.qpos[:7] = q
    mujoco.mj_kinematics(MODEL, DATA)
    return DATA.site_xpos[TIP].copy()


def dh_flange(q: np.ndarray) -> np.ndarray:
    """Flange position from the modified-DH table of docs/robots/panda.md, written out independently of the model."""
    table = [(0, 0.333, 0), (0, 0, -np.pi / 2), (0, 0.316, np.pi / 2), (0.0825, 0, np.pi / 2)]
    table += [(-0.0825, 0.384, -np.pi / 2), (0, 0, np.pi / 2), (0.088, 0, np.pi / 2), (0, 0.107, 0)]
    transform = np.eye(4)
    for (a, d, alpha), theta in zip(table, [*q, 0.0], strict=True):
        ca, sa, ct, stheta = np.cos(alpha), np.sin(alpha), np.cos(theta), np.sin(theta)
        link = np.array(
            [
                [ct, -stheta, 0, a],
                [stheta * ca, ct * ca, -sa, -d * sa],
                [stheta * sa, ct * sa, ca, d * ca],
                [0, 0, 0, 1],
            ]
        )
        transform = transform @ link
    return transform


@settings(max_examples=60, deadline=None)
@given(joint_positions)
def test_model_follows_the_dh_table_and_tip_offset(q):
    flange = dh_flange(q)
    DATA.qpos[:7] = q
    mujoco.mj_kinematics(MODEL, DATA)
    np.testing.assert_allclose(DATA.body("hand").xpos, flange[:3, 3], atol=1e-12)
    np.testing.assert_allclose(simulator_tip(q), flange[:3, 3] + 0.1034 * flange[:3, 2], atol=1e-12)


@settings(max_examples=60, deadline=None)
@given(joint_positions)
def test_tip_position_matches_the_simulator_site(q):
    np.testing.assert_allclose(KINEMATICS.tip_position(q), simulator_tip(q), atol=1e-12)


@settings(max_examples=60, deadline=None)
@given(joint_positions)
def test_tip_jacobian_matches_central_differences_of_the_simulator(q):
    tip, jacobian = KINEMATICS.tip_jacobian(q)
    np.testing.assert_allclose(tip, simulator_tip(q), atol=1e-12)
    np.testing.assert_allclose(jacobian, central_difference(simulator_tip, q), atol=1e-8)


def test_batched_calls_equal_one_at_a_time():
    q = np.random.default_rng(0).uniform(Q_MIN, Q_MAX, (4, 5, 7))
    tip, jacobian = KINEMATICS.tip_jacobian(q)
    assert tip.shape == (4, 5, 3) and jacobian.shape == (4, 5, 3, 7)
    for index in [(0, 0), (1, 3), (3, 4)]:
        tip_one, jacobian_one = KINEMATICS.tip_jacobian(q[index])
        np.testing.assert_array_equal(tip[index], tip_one)
        np.testing.assert_array_equal(jacobian[index], jacobian_one)
    np.testing.assert_array_equal(KINEMATICS.tip_position(q), tip)


def simulator_tip_rotation(q: np.ndarray) -> np.ndarray:
    DATA.qpos[:7] = q
    mujoco.mj_kinematics(MODEL, DATA)
    return DATA.site_xmat[TIP].reshape(3, 3).copy()


def angular_velocity_by_central_differences(q: np.ndarray, h: float = 1e-6) -> np.ndarray:
    """(3, n): column i is the world-frame angular velocity of the tip site per rad/s of joint i, the axial vector of
    dR/dq_i R^T with dR/dq_i by central differences of the simulator's site orientation R."""
    rotation = simulator_tip_rotation(q)
    columns = []
    for i in range(len(q)):
        step = np.zeros_like(q)
        step[i] = h
        skew = (simulator_tip_rotation(q + step) - simulator_tip_rotation(q - step)) / (2 * h) @ rotation.T
        columns.append([skew[2, 1], skew[0, 2], skew[1, 0]])
    return np.array(columns).T


@settings(max_examples=60, deadline=None)
@given(joint_positions)
def test_rotational_jacobian_matches_central_differences_of_the_simulator_site_orientation(q):
    tip, linear, angular = KINEMATICS.tip_jacobians(q)
    np.testing.assert_array_equal(tip, KINEMATICS.tip_jacobian(q)[0])
    np.testing.assert_array_equal(linear, KINEMATICS.tip_jacobian(q)[1])
    np.testing.assert_allclose(angular, angular_velocity_by_central_differences(q), atol=1e-8)
    # Each column is the world-frame axis of a hinge (unit length): the first is the base joint's, world z.
    np.testing.assert_allclose(np.linalg.norm(angular, axis=0), 1.0, atol=1e-12)
    np.testing.assert_allclose(angular[:, 0], [0.0, 0.0, 1.0], atol=1e-12)


def test_batched_rotational_jacobians_equal_one_at_a_time():
    q = np.random.default_rng(1).uniform(Q_MIN, Q_MAX, (3, 4, 7))
    tip, linear, angular = KINEMATICS.tip_jacobians(q)
    assert angular.shape == (3, 4, 3, 7)
    for index in [(0, 0), (2, 3)]:
        for batched, alone in zip((tip, linear, angular), KINEMATICS.tip_jacobians(q[index]), strict=True):
            np.testing.assert_array_equal(batched[index], alone)
