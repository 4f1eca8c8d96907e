"""The Fig. 3 number: whether the hand ends a reach episode flipped (fingertips pointing upwards)."""

from __future__ import annotations

import numpy as np
import pytest
from hand_rotations import HAND_DOWN, rotation_about_x

from psrab.report.hand_flip import FLIPPED_ANGLE, down_angle, final_down_angles
from psrab.run.config import preset, replace
from psrab.run.evaluate import episode_env
from psrab.run.policy import Policy


def test_down_angle_by_hand():
    down = HAND_DOWN
    assert down_angle(down) == pytest.approx(0.0)
    assert down_angle(rotation_about_x(30) @ down) == pytest.approx(30.0)
    assert down_angle(rotation_about_x(-120) @ down) == pytest.approx(120.0)  # fingertips above the horizontal
    assert down_angle(np.eye(3)) == pytest.approx(180.0)  # straight up
    np.testing.assert_allclose(down_angle(np.stack([down, np.eye(3)])), [0.0, 180.0], atol=1e-6)
    assert 0 < FLIPPED_ANGLE < 180


def test_a_policy_that_holds_still_ends_where_the_episode_started():
    """All-zero joint velocities: the hand stays in the start pose, whose angle the simulator gives directly."""
    config = replace(preset("quick", "es", "reach"), nthread=0)
    sizes = (27, 4, 8)
    policy = Policy(np.zeros(27 * 4 + 4 + 4 * 8 + 8, np.float32), sizes, "tanh")
    angles = final_down_angles(config, policy, 3)
    env = episode_env(config)
    env.reset(seed=0)
    start = down_angle(env.unwrapped.sim.tip_rotation(0))
    assert angles.shape == (3,)
    np.testing.assert_allclose(angles, start, atol=1.0)  # the servo sags a little under gravity
    assert 10 < start < 20  # the Panda's start pose: 14 deg
