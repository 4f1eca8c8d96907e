"""Registry smoke test: every registered psrab id is made, reset and stepped with zeros, single and batched."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import psrab  # noqa: F401  (registers the environments)
from psrab.envs.registration import ROBOT_ENV_IDS

PSRAB_IDS = sorted(env_id for env_id in gym.registry if env_id.startswith("psrab/"))


def test_every_robot_and_task_is_registered_and_nothing_else():
    assert sorted(ROBOT_ENV_IDS.values()) == PSRAB_IDS


@pytest.mark.parametrize("env_id", PSRAB_IDS)
def test_make_reset_and_zero_step(env_id):
    env = gym.make(env_id)
    try:
        obs, _ = env.reset(seed=0)
        assert env.observation_space.contains(obs)
        obs, reward, terminated, truncated, info = env.step(np.zeros(env.action_space.shape, env.action_space.dtype))
        assert np.all(np.isfinite(obs)) and np.isfinite(reward)
        assert isinstance(terminated, bool) and isinstance(truncated, bool)
        assert {"is_success", "tip_position", "table_contact"} <= set(info)
    finally:
        env.close()


@pytest.mark.parametrize("env_id", PSRAB_IDS)
def test_make_vec_reset_and_zero_step(env_id):
    envs = gym.make_vec(env_id, num_envs=2)
    try:
        obs, _ = envs.reset(seed=[0, 1])
        assert obs.shape == (2, *envs.single_observation_space.shape)
        actions = np.zeros((2, *envs.single_action_space.shape), envs.single_action_space.dtype)
        obs, reward, terminated, truncated, info = envs.step(actions)
        assert np.all(np.isfinite(obs)) and np.all(np.isfinite(reward)) and reward.shape == (2,)
        assert terminated.shape == truncated.shape == (2,)
        assert np.asarray(info["is_success"]).shape == (2,)
    finally:
        envs.close()
