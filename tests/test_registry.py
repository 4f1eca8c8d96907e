"""Registry smoke test: every registered psrab id is made, reset and stepped with zeros, single and batched; the
robot-neutral ids on every robot that can do their task."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import psrab  # noqa: F401  (registers the environments)
from psrab.envs.registration import ENV_IDS, ROBOT_ENV_IDS
from psrab.robot import IIWA14, PANDA

PSRAB_IDS = sorted(env_id for env_id in gym.registry if env_id.startswith("psrab/"))


def test_every_task_and_every_robot_alias_is_registered_and_nothing_else():
    assert sorted(ENV_IDS.values()) == ["psrab/PickAndLift-v0", "psrab/Reach-v0", "psrab/ReachObstacle-v0"]
    assert sorted([*ENV_IDS.values(), *ROBOT_ENV_IDS.values()]) == PSRAB_IDS


@pytest.mark.parametrize(("robot", "task"), sorted(ROBOT_ENV_IDS))
@pytest.mark.parametrize("make", [gym.make, lambda id_, **kwargs: gym.make_vec(id_, num_envs=2, **kwargs)])
def test_the_neutral_id_takes_the_robot_by_name_or_description_and_matches_its_alias(make, robot, task):
    by_name = make(ENV_IDS[task], robot=robot)
    by_description = make(ENV_IDS[task], robot={"panda": PANDA, "iiwa14": IIWA14}[robot])
    alias = make(ROBOT_ENV_IDS[robot, task])
    try:
        assert by_name.unwrapped.task.robot.name == by_description.unwrapped.task.robot.name == robot
        results = [env.reset(seed=3)[0] for env in (by_name, by_description, alias)]
        for obs in results[1:]:
            np.testing.assert_array_equal(obs, results[0])
    finally:
        for env in (by_name, by_description, alias):
            env.close()


def test_the_neutral_ids_default_to_the_panda():
    env = gym.make(ENV_IDS["reach"])
    assert env.unwrapped.task.robot is PANDA
    env.close()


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
