"""The bias on Gymnasium's Pusher-v5 (7 joints under torques): a dynamically consistent nullspace torque."""

from __future__ import annotations

import gymnasium as gym
import mujoco
import numpy as np
import pytest

import psrab
from psrab.bias.arm import MjDataReadout
from psrab.bias.control import dynamically_consistent_projection
from psrab.integrations import describe
from psrab.integrations.gymnasium_mujoco import PUSHER
from tests.integrations.zero_action_check import zero_action_check

Q_REF = np.array([0.3, 0.3, 0.3, -0.5, 0.3, -0.5, 0.3])
"""A reference a few tenths of a rad from Pusher's reset pose (all zeros)."""
TORQUE_TIP_OFFSET = 0.01
"""Bound (m) on the tip offset after 40 steps of the torque bias (measured 0.75 cm at alpha 1, velocity_gain 5: a
third of it the projector's damping at the stretched reset pose, the rest the projection's first order; see
test_pusher_drift.py)."""


def _pusher() -> gym.Env:
    return gym.make("Pusher-v5")


def test_pusher_is_recognised_without_a_description():
    assert describe(_pusher()) is PUSHER


def test_the_nullspace_torque_changes_no_tip_acceleration():
    env = _pusher()
    env.reset(seed=1)
    pusher = env.unwrapped
    rng = np.random.default_rng(0)
    for _ in range(5):  # poses around Q_REF, away from the stretched (singular) reset pose
        qpos = pusher.data.qpos.copy()
        qpos[:7] = Q_REF + rng.uniform(-0.2, 0.2, 7)
        pusher.set_state(qpos, rng.normal(size=pusher.model.nv))
        state = MjDataReadout(PUSHER, pusher)
        _, jacobian, _ = state.tip_jacobians()
        mass = state.mass_matrix()
        torque = rng.normal(size=7)
        projected = dynamically_consistent_projection(jacobian, mass, torque)
        assert np.max(np.abs(jacobian @ np.linalg.solve(mass, projected))) < 1e-9
        assert np.max(np.abs(jacobian @ np.linalg.solve(mass, torque))) > 1e-2  # the check can fail


def test_the_mass_matrix_gives_mujocos_joint_accelerations():
    env = _pusher()
    env.reset(seed=0)
    pusher = env.unwrapped
    model, data = pusher.model, pusher.data
    qpos = data.qpos.copy()
    qpos[:7] = Q_REF
    pusher.set_state(qpos, np.zeros(model.nv))  # at rest: no damping or Coriolis force; Pusher has no gravity
    state = MjDataReadout(PUSHER, pusher)
    mass = state.mass_matrix()
    torque = np.array([1.0, -0.5, 0.2, 0.3, -0.1, 0.05, 0.02])
    data.qfrc_applied[:7] = torque
    mujoco.mj_forward(model, data)
    assert np.allclose(data.qacc[:7], np.linalg.solve(mass, torque), rtol=1e-9, atol=1e-9)
    assert np.allclose(mass, mass.T) and np.all(np.linalg.eigvalsh(mass) > 0)


def test_zero_action_with_the_torque_bias_keeps_the_tip_and_lowers_l1():
    check = zero_action_check(_pusher, PUSHER, Q_REF)
    assert check.tip_offset < TORQUE_TIP_OFFSET
    assert check.l1_drop >= 0.2
    assert check.unprojected_tip_offset >= 0.05


def test_info_carries_psrabs_keys_and_the_learner_keeps_its_action():
    env = psrab.wrap(_pusher(), reference_pose=Q_REF)
    env.reset(seed=0)
    action = np.full(7, 0.5)
    _, _, _, _, info = env.step(action)
    assert set(info) >= {"bias", "bias_scale", "secondary_loss", "l1"}
    assert info["bias"].shape == (7,) and np.any(info["bias"] != 0)
    assert np.all(action == 0.5)
    assert env.action_space == _pusher().action_space and env.observation_space == _pusher().observation_space


def test_pusher_needs_a_reference_pose():
    with pytest.raises(ValueError, match="psrab knows no upright pose of arm 'pusher'"):
        psrab.wrap(_pusher())
