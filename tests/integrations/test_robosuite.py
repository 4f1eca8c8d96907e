"""The bias on robosuite's Lift (Panda, JOINT_VELOCITY): run in a venv with the ``[robosuite]`` extra (.ci/run)."""

from __future__ import annotations

import numpy as np
import pytest

suite = pytest.importorskip("robosuite", reason="robosuite is tested in its own venv: pip install -e '.[robosuite]'")

import psrab  # noqa: E402
from psrab.bias.arm import MjDataReadout  # noqa: E402
from psrab.bias.wrapper import RedundantActionBias  # noqa: E402
from psrab.integrations import describe  # noqa: E402
from psrab.robot import PANDA  # noqa: E402
from tests.integrations.link_positions import link_positions  # noqa: E402
from tests.integrations.robosuite_envs import robosuite_env  # noqa: E402
from tests.integrations.zero_action_check import zero_action_check  # noqa: E402

RESET_POSE = np.array([0.0, np.pi / 16, 0.0, -np.pi / 2 - np.pi / 3, 0.0, np.pi - 0.2, np.pi / 4])
"""robosuite's Panda ``init_qpos`` (the reset pose without initialization noise)."""


def _lift():
    return robosuite_env("Panda")


def test_lift_is_recognised_with_the_frankas_upright_pose():
    arm = describe(_lift())
    assert arm.tip == "gripper0_right_grip_site"
    assert np.array_equal(arm.action_scale, np.full(7, 0.5))  # +-1 action = +-0.5 rad/s
    assert np.array_equal(arm.upright_pose, PANDA.upright_pose)
    assert arm.gripper_slice == slice(7, 8)


def test_robosuites_panda_shares_the_frankas_joint_conventions():  # so its default q_ref is the upright pose as is
    env = _lift()
    arm = describe(env)
    links = [f"link{i}" for i in range(2, 8)]
    rng = np.random.default_rng(0)
    for q in [PANDA.upright_pose, *rng.uniform(PANDA.q_min, PANDA.q_max, (5, 7))]:
        ours = link_positions(PANDA.load_model(), PANDA.arm_joints, q, "link0", links)
        theirs = link_positions(
            MjDataReadout(arm, env.unwrapped).model,
            arm.arm_joints,
            q,
            "robot0_link0",
            [f"robot0_{link}" for link in links],
        )
        np.testing.assert_allclose(theirs, ours, atol=1e-9)


def test_a_raw_robosuite_env_is_wrapped_as_a_gymnasium_env():
    env = psrab.wrap(_lift().env)
    assert isinstance(env, RedundantActionBias)
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.zeros(8))
    assert set(info) >= {"bias", "bias_scale", "secondary_loss", "l1"} and info["bias"][7] == 0


def test_zero_action_with_the_bias_keeps_the_tip_and_lowers_l1():
    q_ref = RESET_POSE + np.array([0.3, -0.3, 0.3, 0.3, 0.3, -0.3, 0.3])
    check = zero_action_check(_lift, describe(_lift()), q_ref)
    assert check.tip_offset < 0.01
    assert check.l1_drop >= 0.2
    assert check.unprojected_tip_offset >= 0.05


def test_the_bias_follows_the_new_model_after_a_reset():
    env = psrab.wrap(_lift())
    for seed in (0, 1):  # a hard reset builds a new MjModel and MjData
        env.reset(seed=seed)
        assert (
            env.bias.readout.model is env.unwrapped.sim.model._model
            and env.bias.readout.data is env.unwrapped.sim.data._data
        )
    _, _, _, _, info = env.step(np.zeros(8))
    assert np.isfinite(info["secondary_loss"])
