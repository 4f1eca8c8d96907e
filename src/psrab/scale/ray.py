"""Scale-out with Ray: ES offspring evaluations and TD3 experience on Ray actors (``--backend ray``).

The only module of psrab that imports Ray; :mod:`psrab.run.train` imports it lazily when
``config.backend == "ray"``. Install with ``pip install -e ".[ray]"``; every node of a cluster needs
psrab (and its dependencies) importable in the Python the Ray workers run.

OpenAI-ES (:func:`make_evaluator`): ``ray_workers`` actors, each owning ``make_env(config, B_w)`` and a
replica of the :class:`~psrab.learn.openai_es.ESState`. Per generation the driver sends worker w only
its contiguous share of the :class:`~psrab.learn.openai_es.OffspringSpecs` (integers) and the N task
seeds; the worker regenerates its offspring from the integer seeds (:func:`offspring_params`), runs
:func:`evaluate_population` and returns fitness / returns / lengths / info arrays. The driver
concatenates them in offspring order, so the result is bit-identical to the local path (every episode
depends only on its seed and its policy, not on the batch it ran in). After the driver's
:func:`~psrab.learn.openai_es.tell`, :meth:`RayESEvaluator.sync` sends every worker the specs and
fitnesses and the worker replays ``tell`` on its replica: parameter vectors cross the network only when
a worker is created, replaced, or found out of step (a digest of the whole state travels with every
evaluation request and is checked before the worker evaluates). A worker that dies during a generation
(``RayActorError``) is replaced by a new actor holding the driver's current state, and exactly its share
is evaluated again; the shares that finished are kept, so no episode is lost or counted twice.

TD3 (:func:`make_td3_collector`): the ``num_envs`` collection envs are split over ``ray_workers`` actors,
each owning a batched env and its own :class:`~psrab.learn.td3_collect.TD3Collector` feeding a scratch
buffer. Each :meth:`RayTD3Collector.step` broadcasts the actor parameters (numpy arrays, one object in
the object store) and the learner buffer's size (for the warm-up rule), gathers every worker's B_w new
transitions and adds them to the learner's buffer in worker order. Worker 0 uses exactly the seeds of
the local collector (so one worker reproduces the local run bit for bit); worker w > 0 draws its
exploration key from ``SeedSequence([seed, w])`` and its episode seeds from its own w-th of the run's training
seeds (:func:`psrab.run.seeds.training_seeds`, clear of the demonstrations' seeds). A worker that dies is replaced from
its state after its last completed step and that step is redone (its episodes in progress are dropped).
"""

from __future__ import annotations

import contextlib
import dataclasses
import os
from collections.abc import Callable, Sequence
from typing import Any, TypeVar

import jax
import numpy as np
import numpy.typing as npt
import ray
from ray.exceptions import RayActorError

from psrab.learn.metrics import ANY_INFO_KEYS, FINAL_INFO_KEYS, SUM_INFO_KEYS
from psrab.learn.networks import MLPParams
from psrab.learn.observation_norm import ObservationMoments
from psrab.learn.openai_es import (
    ESState,
    OffspringSpecs,
    es_state_from_arrays,
    es_state_to_arrays,
    evaluate_offspring,
    state_digest,
    tell,
)
from psrab.learn.population import PopulationEvaluation
from psrab.learn.replay import ReplayBuffer
from psrab.learn.td3_collect import CompletedEpisodes, TD3Collector
from psrab.run.config import TrainConfig
from psrab.run.env_from_config import make_env
from psrab.run.seeds import worker_seed_offset

ResultT = TypeVar("ResultT", PopulationEvaluation, CompletedEpisodes)

MAX_REPLACEMENTS = 3
"""How often one worker's share of one generation (or one TD3 step) may be retried on a new actor."""

WORKER_START_TIMEOUT_S = 300.0
"""Seconds the driver waits for new workers to come up (each needs 1 CPU of the cluster) before giving up."""

WorkerHook = Callable[[int, int], None]
"""``hook(worker_index, generation)``, run inside an ES worker as each evaluation starts (fault-injection tests)."""


