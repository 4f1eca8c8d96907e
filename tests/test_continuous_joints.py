"""Continuous joints (no range, q_min = -inf and q_max = +inf): an arm description takes them, L1 measures their
wrapped angle difference, joint-limit avoidance leaves them out; half-open or NaN limits are refused."""

from __future__ import annotations

import types

import mujoco
import numpy as np
import pytest
from finite_differences import central_difference
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from psrab.bias import JointLimitAvoidance, ReferencePose
from psrab.bias.arm import MjDataReadout
from psrab.robot.arm import ArmDescription, JointVelocity
from psrab.robot.limits import limited_joints, wrapped_difference

INF = np.inf
Q_MIN = np.array([-INF, -2.41, -INF, -2.66, -INF, -2.23, -INF])
Q_MAX = np.array([INF, 2.41, INF, 2.66, INF, 2.23, INF])
CONTINUOUS = np.array([True, False, True, False, True, False, True])
Q_REF = np.array([0.0, 0.26, 3.14, -2.27, 0.0, 0.96, 1.57])


def _arm(q_min=Q_MIN, q_max=Q_MAX, **changes) -> ArmDescription:
    options = {
        "name": "gen3",
        "arm_joints": tuple(f"joint{i}" for i in range(1, 8)),
        "tip": "tip",
        "control": JointVelocity(),
        "action_scale": 0.5,
        "action_slice": slice(0, 7),
        "q_min": q_min,
        "q_max": q_max,
        **changes,
    }
    return ArmDescription(**options)


ARM = _arm(upright_pose=Q_REF)
turns = arrays(np.int64, 7, elements=st.integers(-3, 3))
poses = arrays(np.float64, 7, elements=st.floats(-2.2, 2.2))


def test_the_limited_joints_are_those_with_finite_limits():
    assert np.array_equal(limited_joints(Q_MIN, Q_MAX), ~CONTINUOUS)
    np.testing.assert_allclose(
        wrapped_difference(np.array([3.0, -3.0, 7.0]), np.array([-3.0, 3.0, 0.0])),
        [6.0 - 2 * np.pi, 2 * np.pi - 6.0, 7.0 - 2 * np.pi],
    )


def test_an_arm_with_continuous_joints_takes_any_finite_pose_of_them():
    q = ARM.check_joint_positions([40.0, 0.0, -40.0, 0.0, 1e3, 0.0, -1e3])
    assert q[4] == 1e3
    with pytest.raises(ValueError, match=r"joint2 = 2\.5000 rad is outside its limits"):
        ARM.check_joint_positions([0.0, 2.5, 0.0, 0.0, 0.0, 0.0, 0.0])


@pytest.mark.parametrize(
    ("q_min", "q_max", "message"),
    [
        (np.where(CONTINUOUS, -INF, -1.0), np.where(CONTINUOUS, 2.0, 1.0), "joint 'joint1': limits .-inf, 2.0. rad"),
        (np.where(CONTINUOUS, np.nan, -1.0), np.ones(7), "q_min of arm 'gen3' must be 7 values"),
        (-np.ones(7), np.full(7, -INF), "q_max of arm 'gen3' must be 7 values"),
    ],
)
def test_half_open_and_nan_limits_are_refused(q_min, q_max, message):
    with pytest.raises(ValueError, match=message):
        _arm(q_min, q_max)


@settings(max_examples=60, deadline=None)
@given(poses, turns)
def test_l1_is_periodic_in_each_continuous_joint_and_unchanged_in_the_others(q, k):
    objective = ReferencePose(robot=ARM)
    shifted = q + 2 * np.pi * np.where(CONTINUOUS, k, 0)
    loss, gradient = objective(q)
    shifted_loss, shifted_gradient = objective(shifted)
    assert shifted_loss == pytest.approx(loss, abs=1e-9)
    np.testing.assert_allclose(shifted_gradient, gradient, atol=1e-9)
    error = np.where(CONTINUOUS, np.angle(np.exp(1j * (q - Q_REF))), q - Q_REF)  # the shortest angle, independently
    assert loss == pytest.approx(0.5 * np.sum(error**2))
    assert np.all(np.abs(gradient[CONTINUOUS]) <= np.pi + 1e-12)


