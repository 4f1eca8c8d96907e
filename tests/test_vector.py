"""``gymnasium.make_vec`` of every registered id: the batched env, its options, Gymnasium's vector conventions."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode
from gymnasium.vector.utils import batch_space

from psrab.bias import BatchedRedundantActionBias, ReferencePose
from psrab.envs import ENV_IDS, BatchedArmEnv


@pytest.mark.parametrize("task", sorted(ENV_IDS))
def test_make_vec_gives_the_batched_env_with_gymnasium_conventions(task):
    envs = gym.make_vec(ENV_IDS[task], num_envs=3, nthread=2)
    single = gym.make(ENV_IDS[task])
    assert isinstance(envs, BatchedArmEnv) and envs.num_envs == 3 and envs.task.name == task
    assert len(envs.sim.datas) == 2  # nthread reached the simulation
    assert envs.metadata["autoreset_mode"] == AutoresetMode.DISABLED
    assert envs.single_observation_space == single.observation_space
    assert envs.single_action_space == single.action_space
    assert envs.observation_space == batch_space(single.observation_space, 3)
    assert envs.action_space == batch_space(single.action_space, 3)
    assert envs.spec.id == ENV_IDS[task] and envs.spec.kwargs["nthread"] == 2
    obs, _ = envs.reset(seed=0)
    assert obs in envs.observation_space
    envs.close()
    single.close()


@pytest.mark.parametrize("bias", [None, "reference"])
def test_make_vec_follows_the_batched_env_step_for_step(bias):
    made = gym.make_vec(ENV_IDS["reach"], num_envs=4, nthread=2, bias=bias, bias_step_size=0.5)
    direct = BatchedArmEnv("reach", 4, nthread=2)
    if bias is not None:
        # make_vec builds through make_arm_env, whose delivery check is off (the wrapper's default is on)
        direct = BatchedRedundantActionBias(direct, ReferencePose(), step_size=0.5, delivery_check=False)
    assert type(made) is type(direct)
    rng = np.random.default_rng(0)
    first, _ = made.reset(seed=7)
    second, _ = direct.reset(seed=7)
    np.testing.assert_array_equal(first, second)
    for _ in range(12):
        actions = rng.uniform(-1, 1, (4, 8))
        a, b = made.step(actions), direct.step(actions)
        for x, y in zip(a[:4], b[:4], strict=True):
            np.testing.assert_array_equal(x, y)
        assert a[4].keys() == b[4].keys()
        for key in a[4]:
            np.testing.assert_array_equal(a[4][key], b[4][key])
    if bias is not None:
        assert np.abs(a[4]["bias"]).max() > 0
    made.close()
    direct.close()


def test_make_vec_refuses_unknown_bias():
    with pytest.raises(ValueError, match="unknown secondary objective 'upright'"):
        gym.make_vec(ENV_IDS["reach"], num_envs=2, bias="upright")


def test_make_vec_passes_task_options():
    envs = gym.make_vec(ENV_IDS["pick-and-lift"], num_envs=2, nthread=0, grasp="attach")
    assert envs.task.grasp == "attach"
    envs.close()
    with pytest.raises(ValueError, match="unknown grasp"):
        gym.make_vec(ENV_IDS["pick-and-lift"], num_envs=2, grasp="glue")


def test_the_grasp_names_of_the_cli_are_the_tasks():
    from typing import get_args

    from psrab.envs.pick_and_lift import GRASPS
    from psrab.run.config import GraspName, TrainConfig

    assert get_args(GraspName) == GRASPS
    assert TrainConfig().grasp == GRASPS[0]


@pytest.mark.parametrize("robot", ["panda", "iiwa14"])
def test_one_builder_gives_a_runs_single_and_batched_envs_step_for_step(robot):
    import dataclasses

    from psrab.run.config import preset, replace
    from psrab.run.env_from_config import make_env

    config = preset("quick", "td3", "reach")
    config = replace(config, robot=robot, bias=dataclasses.replace(config.bias, objective="reference", step_size=0.5))
    batched, single = make_env(config, 2, shaped=False), make_env(config, None)
    made = gym.make_vec(ENV_IDS["reach"], num_envs=2, robot=robot, bias="reference", bias_step_size=0.5)
    first, _ = batched.reset(seed=[5, 6])
    np.testing.assert_array_equal(first[0], single.reset(seed=5)[0])
    np.testing.assert_array_equal(first, made.reset(seed=[5, 6])[0])
    rng = np.random.default_rng(0)
    for _ in range(5):
        actions = rng.uniform(-1, 1, (2, *single.action_space.shape))
        obs, _, _, _, info = batched.step(actions)
        one, _, _, _, one_info = single.step(actions[0])
        np.testing.assert_array_equal(obs[0], one)
        np.testing.assert_array_equal(info["bias"][0], one_info["bias"])
        np.testing.assert_array_equal(obs, made.step(actions)[0])
    assert np.abs(info["bias"]).max() > 0
    for env in (batched, single, made):
        env.close()


def test_a_bias_switch_needs_a_bias_and_switches_one_env():
    from psrab.envs.factory import BiasSwitch, make_arm_env

    with pytest.raises(ValueError, match="a bias switch needs a bias to switch; got bias='none'"):
        make_arm_env("reach", 2, bias="none", bias_switch=BiasSwitch())
    switch = BiasSwitch(on=False)
    envs = make_arm_env("reach", 2, bias="reference", bias_switch=switch)
    envs.reset(seed=0)
    assert not np.any(envs.step(np.full((2, 8), 0.3))[4]["bias"])
    switch.on = True
    assert np.all(np.any(envs.step(np.full((2, 8), 0.3))[4]["bias"], axis=1))
    with pytest.raises(ValueError, match="switches the bias of one env; it already switches another's"):
        make_arm_env("reach", 2, bias="reference", bias_switch=switch)
    envs.close()
