"""``psrab train`` on a Gymnasium id (someone else's env): Pusher-v5 built as a task, biased by ``psrab.wrap``,
trained, resumed and refused where it cannot be."""

from __future__ import annotations

import dataclasses

import gymnasium as gym
import numpy as np
import pytest

from psrab.bias.wrapper import ArmLosses, bias_wrapper_of
from psrab.envs.factory import make_arm_env
from psrab.run.config import TrainConfig, ValidationConfig, preset, replace
from psrab.run.env_from_config import make_env
from psrab.run.policy import Policy
from psrab.run.train import train
from tests.test_train import resumes_bit_identical, without_time
from tests.test_train import rows as metrics_rows

Q_REF = (0.3, 0.3, 0.3, -0.5, 0.3, -0.5, 0.3)
"""A reference a few tenths of a rad from Pusher's reset pose (all zeros), as tests/integrations/test_pusher.py."""


def test_the_learner_acts_in_the_unit_box_and_the_env_executes_its_torques_plus_the_bias():
    plain = make_arm_env("Pusher-v5", reference_pose=np.array(Q_REF))
    biased = make_arm_env("Pusher-v5", bias="reference", reference_pose=np.array(Q_REF))
    action = np.array([0.5, -0.25, 0.3, -0.4, 0.1, 0.0, 0.2], np.float32)  # inside the box: room for the bias
    for env in (plain, biased):
        assert env.action_space.low.tolist() == [-1.0] * 7 and env.action_space.high.tolist() == [1.0] * 7
        env.reset(seed=3)
    _, _, _, _, plain_info = plain.step(action)
    _, _, _, _, biased_info = biased.step(action)
    torque = 2.0 * action  # Pusher's box is +-2 N m
    executed = {env: env.unwrapped.data.actuator_force for env in (plain, biased)}  # N m, after MuJoCo's ctrlrange
    np.testing.assert_allclose(executed[plain], torque, atol=1e-6)
    np.testing.assert_allclose(executed[biased], torque + biased_info["bias"], atol=1e-6)
    assert np.max(np.abs(biased_info["bias"])) > 1e-3  # the bias acted
    for env, info in ((plain, plain_info), (biased, biased_info)):  # L1 = 1/2 |q - q_ref|^2, reported by both
        q = env.unwrapped.data.qpos[:7]
        assert info["l1"] == pytest.approx(0.5 * np.sum((q - np.array(Q_REF)) ** 2), rel=1e-12)
    assert isinstance(plain.env, ArmLosses) and bias_wrapper_of(plain) is None


def tiny_pusher(runs_dir, **changes) -> TrainConfig:
    """TD3 on Pusher-v5 with the bias: 3 rounds of 4 episodes of 100 steps, small networks."""
    config = preset("quick", "td3", "Pusher-v5")
    config = replace(
        config,
        runs_dir=str(runs_dir),
        num_envs=4,
        total_episodes=12,
        validation=ValidationConfig(interval_episodes=4, episodes=4),
        td3=dataclasses.replace(config.td3, hidden_sizes=(16, 16), warmup_steps=200, buffer_capacity=2000),
        bias=dataclasses.replace(config.bias, objective="reference", reference_pose=Q_REF),
    )
    return replace(config, **changes)


def _rows(run_dir) -> list[dict[str, str]]:
    return without_time(metrics_rows(run_dir))


