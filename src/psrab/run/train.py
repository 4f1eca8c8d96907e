"""Training runs: TD3 or OpenAI-ES on a psrab task, validated, logged, checkpointed, resumable.

A run writes ``<runs_dir>/<name>/``: ``config.json`` (the resolved configuration), ``environment.json`` (the
package versions and CPU of every call that trained it, :mod:`psrab.run.machine_record`), ``metrics.csv`` and
``tensorboard/`` (one row per validation, paper Fig. 2), ``checkpoint.npz`` (everything needed to continue:
parameters, optimiser states, replay buffer, RNG states, counters), ``policy.npz`` (the final greedy policy) and
``policy_best.npz`` (the best validated one, :mod:`psrab.run.best_policy`); ``psrab train`` and ``psrab experiment``
then write its final episodes, which make it finished (:mod:`psrab.run.final_measures`). A validation (and a
checkpoint) falls every ``validation.interval_episodes`` training episodes, always between whole rounds of episodes,
so a run resumed from its last checkpoint repeats exactly what the interrupted run did and ends with bit-identical
parameters.

:func:`train` reads top to bottom in its phases: resolve the run folder, build the learner (restored from
the checkpoint when resuming), then collect and update until a validation is due, validate, checkpoint,
and at the end save the greedy policy. A learner is anything with the
:class:`~psrab.run.agents.protocol.Learner` interface: one agent per algorithm (:mod:`psrab.run.agents.td3`,
:mod:`psrab.run.agents.es`), each with its train state and its serializer, their experience or fitness from this
process or from Ray actors (:mod:`psrab.run.backend`). The checkpoint stores an agent's parts as arrays
``<part>.<name>`` (:func:`psrab.run.checkpoint.join_parts`), the names checkpoints have always had.
"""

from __future__ import annotations

import dataclasses
import itertools
import json
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
from gymnasium.vector import VectorEnv

from psrab.learn.metrics import METRICS
from psrab.learn.vector_env import EpisodeResults
from psrab.run.agents.es import ESLearner
from psrab.run.agents.protocol import Learner
from psrab.run.agents.td3 import TD3Learner
from psrab.run.backend import backend_of
from psrab.run.best_policy import RANKING, ranks_above, validation_record
from psrab.run.checkpoint import join_parts, load_checkpoint, save_checkpoint, split_parts
from psrab.run.config import TrainConfig, read_run_config, replace, to_dict
from psrab.run.env_from_config import make_env
from psrab.run.final_measures import drop_final_episodes
from psrab.run.log import MetricsLog, progress_bar
from psrab.run.machine_record import record_environment
from psrab.run.policy import POLICY_FILES
from psrab.run.validation import critic_against_returns, episode_metrics, validation_episodes

CHECKPOINT_FILE = "checkpoint.npz"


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
            ``config.json`` records the new total. TD3's epsilon schedule stretches over the new total. The run's
            final episodes, if it has them, are dropped (the run is no longer finished).
    Raises:
        FileExistsError: a new run would overwrite an existing one.
        CheckpointError: the checkpoint is corrupt or belongs to another kind of run.
    """
    # The run folder, the envs and the learner (restored when resuming); a fresh run validates at 0 episodes. The
    # folder is written once the envs and the learner are built, so a config they refuse leaves nothing behind.
    config, run_dir = _resolve_run_folder(config, resume, extend_to)
    backend_of(config).start(config)  # before JAX's threads: Ray's processes are forked from this one
    env = make_env(config, config.num_envs)
    validation_env = make_env(config, min(config.num_envs, max(config.validation.episodes, 1)), shaped=False)
    learner = _build_learner(config, env)
    _write_run_folder(config, run_dir, resume, extend_to)
    header = _restore_checkpoint(config, run_dir, learner) if resume else None
    if extend_to is not None:
        drop_final_episodes(run_dir)  # the shorter run's: until they are written anew the run is not finished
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
    """The run's configuration and folder (nothing written yet: :func:`_write_run_folder`).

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
    elif extend_to is not None:
        raise ValueError("extend_to applies to a resumed run")
    elif run_dir.exists() and any(run_dir.iterdir()):
        if config.run_name:
            raise FileExistsError(f"run folder {run_dir} exists: continue it with --resume, or pick another --run-name")
        run_dir = next(  # an unnamed run never overwrites an earlier one: it takes the next free suffix
            path for n in itertools.count(2) if not (path := Path(f"{run_dir}-{n}")).exists()
        )
        config = replace(config, run_name=run_dir.name)  # so that --resume finds this folder
    return config, run_dir


def _write_run_folder(config: TrainConfig, run_dir: Path, resume: bool, extend_to: int | None) -> None:
    """Create the run folder with its ``config.json`` (a fresh run), or record a resumed run's new total."""
    if resume and extend_to is None:
        return
    run_dir.mkdir(parents=True, exist_ok=True)
    (run_dir / "config.json").write_text(json.dumps(to_dict(config), indent=2))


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
    learner.restore(split_parts(arrays), header)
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
        """A fresh run's first steps: the learner's preparation (TD3: the scripted demonstrations, if any), timed into
        the training clock, the validation at 0 episodes, the first checkpoint."""
        started = time.perf_counter()
        message = self.learner.prepare()
        self.wall_time += time.perf_counter() - started
        if message is not None:
            print(message, file=sys.stderr)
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
        learner, config = self.learner, self.config
        discount = config.td3.gamma if config.validation.critic_check else None
        evaluation = validation_episodes(
            self.validation_env, learner.policy(), config.validation.episodes, None, discount
        )
        metrics = episode_metrics(evaluation, config.bias.objective)
        if discount is not None:
            assert isinstance(learner, TD3Learner)  # TrainConfig refuses the check for ES
            metrics.update(critic_against_returns(evaluation, learner.critic_value))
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
        parts, header = self.learner.checkpoint_state()
        header.update(checkpoint_expectation(self.config, self.learner), wall_time_s=self.wall_time)
        header.update(best_validation=self.best, ranked_from_episodes=self.ranked_from_episodes)
        save_checkpoint(self.run_dir / CHECKPOINT_FILE, join_parts(parts), header)


def _show_progress(bar: Any, learner: Learner, last_row: dict[str, float], new_episodes: int) -> None:
    """Advance the progress bar by ``new_episodes``, showing the steps and the last validation."""
    success = last_row["val_success_rate"]
    shown = (
        {"val_success": f"{success:.2f}"}
        if np.isfinite(success)
        else {"val_return": f"{last_row['val_episode_return']:.1f}"}
    )
    bar.set_postfix(steps=learner.env_steps, **shown, val_L1=f"{last_row['val_l1']:.3f}", refresh=False)
    bar.update(new_episodes)
