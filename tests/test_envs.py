"""The three environments: API conformance, rewards by hand, determinism, batching, bad input, faults."""

from __future__ import annotations

import re

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from psrab.bias import BatchedRedundantActionBias, RedundantActionBias
from psrab.envs import ENV_IDS, BatchedArmEnv, make_task
from psrab.envs.registration import ROBOT_ENV_IDS
from psrab.envs.space_docs import space_sections
from psrab.envs.task import distance_reward
from psrab.robot import PANDA, get_robot

FINGER_OPEN, OBSERVATION_Q_SCALE, START_POSE = PANDA.gripper.open_width, PANDA.observation_q_scale, PANDA.start_pose

TASK_NAMES = sorted(ENV_IDS)
OBJECTIVE_OF = {"reach": "reference", "pick-and-lift": "reference", "reach-obstacle": "obstacle"}


@pytest.mark.parametrize(("robot", "task"), sorted(ROBOT_ENV_IDS))
@pytest.mark.parametrize("wrapped", [False, True])
def test_check_env_passes_for_every_registered_env(robot, task, wrapped):
    env = gym.make(ROBOT_ENV_IDS[robot, task]).unwrapped
    if wrapped:
        env = RedundantActionBias(env, OBJECTIVE_OF[task])
    check_env(env, skip_render_check=True)


@pytest.mark.parametrize("task", TASK_NAMES)
def test_spaces_and_info_keys(task):
    env = gym.make(ENV_IDS[task])
    obs, _ = env.reset(seed=0)
    expected_size = {"reach": 27, "reach-obstacle": 27, "pick-and-lift": 35}[task]
    assert env.observation_space.shape == (expected_size,) and obs.shape == (expected_size,)
    assert env.action_space.shape == (8,)
    part = env.unwrapped.sim.observation_layout
    np.testing.assert_allclose(obs[part["q"]] * OBSERVATION_Q_SCALE, env.unwrapped.task.initial_arm_pose({}), rtol=1e-6)
    np.testing.assert_allclose(obs[part["fingers"]], 1.0, atol=1e-3)  # fingers open, scaled by 0.04 m
    assert obs[part["gripper_open"]] == 1.0  # gripper-open flag
    _, _, terminated, truncated, info = env.step(env.action_space.sample())
    for key in ("is_success", "tip_position", "secondary_loss", "l1", "table_contact", "sim_unstable"):
        assert key in info
    assert any(key.startswith("reward_") for key in info)
    assert not terminated and not truncated


def documented_spaces(doc: str, robot: str) -> tuple[int, int, list[int]]:
    """From an env docstring's space sections, ``robot``'s action size, observation size and part sizes."""
    section = doc.split("## Action Space")[1].split("## Rewards")[0]
    text = " ".join(section.split())  # the paragraphs unwrapped, stripped
    action = re.search(rf"{robot}: ``Box\(-1, 1, \((\d+),\)\)``", text)
    observation = re.search(rf"{robot}: ``Box\(-inf, inf, \((\d+),\)\)``: (.*?)\.(?= \w+: ``Box| Another|$)", text)
    assert action and observation, f"no space sections for {robot} in {section}"
    parts = [int(size) for size in re.findall(r"\((\d+)\)(?:,|$)", observation.group(2))]
    return int(action.group(1)), int(observation.group(1)), parts


@pytest.mark.parametrize(("robot", "task"), sorted(ROBOT_ENV_IDS))
def test_the_space_docstrings_give_the_real_sizes_for_every_robot(robot, task):
    env = gym.make(ENV_IDS[task], robot=robot)
    action_size, observation_size, parts = documented_spaces(type(env.unwrapped).__doc__, robot)
    assert env.action_space.shape == (action_size,)
    assert env.observation_space.shape == (observation_size,)
    assert parts == [where.stop - where.start for where in env.unwrapped.sim.observation_layout.values()]
    sections = space_sections(get_robot(robot), env.unwrapped.task)  # the same text for one robot, any robot
    assert documented_spaces(sections.replace("``Box", f"{robot}: ``Box") + " ## Rewards", robot)[:2] == (
        action_size,
        observation_size,
    )
    env.close()


