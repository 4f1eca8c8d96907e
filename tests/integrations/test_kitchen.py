"""The bias on Gymnasium-Robotics' FrankaKitchen-v1 (position servos integrating a velocity): run in a venv with the
``[kitchen]`` extra (.ci/run)."""

from __future__ import annotations

import numpy as np
import pytest

gym_robotics = pytest.importorskip(
    "gymnasium_robotics", reason="Franka Kitchen is tested in its own venv: pip install -e '.[kitchen]'"
)

import gymnasium as gym  # noqa: E402

from psrab.bias.arm import MjDataReadout  # noqa: E402
from psrab.integrations import describe  # noqa: E402
from psrab.integrations.kitchen import CONTROL_PERIOD, DELIVERED_FRACTION, KITCHEN_PANDA  # noqa: E402
from psrab.integrations.measure import delivered_fraction  # noqa: E402
from tests.integrations.link_positions import link_positions  # noqa: E402
from tests.integrations.zero_action_check import zero_action_check  # noqa: E402

gym.register_envs(gym_robotics)
KITCHEN_TIP_OFFSET = {True: 0.02, False: 0.12}
"""Bound (m) on the tip offset after 40 zero-action steps with the bias, with the wrapper's delivery check and without
(measured 1.3 cm and 9.9 cm: joint 2 rests on its limit at the reset and its servo cannot lift it; see
psrab.integrations.kitchen). The check leaves joint 2 out, so L1 falls less (15% against 26%)."""
KITCHEN_L1_DROP = {True: 0.1, False: 0.2}


def _kitchen() -> gym.Env:
    return gym.make("FrankaKitchen-v1")


def test_kitchen_is_recognised():
    assert describe(_kitchen()) is KITCHEN_PANDA


def test_the_delivered_fractions_are_those_measured_on_the_env():
    measured = delivered_fraction(_kitchen, KITCHEN_PANDA, CONTROL_PERIOD)
    free = [0, 2, 3, 4, 5, 6]  # joint 2 rests on its limit at the reset
    assert np.allclose(measured[free], np.asarray(DELIVERED_FRACTION)[free], atol=0.02)
    assert measured[1] < 0.05


@pytest.mark.parametrize("delivery_check", [True, False], ids=["checked", "unchecked"])
def test_zero_action_with_the_bias_against_the_servos_bound(delivery_check):
    env = _kitchen()
    env.reset(seed=0)
    q_ref = MjDataReadout(KITCHEN_PANDA, env.unwrapped).q() + np.array([0.3, 0.3, -0.3, 0.3, -0.3, 0.3, -0.3])
    check = zero_action_check(_kitchen, KITCHEN_PANDA, q_ref, delivery_check=delivery_check)
    print(f"Kitchen, delivery check {delivery_check}: {check}")
    assert check.tip_offset < KITCHEN_TIP_OFFSET[delivery_check]
    assert check.l1_drop >= KITCHEN_L1_DROP[delivery_check]
    assert check.unprojected_tip_offset >= 3 * check.tip_offset


def test_the_default_reference_is_the_frankas_upright_pose_in_kitchens_joint_conventions():
    from psrab.robot.panda import PANDA

    links = [f"link{i}" for i in range(2, 8)]
    upright = link_positions(PANDA.load_model(), PANDA.arm_joints, PANDA.upright_pose, "link0", links)
    kitchen_links = [f"panda0_{link}" for link in links]
    model = _kitchen().unwrapped.model
    in_kitchen = link_positions(
        model, KITCHEN_PANDA.arm_joints, KITCHEN_PANDA.upright_pose, "panda0_link0", kitchen_links
    )
    np.testing.assert_allclose(in_kitchen, upright, atol=1e-3)  # every link where the Panda's upright pose puts it
