"""Training runs: TD3 or OpenAI-ES on a psrab task, validated, logged, checkpointed, resumable.

A run writes ``<runs_dir>/<name>/``: ``config.json`` (the resolved configuration), ``metrics.csv`` and
``tensorboard/`` (one row per validation, paper Fig. 2), ``checkpoint.npz`` (everything needed to
continue: parameters, optimiser states, replay buffer, RNG states, counters) and ``policy.npz`` (the
final greedy policy). A validation (and a checkpoint) falls every ``validation.interval_episodes``
training episodes, always between whole rounds of episodes, so a run resumed from its last checkpoint
repeats exactly what the interrupted run did and ends with bit-identical parameters.
"""

from __future__ import annotations

import itertools
import json
import sys
import time
from pathlib import Path
from typing import Any

import jax
import numpy as np
from gymnasium.vector import VectorEnv

from psrab.learn.networks import flatten_mlp
from psrab.learn.openai_es import (
    LocalEvaluator,
    OffspringEvaluator,
    ask,
    es_init,
    es_state_from_arrays,
    es_state_to_arrays,
    policy_layer_sizes,
    tell,
)
from psrab.learn.replay import ReplayBuffer
from psrab.learn.td3 import (
    HIDDEN_ACTIVATION,
    epsilon_schedule,
    td3_init,
    td3_state_from_arrays,
    td3_state_to_arrays,
    td3_update_steps,
)
from psrab.learn.td3_collect import ExperienceCollector, TD3Collector
from psrab.run.checkpoint import CheckpointError, load_checkpoint, save_checkpoint
from psrab.run.config import TrainConfig, read_run_config, replace, to_dict
from psrab.run.demonstrations import add_demonstrations
from psrab.run.environment import make_env
from psrab.run.log import MetricsLog, progress_bar
from psrab.run.policy import Policy
from psrab.run.validation import METRICS, validate

TRAINING_SEED_STRIDE = 10_000_000
"""Training episode seeds of run seed s start at s * TRAINING_SEED_STRIDE (validation seeds lie above 1e9)."""
DEMONSTRATION_SEED_OFFSET = TRAINING_SEED_STRIDE // 2
"""Scripted demonstrations of run seed s start at seed s * TRAINING_SEED_STRIDE + this offset."""


