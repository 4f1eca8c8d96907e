"""The bias's task space and critic row in a run's config: defaults that old runs read as the paper's, refusals."""

from __future__ import annotations

import dataclasses

import pytest

from psrab.bias.wrapper import bias_wrapper_of
from psrab.run.config import BiasConfig, TrainConfig, from_dict, to_dict
from psrab.run.env_from_config import make_env


def biased(**changes) -> TrainConfig:
    config = TrainConfig()
    return dataclasses.replace(config, bias=dataclasses.replace(config.bias, objective="reference", **changes))


def test_a_config_json_without_task_space_or_critic_reads_as_the_papers_bias():
    data = to_dict(biased())
    del data["bias"]["task_space"], data["bias"]["critic"]
    config = from_dict(data)
    assert config.bias.task_space == "position" and not config.bias.critic
    assert config == biased() and config.name == "td3-reach-reference-seed0"  # the name published runs have


def test_the_run_name_says_the_task_space_and_the_critic_when_not_the_papers():
    assert biased(task_space="pose").name == "td3-reach-reference-pose-seed0"
    assert biased(task_space="position-yaw", critic=True).name == "td3-reach-reference-position-yaw-critic-seed0"


def test_the_run_env_gets_the_task_space():
    for config, num_envs, task_space in [
        (biased(task_space="position-yaw"), 2, "position-yaw"),
        (biased(), None, "position"),
    ]:
        env = make_env(config, num_envs)
        assert bias_wrapper_of(env).bias.task_space == task_space
        env.close()
    env = make_env(TrainConfig(), 2)
    assert bias_wrapper_of(env) is None
    env.close()


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"bias": BiasConfig(task_space="pose")}, r"bias.objective is 'none'"),
        (
            {"bias": BiasConfig(objective="reference", task_space="pose", critic=True)},
            r"leave a 7-joint arm no nullspace",
        ),
        ({"bias": BiasConfig(objective="reference", critic=True), "backend": "ray"}, "local backend only"),
        ({"bias": BiasConfig(objective="reference", critic=True), "algorithm": "es"}, r"needs TD3's critic"),
    ],
)
def test_bias_options_that_cannot_work_are_refused(changes, message):
    with pytest.raises(ValueError, match=message):
        dataclasses.replace(TrainConfig(), **changes)


def test_the_critic_row_needs_the_acting_actors_critic():
    config = biased(critic=True)
    with pytest.raises(ValueError, match="act_while_updating off"):
        dataclasses.replace(config, td3=dataclasses.replace(config.td3, act_while_updating=True))