def test_a_pusher_run_trains_reports_l1_and_resumes_bit_identical(tmp_path):
    whole, _ = resumes_bit_identical(tiny_pusher, tmp_path)
    rows = _rows(whole)
    assert [int(float(row["env_steps"])) for row in rows] == [0, 400, 800, 1200]
    last = {key: float(value) for key, value in rows[-1].items()}
    assert np.isnan(last["val_success_rate"])  # Pusher has no success
    assert -200 < last["val_episode_return"] < 0 and 0 < last["val_l1"] < 10
    assert (whole / "policy_best.npz").is_file()  # ranked by return when there is no success


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"task": "NoSuchEnv-v0"}, "neither a psrab task"),
        ({"task": "psrab/Reach-v0"}, "name it by its task name"),
        ({"robot": "iiwa14"}, "robot: psrab's own tasks only"),
        ({"bias": {"critic": True}}, "bias.critic: psrab's own tasks only"),
        ({"l1_penalty": 0.1}, "l1_penalty: psrab's own tasks only"),
    ],
)
def test_what_a_gymnasium_task_cannot_take_is_refused_by_name(tmp_path, changes, message):
    config = tiny_pusher(tmp_path)
    if "bias" in changes:
        changes = {"bias": dataclasses.replace(config.bias, **changes["bias"])}
    with pytest.raises(ValueError, match=message):
        replace(config, **changes)


def test_pusher_without_a_reference_pose_is_refused_naming_it():
    with pytest.raises(ValueError, match="reference_pose"):
        make_arm_env("Pusher-v5", 2, bias="reference")
    with pytest.raises(ValueError, match="reference_pose"):
        make_arm_env("Pusher-v5", 2)  # the unbiased agent reports L1 too, so it needs the pose as well


def goal_pusher(**kwargs) -> gym.Env:
    """Pusher-v5 with a goal-style Dict observation (as Gymnasium-Robotics' envs): ``observation`` (the arm's joints
    and velocities, 14), ``achieved_goal`` (the object, 3) and ``desired_goal`` (the goal, 3), in that order."""
    env = gym.make("Pusher-v5", **kwargs)
    box = env.observation_space
    space = gym.spaces.Dict(
        {
            "observation": gym.spaces.Box(box.low[:14], box.high[:14], dtype=box.dtype),
            "achieved_goal": gym.spaces.Box(box.low[17:20], box.high[17:20], dtype=box.dtype),
            "desired_goal": gym.spaces.Box(box.low[20:], box.high[20:], dtype=box.dtype),
        }
    )

    def split(obs: np.ndarray) -> dict[str, np.ndarray]:
        return {"observation": obs[:14], "achieved_goal": obs[17:20], "desired_goal": obs[20:]}

    return gym.wrappers.TransformObservation(env, split, space)


@pytest.fixture
def goal_pusher_id():
    gym.register("psrab-test/GoalPusher-v0", entry_point=goal_pusher, max_episode_steps=100)
    yield "psrab-test/GoalPusher-v0"
    del gym.registry["psrab-test/GoalPusher-v0"]


def test_a_dict_observation_is_flattened_in_sorted_key_order_goals_included(goal_pusher_id):
    env = make_arm_env(goal_pusher_id, bias="reference", reference_pose=np.array(Q_REF))
    pusher = gym.make("Pusher-v5")
    assert env.observation_space == gym.spaces.Box(-np.inf, np.inf, (20,), np.float64)
    obs, _ = env.reset(seed=4)
    raw, _ = pusher.reset(seed=4)
    # achieved_goal (the object), desired_goal (the goal), observation (joints and velocities): sorted by key
    np.testing.assert_array_equal(obs, np.concatenate([raw[17:20], raw[20:], raw[:14]]))
    action = np.full(7, 0.2, np.float32)
    obs, _, _, _, info = env.step(action)
    raw, _, _, _, _ = pusher.step(2.0 * action + info["bias"])  # the same torques: Pusher's box is +-2 N m
    np.testing.assert_allclose(obs, np.concatenate([raw[17:20], raw[20:], raw[:14]]), atol=1e-9)
    env.close()
    pusher.close()


def test_a_dict_observation_env_trains(tmp_path, goal_pusher_id):
    config = tiny_pusher(tmp_path, task=goal_pusher_id, num_envs=2, total_episodes=2)
    config = replace(config, validation=ValidationConfig(interval_episodes=2, episodes=2))
    run = train(config, show_progress=False)
    rows = _rows(run)
    assert [int(float(row["env_steps"])) for row in rows] == [0, 200]
    assert 0 < float(rows[-1]["val_l1"]) < 10
    assert Policy.load(run / "policy.npz")[0].flat.size > 0