class TD3Learner:
    """TD3 with ``num_envs`` workers feeding one replay buffer; one ``advance`` = one step of every worker."""

    def __init__(self, config: TrainConfig, env: VectorEnv):
        self.config, self.env = config, env
        td3 = config.td3
        self.obs_dim = int(env.single_observation_space.shape[0])
        self.act_dim = int(env.single_action_space.shape[0])
        self.state = td3_init(jax.random.PRNGKey(config.seed), self.obs_dim, self.act_dim, td3)
        self.buffer = ReplayBuffer(td3.buffer_capacity, self.obs_dim, self.act_dim)
        self.demo_transitions = td3.demo_episodes * env.unwrapped.task.episode_steps
        """Transitions of scripted demonstrations at the head of the buffer (episodes run full length)."""
        self.warmup_size = td3.warmup_steps + self.demo_transitions
        """Buffer size at which the random warm-up ends and the updates begin."""
        collector_args: dict[str, Any] = {
            "seed": config.seed + 1,
            "warmup_steps": self.warmup_size,
            "exploration_noise": td3.exploration_noise,
            "first_episode_seed": config.seed * TRAINING_SEED_STRIDE,
        }
        self.collector: ExperienceCollector
        if config.backend == "ray":
            from psrab.scale.ray import make_td3_collector

            self.collector = make_td3_collector(config, self.buffer, **collector_args)
        else:
            self.collector = TD3Collector(env, self.buffer, **collector_args)
        self.rng = np.random.default_rng(config.seed + 2)
        self.episodes = 0
        self.total_steps = config.total_episodes * env.unwrapped.task.episode_steps

    @property
    def env_steps(self) -> int:
        return self.collector.env_steps

    def add_demonstrations(self) -> int:
        """Fill the head of the buffer with ``td3.demo_episodes`` successful scripted episodes (a fresh run
        only); return the scripted episodes run."""
        if not self.config.td3.demo_episodes:
            return 0
        seed = self.config.seed * TRAINING_SEED_STRIDE + DEMONSTRATION_SEED_OFFSET
        return add_demonstrations(self.env, self.buffer, self.config.task, self.config.td3.demo_episodes, seed)

    def advance(self) -> list[dict[str, np.ndarray]]:
        """Step all workers once, update the critics once per transition; return the episodes that ended."""
        td3 = self.config.td3
        exploring = max(self.collector.env_steps - td3.warmup_steps, 0)
        epsilon = epsilon_schedule(
            exploring, max(self.total_steps - td3.warmup_steps, 1), td3.epsilon_start, td3.epsilon_end
        )
        completed = self.collector.step(self.state.actor, epsilon)
        if self.buffer.size >= max(self.warmup_size, td3.batch_size):
            batches = self.buffer.sample(self.rng, td3.batch_size, num_batches=self.collector.num_envs)
            self.state, _ = td3_update_steps(self.state, batches, td3)
        self.episodes += len(completed.returns)
        return [
            {
                "returns": completed.returns,
                **completed.final_info,
                **{f"any_{k}": v for k, v in completed.any_info.items()},
            }
        ]

    def policy(self) -> Policy:
        sizes = (self.obs_dim, *self.config.td3.hidden_sizes, self.act_dim)
        return Policy(np.asarray(flatten_mlp(self.state.actor)), sizes, HIDDEN_ACTIVATION)

    def arrays(self) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        arrays = {f"td3.{k}": v for k, v in td3_state_to_arrays(self.state).items()}
        arrays.update({f"buffer.{k}": np.asarray(v) for k, v in self.buffer.state_dict().items()})
        arrays.update({f"collector.{k}": np.asarray(v) for k, v in self.collector.state_dict().items()})
        return arrays, {"episodes": self.episodes, "sampling_rng": self.rng.bit_generator.state}

    def restore(self, arrays: dict[str, np.ndarray], header: dict[str, Any]) -> None:
        def part(prefix: str) -> dict[str, np.ndarray]:
            return {k[len(prefix) :]: v for k, v in arrays.items() if k.startswith(prefix)}

        self.state = td3_state_from_arrays(part("td3."), self.obs_dim, self.act_dim, self.config.td3)
        self.buffer.load_state_dict(part("buffer."))
        self.collector.load_state_dict(part("collector."))
        self.rng.bit_generator.state = header["sampling_rng"]
        self.episodes = int(header["episodes"])


