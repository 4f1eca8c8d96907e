"""Training runs: TD3 or OpenAI-ES on a psrab task, validated, logged, checkpointed, resumable.

A run writes ``<runs_dir>/<name>/``: ``config.json`` (the resolved configuration), ``environment.json`` (the
package versions and CPU of every call that trained it, :mod:`psrab.run.environment_record`), ``metrics.csv`` and
``tensorboard/`` (one row per validation, paper Fig. 2), ``checkpoint.npz`` (everything needed to continue:
parameters, optimiser states, replay buffer, RNG states, counters), ``policy.npz`` (the final greedy policy) and
``policy_best.npz`` (the best validated one, :mod:`psrab.run.best_policy`). A validation (and a checkpoint) falls
every ``validation.interval_episodes`` training episodes, always between whole rounds of episodes, so a run resumed
from its last checkpoint repeats exactly what the interrupted run did and ends with bit-identical parameters.

:func:`train` reads top to bottom in its phases: resolve the run folder, build the learner (restored from
the checkpoint when resuming), then collect and update until a validation is due, validate, checkpoint,
and at the end save the greedy policy. A learner is anything with the :class:`Learner` interface:
:class:`TD3Learner` and :class:`ESLearner` here, their experience or fitness from this process or from
Ray actors (:mod:`psrab.run.backend`).
"""

from __future__ import annotations

import dataclasses
import itertools
import json
import math
import sys
import time
from concurrent.futures import Future, ThreadPoolExecutor
from pathlib import Path
from typing import Any, Protocol

import jax
import jax.numpy as jnp
import numpy as np
from gymnasium.vector import VectorEnv

from psrab.learn.metrics import METRICS
from psrab.learn.networks import flatten_mlp, pytree_from_arrays, pytree_to_arrays
from psrab.learn.openai_es import (
    OffspringEvaluator,
    acting_params,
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
    TD3State,
    epsilon_schedule,
    td3_init,
    td3_state_from_arrays,
    td3_state_to_arrays,
    td3_update_steps,
)
from psrab.learn.td3_collect import ExperienceCollector
from psrab.run.backend import backend_of
from psrab.run.best_policy import RANKING, ranks_above, validation_record
from psrab.run.checkpoint import CheckpointError, load_checkpoint, save_checkpoint
from psrab.run.config import TrainConfig, read_run_config, replace, to_dict
from psrab.run.demonstrations import add_demonstrations
from psrab.run.environment import make_env
from psrab.run.environment_record import record_environment
from psrab.run.log import MetricsLog, progress_bar
from psrab.run.policy import POLICY_FILES, Policy
from psrab.run.seeds import demonstration_seeds, training_seeds
from psrab.run.validation import validate

CHECKPOINT_FILE = "checkpoint.npz"
EpisodeResults = list[dict[str, np.ndarray]]
"""Training episodes that ended, as tables of ``(E,)`` arrays: ``returns``, final info keys, ``any_<key>``."""


class Learner(Protocol):
    """What :func:`train` uses of a learner (:class:`TD3Learner`, :class:`ESLearner`)."""

    obs_dim: int
    act_dim: int
    episodes: int
    """Training episodes finished so far."""

    @property
    def env_steps(self) -> int:
        """Environment steps taken so far."""
        ...

    def advance(self) -> EpisodeResults:
        """One round of collection and update; the training episodes that ended in it."""
        ...

    def policy(self) -> Policy:
        """The current greedy policy."""
        ...

    def arrays(self) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """The checkpoint's arrays and header entries of the learner."""
        ...

    def restore(self, arrays: dict[str, np.ndarray], header: dict[str, Any]) -> None:
        """Continue from :meth:`arrays` output."""
        ...


