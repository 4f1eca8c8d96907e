"""Where a run's experience (TD3) or fitness (OpenAI-ES) comes from: this process, or Ray actors.

A :class:`Backend` builds the one part of a learner that touches environments: TD3's experience
collector and ES's offspring evaluator. ``local`` runs them over the run's own batched env; ``ray``
runs them on ``config.ray_workers`` Ray actors, each with its own envs (:mod:`psrab.scale.ray`, imported
only when used). :func:`backend_of` picks the one ``config.backend`` names.
"""

from __future__ import annotations

from typing import Any, Protocol

from gymnasium.vector import VectorEnv

from psrab.learn.openai_es import LocalEvaluator, OffspringEvaluator
from psrab.learn.replay import ReplayBuffer
from psrab.learn.td3_collect import ExperienceCollector, TD3Collector
from psrab.run.config import Backend as BackendName
from psrab.run.config import TrainConfig


class Backend(Protocol):
    """Builds the learners' env-facing parts."""

    def start(self, config: TrainConfig) -> None:
        """Start what the backend runs on, before this process builds its envs and learner: a process forked after
        JAX has started its threads may deadlock, and JAX warns of it ("os.fork() was called")."""
        ...

    def td3_collector(
        self, config: TrainConfig, env: VectorEnv, buffer: ReplayBuffer, **collector_args: Any
    ) -> ExperienceCollector:
        """TD3's collector of ``config.td3``, filling ``buffer``; ``collector_args`` as for ``TD3Collector``."""
        ...

    def es_evaluator(self, config: TrainConfig, env: VectorEnv) -> OffspringEvaluator:
        """OpenAI-ES's offspring evaluator."""
        ...


class LocalBackend:
    """Experience and fitness from this process, over the run's batched env."""

    def start(self, config: TrainConfig) -> None:
        return None

    def td3_collector(
        self, config: TrainConfig, env: VectorEnv, buffer: ReplayBuffer, **collector_args: Any
    ) -> ExperienceCollector:
        return TD3Collector(env, buffer, config.td3, **collector_args)

    def es_evaluator(self, config: TrainConfig, env: VectorEnv) -> OffspringEvaluator:
        return LocalEvaluator(env, config.es)


class RayBackend:
    """Experience and fitness from Ray actors with their own envs (the run's env is then used for nothing else)."""

    def start(self, config: TrainConfig) -> None:
        from psrab.scale.ray import connect

        connect(config)  # ray.init forks Ray's own processes from this one

    def td3_collector(
        self, config: TrainConfig, env: VectorEnv, buffer: ReplayBuffer, **collector_args: Any
    ) -> ExperienceCollector:
        from psrab.scale.ray import make_td3_collector

        return make_td3_collector(config, buffer, **collector_args)

    def es_evaluator(self, config: TrainConfig, env: VectorEnv) -> OffspringEvaluator:
        from psrab.scale.ray import make_evaluator

        return make_evaluator(config)


BACKENDS: dict[BackendName, Backend] = {"local": LocalBackend(), "ray": RayBackend()}
"""Every backend by its name in ``TrainConfig.backend``."""


def backend_of(config: TrainConfig) -> Backend:
    """The backend ``config.backend`` names."""
    return BACKENDS[config.backend]
