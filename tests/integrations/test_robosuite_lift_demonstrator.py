"""robosuite Lift's scripted demonstrator (``psrab.integrations.robosuite_lift_demonstrator``), the demonstrations it
puts in a TD3 run's buffer, and the table contacts a robosuite task reports; run in a venv with the ``[robosuite]``
extra (.ci/run)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

pytest.importorskip("robosuite", reason="robosuite is tested in its own venv: pip install -e '.[robosuite]'")

from psrab.envs.factory import make_arm_env
from psrab.integrations.robosuite_lift_demonstrator import ScriptedLift
from psrab.integrations.robosuite_task import RobosuiteTask
from psrab.learn.replay import ReplayBuffer
from psrab.run.config import preset, replace
from psrab.run.demonstrations import add_demonstrations
from psrab.run.env_from_config import make_env

LIFT = "robosuite:Lift/Panda/horizon=100"


def lifted_at(env, controller, seed: int) -> int | None:
    """The first step (0-based) of a seeded episode at which robosuite's Lift succeeds under ``controller``."""
    env.reset(seed=seed)
    for step in range(100):
        *_, info = env.step(controller(env.unwrapped))
        if info["is_success"]:
            return step
    return None


@pytest.mark.parametrize("bias", [None, "reference"], ids=["unbiased", "biased"])
def test_the_scripted_controller_lifts_the_cube_in_every_seeded_episode(bias):
    env = make_arm_env(LIFT, bias=bias)
    steps = [lifted_at(env, ScriptedLift(), seed) for seed in range(8)]
    env.close()
    assert all(step is not None and step < 60 for step in steps), steps


def test_a_controller_that_does_not_close_the_gripper_lifts_nothing():  # so the test above can fail
    class NeverCloses(ScriptedLift):
        def target(self, suite_env, tip, cube):
            target, _ = super().target(suite_env, tip, cube)
            return target, -1.0

    env = make_arm_env(LIFT)
    assert [lifted_at(env, NeverCloses(), seed) for seed in range(2)] == [None, None]
    env.close()


def test_demonstrations_fill_the_buffer_with_the_unbiased_actions_of_successful_episodes(tmp_path):
    config = preset("quick", "td3", "robosuite:Lift/Panda/horizon=60")
    config = replace(
        config,
        runs_dir=str(tmp_path),
        num_envs=2,
        td3=dataclasses.replace(config.td3, demo_episodes=2),
        bias=dataclasses.replace(config.bias, objective="reference"),
    )
    env = make_env(config, 2)
    buffer = ReplayBuffer(200, env.single_observation_space.shape[0], env.single_action_space.shape[0])
    assert add_demonstrations(env, buffer, config.task, config.td3, first_seed=10) == 2
    env.close()
    assert buffer.size == 120
    episodes = buffer._data.reward[:120].reshape(2, 60)
    assert np.all(episodes[:, -1] > episodes[:, 0])  # the cube lifted at the end: robosuite's largest dense reward
    actions = buffer._data.action[:120]
    assert np.all(np.abs(actions) <= 1.0) and set(np.unique(actions[:, -1])) == {-1.0, 1.0}  # gripper open, closed

    # the stored actions are the controller's own, not the executed ones: replayed on an env without the bias, the
    # first step's action is the controller's action there
    plain = make_arm_env("robosuite:Lift/Panda/horizon=60")
    plain.reset(seed=10)
    np.testing.assert_allclose(actions[0], ScriptedLift()(plain.unwrapped), atol=1e-6)
    plain.close()


def test_demonstrations_are_refused_for_a_robosuite_env_without_a_scripted_controller(tmp_path):
    config = preset("quick", "td3", "robosuite:Door/Panda")
    with pytest.raises(ValueError, match=r"task .robosuite:Door/Panda. has none; .* robosuite:Lift/ROBOT"):
        replace(config, runs_dir=str(tmp_path), td3=dataclasses.replace(config.td3, demo_episodes=2))


def test_the_table_contacts_are_the_robots_with_the_tables_geoms():
    env = make_arm_env(LIFT)
    env.reset(seed=0)
    task = env
    while not isinstance(task, RobosuiteTask):
        task = task.env
    contacts, model = task._contacts, env.unwrapped.sim.model._model
    names = lambda mask: {model.geom(i).name for i in np.flatnonzero(mask)}  # noqa: E731
    assert "table_collision" in names(contacts.table_geoms) and "cube_g0" not in names(contacts.table_geoms)
    assert "gripper0_right_finger1_pad_collision" in names(contacts.robot_geoms) - names(contacts.arm_geoms)
    assert "robot0_link7_collision" in names(contacts.arm_geoms)
    assert not names(contacts.robot_geoms) & {"cube_g0", "table_collision"}

    # the hand driven down beside the cube: the fingers touch the table, the links do not
    touched = np.zeros(2)
    for _ in range(60):
        action = np.zeros(8)
        action[[1, 3]] = 1.0, 0.3  # lean forward and down
        *_, info = env.step(action)
        touched += info["table_contact"], info["arm_table_contact"]
    env.close()
    assert touched[0] > 10 and touched[1] == 0