def test_an_env_without_a_flat_observation_is_refused_naming_it():
    def column_pusher(**kwargs) -> gym.Env:
        env = gym.make("Pusher-v5", **kwargs)
        space = gym.spaces.Box(-np.inf, np.inf, (23, 1), np.float64)
        return gym.wrappers.TransformObservation(env, lambda obs: obs[:, None], space)

    gym.register("psrab-test/ColumnPusher-v0", entry_point=column_pusher, max_episode_steps=100)
    try:
        with pytest.raises(ValueError, match=r"a flat Box observation \(or a Dict of them\), got Box\(.*\(23, 1\)"):
            make_arm_env("psrab-test/ColumnPusher-v0", reference_pose=np.array(Q_REF))
    finally:
        del gym.registry["psrab-test/ColumnPusher-v0"]


def test_a_run_its_env_refuses_leaves_no_run_folder(tmp_path):
    config = tiny_pusher(tmp_path)
    config = replace(config, bias=dataclasses.replace(config.bias, reference_pose=()))  # Pusher has no upright pose
    with pytest.raises(ValueError, match="reference_pose"):
        train(config, show_progress=False)
    assert not any(tmp_path.iterdir())


def test_the_builder_gives_a_gymnasium_ids_single_and_batched_envs_step_for_step():
    single = make_arm_env("Pusher-v5", bias="reference", reference_pose=np.array(Q_REF))
    batched = make_arm_env("Pusher-v5", 3, bias="reference", reference_pose=np.array(Q_REF))
    assert isinstance(batched, gym.vector.SyncVectorEnv) and batched.num_envs == 3
    assert batched.metadata["autoreset_mode"] == gym.vector.AutoresetMode.DISABLED
    assert batched.single_observation_space == single.observation_space
    obs, _ = batched.reset(seed=[8, 9, 10])
    np.testing.assert_array_equal(obs[0], single.reset(seed=8)[0])
    rng = np.random.default_rng(1)
    for _ in range(5):
        actions = rng.uniform(-0.5, 0.5, (3, 7)).astype(np.float32)
        obs, reward, _, _, info = batched.step(actions)
        one, one_reward, _, _, one_info = single.step(actions[0])
        np.testing.assert_array_equal(obs[0], one)
        assert reward[0] == one_reward
        np.testing.assert_array_equal(info["bias"][0], one_info["bias"])
    assert np.abs(info["bias"]).max() > 0
    single.close()
    batched.close()


def test_the_builder_refuses_psrab_options_for_a_gymnasium_id_and_unknown_names_by_name():
    with pytest.raises(ValueError, match=r"robot, l1_penalty: psrab's own tasks only; .*'Pusher-v5'"):
        make_arm_env("Pusher-v5", 2, robot="panda", l1_penalty=0.1, reference_pose=Q_REF)
    with pytest.raises(ValueError, match=r"'rech' is neither a psrab task .*did you mean psrab's 'reach'\?"):
        make_arm_env("rech")


def test_a_gymnasium_tasks_bias_takes_the_task_space_and_refuses_a_speed_cap_on_torques_by_name(tmp_path):
    config = tiny_pusher(tmp_path)
    posed = replace(config, bias=dataclasses.replace(config.bias, task_space="pose"))
    env = make_env(posed, None)
    assert bias_wrapper_of(env).bias.task_space == "pose"
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.zeros(env.action_space.shape))
    assert np.abs(info["bias"]).max() > 0
    env.close()
    capped = replace(config, bias=dataclasses.replace(config.bias, max_speed=0.5))
    with pytest.raises(ValueError, match=r"max_speed caps the bias's joint speed, but arm .* is under JointTorque"):
        make_env(capped, None)
