"""robosuite's other arms: the Kinova3 (continuous joints, no ranges) biased without limits given, the Sawyer (its first
joint against a standing self-contact) biased without that joint by the delivery check from the first step, two-arm
robots refused naming the supported ones, and an arm description that does not fit refused naming what to pass. Run in
a venv with the ``[robosuite]`` extra (.ci/run)."""

from __future__ import annotations

import dataclasses
import re

import numpy as np
import pytest

suite = pytest.importorskip("robosuite", reason="robosuite is tested in its own venv: pip install -e '.[robosuite]'")

import psrab  # noqa: E402
from psrab.bias.arm import MjDataReadout  # noqa: E402
from psrab.integrations import describe  # noqa: E402
from psrab.integrations.robosuite import SINGLE_ARM_ROBOTS  # noqa: E402
from tests.integrations.robosuite_envs import robosuite_env  # noqa: E402
from tests.integrations.zero_action_check import zero_action_check  # noqa: E402

KINOVA3_RESET = np.array([0.0, 0.65, 0.0, 1.89, 0.0, 0.6, -np.pi / 2])
"""robosuite's Kinova3 ``init_qpos`` (the reset pose without initialization noise)."""
CONTINUOUS = np.array([True, False, True, False, True, False, True])
"""The Kinova3's joints 1, 3, 5 and 7 turn without end: the MJCF gives them no range."""
OFFSET = np.array([0.3, -0.3, 0.3, 0.3, 0.3, -0.3, 0.3])
"""Each test's reference pose: the reset pose plus this (rad)."""
Q_REF = KINOVA3_RESET + OFFSET


def _kinova3():
    return robosuite_env("Kinova3")


def test_the_kinova3s_continuous_joints_have_no_limits_and_its_others_the_models():
    env = _kinova3()
    readout = MjDataReadout(describe(env), env.unwrapped)
    robot = readout.robot
    assert np.all(np.isneginf(robot.q_min[CONTINUOUS])) and np.all(np.isposinf(robot.q_max[CONTINUOUS]))
    ids = readout.kinematics.joint_ids
    np.testing.assert_array_equal(robot.q_max[~CONTINUOUS], readout.model.jnt_range[ids, 1][~CONTINUOUS])


def test_kinova3_zero_action_with_the_bias_keeps_the_tip_and_lowers_l1():
    check = zero_action_check(_kinova3, describe(_kinova3()), Q_REF)
    assert check.tip_offset < 0.002
    assert check.l1_drop >= 0.2
    assert check.unprojected_tip_offset >= 0.05


def _sawyer():
    return robosuite_env("Sawyer")


@pytest.mark.parametrize("delivery_check", [True, False], ids=["checked", "unchecked"])
def test_sawyer_zero_action_keeps_the_tip_only_with_the_delivery_check(delivery_check):
    # the Sawyer's link0 rests against its base: joint 0 delivers 0.3% of the velocity commanded (JOINT_VELOCITY)
    arm = describe(_sawyer())
    env = _sawyer()
    q_ref = MjDataReadout(arm, env.unwrapped).q() + OFFSET
    env.close()
    check = zero_action_check(_sawyer, arm, q_ref, delivery_check=delivery_check)
    print(f"Sawyer, delivery check {delivery_check}: {check}")
    if delivery_check:
        assert check.tip_offset < 0.002
        assert check.l1_drop >= 0.2
    else:
        assert check.tip_offset > 0.02  # the bias counts on joint 0 moving: the tip moves 3.4 cm
    assert check.unprojected_tip_offset >= 0.05


@pytest.mark.parametrize(("robot", "pinned"), [("Sawyer", [True] + [False] * 6), ("Panda", [False] * 7)])
def test_a_joint_a_standing_self_contact_pins_gets_no_bias_from_the_first_step(robot, pinned):
    # the Sawyer's link0 sits in its base's collision cylinder; the Panda touches nothing of itself
    env = robosuite_env(robot)
    arm = describe(env)
    env = psrab.wrap(env, reference_pose=MjDataReadout(arm, env.unwrapped).q() + OFFSET, arm=arm)
    env.reset(seed=0)
    np.testing.assert_array_equal(env.bias.stuck, pinned)  # known before any command
    for _ in range(5):
        _, _, _, _, info = env.step(np.zeros(env.action_space.shape))
        bias = info["bias"][arm.action_slice]
        np.testing.assert_array_equal(info["stuck_joints"], pinned)
        assert np.all(bias[pinned] == 0) and np.abs(bias).max() > 0.1


