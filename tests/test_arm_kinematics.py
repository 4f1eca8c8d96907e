"""ArmKinematics's two ways in, one computation: a batch of arm configurations (the other joints at qpos0, psrab's
simulator) and one whole state (someone else's env, every joint where it is)."""

from __future__ import annotations

import numpy as np
import pytest

from psrab.robot import PANDA
from psrab.robot.arm import ArmDescription
from psrab.robot.kinematics import ArmKinematics

MODEL = PANDA.load_model()
Q = np.array([-2.08, 0.6, 1.24, -2.57, -0.61, 3.41, 0.36])
"""A pose where the open fingers change J_v's last bits (they shift the arm's centre of mass, to which MuJoCo's
Jacobians are referred; about one pose in ten)."""


def _state(fingers: float) -> np.ndarray:
    """The model's qpos0 with the arm at Q and both fingers at ``fingers`` m."""
    qpos = MODEL.qpos0.copy()
    qpos[:7] = Q
    qpos[7:9] = fingers
    return qpos


def test_a_whole_state_with_the_others_at_qpos0_is_the_arm_configuration_bit_for_bit():
    kinematics = ArmKinematics(MODEL, PANDA)
    for whole, arm in zip(kinematics.state_jacobians(_state(0.0)), kinematics.tip_jacobians(Q), strict=True):
        np.testing.assert_array_equal(whole, arm)
    described = ArmKinematics(MODEL, ArmDescription.of_robot(PANDA))  # the same arm, described as a foreign one
    for a, b in zip(described.state_jacobians(_state(0.0)), kinematics.state_jacobians(_state(0.0)), strict=True):
        np.testing.assert_array_equal(a, b)


def test_a_whole_states_fingers_are_forgotten_by_the_next_arm_configuration():
    kinematics, fresh = ArmKinematics(MODEL, PANDA), ArmKinematics(MODEL, PANDA)
    _, linear, _ = kinematics.state_jacobians(_state(0.04))
    # the open fingers move the arm's centre of mass, not its tip: the same J_v up to rounding, not bit for bit
    np.testing.assert_allclose(linear, fresh.tip_jacobian(Q)[1], rtol=0, atol=1e-15)
    assert not np.array_equal(linear, fresh.tip_jacobian(Q)[1])
    for after, alone in zip(kinematics.tip_jacobians(Q), fresh.tip_jacobians(Q), strict=True):
        np.testing.assert_array_equal(after, alone)
    np.testing.assert_array_equal(kinematics.mass_matrix(_state(0.04)), fresh.mass_matrix(_state(0.04)))


def test_a_whole_state_of_the_wrong_size_is_refused():
    kinematics = ArmKinematics(MODEL, PANDA)
    with pytest.raises(ValueError, match=r"qpos must have shape \(9,\) \(the model's nq\), got shape \(7,\)"):
        kinematics.state_jacobians(Q)
    with pytest.raises(ValueError, match=r"joint positions must have shape \(\.\.\., 7\), got shape \(9,\)"):
        kinematics.tip_jacobians(_state(0.0))
