"""The Fig. 5 number: from which side the hand approaches the cube at the grasp."""

from __future__ import annotations

import numpy as np
import pytest
from hand_rotations import HAND_DOWN, rotation_about_x

from psrab.report.grasp import approach_tilt, grasp_tilts
from psrab.run.config import preset, replace
from psrab.run.policy import Policy


def test_approach_tilt_by_hand():
    down = HAND_DOWN
    assert approach_tilt(down) == pytest.approx(0.0)
    # Turning the hand by 30 deg about x swings its approach axis from -z towards +y: it comes from the right.
    tilted = rotation_about_x(30) @ down
    np.testing.assert_allclose(tilted[:, 2], [0, 0.5, -np.sqrt(3) / 2], atol=1e-12)
    assert approach_tilt(tilted) == pytest.approx(30.0)
    assert approach_tilt(rotation_about_x(-45) @ down) == pytest.approx(-45.0)
    np.testing.assert_allclose(approach_tilt(np.stack([down, tilted])), [0.0, 30.0], atol=1e-9)


def test_grasp_tilts_of_a_policy_that_never_grasps_are_nan():
    config = replace(preset("quick", "td3", "pick-and-lift"), nthread=0)
    sizes = (35, 8, 8)
    policy = Policy(np.zeros(35 * 8 + 8 + 8 * 8 + 8), sizes, "relu")  # all-zero actions: gripper never closes
    tilts = grasp_tilts(config, policy, 3)
    assert tilts.shape == (3,) and np.isnan(tilts).all()
    with pytest.raises(ValueError, match="grasp tilts need the pick-and-lift task, not 'reach'"):
        grasp_tilts(preset("quick", "td3", "reach"), policy, 1)