@pytest.mark.parametrize(("robot", "task"), sorted(ROBOT_ENV_IDS))
def test_observation_layout_names_every_entry_once(robot, task):
    env = BatchedArmEnv(task, num_envs=2, robot=robot)
    env.reset(seed=0)
    sim, layout = env.sim, env.sim.observation_layout
    starts = [where.start for where in layout.values()]
    stops = [where.stop for where in layout.values()]
    assert starts == [0, *stops[:-1]] and stops[-1] == sim.observation_size  # contiguous, in order, complete
    outcome = sim.initial_outcome()
    parts = sim.observation_parts(outcome.observation)
    assert [name for name, _ in parts] == list(layout)
    obs = sim.observe(outcome.observation)
    for name, part in parts:
        np.testing.assert_array_equal(obs[:, layout[name]], part.astype(np.float32))


def test_reach_observation_scaling_and_reward_by_hand():
    env = gym.make("psrab/PandaReach-v0")
    obs, _ = env.reset(seed=3)
    sim = env.unwrapped.sim
    part = sim.observation_layout
    np.testing.assert_allclose(obs[part["q"]], START_POSE / OBSERVATION_Q_SCALE, rtol=1e-6)
    np.testing.assert_allclose(obs[part["fingers"]], sim.qpos[0, sim.finger_qpos_adr] / FINGER_OPEN, rtol=1e-6)
    target = obs[part["target"]].astype(float)
    np.testing.assert_allclose(target, sim.layout["target"][0], rtol=1e-6)
    _, reward, _, _, info = env.step(np.zeros(8))
    distance = np.linalg.norm(info["tip_position"] - sim.layout["target"][0])
    assert reward == pytest.approx(0.1 / distance)
    assert info["reward_distance"] == pytest.approx(reward)
    assert distance_reward(np.zeros(3), np.array([0.0, 0.0, 0.005])) == pytest.approx(10.0)  # capped at 1/d_min


def test_reach_success_cylinder():
    task = make_task("reach", PANDA)
    from psrab.envs.reach import SUCCESS_HALF_HEIGHT, SUCCESS_RADIUS

    assert (SUCCESS_RADIUS, SUCCESS_HALF_HEIGHT) == (0.05, 0.04)
    env = gym.make("psrab/PandaReach-v0")
    env.reset(seed=0)
    sim = env.unwrapped.sim
    for offset, inside in [
        ((0.049, 0, 0), True),
        ((0.0, 0.0, 0.039), True),
        ((0.051, 0, 0), False),
        ((0, 0, 0.041), False),
    ]:
        sim.layout["target"][0] = sim.tip[0] - np.array(offset)
        outcome, _ = sim.step(np.zeros((1, 8)))
        sim.layout["target"][0] = sim.tip[0] - np.array(offset)
        outcome = sim.initial_outcome()
        assert bool(outcome.success[0]) is inside, offset
    assert task.episode_steps == 40


def test_pick_and_lift_reward_by_hand():
    env = gym.make("psrab/PandaPickAndLift-v0")
    obs, _ = env.reset(seed=5)
    cube = obs[env.unwrapped.sim.observation_layout["cube_pose"]][:3].astype(float)
    _, reward, _, _, info = env.step(np.zeros(8))
    assert not info["grasped"]
    expected = 0.1 / np.linalg.norm(info["tip_position"] - info["cube_position"])
    assert reward == pytest.approx(expected)
    assert np.linalg.norm(info["cube_position"] - cube) < 1e-3  # the cube rests on the table
    assert env.unwrapped.task.episode_steps == 100


@pytest.mark.parametrize("task", TASK_NAMES)
def test_same_seed_same_trajectory(task):
    def rollout(seed):
        env = gym.make(ENV_IDS[task])
        env.action_space.seed(seed)
        observations = [env.reset(seed=seed)[0]]
        for _ in range(15):
            observations.append(env.step(env.action_space.sample())[0])
        return np.array(observations)

    np.testing.assert_array_equal(rollout(7), rollout(7))
    assert not np.array_equal(rollout(7), rollout(8))


@pytest.mark.parametrize("task", TASK_NAMES)
@pytest.mark.parametrize("nthread", [0, 2])
def test_batched_equals_single_envs(task, nthread):
    seeds, steps = [11, 12, 13], 12
    actions = np.random.default_rng(0).uniform(-1, 1, (steps, len(seeds), 8))
    batched = BatchedRedundantActionBias(BatchedArmEnv(task, len(seeds), nthread=nthread), OBJECTIVE_OF[task])
    batch_obs = [batched.reset(seed=seeds)[0]]
    batch_info = []
    for t in range(steps):
        obs, _, _, _, info = batched.step(actions[t])
        batch_obs.append(obs)
        batch_info.append(info)
    for i, seed in enumerate(seeds):
        env = RedundantActionBias(gym.make(ENV_IDS[task]), OBJECTIVE_OF[task])
        single = [env.reset(seed=seed)[0]]
        for t in range(steps):
            obs, _, _, _, info = env.step(actions[t, i])
            single.append(obs)
            np.testing.assert_array_equal(info["bias"], batch_info[t]["bias"][i])
            assert info["secondary_loss"] == batch_info[t]["secondary_loss"][i]
        np.testing.assert_array_equal(np.array(single), np.array(batch_obs)[:, i])


