"""What the training loop uses of an agent (the form of the training episodes it reports:
:data:`psrab.learn.vector_env.EpisodeResults`)."""

from __future__ import annotations

from typing import Any, Protocol

import numpy as np

from psrab.learn.vector_env import EpisodeResults
from psrab.run.policy import Policy

CheckpointParts = dict[str, dict[str, np.ndarray]]
"""An agent's state as named parts of named arrays (``{"buffer": {"obs": ...}, ...}``); the checkpoint file stores
array ``<part>.<name>`` for each (:func:`psrab.run.checkpoint.join_parts`)."""


class Learner(Protocol):
    """What :func:`psrab.run.train.train` uses of an agent (:class:`~psrab.run.agents.td3.TD3Learner`,
    :class:`~psrab.run.agents.es.ESLearner`)."""

    obs_dim: int
    act_dim: int
    episodes: int
    """Training episodes finished so far."""

    @property
    def env_steps(self) -> int:
        """Environment steps taken so far."""
        ...

    def prepare(self) -> str | None:
        """A fresh run's preparation before its first validation (TD3: the scripted demonstrations); a line for the
        user about it, or None when there is nothing to prepare."""
        ...

    def advance(self) -> EpisodeResults:
        """One round of collection and update; the training episodes that ended in it."""
        ...

    def policy(self) -> Policy:
        """The current greedy policy."""
        ...

    def checkpoint_state(self) -> tuple[CheckpointParts, dict[str, Any]]:
        """Everything needed to continue: the agent's arrays, by part, and its (JSON) header entries."""
        ...

    def restore(self, parts: CheckpointParts, header: dict[str, Any]) -> None:
        """Continue from :meth:`checkpoint_state` output (read back from a checkpoint)."""
        ...
