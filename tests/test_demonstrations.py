"""Scripted demonstrations in TD3's warm-up buffer: what goes in, and when it is refused."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from psrab.learn.replay import ReplayBuffer
from psrab.learn.td3 import TD3Config
from psrab.report.demonstrator import demonstrator_outcomes
from psrab.run.agents.td3 import TD3Learner
from psrab.run.config import preset, replace
from psrab.run.demonstrations import CONTROLLERS, add_demonstrations
from psrab.run.env_from_config import make_env


def test_the_buffer_gets_the_unbiased_actions_of_successful_scripted_episodes():
    config = preset("quick", "td3", "pick-and-lift")
    config = replace(config, num_envs=4, nthread=0, bias=dataclasses.replace(config.bias, objective="reference"))
    buffer = ReplayBuffer(1000, 35, 8)
    two = TD3Config(demo_episodes=2)
    attempts = add_demonstrations(make_env(config, 4), buffer, "pick-and-lift", two, first_seed=100)
    # Replay the four scripted episodes one by one through a biased single env: the buffer holds the first two
    # successful ones, with the controller's actions (not the executed a + s b) and the env's rewards.
    expected, biases = [], []
    for seed in range(100, 100 + attempts):
        env, controller = make_env(config, 1), CONTROLLERS["pick-and-lift"]()
        env.reset(seed=[seed])
        actions, rewards, success = [], [], False
        for _ in range(100):
            actions.append(controller(env.unwrapped)[0])
            _, reward, _, _, info = env.step(actions[-1][None])
            rewards.append(reward[0])
            biases.append(np.abs(info["bias"]).max())
            success |= bool(info["is_success"][0])
        if success:
            expected.append((np.array(actions, np.float32), np.array(rewards, np.float32)))
        env.close()
    data = buffer.state_dict()
    assert buffer.size == 200 and len(expected) >= 2
    for k, (actions, rewards) in enumerate(expected[:2]):
        np.testing.assert_array_equal(data["action"][100 * k : 100 * (k + 1)], actions)
        np.testing.assert_array_equal(data["reward"][100 * k : 100 * (k + 1)], rewards)
    np.testing.assert_array_equal(data["terminated"][:200], 0.0)
    assert max(biases) > 0.1  # the executed actions differed from the stored ones


def test_n_step_demonstrations_sum_the_rewards_of_the_same_episodes():
    config = replace(preset("quick", "td3", "pick-and-lift"), num_envs=2, nthread=0)
    one, three = ReplayBuffer(1000, 35, 8), ReplayBuffer(1000, 35, 8)
    add_demonstrations(make_env(config, 2), one, "pick-and-lift", TD3Config(demo_episodes=1), first_seed=100)
    three_step = TD3Config(demo_episodes=1, n_step=3, gamma=0.5)
    add_demonstrations(make_env(config, 2), three, "pick-and-lift", three_step, first_seed=100)
    rewards, got = one.state_dict()["reward"], three.state_dict()
    assert three.size == 100  # one transition per step, the last two spanning 2 and 1 steps
    np.testing.assert_array_equal(got["horizon"], [3.0] * 98 + [2.0, 1.0])
    padded = np.concatenate([rewards, [0.0, 0.0]])
    np.testing.assert_allclose(got["reward"], padded[:-2] + 0.5 * padded[1:-1] + 0.25 * padded[2:], rtol=1e-6)
    np.testing.assert_array_equal(got["next_obs"][:98], one.state_dict()["next_obs"][2:])


def test_demonstrations_count_apart_from_the_warmup_and_sit_in_the_checkpointed_buffer():
    config = preset("quick", "td3", "pick-and-lift")
    config = replace(config, num_envs=2, nthread=0, td3=dataclasses.replace(config.td3, demo_episodes=2))
    learner = TD3Learner(config, make_env(config, 2))
    assert "200 transitions of 2 successful scripted episodes" in learner.prepare()
    assert learner.buffer.size == learner.demo_transitions == 200
    assert learner.warmup_size == config.td3.warmup_steps + 200
    learner.advance()  # still the random warm-up: the agent's own first transitions follow the demonstrations
    assert learner.buffer.size == 202 and learner.env_steps == 2


def test_tasks_without_a_scripted_controller_refuse_demonstrations():
    config = preset("quick", "td3", "reach-obstacle")
    with pytest.raises(
        ValueError, match=r"task 'reach-obstacle' has none; tasks with one: pick-and-lift, reach, robosuite:Lift/ROBOT"
    ):
        replace(config, td3=dataclasses.replace(config.td3, demo_episodes=5))
    with pytest.raises(ValueError, match="demo_episodes must be >= 0, got -1"):
        dataclasses.replace(config.td3, demo_episodes=-1)


def test_the_tilt_gain_is_pick_and_lifts_and_not_negative():
    reach = preset("quick", "td3", "reach")
    with pytest.raises(
        ValueError, match=r"td3\.demo_tilt_gain applies to pick-and-lift's demonstrator only, not to 'reach'"
    ):
        replace(reach, td3=dataclasses.replace(reach.td3, demo_tilt_gain=3.0))
    with pytest.raises(ValueError, match="demo_tilt_gain must be >= 0 1/s"):
        dataclasses.replace(reach.td3, demo_tilt_gain=-1.0)


INCLINED_POSE = (-0.3, -0.82, 0.0, -2.15, -1.0, 1.75, 0.75)  # configs/fig5_inclined.toml


def test_a_demonstrator_leaving_the_tilt_to_the_bias_grasps_under_it_and_from_the_inclined_side():
    """Steering the hand's whole orientation fights the paper's bias (alpha 1) and fails on most cubes within 0.5 m
    of the base; steering its yaw alone, with the tilt at gain 3 in the nullspace, succeeds with and without the
    bias, and the inclined reference turns its grasps towards the reference's side (negative tilts)."""
    base = preset("quick", "td3", "pick-and-lift")

    def outcomes(tilt_gain: float | None, objective: str, pose: tuple[float, ...] = ()) -> dict[str, np.ndarray]:
        bias = dataclasses.replace(base.bias, objective=objective, reference_pose=pose)
        td3 = dataclasses.replace(base.td3, demo_tilt_gain=tilt_gain)
        return demonstrator_outcomes(replace(base, bias=bias, td3=td3), episodes=50)

    steered, free = outcomes(None, "reference"), outcomes(3.0, "reference")
    unbiased, inclined = outcomes(3.0, "none"), outcomes(3.0, "reference", INCLINED_POSE)
    print(
        f"success: steered {steered['success'].mean():.2f}, tilt left to the bias {free['success'].mean():.2f}, "
        f"no bias {unbiased['success'].mean():.2f}; median tilt upright {np.nanmedian(free['tilt']):.1f} deg, "
        f"inclined {np.nanmedian(inclined['tilt']):.1f} deg"
    )
    assert steered["success"].mean() <= 0.6
    assert free["success"].mean() >= 0.9 and unbiased["success"].mean() >= 0.9
    assert np.nanmedian(inclined["tilt"]) < np.nanmedian(free["tilt"]) - 5.0


