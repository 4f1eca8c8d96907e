"""A Gymnasium task's control cost summed apart from its return: Pusher-v5's ``reward_ctrl`` (the cost of the torque
the env executed, the bias's included) over each evaluated and collected episode, stored in ``final_episodes.npz``
as ``sum_reward_ctrl``, re-measured for published runs by ``psrab evaluate --final``; psrab's own tasks have none."""

from __future__ import annotations

import json

import gymnasium as gym
import numpy as np
import pytest

from psrab.learn.metrics import SUM_INFO_KEYS
from psrab.learn.replay import ReplayBuffer
from psrab.learn.td3_collect import CompletedEpisodes, TD3Collector
from psrab.run.config import BiasConfig, preset, replace, to_dict
from psrab.run.env_from_config import make_env
from psrab.run.evaluate import episode_env
from psrab.run.experiment import finish_run, measure_finished_run
from psrab.run.final_measures import FINAL_EPISODES_FILE, FINAL_MEASURES_FILE
from psrab.run.policy import Policy
from psrab.run.seeds import VALIDATION_SEED
from psrab.run.validation import validation_episodes

Q_REF = (0.3, 0.3, 0.3, -0.5, 0.3, -0.5, 0.3)
"""As tests/integrations/test_gymnasium_task.py: a reference a few tenths of a rad from Pusher's reset pose."""


def pusher_config(runs_dir, objective: str = "reference"):
    config = preset("quick", "td3", "Pusher-v5")
    bias = BiasConfig(objective, reference_pose=Q_REF)
    return replace(config, runs_dir=str(runs_dir), run_name="run", num_envs=4, bias=bias, nthread=0)


def random_policy(seed: int = 0) -> Policy:
    """A 23-8-7 policy with weights large enough that its torques differ from step to step."""
    sizes = (23, 8, 7)
    rng = np.random.default_rng(seed)
    return Policy(rng.normal(0, 0.5, 23 * 8 + 8 + 8 * 7 + 7).astype(np.float32), sizes, "tanh")


def single_env_episode(config, policy: Policy, seed: int) -> tuple[float, float, float]:
    """One greedy episode on one env: (return, sum of reward_ctrl, sum of reward_dist + reward_near)."""
    env = episode_env(config)
    obs, _ = env.reset(seed=seed)
    total = ctrl = task = 0.0
    done = False
    while not done:
        obs, reward, terminated, truncated, info = env.step(policy(obs[None])[0])
        total, ctrl, task = total + reward, ctrl + info["reward_ctrl"], task + info["reward_dist"] + info["reward_near"]
        done = terminated or truncated
    env.close()
    return total, ctrl, task


def test_sum_info_keys_are_the_control_cost():
    assert SUM_INFO_KEYS == ("reward_ctrl",)


def test_evaluated_pusher_episodes_sum_the_executed_torques_control_cost(tmp_path):
    """Batched validation episodes (3 envs, 4 episodes: the second chunk padded) against one env stepped by hand: the
    sum is the episode's own, and return less it is Pusher's distance terms."""
    config, policy = pusher_config(tmp_path), random_policy()
    env = make_env(config, 3, shaped=False)
    evaluation = validation_episodes(env, policy, 4)
    env.close()
    assert sorted(evaluation.sum_info) == ["reward_ctrl"] and evaluation.sum_info["reward_ctrl"].shape == (1, 4)
    for i in range(4):
        total, ctrl, task = single_env_episode(config, policy, VALIDATION_SEED + i)
        assert evaluation.returns[0, i] == pytest.approx(total, rel=1e-9)
        assert evaluation.sum_info["reward_ctrl"][0, i] == pytest.approx(ctrl, rel=1e-9)
        assert evaluation.returns[0, i] - evaluation.sum_info["reward_ctrl"][0, i] == pytest.approx(task, rel=1e-9)
    assert np.all(evaluation.sum_info["reward_ctrl"] < -1.0)  # 100 steps of -0.1 |tau|^2: not a single step's


def test_psrabs_own_tasks_sum_nothing(tmp_path):
    config = replace(preset("quick", "td3", "reach"), runs_dir=str(tmp_path), num_envs=2, nthread=0)
    policy = Policy(np.zeros(config_obs(config) * 8 + 8 + 8 * 8 + 8, np.float32), (config_obs(config), 8, 8), "relu")
    env = make_env(config, 2, shaped=False)
    evaluation = validation_episodes(env, policy, 2)
    env.close()
    assert evaluation.sum_info == {} and sorted(evaluation.final_info) == ["is_success", "l1", "secondary_loss"]


def config_obs(config) -> int:
    env = make_env(config, None, shaped=False)
    size = env.observation_space.shape[0]
    env.close()
    return size