class TD3Learner:
    """TD3 with ``num_envs`` workers feeding one replay buffer; one ``advance`` = one step of every worker.

    With ``td3.act_while_updating`` the update of one ``advance`` runs in a second thread while the next one steps
    the envs (the physics and XLA both release the GIL), acting with ``acting_actor``: the actor as it was before
    that update. Everything that reads the state (:meth:`policy`, :meth:`arrays`) first waits for the update.
    """

    def __init__(self, config: TrainConfig, env: VectorEnv):
        self.config, self.env = config, env
        td3 = config.td3
        self.obs_dim = int(env.single_observation_space.shape[0])
        self.act_dim = int(env.single_action_space.shape[0])
        self.state = td3_init(jax.random.PRNGKey(config.seed), self.obs_dim, self.act_dim, td3)
        self.demo_transitions = td3.demo_episodes * env.unwrapped.task.episode_steps
        """Transitions of scripted demonstrations at the head of the buffer (episodes run full length)."""
        protected = self.demo_transitions if td3.bc_weight else 0  # behaviour cloning samples them to the end
        self.buffer = ReplayBuffer(td3.buffer_capacity, self.obs_dim, self.act_dim, protected)
        self.warmup_size = td3.warmup_steps + self.demo_transitions
        """Buffer size at which the random warm-up ends and the updates begin."""
        collector_args: dict[str, Any] = {
            "seed": config.seed + 1,
            "warmup_steps": self.warmup_size,
            "exploration_noise": td3.exploration_noise,
            "first_episode_seed": training_seeds(config.seed).start,
        }
        backend = backend_of(config)
        self.collector: ExperienceCollector = backend.td3_collector(config, env, self.buffer, **collector_args)
        self.rng = np.random.default_rng(config.seed + 2)
        self.episodes = 0
        self.total_steps = config.total_episodes * env.unwrapped.task.episode_steps
        self._updates = ThreadPoolExecutor(1, "td3-update") if td3.act_while_updating else None
        self.acting_actor = _copy_tree(self.state.actor) if self._updates else None
        """With ``td3.act_while_updating``, the actor the envs act with while an update runs (else None)."""
        self._pending: Future[TD3State] | None = None

    def _settle(self) -> TD3State:
        """The state after every update started so far (waits for the running one)."""
        if self._pending is not None:
            self.state, self._pending = self._pending.result(), None
        return self.state

    @property
    def env_steps(self) -> int:
        return self.collector.env_steps

    def add_demonstrations(self) -> int:
        """Fill the head of the buffer with ``td3.demo_episodes`` successful scripted episodes (a fresh run
        only); return the scripted episodes run."""
        if not self.config.td3.demo_episodes:
            return 0
        seed = demonstration_seeds(self.config.seed).start
        td3 = self.config.td3
        return add_demonstrations(
            self.env, self.buffer, self.config.task, td3.demo_episodes, seed, td3.demo_noise, td3.demo_tilt_gain
        )

    def advance(self) -> EpisodeResults:
        """Step all workers once, then ``td3.updates_per_transition`` updates per new transition; return the episodes
        that ended."""
        td3 = self.config.td3
        exploring = max(self.collector.env_steps - td3.warmup_steps, 0)
        epsilon = epsilon_schedule(
            exploring, max(self.total_steps - td3.warmup_steps, 1), td3.epsilon_start, td3.epsilon_end
        )
        completed = self.collector.step(self.acting_actor if self._updates else self.state.actor, epsilon)
        updates = self._updates_due()
        if updates and self.buffer.size >= max(self.warmup_size, td3.batch_size):
            batches = self.buffer.sample(self.rng, td3.batch_size, num_batches=updates)
            demos = None
            if td3.bc_weight:
                demos = self.buffer.sample(self.rng, td3.batch_size, updates, protected_only=True)
            if self._updates is None:
                self.state, _ = td3_update_steps(self.state, batches, td3, demos)
            else:
                state = self._settle()
                self.acting_actor = _copy_tree(state.actor)  # the state itself is donated to the update
                self._pending = self._updates.submit(lambda: td3_update_steps(state, batches, td3, demos)[0])
        self.episodes += len(completed.returns)
        return [
            {
                "returns": completed.returns,
                **{f"final_{k}": v for k, v in completed.final_info.items()},
                **{f"any_{k}": v for k, v in completed.any_info.items()},
            }
        ]

    def _updates_due(self) -> int:
        """Updates for the step just taken: ``floor(r * steps) - floor(r * (steps - B))`` at r updates per transition
        (B for r = 1), a function of the step count alone, so a resumed run updates exactly as an uninterrupted one."""
        ratio, steps = self.config.td3.updates_per_transition, self.collector.env_steps
        return math.floor(ratio * steps) - math.floor(ratio * (steps - self.collector.num_envs))

    def policy(self) -> Policy:
        sizes = (self.obs_dim, *self.config.td3.hidden_sizes, self.act_dim)
        return Policy(np.asarray(flatten_mlp(self._settle().actor)), sizes, HIDDEN_ACTIVATION)

    def arrays(self) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        arrays = {f"td3.{k}": v for k, v in td3_state_to_arrays(self._settle()).items()}
        if self._updates is not None:
            arrays.update({f"acting_actor.{k}": v for k, v in pytree_to_arrays(self.acting_actor).items()})
        arrays.update({f"buffer.{k}": np.asarray(v) for k, v in self.buffer.state_dict().items()})
        arrays.update({f"collector.{k}": np.asarray(v) for k, v in self.collector.state_dict().items()})
        return arrays, {"episodes": self.episodes, "sampling_rng": self.rng.bit_generator.state}

    def restore(self, arrays: dict[str, np.ndarray], header: dict[str, Any]) -> None:
        def part(prefix: str) -> dict[str, np.ndarray]:
            return {k[len(prefix) :]: v for k, v in arrays.items() if k.startswith(prefix)}

        self.state = td3_state_from_arrays(part("td3."), self.obs_dim, self.act_dim, self.config.td3)
        if self._updates is not None:
            self.acting_actor = pytree_from_arrays(part("acting_actor."), self.state.actor)
        self.buffer.load_state_dict(part("buffer."))
        self.collector.load_state_dict(part("collector."))
        self.rng.bit_generator.state = header["sampling_rng"]
        self.episodes = int(header["episodes"])