def test_behaviour_cloning_keeps_the_demonstrations_through_a_full_buffer():
    config = preset("quick", "td3", "reach")
    td3 = dataclasses.replace(
        config.td3,
        hidden_sizes=(16, 16),
        batch_size=16,
        demo_episodes=2,
        bc_weight=1.0,
        buffer_capacity=200,
        warmup_steps=20,
    )
    config = replace(config, num_envs=2, nthread=0, td3=td3)
    learner = TD3Learner(config, make_env(config, 2))
    learner.prepare()
    demos = {k: np.asarray(v)[:80].copy() for k, v in learner.buffer.state_dict().items() if np.ndim(v)}
    actor = np.asarray(learner.state.actor[0]["W"]).copy()
    for _ in range(150):  # 300 agent transitions through the 120 slots after the demonstrations
        learner.advance()
    held = learner.buffer.state_dict()
    for name, values in demos.items():
        np.testing.assert_array_equal(np.asarray(held[name])[:80], values)
    assert not np.array_equal(np.asarray(learner.state.actor[0]["W"]), actor)
    with pytest.raises(ValueError, match="bc_weight must be >= 0 and needs demonstrations"):
        dataclasses.replace(td3, demo_episodes=0)


def test_noisy_demonstrations_store_the_executed_noisy_actions_and_still_succeed():
    config = preset("quick", "td3", "reach")
    config = replace(config, num_envs=4, nthread=0)
    clean, noisy = ReplayBuffer(1000, 27, 8), ReplayBuffer(1000, 27, 8)
    add_demonstrations(make_env(config, 4), clean, "reach", TD3Config(demo_episodes=4), first_seed=100)
    add_demonstrations(make_env(config, 4), noisy, "reach", TD3Config(demo_episodes=4, demo_noise=0.1), first_seed=100)
    deviation = noisy.state_dict()["action"][:40, :7] - clean.state_dict()["action"][:40, :7]
    assert 0.05 < np.std(deviation) < 0.2  # the first step's perturbation is N(0, 0.1), later ones compound
    np.testing.assert_array_equal(noisy.state_dict()["action"][:, 7], clean.state_dict()["action"][:, 7])
    with pytest.raises(ValueError, match=r"demo_noise must be >= 0, got -0\.1"):
        dataclasses.replace(config.td3, demo_noise=-0.1)