def connect(config: TrainConfig) -> None:
    """Make sure this process is connected to Ray.

    Keeps an existing connection (e.g. a test's ``ray.init(num_cpus=2)``); otherwise joins the cluster
    at ``config.ray_address``, or (empty address) starts a local one with enough CPUs for the workers.
    """
    if ray.is_initialized():
        return
    if config.ray_address:
        ray.init(address=config.ray_address)
    else:
        ray.init(num_cpus=max(os.cpu_count() or 1, config.ray_workers), include_dashboard=False)


def _check_workers(config: TrainConfig) -> int:
    if config.ray_workers < 1:
        raise ValueError(f"ray_workers must be >= 1, got {config.ray_workers}")
    return int(config.ray_workers)


def wait_until_started(workers: Sequence[Any], what: str) -> None:
    """Block until every actor in ``workers`` has been constructed.

    Raises:
        RuntimeError: they are not up after :data:`WORKER_START_TIMEOUT_S` (typically: the cluster has fewer
            free CPUs than workers, or psrab is not importable on its nodes).
    """
    try:
        ray.get([worker.ready.remote() for worker in workers], timeout=WORKER_START_TIMEOUT_S)
    except ray.exceptions.GetTimeoutError:
        raise RuntimeError(
            f"{len(workers)} {what} workers (1 CPU each) did not start within {WORKER_START_TIMEOUT_S:.0f} s; "
            f"free cluster resources: {ray.available_resources()}"
        ) from None


def _kill(actor: Any) -> None:
    with contextlib.suppress(Exception):  # already gone
        ray.kill(actor, no_restart=True)


def _stack_info(
    tables: Sequence[dict[str, np.ndarray]], shapes: Sequence[tuple[int, ...]], fill: float
) -> dict[str, np.ndarray]:
    """Concatenate per-part info tables along axis 0; a key a part lacks is ``fill`` of that part's shape."""
    keys = list(dict.fromkeys(key for table in tables for key in table))
    return {
        key: np.concatenate([t.get(key, np.full(shape, fill)) for t, shape in zip(tables, shapes, strict=True)])
        for key in keys
    }


# --------------------------------------------------------------------------------------------- ES


class ESWorker:
    """Ray actor: one batched env and an :class:`ESState` replica; evaluates offspring given as integers.

    Args:
        config: the run's configuration (task, bias, ``es`` hyper-parameters, ``nthread``).
        num_envs: B_w, the worker's batch of episodes stepped together.
        index: the worker's position w (passed to ``hook``).
        state_arrays: :func:`es_state_to_arrays` of the current state (a replacement worker), or None
            (the state arrives with :meth:`set_state`).
        hook: :data:`WorkerHook` or None.
    """

    def __init__(
        self,
        config: TrainConfig,
        num_envs: int,
        index: int,
        state_arrays: dict[str, np.ndarray] | None = None,
        hook: WorkerHook | None = None,
    ) -> None:
        self.config, self.index, self.hook = config, index, hook
        self.env = make_env(config, num_envs)
        self.state: ESState | None = None if state_arrays is None else es_state_from_arrays(state_arrays)

    def ready(self) -> bool:
        """True once constructed (see :func:`wait_until_started`)."""
        return True

    def set_state(self, state_arrays: dict[str, np.ndarray]) -> None:
        """Replace the replica by the driver's state (:func:`es_state_to_arrays` form)."""
        self.state = es_state_from_arrays(state_arrays)

    def tell(self, specs: OffspringSpecs, fitness: npt.NDArray[np.float64], observations: ObservationMoments) -> None:
        """Replay the driver's update on the replica; a replica of another generation is dropped."""
        if self.state is None or self.state.generation != specs.generation:
            self.state = None
            return
        self.state = tell(self.state, specs, fitness, self.config.es, observations)

    def evaluate(self, specs: OffspringSpecs, task_seeds: list[int], digest: str) -> PopulationEvaluation | None:
        """Evaluate the offspring ``specs`` (P_w of them) on the N ``task_seeds``.

        Returns:
            :class:`PopulationEvaluation` with ``(P_w,)`` fitness and ``(P_w, N)`` arrays, or None when the
            replica is missing or differs from the driver's state (``digest``): the driver then resends it.
        """
        if self.state is None or state_digest(self.state) != digest:
            return None
        if self.hook is not None:
            self.hook(self.index, specs.generation)
        return evaluate_offspring(self.env, self.state, specs, task_seeds, self.config.es)