@jax.jit
def _copy_tree(tree: Any) -> Any:
    """A copy of a pytree of arrays in new buffers (the original may then be donated)."""
    return jax.tree_util.tree_map(jnp.copy, tree)


class ESLearner:
    """OpenAI-ES; one ``advance`` = one generation (population x N episodes on N shared task seeds).

    The offspring are evaluated by ``evaluator`` (default: the one ``config.backend`` builds).
    """

    def __init__(self, config: TrainConfig, env: VectorEnv, evaluator: OffspringEvaluator | None = None):
        self.config, self.env = config, env
        self.obs_dim = int(env.single_observation_space.shape[0])
        self.act_dim = int(env.single_action_space.shape[0])
        self.layer_sizes = policy_layer_sizes(self.obs_dim, self.act_dim, config.es)
        self.state = es_init(jax.random.PRNGKey(config.seed), self.obs_dim, self.act_dim, config.es, config.seed)
        self.evaluator = backend_of(config).es_evaluator(config, env) if evaluator is None else evaluator
        self.episodes = 0
        self.env_steps = 0

    def task_seeds(self, generation: int) -> list[int]:
        """The N task seeds every offspring of ``generation`` is evaluated on."""
        n = self.config.es.episodes_per_offspring
        first = training_seeds(self.config.seed).start + generation * n
        return list(range(first, first + n))

    def advance(self) -> EpisodeResults:
        """Evaluate one generation and update the search distribution; return its episodes' results."""
        es = self.config.es
        specs = ask(self.state, es)
        seeds = self.task_seeds(self.state.generation)
        evaluation = self.evaluator.evaluate(self.state, specs, seeds)
        self.state = tell(self.state, specs, evaluation.fitness, es, evaluation.observation_moments())
        self.evaluator.sync(self.state)
        self.episodes += evaluation.returns.size
        self.env_steps += int(evaluation.lengths.sum())
        return [
            {
                "returns": evaluation.returns.ravel(),
                **{f"final_{k}": v.ravel() for k, v in evaluation.final_info.items()},
                **{f"any_{k}": v.ravel() for k, v in evaluation.any_info.items()},
            }
        ]

    def policy(self) -> Policy:
        theta = acting_params(self.state, self.state.theta, self.layer_sizes)
        return Policy(np.asarray(theta), self.layer_sizes, self.config.es.hidden_activation)

    def arrays(self) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        arrays = {f"es.{k}": v for k, v in es_state_to_arrays(self.state).items()}
        return arrays, {"episodes": self.episodes, "env_steps": self.env_steps}

    def restore(self, arrays: dict[str, np.ndarray], header: dict[str, Any]) -> None:
        state = es_state_from_arrays({k[3:]: v for k, v in arrays.items() if k.startswith("es.")})
        if state.theta.shape != self.state.theta.shape:
            raise CheckpointError(
                f"checkpoint policy has {state.theta.shape[0]} parameters, this run's has {self.state.theta.shape[0]}"
            )
        if (state.observations is None) != (self.state.observations is None):
            saved, wanted = ("does not", "does") if state.observations is None else ("does", "does not")
            raise CheckpointError(
                f"checkpoint {saved} normalise observations, this run's config (es.normalize_observations) {wanted}"
            )
        self.state = state
        self.episodes, self.env_steps = int(header["episodes"]), int(header["env_steps"])
        self.evaluator.sync(self.state)