def test_kinova3_l1_turns_a_continuous_joint_the_short_way_round():  # q_ref and q_ref + 2 pi: the same bias
    turned = Q_REF + 2 * np.pi * np.array([1, 0, -1, 0, 2, 0, 1])
    biases = []
    for q_ref in (Q_REF, turned):
        env = psrab.wrap(_kinova3(), reference_pose=q_ref)
        env.reset(seed=0)
        infos = [env.step(np.zeros(8))[4] for _ in range(5)]
        biases.append(np.array([info["bias"] for info in infos]))
        assert infos[-1]["l1"] == pytest.approx(
            0.5 * np.sum(np.angle(np.exp(1j * (env.bias.readout.q() - q_ref))) ** 2)
        )
    np.testing.assert_allclose(biases[1], biases[0], atol=1e-6)  # the turns round off at 1e-15 rad; the sim amplifies


def test_joint_limit_avoidance_on_the_kinova3_pushes_only_its_limited_joints():
    env = psrab.wrap(_kinova3(), "joint-limits")
    env.reset(seed=0)
    _, gradient = env.bias.readout.loss(env.bias.objective)
    assert np.all(gradient[CONTINUOUS] == 0) and np.all(gradient[~CONTINUOUS] != 0)


@pytest.mark.parametrize(("robot", "arms"), [("Baxter", "right, left"), ("GR1ArmsOnly", "right, left")])
def test_a_two_arm_robot_is_refused_naming_the_single_arm_robots(robot, arms):
    env = robosuite_env(robot, "TwoArmLift")
    message = f"robosuite robot {robot!r} has 2 arms ({arms}); psrab.wrap biases one arm: a single-arm robot, one of"
    with pytest.raises(ValueError, match=re.escape(f"{message} {', '.join(SINGLE_ARM_ROBOTS)} (")):
        psrab.wrap(env)


def test_two_robots_in_one_env_are_refused():
    with pytest.raises(ValueError, match=r"the env has 2 robots \(Panda, Panda\); psrab.wrap biases one"):
        psrab.wrap(robosuite_env(["Panda", "Panda"], "TwoArmLift"))


@pytest.mark.parametrize("robot", SINGLE_ARM_ROBOTS)
def test_every_single_arm_robot_is_described_and_stepped(robot):
    env = robosuite_env(robot)
    arm = describe(env)
    env = psrab.wrap(env, reference_pose=MjDataReadout(arm, env.unwrapped).q())
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.zeros(env.action_space.shape))
    assert np.isfinite(info["l1"]) and np.all(np.isfinite(info["bias"]))


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"action_scale": np.ones(6)}, r"action_scale must be a scalar or 7 values \(one per arm joint\), got shape"),
        ({"action_scale": "fast"}, "action_scale of arm 'robosuite-Panda' must be numbers, got 'fast'"),
        ({"action_slice": slice(2, 9)}, "action_slice must select 7 consecutive entries .* of the env's 8-entry"),
        ({"gripper_slice": slice(5, 8)}, "gripper_slice must select entries of the env's 8-entry action outside"),
        ({"gripper_slice": slice(8, 10)}, "gripper_slice must select entries of the env's 8-entry action outside"),
    ],
)
def test_an_arm_that_does_not_fit_the_env_is_refused_naming_what_to_pass(change, message):
    env = robosuite_env("Panda")
    with pytest.raises(ValueError, match=message):
        psrab.wrap(env, arm=dataclasses.replace(describe(env), **change))


def test_an_arm_with_more_joints_than_its_action_entries_is_refused():
    env = robosuite_env("Panda")
    arm = describe(env)
    joints = (*arm.arm_joints, "gripper0_right_finger_joint1")
    with pytest.raises(ValueError, match="action_slice must select 8 consecutive entries"):
        dataclasses.replace(arm, arm_joints=joints, action_scale=0.5)