@settings(max_examples=40, deadline=None)
@given(poses)
def test_the_wrapped_l1_gradient_matches_finite_differences(q):
    objective = ReferencePose(robot=ARM)
    if np.any(np.abs(np.abs(wrapped_difference(q, Q_REF)) - np.pi) < 1e-3):  # the wrap's seam, where L1 has a kink
        return
    numeric = central_difference(lambda x: objective(x)[0], q)
    np.testing.assert_allclose(objective(q)[1], numeric, atol=1e-6)


def test_l1_of_an_arm_with_finite_limits_is_the_plain_difference():
    arm = _arm(-np.full(7, 10.0), np.full(7, 10.0))
    q = Q_REF + np.array([5.0, -5.0, 4.0, 0.0, 0.0, 0.0, 0.0])
    loss, gradient = ReferencePose(Q_REF, robot=arm)(q)
    assert loss == 0.5 * np.sum((q - Q_REF) ** 2) and np.array_equal(gradient, q - Q_REF)


@settings(max_examples=40, deadline=None)
@given(poses, arrays(np.float64, 7, elements=st.floats(-50, 50)))
def test_joint_limit_avoidance_leaves_the_continuous_joints_out(q, continuous_positions):
    objective = JointLimitAvoidance(np.linspace(0.5, 2, 7), robot=ARM)
    moved = np.where(CONTINUOUS, continuous_positions, q)
    loss, gradient = objective(moved)
    assert np.all(gradient[CONTINUOUS] == 0) and loss == objective(q)[0]
    span = Q_MAX[~CONTINUOUS] - Q_MIN[~CONTINUOUS]
    expected = np.sum(np.linspace(0.5, 2, 7)[~CONTINUOUS] * (q[~CONTINUOUS] / span) ** 2) / 14
    assert loss == pytest.approx(expected)
    assert np.all(np.isfinite(gradient))


def test_joint_limit_avoidance_refuses_an_arm_without_limited_joints():
    with pytest.raises(ValueError, match="no joint of arm 'free' has limits"):
        JointLimitAvoidance(robot=_arm(np.full(7, -INF), np.full(7, INF), name="free"))


def _chain(last_joint: str) -> types.SimpleNamespace:
    """A real four-joint chain: two hinges without a range, a limited hinge, and ``last_joint`` (an MJCF joint)."""
    xml = f"""<mujoco><compiler autolimits="true" angle="radian"/><worldbody>
      <body name="b1"><joint name="j1" type="hinge" axis="0 0 1"/>
      <geom type="capsule" size="0.05" fromto="0 0 0 0 0 0.3"/>
      <body name="b2" pos="0 0 0.3"><joint name="j2" type="hinge" axis="0 1 0"/>
      <geom type="capsule" size="0.05" fromto="0 0 0 0.3 0 0"/>
      <body name="b3" pos="0.3 0 0"><joint name="j3" type="hinge" axis="0 1 0" range="-2 2"/>
      <geom type="capsule" size="0.04" fromto="0 0 0 0.3 0 0"/>
      <body name="b4" pos="0.3 0 0">{last_joint}<geom size="0.03"/><site name="tip"/></body></body></body></body>
    </worldbody></mujoco>"""
    model = mujoco.MjModel.from_xml_string(xml)
    return types.SimpleNamespace(model=model, data=mujoco.MjData(model))


def _chain_arm() -> ArmDescription:
    return ArmDescription(
        name="chain",
        arm_joints=("j1", "j2", "j3", "j4"),
        tip="tip",
        control=JointVelocity(),
        action_scale=1.0,
        action_slice=slice(0, 4),
    )


def test_a_hinge_without_a_range_in_the_model_is_a_continuous_joint():
    robot = MjDataReadout(_chain_arm(), _chain('<joint name="j4" type="hinge" axis="0 1 0" range="-1 1"/>')).robot
    np.testing.assert_array_equal(robot.q_min, [-INF, -INF, -2, -1])
    np.testing.assert_array_equal(robot.q_max, [INF, INF, 2, 1])


def test_a_slide_joint_without_a_range_is_refused_naming_it():
    with pytest.raises(ValueError, match=r"arm 'chain': slide joint 'j4' has no limits .* give its range in the model"):
        MjDataReadout(_chain_arm(), _chain('<joint name="j4" type="slide" axis="1 0 0"/>'))
