"""The Ray backend on a real local cluster (``ray.init(num_cpus=2)``): ES evaluation bit-identical to the
local path, a worker killed mid-generation, TD3 collection, and ``train(backend="ray")`` end to end."""

from __future__ import annotations

import csv
import dataclasses
import gc
import os
import sys
import traceback
from pathlib import Path

import jax
import numpy as np
import pytest

ray = pytest.importorskip("ray", reason="the Ray backend needs the [ray] extra: pip install -e '.[ray]'")

from psrab.learn.openai_es import ESConfig  # noqa: E402
from psrab.learn.replay import ReplayBuffer  # noqa: E402
from psrab.learn.td3 import TD3Config, td3_init  # noqa: E402
from psrab.learn.td3_collect import TD3Collector  # noqa: E402
from psrab.run.agents.es import ESLearner  # noqa: E402
from psrab.run.config import TrainConfig, ValidationConfig  # noqa: E402
from psrab.run.env_from_config import make_env  # noqa: E402
from psrab.run.train import train  # noqa: E402
from psrab.scale.ray import make_evaluator, make_td3_collector  # noqa: E402

ES_CONFIG = TrainConfig(
    algorithm="es",
    num_envs=4,
    nthread=1,
    total_episodes=16,
    es=ESConfig(population_size=8, episodes_per_offspring=2, hidden_sizes=(16, 16), normalize_observations=True),
    validation=ValidationConfig(interval_episodes=16, episodes=4),
    backend="ray",
    ray_workers=2,
)
TD3_CONFIG = TrainConfig(
    algorithm="td3",
    num_envs=4,
    nthread=1,
    total_episodes=8,
    td3=TD3Config(hidden_sizes=(16, 16), warmup_steps=40, batch_size=16, buffer_capacity=1000),
    validation=ValidationConfig(interval_episodes=4, episodes=4),
    backend="ray",
    ray_workers=2,
)
GENERATIONS = 2


@pytest.fixture(scope="module", autouse=True)
def ray_cluster():
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    ray.cloudpickle.register_pickle_by_value(sys.modules[__name__])  # the worker hook below runs in the actors
    yield
    ray.shutdown()


def kill_plan_hook(directory: str):
    """A worker hook: a file ``kill-w{index}-g{generation}`` in ``directory`` makes that worker's process exit
    (once) as that evaluation starts; every start is recorded as ``started-w{index}-g{generation}``."""

    def hook(index: int, generation: int) -> None:
        folder = Path(directory)
        (folder / f"started-w{index}-g{generation}").touch()
        plan = folder / f"kill-w{index}-g{generation}"
        if plan.exists():
            plan.unlink()
            os._exit(1)

    return hook


@pytest.fixture(scope="module")
def local_generations():
    """(fitness, returns, theta) after each of GENERATIONS local generations, and the episode count."""
    config = dataclasses.replace(ES_CONFIG, backend="local")
    learner = ESLearner(config, make_env(config, config.num_envs))
    history = []
    for _ in range(GENERATIONS):
        results = learner.advance()
        history.append((results[0]["returns"], np.asarray(learner.state.theta)))
    return history, learner.episodes


class TestESEvaluator:
    @pytest.fixture(scope="class")
    def evaluator(self, tmp_path_factory):
        directory = tmp_path_factory.mktemp("kill-plan")
        evaluator = make_evaluator(ES_CONFIG, worker_hook=kill_plan_hook(str(directory)))
        evaluator.plan_directory = directory
        yield evaluator
        evaluator.close()

    def run(self, evaluator) -> tuple[list[tuple[np.ndarray, np.ndarray]], int]:
        learner = ESLearner(ES_CONFIG, make_env(ES_CONFIG, 1), evaluator)
        history = []
        for _ in range(GENERATIONS):
            results = learner.advance()
            history.append((results[0]["returns"], np.asarray(learner.state.theta)))
        return history, learner.episodes

    def test_bit_identical_to_local_and_only_seeds_after_the_first_state(self, evaluator, local_generations) -> None:
        before = dict(evaluator.stats)
        history, episodes = self.run(evaluator)
        expected, expected_episodes = local_generations
        assert episodes == expected_episodes == GENERATIONS * 8 * 2
        for (returns, theta), (want_returns, want_theta) in zip(history, expected, strict=True):
            np.testing.assert_array_equal(returns, want_returns)
            np.testing.assert_array_equal(theta, want_theta)
        # generation 0 needs the state once per worker; generation 1 runs on the workers' own `tell`
        assert evaluator.stats["state_pushes"] - before["state_pushes"] == ES_CONFIG.ray_workers
        assert evaluator.stats["resyncs"] == evaluator.stats["replacements"] == 0

    def test_worker_dying_mid_generation_is_replaced_and_only_its_share_redone(
        self, evaluator, local_generations
    ) -> None:
        plan = evaluator.plan_directory
        (plan / "kill-w0-g1").touch()
        killed = evaluator.workers[0]
        history, episodes = self.run(evaluator)
        expected, expected_episodes = local_generations
        assert not (plan / "kill-w0-g1").exists()  # the planned death happened
        assert evaluator.stats["replacements"] == 1 and evaluator.stats["redone_shares"] == 1
        assert evaluator.workers[0] != killed
        assert episodes == expected_episodes  # no generation lost or counted twice
        for (returns, theta), (want_returns, want_theta) in zip(history, expected, strict=True):
            np.testing.assert_array_equal(returns, want_returns)
            np.testing.assert_array_equal(theta, want_theta)