def concatenate_results(parts: Sequence[ResultT]) -> ResultT:
    """Join results of consecutive workers (a :class:`PopulationEvaluation` or :class:`CompletedEpisodes`
    each, in the given order) along their first axis.

    An info key missing from a part (its env never reported it) is NaN there (final, sum) or 0.0 (any); a field
    that no part recorded (None: an evaluation without a discount) stays None.
    """
    shapes = [p.returns.shape for p in parts]
    fills = {"final_info": np.nan, "any_info": 0.0, "sum_info": np.nan}

    def joined(name: str) -> Any:
        values = [getattr(p, name) for p in parts]
        if name in fills:
            return _stack_info(values, shapes, fills[name])
        return None if all(value is None for value in values) else np.concatenate(values)

    return type(parts[0])(**{field.name: joined(field.name) for field in dataclasses.fields(parts[0])})


class RayESEvaluator:
    """Evaluates ES generations on Ray actors; plugs into :class:`psrab.run.agents.es.ESLearner`.

    Args:
        config: the run's configuration; ``ray_workers`` actors are started (needs a Ray connection,
            see :func:`connect`).
        worker_hook: :data:`WorkerHook` run in the workers at the start of each evaluation (tests).

    Attributes:
        workers: the current actor handles, ``(ray_workers,)``.
        stats: ``state_pushes`` (full states sent), ``replacements`` (dead workers replaced),
            ``redone_shares`` (shares evaluated again), ``resyncs`` (replicas found out of step).
    """

    def __init__(self, config: TrainConfig, worker_hook: WorkerHook | None = None) -> None:
        self.config = config
        self.num_workers = _check_workers(config)
        episodes = config.es.population_size * config.es.episodes_per_offspring
        share = -(-config.es.population_size // self.num_workers) * config.es.episodes_per_offspring
        self.worker_envs = max(1, min(config.num_envs, share, episodes))
        """B_w: episodes a worker steps together (the ES evaluation batch, capped at its share)."""
        self.worker_hook = worker_hook
        self._remote = ray.remote(num_cpus=1, max_restarts=0)(ESWorker)
        self.workers: list[Any] = [self._start(w, None) for w in range(self.num_workers)]
        wait_until_started(self.workers, "ES")
        self._generation: list[int | None] = [None] * self.num_workers  # replica generation, None: unknown
        self._last: tuple[OffspringSpecs, np.ndarray, ObservationMoments] | None = None
        self.stats = {"state_pushes": 0, "replacements": 0, "redone_shares": 0, "resyncs": 0}

    def _start(self, index: int, state_arrays: Any) -> Any:
        return self._remote.remote(self.config, self.worker_envs, index, state_arrays, self.worker_hook)

    def _replace(self, index: int, state_ref: Any, generation: int) -> None:
        _kill(self.workers[index])
        self.workers[index] = self._start(index, state_ref)
        self._generation[index] = generation
        self.stats["replacements"] += 1

    def evaluate(self, state: ESState, specs: OffspringSpecs, task_seeds: list[int]) -> PopulationEvaluation:
        """Evaluate all offspring ``specs`` of ``state``'s generation on the N ``task_seeds``.

        Returns:
            :class:`PopulationEvaluation` with ``(P,)`` fitness and ``(P, N)`` arrays in ``specs`` order,
            bit-identical to :func:`evaluate_population` of :func:`offspring_params` over a local env.

        Raises:
            RuntimeError: a worker's share failed on more than :data:`MAX_REPLACEMENTS` new actors.
        """
        seeds = [int(s) for s in task_seeds]
        digest = state_digest(state)
        state_ref: Any = None

        def state_object() -> Any:
            nonlocal state_ref
            if state_ref is None:
                state_ref = ray.put(es_state_to_arrays(state))
            return state_ref

        shares = np.array_split(np.arange(specs.pair.size), self.num_workers)
        pending: dict[Any, int] = {}

        def submit(w: int) -> None:
            if self._generation[w] != state.generation:
                self.workers[w].set_state.remote(state_object())
                self._generation[w] = state.generation
                self.stats["state_pushes"] += 1
            pending[self.workers[w].evaluate.remote(specs.select(shares[w]), seeds, digest)] = w

        for w in range(self.num_workers):
            if shares[w].size:
                submit(w)
        results: dict[int, PopulationEvaluation] = {}
        retries = [0] * self.num_workers
        while pending:
            (ref,), _ = ray.wait(list(pending), num_returns=1)
            w = pending.pop(ref)
            try:
                result = ray.get(ref)
            except RayActorError:
                retries[w] += 1
                if retries[w] > MAX_REPLACEMENTS:
                    raise RuntimeError(
                        f"ES worker {w} died {retries[w]} times in generation {state.generation}"
                    ) from None
                self._replace(w, state_object(), state.generation)
                self.stats["redone_shares"] += 1
                submit(w)
                continue
            if result is None:  # replica out of step: resend the state once, then give up
                retries[w] += 1
                if retries[w] > MAX_REPLACEMENTS:
                    raise RuntimeError(f"ES worker {w} cannot reproduce the driver's state")
                self._generation[w] = None
                self.stats["resyncs"] += 1
                submit(w)
                continue
            results[w] = result
        evaluation = concatenate_results([results[w] for w in sorted(results)])
        self._last = (specs, evaluation.fitness, evaluation.observation_moments())
        return evaluation

    def sync(self, state: ESState) -> None:
        """Bring the replicas to ``state``: after ``tell`` of the last evaluation, send (specs, fitness, moments).

        Any other state (e.g. restored from a checkpoint) is sent whole with the next evaluation.
        """
        if self._last is not None and self._last[0].generation + 1 == state.generation:
            specs, fitness, observations = self._last
            for w, worker in enumerate(self.workers):
                if self._generation[w] == specs.generation:
                    worker.tell.remote(specs, fitness, observations)
                    self._generation[w] = state.generation
        else:
            self._generation = [None] * self.num_workers
        self._last = None

    def close(self) -> None:
        """Stop the workers."""
        for worker in self.workers:
            _kill(worker)
        self.workers = []


def make_evaluator(config: TrainConfig, worker_hook: WorkerHook | None = None) -> RayESEvaluator:
    """Connect to Ray (:func:`connect`) and start the ES evaluator of ``config``."""
    connect(config)
    return RayESEvaluator(config, worker_hook)


# -------------------------------------------------------------------------------------------- TD3


class ScratchBuffer:
    """Holds one step's transitions of a worker's collector until the driver takes them.

    ``size`` is the LEARNER buffer's size, set by the driver before each step, so the collector's
    warm-up rule (random actions while ``buffer.size < warmup_steps``) is the local one.
    """

    def __init__(self, obs_dim: int, act_dim: int) -> None:
        self.obs_dim, self.act_dim = int(obs_dim), int(act_dim)
        self.size = 0
        self.pending: list[tuple[np.ndarray, ...]] = []

    def add_batch(
        self, obs: Any, action: Any, reward: Any, next_obs: Any, terminated: Any, horizon: Any = None
    ) -> None:
        """Keep ``(obs (M, obs_dim), action (M, act_dim), reward (M,), next_obs, terminated (M,), horizon (M,))`` (M
        transitions: B_w one-step ones, or as many n-step ones as the step completed; horizon None: 1 for all)."""
        horizon = np.ones(len(reward)) if horizon is None else horizon
        self.pending.append(tuple(np.array(v) for v in (obs, action, reward, next_obs, terminated, horizon)))

    def take(self) -> tuple[np.ndarray, ...]:
        """The transitions added since the last call, concatenated: 6 arrays of the same leading size."""
        out = tuple(np.concatenate(field) for field in zip(*self.pending, strict=True))
        self.pending = []
        return out


class TD3Worker:
    """Ray actor: a batched env of B_w envs and a :class:`TD3Collector` over a :class:`ScratchBuffer`.

    Args:
        config: the run's configuration; its ``td3`` is the collector's.
        num_envs: B_w.
        collector_args: keyword arguments of :class:`TD3Collector` (seeds, warm-up, info keys).
        state: a :meth:`TD3Collector.state_dict` to continue from (a replacement worker), or None.
    """

    def __init__(
        self, config: TrainConfig, num_envs: int, collector_args: dict[str, Any], state: dict[str, Any] | None
    ) -> None:
        self.env = make_env(config, num_envs)
        obs_dim, act_dim = (
            int(space.shape[0]) for space in (self.env.single_observation_space, self.env.single_action_space)
        )
        self.buffer = ScratchBuffer(obs_dim, act_dim)
        self.collector = TD3Collector(self.env, self.buffer, config.td3, **collector_args)  # type: ignore[arg-type]
        if state is not None:
            self.collector.load_state_dict(state)

    def step(
        self, actor_params: MLPParams | None, epsilon: float, learner_buffer_size: int
    ) -> tuple[tuple[np.ndarray, ...], CompletedEpisodes, dict[str, Any]]:
        """One collector step; returns (the transitions it wrote, the episodes that ended, the new state_dict)."""
        self.buffer.size = int(learner_buffer_size)
        completed = self.collector.step(actor_params, epsilon)  # type: ignore[arg-type]
        return self.buffer.take(), completed, self.collector.state_dict()

    def ready(self) -> bool:
        """True once constructed (see :func:`wait_until_started`)."""
        return True

    def state_dict(self) -> dict[str, Any]:
        """The collector's :meth:`TD3Collector.state_dict`."""
        return self.collector.state_dict()

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore the collector; its next step starts new episodes."""
        self.collector.load_state_dict(state)


class RayTD3Collector:
    """TD3 experience from Ray actors, with the interface of :class:`TD3Collector`.

    Args:
        config: the run's configuration: ``num_envs`` envs in all, split over ``ray_workers`` actors
            (``np.array_split`` sizes); every worker's collector follows ``config.td3`` (as :class:`TD3Collector`'s
            ``config``).
        buffer: the learner's replay buffer; each :meth:`step` adds the transitions of ``num_envs`` env steps to it
            (``num_envs`` one-step ones; with ``td3.n_step`` > 1 the n-step ones the step completed).
        seed, warmup_steps, first_episode_seed, final_info_keys, any_info_keys, sum_info_keys:
            as for :class:`TD3Collector` (worker 0 uses them as they are; see the module docstring for w > 0).
    """

    def __init__(
        self,
        config: TrainConfig,
        buffer: ReplayBuffer,
        *,
        seed: int,
        warmup_steps: int,
        first_episode_seed: int = 0,
        final_info_keys: Sequence[str] = FINAL_INFO_KEYS,
        any_info_keys: Sequence[str] = ANY_INFO_KEYS,
        sum_info_keys: Sequence[str] = SUM_INFO_KEYS,
    ) -> None:
        self.num_workers = _check_workers(config)
        if self.num_workers > config.num_envs:
            raise ValueError(f"ray_workers ({self.num_workers}) must be <= num_envs ({config.num_envs}) for TD3")
        self.config, self.buffer = config, buffer
        self.num_envs = int(config.num_envs)
        self.worker_envs = [len(a) for a in np.array_split(np.arange(self.num_envs), self.num_workers)]
        self.warmup_steps = int(warmup_steps)
        self._args = [
            {
                "seed": int(seed) if w == 0 else int(np.random.SeedSequence([int(seed), w]).generate_state(1)[0]),
                "warmup_steps": self.warmup_steps,
                "first_episode_seed": int(first_episode_seed) + worker_seed_offset(w, self.num_workers),
                "final_info_keys": tuple(final_info_keys),
                "any_info_keys": tuple(any_info_keys),
                "sum_info_keys": tuple(sum_info_keys),
            }
            for w in range(self.num_workers)
        ]
        self._remote = ray.remote(num_cpus=1, max_restarts=0)(TD3Worker)
        self.workers: list[Any] = [self._start(w, None) for w in range(self.num_workers)]
        wait_until_started(self.workers, "TD3")
        self._states: list[dict[str, Any] | None] = [None] * self.num_workers
        self.env_steps = 0
        """Env steps taken so far, over all envs (``num_envs`` per :meth:`step`)."""
        self.stats = {"replacements": 0}

    def _start(self, w: int, state: dict[str, Any] | None) -> Any:
        return self._remote.remote(self.config, self.worker_envs[w], self._args[w], state)

    def step(self, actor_params: MLPParams, epsilon: float) -> CompletedEpisodes:
        """Advance every worker's envs by one step; add their transitions to the buffer (see ``buffer``).

        Args:
            actor_params: the online actor (sent as numpy arrays; not sent during warm-up).
            epsilon: share of uniform random actions, in [0, 1].

        Returns:
            The episodes that ended at this step, worker by worker.
        """
        if not 0.0 <= epsilon <= 1.0:
            raise ValueError(f"epsilon must be in [0, 1], got {epsilon}")
        size = self.buffer.size
        params = None if size < self.warmup_steps else ray.put(jax.tree_util.tree_map(np.asarray, actor_params))
        refs = {self.workers[w].step.remote(params, epsilon, size): w for w in range(self.num_workers)}
        results: dict[int, Any] = {}
        retries = [0] * self.num_workers
        while refs:
            (ref,), _ = ray.wait(list(refs), num_returns=1)
            w = refs.pop(ref)
            try:
                results[w] = ray.get(ref)
            except RayActorError:
                retries[w] += 1
                if retries[w] > MAX_REPLACEMENTS:
                    raise RuntimeError(f"TD3 worker {w} died {retries[w]} times in one step") from None
                _kill(self.workers[w])
                self.workers[w] = self._start(w, self._states[w])
                self.stats["replacements"] += 1
                refs[self.workers[w].step.remote(params, epsilon, size)] = w
        transitions = [results[w][0] for w in range(self.num_workers)]
        self.buffer.add_batch(*(np.concatenate(field) for field in zip(*transitions, strict=True)))
        self._states = [results[w][2] for w in range(self.num_workers)]
        self.env_steps += self.num_envs
        return concatenate_results([results[w][1] for w in range(self.num_workers)])

    def state_dict(self) -> dict[str, np.ndarray | int]:
        """Every worker's collector state stacked: ``key`` ``(W, 2)`` uint32, ``next_episode_seed`` ``(W,)``,
        ``worker_env_steps`` ``(W,)``, and ``env_steps`` (the total)."""
        missing = [w for w, s in enumerate(self._states) if s is None]
        for w, state in zip(missing, ray.get([self.workers[w].state_dict.remote() for w in missing]), strict=True):
            self._states[w] = state
        states: list[dict[str, Any]] = self._states  # type: ignore[assignment]
        return {
            "key": np.stack([np.asarray(s["key"], np.uint32) for s in states]),
            "next_episode_seed": np.array([int(s["next_episode_seed"]) for s in states], np.int64),
            "worker_env_steps": np.array([int(s["env_steps"]) for s in states], np.int64),
            "env_steps": self.env_steps,
        }

    def load_state_dict(self, state: dict[str, npt.ArrayLike]) -> None:
        """Restore :meth:`state_dict` output (same ``ray_workers``); every worker then starts new episodes.

        Raises:
            ValueError: the state has another number of workers (e.g. a checkpoint of a local run).
        """
        key = np.asarray(state["key"], np.uint32)
        if key.shape != (self.num_workers, 2):
            raise ValueError(
                f"collector state has key shape {key.shape}, a Ray collector of {self.num_workers} workers "
                f"needs ({self.num_workers}, 2): resume with the backend and ray_workers of the saved run"
            )
        seeds = np.asarray(state["next_episode_seed"], np.int64).reshape(self.num_workers)
        steps = np.asarray(state["worker_env_steps"], np.int64).reshape(self.num_workers)
        self._states = [
            {"key": key[w], "next_episode_seed": int(seeds[w]), "env_steps": int(steps[w])}
            for w in range(self.num_workers)
        ]
        ray.get([worker.load_state_dict.remote(s) for worker, s in zip(self.workers, self._states, strict=True)])
        self.env_steps = int(np.asarray(state["env_steps"]))

    def close(self) -> None:
        """Stop the workers."""
        for worker in self.workers:
            _kill(worker)
        self.workers = []


def make_td3_collector(config: TrainConfig, buffer: ReplayBuffer, **collector_args: Any) -> RayTD3Collector:
    """Connect to Ray (:func:`connect`) and start the TD3 collector of ``config`` feeding ``buffer``.

    ``collector_args`` are :class:`TD3Collector`'s keyword arguments (``seed`` and ``warmup_steps`` required); the
    collectors follow ``config.td3``.
    """
    connect(config)
    return RayTD3Collector(config, buffer, **collector_args)