class RewardCtrlRecorder(gym.vector.VectorWrapper):
    """Keeps every step's ``reward_ctrl`` (B,) as the env reported it (the collector's own view of the episodes)."""

    def __init__(self, env):
        super().__init__(env)
        self.steps: list[np.ndarray] = []

    def step(self, actions):
        result = self.env.step(actions)
        self.steps.append(np.asarray(result[4]["reward_ctrl"], float).copy())
        return result


def test_collected_pusher_episodes_sum_their_control_cost(tmp_path):
    """TD3's collection (warm-up: random torques): each ended episode's sum is the sum of what the env reported."""
    config = pusher_config(tmp_path)
    env = RewardCtrlRecorder(make_env(config, 2))
    collector = TD3Collector(env, ReplayBuffer(500, 23, 7), config.td3, seed=0, warmup_steps=10_000)
    ended = [collector.step(None, 1.0) for _ in range(100)]  # the warm-up's random actions need no actor
    env.close()
    last = ended[-1]
    assert all(e.returns.size == 0 for e in ended[:-1]) and last.returns.size == 2
    np.testing.assert_allclose(last.sum_info["reward_ctrl"], np.sum(env.steps, axis=0), rtol=1e-12)
    assert np.all(last.sum_info["reward_ctrl"] < -1.0)


def test_concatenated_worker_results_leave_a_sum_a_worker_lacks_unknown():
    ray_module = pytest.importorskip("psrab.scale.ray", reason="the Ray backend needs the [ray] extra")
    part = CompletedEpisodes(
        np.zeros(2), np.ones(2, np.int64), np.arange(2), {}, {}, {"reward_ctrl": np.array([-1.0, -2.0])}
    )
    other = CompletedEpisodes(np.zeros(1), np.ones(1, np.int64), np.arange(1), {}, {}, {})
    joined = ray_module.concatenate_results([part, other])
    np.testing.assert_array_equal(joined.sum_info["reward_ctrl"], [-1.0, -2.0, np.nan])


def written_run(tmp_path, objective: str = "reference"):
    config = pusher_config(tmp_path, objective)
    run = tmp_path / "run"
    run.mkdir()
    (run / "config.json").write_text(json.dumps(to_dict(config)))
    random_policy().save(run / "policy.npz", {})
    return config, run


def test_final_episodes_store_the_control_cost_and_evaluate_final_adds_it_to_runs_without(tmp_path):
    """finish_run stores sum_reward_ctrl; a run written before (the published ones) gets it from psrab evaluate
    --final, which re-runs the same episodes: every stored array stays as it was, even where the re-run's rounding
    differs."""
    config, run = written_run(tmp_path)
    finish_run(config, 4)
    with np.load(run / FINAL_EPISODES_FILE) as archive:
        written = dict(archive)
    assert sorted(written) == ["final_l1", "final_secondary_loss", "lengths", "returns", "sum_reward_ctrl"]
    _, ctrl, _ = single_env_episode(config, random_policy(), VALIDATION_SEED + 3)
    # 4 envs batched: the float32 policy rounds differently from one env's, and 100 steps carry that to ~1e-5
    assert written["sum_reward_ctrl"][3] == pytest.approx(ctrl, rel=1e-4)
    written["returns"] = written["returns"] * (1 + 1e-7)  # another machine's float rounding: within REPRODUCED
    np.savez(run / FINAL_EPISODES_FILE, **{k: v for k, v in written.items() if k != "sum_reward_ctrl"})
    measure_finished_run(run)
    with np.load(run / FINAL_EPISODES_FILE) as archive:
        again = dict(archive)
    assert sorted(again) == sorted(written)
    for key, value in written.items():
        np.testing.assert_array_equal(again[key], value, err_msg=key)


def test_evaluate_final_adds_nothing_to_episodes_that_no_longer_reproduce_and_says_so(tmp_path):
    """Stored returns that the policy no longer gives (the env or the bias changed since the run): final_episodes.npz
    is left as it was, without the control cost, and a warning names the array and the largest difference; the
    measures are written as before."""
    config, run = written_run(tmp_path, "none")
    finish_run(config, 4)
    with np.load(run / FINAL_EPISODES_FILE) as archive:
        changed = {key: archive[key] for key in ("returns", "lengths", "final_l1", "final_secondary_loss")}
    changed["returns"] = changed["returns"] + np.array([0.0, 0.5, 0.0, 0.0])
    np.savez(run / FINAL_EPISODES_FILE, **changed)
    before = (run / FINAL_EPISODES_FILE).read_bytes()
    (run / FINAL_MEASURES_FILE).unlink()
    with pytest.warns(UserWarning, match=r"returns differs .* by up to 0\.5.* left as it was, without sum_reward_ctrl"):
        measure_finished_run(run)
    assert (run / FINAL_EPISODES_FILE).read_bytes() == before
    with np.load(run / FINAL_MEASURES_FILE) as measures:
        np.testing.assert_array_equal(measures["seeds"], VALIDATION_SEED + np.arange(4))