def test_td3_collector_workers_feed_the_buffer_in_worker_order() -> None:
    """Worker 0 of 2 reproduces a local collector of its 2 envs; worker 1, killed, is replaced and goes on."""
    config = TD3_CONFIG
    env = make_env(config, 2)
    obs_dim, act_dim = env.single_observation_space.shape[0], env.single_action_space.shape[0]
    actor = td3_init(jax.random.PRNGKey(0), obs_dim, act_dim, config.td3).actor
    args = {"seed": 1, "warmup_steps": 20, "first_episode_seed": 100}
    buffer = ReplayBuffer(1000, obs_dim, act_dim)
    collector = make_td3_collector(config, buffer, **args)
    local_buffer = ReplayBuffer(1000, obs_dim, act_dim)
    # 2 of the 4 envs: the same 5 random steps
    local = TD3Collector(env, local_buffer, config.td3, **{**args, "warmup_steps": 10})
    try:
        steps, seeds = 42, []
        for step in range(steps):
            if step == 2:
                ray.kill(collector.workers[1])
            done = collector.step(actor, 0.3)
            local.step(actor, 0.3)
            seeds += list(done.seeds)
        assert collector.stats["replacements"] == 1
        assert collector.env_steps == buffer.size == steps * 4
        data = buffer.state_dict()
        want = local_buffer.state_dict()
        for name in ("obs", "action", "reward", "next_obs"):
            rows = np.asarray(data[name]).reshape(steps, 4, -1)
            np.testing.assert_array_equal(rows[:, :2].reshape(-1, *np.shape(want[name])[1:]), want[name])
        # 40-step episodes: worker 0's first two end at step 39; worker 1's first two were dropped when it died
        # at step 2, its replacement's (the next seeds of its block: the second half of the training seeds, below
        # the demonstrations' at 5_000_000) end at step 41
        assert seeds == [100, 101, 2_500_102, 2_500_103]
        state = collector.state_dict()
        assert state["key"].shape == (2, 2) and int(state["env_steps"]) == steps * 4
    finally:
        collector.close()


def test_td3_collector_workers_write_n_step_transitions_as_a_local_collector() -> None:
    """With n_step 3, the Ray buffer holds worker 0's n-step transitions exactly as a local collector of its envs."""
    config = dataclasses.replace(TD3_CONFIG, td3=dataclasses.replace(TD3_CONFIG.td3, n_step=3, gamma=0.9))
    env = make_env(config, 2)
    obs_dim, act_dim = env.single_observation_space.shape[0], env.single_action_space.shape[0]
    actor = td3_init(jax.random.PRNGKey(0), obs_dim, act_dim, config.td3).actor
    args = {"seed": 1, "warmup_steps": 20, "first_episode_seed": 100}
    buffer, local_buffer = ReplayBuffer(1000, obs_dim, act_dim), ReplayBuffer(1000, obs_dim, act_dim)
    collector = make_td3_collector(config, buffer, **args)
    local = TD3Collector(env, local_buffer, config.td3, **{**args, "warmup_steps": 10})
    try:
        for _ in range(42):  # over the end of the 40-step episodes
            collector.step(actor, 0.3)
            local.step(actor, 0.3)
        data, want = buffer.state_dict(), local_buffer.state_dict()
        assert buffer.size == 2 * local_buffer.size == 4 * 40  # the new episodes' 2 steps still wait for a third
        local_obs = {row.tobytes() for row in np.asarray(want["obs"])}
        rows = [i for i, row in enumerate(np.asarray(data["obs"])) if row.tobytes() in local_obs]  # worker 0's
        assert set(np.asarray(data["horizon"])) == {1.0, 2.0, 3.0}
        for name in ("obs", "action", "reward", "next_obs", "terminated", "horizon"):
            np.testing.assert_array_equal(np.asarray(data[name])[rows], want[name], err_msg=name)
    finally:
        collector.close()


def metrics_rows(run_dir: Path) -> list[dict[str, str]]:
    with (run_dir / "metrics.csv").open() as f:
        return list(csv.DictReader(f))


@pytest.mark.parametrize("config", [ES_CONFIG, TD3_CONFIG], ids=["es", "td3"])
def test_train_with_ray_backend_end_to_end(config: TrainConfig, tmp_path: Path) -> None:
    """The runner's wiring (one worker each: several workers are tested above)."""
    config = dataclasses.replace(config, runs_dir=str(tmp_path), ray_workers=1)
    try:
        run_dir, failure = train(config, show_progress=False), None
    except Exception as error:  # keep no frame alive: it would hold the run's actors and their CPUs
        run_dir, failure = None, "".join(traceback.format_exception(error))
    gc.collect()
    assert failure is None, failure
    rows = metrics_rows(run_dir)
    assert float(rows[-1]["episodes"]) >= config.total_episodes
    assert len(rows) >= 2 and np.isfinite(float(rows[-1]["val_episode_return"]))
    assert (run_dir / "policy.npz").exists() and (run_dir / "checkpoint.npz").exists()