class ESLearner:
    """OpenAI-ES; one ``advance`` = one generation (population x N episodes on N shared task seeds).

    The offspring are evaluated by ``evaluator`` (default: a :class:`LocalEvaluator` over ``env``).
    """

    def __init__(self, config: TrainConfig, env: VectorEnv, evaluator: OffspringEvaluator | None = None):
        self.config, self.env = config, env
        self.obs_dim = int(env.single_observation_space.shape[0])
        self.act_dim = int(env.single_action_space.shape[0])
        self.layer_sizes = policy_layer_sizes(self.obs_dim, self.act_dim, config.es)
        self.state = es_init(jax.random.PRNGKey(config.seed), self.obs_dim, self.act_dim, config.es, config.seed)
        self.evaluator = LocalEvaluator(env, config.es) if evaluator is None else evaluator
        self.episodes = 0
        self.env_steps = 0

    def task_seeds(self, generation: int) -> list[int]:
        """The N task seeds every offspring of ``generation`` is evaluated on."""
        n = self.config.es.episodes_per_offspring
        first = self.config.seed * TRAINING_SEED_STRIDE + generation * n
        return list(range(first, first + n))

    def advance(self) -> list[dict[str, np.ndarray]]:
        """Evaluate one generation and update the search distribution; return its episodes' results."""
        es = self.config.es
        specs = ask(self.state, es)
        seeds = self.task_seeds(self.state.generation)
        evaluation = self.evaluator.evaluate(self.state, specs, seeds)
        self.state = tell(self.state, specs, evaluation.fitness, es)
        self.evaluator.sync(self.state)
        self.episodes += evaluation.returns.size
        self.env_steps += int(evaluation.lengths.sum())
        return [
            {
                "returns": evaluation.returns.ravel(),
                **{k: v.ravel() for k, v in evaluation.final_info.items()},
                **{f"any_{k}": v.ravel() for k, v in evaluation.any_info.items()},
            }
        ]

    def policy(self) -> Policy:
        return Policy(np.asarray(self.state.theta), self.layer_sizes, self.config.es.hidden_activation)

    def arrays(self) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        arrays = {f"es.{k}": v for k, v in es_state_to_arrays(self.state).items()}
        return arrays, {"episodes": self.episodes, "env_steps": self.env_steps}

    def restore(self, arrays: dict[str, np.ndarray], header: dict[str, Any]) -> None:
        state = es_state_from_arrays({k[3:]: v for k, v in arrays.items() if k.startswith("es.")})
        if state.theta.shape != self.state.theta.shape:
            raise CheckpointError(
                f"checkpoint policy has {state.theta.shape[0]} parameters, this run's has {self.state.theta.shape[0]}"
            )
        self.state = state
        self.episodes, self.env_steps = int(header["episodes"]), int(header["env_steps"])
        self.evaluator.sync(self.state)


def _training_summary(results: list[dict[str, np.ndarray]]) -> dict[str, float]:
    """Training-episode means since the last validation (exploring policy / offspring)."""

    def mean(key: str) -> float:
        values = [r[key] for r in results if key in r and len(r[key])]
        return float(np.nanmean(np.concatenate(values))) if values else float("nan")

    return {
        "train_success_rate": mean("any_is_success"),
        "train_grasp_rate": mean("any_grasped"),
        "train_episode_return": mean("returns"),
        "train_l1": mean("l1"),
    }


def checkpoint_expectation(config: TrainConfig, learner: Any) -> dict[str, Any]:
    """Header entries a checkpoint must match to continue this run."""
    hidden = config.td3.hidden_sizes if config.algorithm == "td3" else config.es.hidden_sizes
    return {
        "algorithm": config.algorithm,
        "task": config.task,
        "bias": config.bias.objective,
        "obs_dim": learner.obs_dim,
        "act_dim": learner.act_dim,
        "hidden_sizes": list(hidden),
    }