def _training_summary(results: EpisodeResults) -> dict[str, float]:
    """Training-episode means since the last validation (exploring policy / offspring)."""

    def mean(key: str) -> float:
        values = [r[key] for r in results if key in r and len(r[key])]
        return float(np.nanmean(np.concatenate(values))) if values else float("nan")

    return {f"train_{entry.name}": mean(entry.key) for entry in METRICS if entry.training}


def checkpoint_expectation(config: TrainConfig, learner: Learner) -> dict[str, Any]:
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
    # The run folder, the envs and the learner (restored when resuming); a fresh run validates at 0 episodes.
    config, run_dir = _resolve_run_folder(config, resume, extend_to)
    env = make_env(config, config.num_envs)
    validation_env = make_env(config, min(config.num_envs, max(config.validation.episodes, 1)), shaped=False)
    learner = _build_learner(config, env)
    header = _restore_checkpoint(config, run_dir, learner) if resume else None
    # Without a checkpoint (a fresh run, or one killed before its first) nothing is kept: the run starts over,
    # its demonstrations included, and its metrics rows are rewritten.
    log = MetricsLog(run_dir, "episodes", keep_until=None if header is None else learner.episodes)
    run = _Run(config, run_dir, learner, validation_env, log)
    if header is None:
        run.start()
    else:
        run.continue_from(header)
    record_environment(run_dir, learner.episodes, continued=header is not None)

    # Collect and update until a validation is due; validate and checkpoint; until the total is reached.
    interval = config.validation.interval_episodes
    bar = progress_bar(
        show_progress,
        config.total_episodes,
        learner.episodes,
        "episodes",
        f"{config.algorithm} {config.task} bias={config.bias.objective}",
    )
    results: EpisodeResults = []
    validations = 0
    next_validation = (learner.episodes // interval + 1) * interval
    try:
        while learner.episodes < config.total_episodes:
            before = learner.episodes
            results += run.collect_and_update()
            if learner.episodes > before:
                _show_progress(bar, learner, log.rows[-1], learner.episodes - before)
            if learner.episodes >= min(next_validation, config.total_episodes):
                run.validate(results)
                run.checkpoint()
                results, validations = [], validations + 1
                next_validation += interval * max(1, (learner.episodes - next_validation) // interval + 1)
                if stop_after is not None and validations >= stop_after:
                    return run_dir
    finally:
        bar.close()
        log.close()
    # The final greedy policy, with the record of its validation (the last row).
    header = {**_policy_header(config), "policy": "last", "validation": validation_record(log.rows[-1])}
    learner.policy().save(run_dir / POLICY_FILES["last"], header)
    return run_dir


def _policy_header(config: TrainConfig) -> dict[str, Any]:
    """What a saved policy's header says of the run it came from."""
    return {"algorithm": config.algorithm, "task": config.task, "bias": config.bias.objective}


def _resolve_run_folder(config: TrainConfig, resume: bool, extend_to: int | None) -> tuple[TrainConfig, Path]:
    """The run's configuration and folder, the folder created with its ``config.json``.

    A resumed run takes the configuration saved in its folder (its total raised to ``extend_to``, if given); a new
    unnamed run whose folder exists takes the next free suffix (``-2``, ``-3``, ...) instead of overwriting it.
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
    run_dir.mkdir(parents=True, exist_ok=True)
    if not resume:
        (run_dir / "config.json").write_text(json.dumps(to_dict(config), indent=2))
    return config, run_dir


def _build_learner(config: TrainConfig, env: VectorEnv) -> TD3Learner | ESLearner:
    """The run's learner over the training ``env``, its collector or evaluator from ``config.backend``."""
    return TD3Learner(config, env) if config.algorithm == "td3" else ESLearner(config, env)


def _restore_checkpoint(config: TrainConfig, run_dir: Path, learner: Learner) -> dict[str, Any] | None:
    """Continue ``learner`` from the run's checkpoint, if it has one (a run killed before its first has none);
    return the checkpoint's header (None without one)."""
    path = run_dir / CHECKPOINT_FILE
    if not path.exists():
        return None
    arrays, header = load_checkpoint(path, checkpoint_expectation(config, learner))
    learner.restore(arrays, header)
    return header


@dataclasses.dataclass
class _Run:
    """A run in progress: its learner, its training clock, its metrics log, its best policy and its checkpoint."""

    config: TrainConfig
    run_dir: Path
    learner: Learner
    validation_env: VectorEnv
    log: MetricsLog
    wall_time: float = 0.0
    """Training wall time (s) over every call that ran this run: collection, updates, demonstrations."""
    best: dict[str, float] | None = None
    """The record of the best validation so far (:func:`psrab.run.best_policy.validation_record`); None before
    the first."""
    ranked_from_episodes: int | None = 0
    """Training episodes of the first validation ranked for the best policy: 0, or for a run resumed from a
    checkpoint older than best policies the first validation after the resume (None until it falls)."""

    def continue_from(self, header: dict[str, Any]) -> None:
        """Take the training clock and the best validation so far from a restored checkpoint's ``header``."""
        self.wall_time = float(header["wall_time_s"])
        self.best = header.get("best_validation")
        self.ranked_from_episodes = header.get("ranked_from_episodes")

    def start(self) -> None:
        """A fresh run's first steps: the scripted demonstrations (if any), the validation at 0 episodes, the first
        checkpoint."""
        if isinstance(self.learner, TD3Learner) and self.config.td3.demo_episodes:
            started = time.perf_counter()
            attempts = self.learner.add_demonstrations()
            self.wall_time += time.perf_counter() - started
            print(
                f"{self.learner.demo_transitions} transitions of {self.config.td3.demo_episodes} successful scripted "
                f"episodes (of {attempts} run) put in the replay buffer",
                file=sys.stderr,
            )
        self.validate([])
        self.checkpoint()

    def collect_and_update(self) -> EpisodeResults:
        """One :meth:`Learner.advance`, timed into the training clock."""
        started = time.perf_counter()
        results = self.learner.advance()
        self.wall_time += time.perf_counter() - started
        return results

    def validate(self, results: EpisodeResults) -> None:
        """Log a row: the greedy policy's validation metrics and the training episodes' means since the last row."""
        learner = self.learner
        metrics = validate(
            self.validation_env, learner.policy(), self.config.validation.episodes, self.config.bias.objective
        )
        row = {"episodes": learner.episodes, "env_steps": learner.env_steps, "wall_time_s": self.wall_time}
        row.update({f"val_{key}": value for key, value in metrics.items()})
        row.update(_training_summary(results))
        self.log.log(row)
        self._keep_if_best(validation_record(row))

    def _keep_if_best(self, record: dict[str, float]) -> None:
        """Write the greedy policy to ``policy_best.npz`` if its validation ``record`` ranks above the best so far."""
        if self.ranked_from_episodes is None:
            self.ranked_from_episodes = int(record["episodes"])
        if not ranks_above(record, self.best):
            return
        header = {
            **_policy_header(self.config),
            "policy": "best",
            "validation": record,
            "ranked_by": RANKING,
            "ranked_from_episodes": self.ranked_from_episodes,
        }
        self.learner.policy().save(self.run_dir / POLICY_FILES["best"], header)
        self.best = record

    def checkpoint(self) -> None:
        """Write everything needed to continue the run from here."""
        arrays, header = self.learner.arrays()
        header.update(checkpoint_expectation(self.config, self.learner), wall_time_s=self.wall_time)
        header.update(best_validation=self.best, ranked_from_episodes=self.ranked_from_episodes)
        save_checkpoint(self.run_dir / CHECKPOINT_FILE, arrays, header)


def _show_progress(bar: Any, learner: Learner, last_row: dict[str, float], new_episodes: int) -> None:
    """Advance the progress bar by ``new_episodes``, showing the steps and the last validation."""
    bar.set_postfix(
        steps=learner.env_steps,
        val_success=f"{last_row['val_success_rate']:.2f}",
        val_L1=f"{last_row['val_l1']:.3f}",
        refresh=False,
    )
    bar.update(new_episodes)
