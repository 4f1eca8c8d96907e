"""``psrab train td3 gymnasium_robotics:FrankaKitchen-v1`` (the id the docstring of
``psrab.integrations.gymnasium_task`` gives): its Dict observation, goals included, flattened; run in a venv with the
``[kitchen]`` extra (.ci/run)."""

from __future__ import annotations

import csv
import dataclasses

import numpy as np
import pytest

pytest.importorskip(
    "gymnasium_robotics", reason="Franka Kitchen is tested in its own venv: pip install -e '.[kitchen]'"
)

import gymnasium as gym

from psrab.envs.factory import make_arm_env
from psrab.integrations import gymnasium_task
from psrab.run.config import ValidationConfig, preset, replace
from psrab.run.policy import Policy
from psrab.run.train import train

KITCHEN = "gymnasium_robotics:FrankaKitchen-v1"


def test_the_documented_kitchen_id_is_the_one_tested():
    assert KITCHEN in gymnasium_task.__doc__


def test_kitchens_observation_is_flattened_goals_included():
    raw = gym.make(KITCHEN)
    env = make_arm_env(KITCHEN, bias="reference")
    goals = raw.observation_space["achieved_goal"]
    size = 2 * gym.spaces.flatdim(goals) + raw.observation_space["observation"].shape[0]
    assert env.observation_space.shape == (size,) == (93,)
    obs, _ = env.reset(seed=1)
    dict_obs, _ = raw.reset(seed=1)
    np.testing.assert_array_equal(obs, gym.spaces.flatten(raw.observation_space, dict_obs))
    # sorted keys: achieved_goal, desired_goal, observation (its first 9 entries: the arm's and gripper's joints)
    np.testing.assert_array_equal(obs[-59:], dict_obs["observation"])
    np.testing.assert_array_equal(obs[:2], dict_obs["achieved_goal"]["bottom burner"])
    env.close()
    raw.close()


def test_td3_trains_a_few_steps_on_the_documented_kitchen_id(tmp_path):
    config = preset("quick", "td3", KITCHEN)
    config = replace(
        config,
        runs_dir=str(tmp_path),
        num_envs=2,
        total_episodes=2,
        validation=ValidationConfig(interval_episodes=2, episodes=2),
        td3=dataclasses.replace(config.td3, hidden_sizes=(16, 16), warmup_steps=200, buffer_capacity=1000),
        bias=dataclasses.replace(config.bias, objective="reference"),
    )
    run = train(config, show_progress=False)
    with (run / "metrics.csv").open() as file:
        rows = list(csv.DictReader(file))
    steps = gym.spec("FrankaKitchen-v1").max_episode_steps
    assert [int(float(row["env_steps"])) for row in rows] == [0, 2 * steps]
    assert np.isfinite(float(rows[-1]["val_l1"])) and float(rows[-1]["val_l1"]) > 0  # rad^2, at the episodes' end
    assert np.isfinite(Policy.load(run / "policy.npz")[0].flat).all()