def train(
    config: TrainConfig,
    resume: bool = False,
    show_progress: bool = True,
    stop_after: int | None = None,
    extend_to: int | None = None,
) -> Path:
    """Run (or continue, with ``resume``) the training ``config`` describes; return the run folder.

    Args:
        config: the run's configuration (when resuming, the one in the run's ``config.json`` is used).
        resume: continue from ``checkpoint.npz`` of the existing run folder.
        show_progress: draw a progress bar on stderr.
        stop_after: stop (as if killed) after this many validations of this call; for tests.
        extend_to: with ``resume``, train on to this many episodes in all (at least the run's ``total_episodes``);
            ``config.json`` records the new total. TD3's epsilon schedule stretches over the new total.
    Raises:
        FileExistsError: a new run would overwrite an existing one.
        CheckpointError: the checkpoint is corrupt or belongs to another kind of run.
    """
    run_dir = Path(config.runs_dir) / config.name
    if resume:
        config = replace(read_run_config(run_dir), runs_dir=config.runs_dir)
        if extend_to is not None:
            if extend_to < config.total_episodes:
                raise ValueError(
                    f"a run can be extended, not shortened: {extend_to} < {config.total_episodes} episodes"
                )
            config = replace(config, total_episodes=extend_to)
            (run_dir / "config.json").write_text(json.dumps(to_dict(config), indent=2))
    elif extend_to is not None:
        raise ValueError("extend_to applies to a resumed run")
    elif run_dir.exists() and any(run_dir.iterdir()):
        if config.run_name:
            raise FileExistsError(f"run folder {run_dir} exists: continue it with --resume, or pick another --run-name")
        run_dir = next(  # an unnamed run never overwrites an earlier one: it takes the next free suffix
            path for n in itertools.count(2) if not (path := Path(f"{run_dir}-{n}")).exists()
        )
        config = replace(config, run_name=run_dir.name)  # so that --resume finds this folder
    checkpoint_path = run_dir / "checkpoint.npz"
    run_dir.mkdir(parents=True, exist_ok=True)
    if not resume:
        (run_dir / "config.json").write_text(json.dumps(to_dict(config), indent=2))

    env = make_env(config, config.num_envs)
    validation_env = make_env(config, min(config.num_envs, max(config.validation.episodes, 1)), shaped=False)
    evaluator = None
    if config.backend == "ray" and config.algorithm == "es":
        from psrab.scale.ray import make_evaluator

        evaluator = make_evaluator(config)
    learner: TD3Learner | ESLearner = (
        TD3Learner(config, env) if config.algorithm == "td3" else ESLearner(config, env, evaluator)
    )
    wall_time = 0.0
    if resume and checkpoint_path.exists():
        arrays, header = load_checkpoint(checkpoint_path, checkpoint_expectation(config, learner))
        learner.restore(arrays, header)
        wall_time = float(header["wall_time_s"])
    log = MetricsLog(run_dir, "episodes", keep_until=learner.episodes if resume else None)
    interval = config.validation.interval_episodes

    def validation_row(results: list[dict[str, np.ndarray]]) -> dict[str, float]:
        metrics = validate(validation_env, learner.policy(), config.validation.episodes)
        row = {"episodes": learner.episodes, "env_steps": learner.env_steps, "wall_time_s": wall_time}
        row.update({f"val_{key}": metrics[key] for key in METRICS})
        row.update(_training_summary(results))
        return row

    def save() -> None:
        arrays, header = learner.arrays()
        header.update(checkpoint_expectation(config, learner), wall_time_s=wall_time)
        save_checkpoint(checkpoint_path, arrays, header)

    if not log.rows:
        if isinstance(learner, TD3Learner) and config.td3.demo_episodes:
            started = time.perf_counter()
            attempts = learner.add_demonstrations()
            wall_time += time.perf_counter() - started
            print(
                f"{learner.demo_transitions} transitions of {config.td3.demo_episodes} successful scripted "
                f"episodes (of {attempts} run) put in the replay buffer",
                file=sys.stderr,
            )
        log.log(validation_row([]))
        save()
    bar = progress_bar(
        show_progress,
        config.total_episodes,
        learner.episodes,
        "episodes",
        f"{config.algorithm} {config.task} bias={config.bias.objective}",
    )
    results: list[dict[str, np.ndarray]] = []
    validations = 0
    next_validation = (learner.episodes // interval + 1) * interval
    try:
        while learner.episodes < config.total_episodes:
            started, before = time.perf_counter(), learner.episodes
            results += learner.advance()
            wall_time += time.perf_counter() - started
            if learner.episodes > before:
                last = log.rows[-1]
                bar.set_postfix(
                    steps=learner.env_steps,
                    val_success=f"{last['val_success_rate']:.2f}",
                    val_L1=f"{last['val_l1']:.3f}",
                    refresh=False,
                )
                bar.update(learner.episodes - before)
            if learner.episodes >= min(next_validation, config.total_episodes):
                row = validation_row(results)
                log.log(row)
                save()
                results, validations = [], validations + 1
                next_validation += interval * max(1, (learner.episodes - next_validation) // interval + 1)
                if stop_after is not None and validations >= stop_after:
                    return run_dir
    finally:
        bar.close()
        log.close()
    learner.policy().save(
        run_dir / "policy.npz", {"algorithm": config.algorithm, "task": config.task, "bias": config.bias.objective}
    )
    return run_dir