def test_batched_reset_mask_restarts_only_selected_envs():
    env = BatchedArmEnv("reach", 3, nthread=0)
    env.reset(seed=[1, 2, 3])
    for _ in range(40):
        _, _, _, truncated, _ = env.step(np.zeros((3, 8)))
    assert truncated.all()
    before = env.sim.state.copy()
    env.reset(seed=[None, 9, None], options={"reset_mask": np.array([False, True, False])})
    np.testing.assert_array_equal(env.sim.state[[0, 2]], before[[0, 2]])
    assert env.steps.tolist() == [40, 0, 40]


@pytest.mark.parametrize(
    ("action", "message"),
    [
        (np.full(8, np.nan), "must be finite"),
        (np.array([0, 0, np.inf, 0, 0, 0, 0, 0]), "must be finite"),
        (np.zeros(7), r"shape \(8,\)"),
        (np.zeros((2, 8)), r"shape \(8,\)"),
    ],
)
@pytest.mark.parametrize("wrapped", [False, True])
def test_bad_actions_are_refused_and_leave_the_state_untouched(action, message, wrapped):
    env = gym.make("psrab/PandaReach-v0")
    if wrapped:
        env = RedundantActionBias(env)
    env.reset(seed=0)
    env.step(np.full(8, 0.3))
    before = env.unwrapped.sim.state.copy()
    with pytest.raises(ValueError, match=message):
        env.step(action)
    np.testing.assert_array_equal(env.unwrapped.sim.state, before)


def test_unknown_names_are_refused():
    with pytest.raises(ValueError, match=r"unknown task 'push'; choose one of \['pick-and-lift', 'reach'"):
        make_task("push", PANDA)
    with pytest.raises(ValueError, match="unknown secondary objective"):
        RedundantActionBias(gym.make("psrab/PandaReach-v0"), "upright")
    with pytest.raises(ValueError, match="render_mode"):
        gym.make("psrab/PandaReach-v0", render_mode="ascii")


def test_diverging_simulation_truncates_with_finite_observations():
    env = gym.make("psrab/PandaReach-v0")
    env.reset(seed=0)
    sim = env.unwrapped.sim
    sim.state[0, 1 + sim.model.nq] = 1e9  # joint1 spinning at 1e9 rad/s: the integration blows up
    obs, _, terminated, truncated, info = env.step(np.zeros(8))
    assert info["sim_unstable"] and truncated and not terminated
    assert np.all(np.isfinite(obs))


@pytest.mark.parametrize("task", TASK_NAMES)
def test_rgb_rendering(task):
    env = gym.make(ENV_IDS[task], render_mode="rgb_array", width=160, height=120)
    env.reset(seed=0)
    try:
        frame = env.render()
    except Exception as error:  # no OpenGL on this machine: .ci/run installs Mesa, so CI renders
        if "gl" not in str(error).lower():
            raise
        pytest.skip(f"no offscreen OpenGL here ({error}); install libegl1 libgl1-mesa-dri or libosmesa6")
    assert frame.shape == (120, 160, 3) and frame.dtype == np.uint8
    assert frame.std() > 5  # a real picture, not a blank
    env.close()


def test_table_contact_of_the_pads_alone_is_not_arm_contact():
    """Joint 2 forward with the wrist as it is: the fingertips touch the table first (table contact only);
    with joint 4 opening too, the hand comes down flat and touches it (arm contact)."""
    env = gym.make("psrab/PandaReach-v0")
    first = {}
    for name, action in (("pads", [0, 1, 0, 1, 0, 0, 0, -1]), ("hand", [0, 1, 0, -1, 0, 0, 0, -1])):
        env.reset(seed=0)
        for step in range(40):
            _, _, _, _, info = env.step(np.array(action, dtype=float))
            assert not info["arm_table_contact"] or info["table_contact"]
            for key in ("table_contact", "arm_table_contact"):
                if info[key]:
                    first.setdefault((name, key), step)
    assert ("pads", "table_contact") in first and ("pads", "arm_table_contact") not in first
    assert first[("hand", "arm_table_contact")] == first[("hand", "table_contact")]
