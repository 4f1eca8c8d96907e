"""Greedy validation episodes and the numbers each point of the paper's Fig. 2 shows."""

from __future__ import annotations

from collections.abc import Sequence
from typing import get_args

import jax.numpy as jnp
import numpy as np
from gymnasium.vector import VectorEnv

from psrab.learn.metrics import METRICS, Metric
from psrab.learn.population import PopulationEvaluation, evaluate_population
from psrab.run.config import BiasName
from psrab.run.policy import Policy
from psrab.run.seeds import VALIDATION_SEED


def episode_metrics(evaluation: PopulationEvaluation, objective: str) -> dict[str, float]:
    """Each metric of :data:`psrab.learn.metrics.METRICS` (by name) as a mean over all episodes of an evaluation.

    Args:
        evaluation: the episodes (returns, lengths and info aggregates, each ``(1, episodes)``).
        objective: the run's bias objective (``bias.objective``); a metric that belongs to another objective
            (the obstacle's L2, the joint-limit loss) is NaN, as is one whose info key the task lacks.
    """
    if objective not in get_args(BiasName):
        raise ValueError(f"objective must be one of {get_args(BiasName)}, got {objective!r}")
    tables = {"any": evaluation.any_info, "final": evaluation.final_info}

    def mean(entry: Metric) -> float:
        if entry.objective not in (None, objective):
            return float("nan")
        if entry.aggregation == "return":
            return float(evaluation.returns.mean())
        if entry.aggregation == "per_step":
            return float((evaluation.returns / np.maximum(evaluation.lengths, 1)).mean())
        table = tables[entry.aggregation]
        return float(np.nanmean(table[entry.info_key])) if entry.info_key in table else float("nan")

    return {entry.name: mean(entry) for entry in METRICS}


def validation_episodes(
    env: VectorEnv, policy: Policy, episodes: int, seeds: Sequence[int] | None = None
) -> PopulationEvaluation:
    """Run ``episodes`` greedy episodes of ``policy`` on the batched ``env`` (default seeds: the validation set)."""
    seeds = list(range(VALIDATION_SEED, VALIDATION_SEED + episodes)) if seeds is None else list(seeds)
    return evaluate_population(
        env,
        jnp.asarray(policy.flat)[None],
        seeds,
        policy.layer_sizes,
        hidden_activation=policy.activation,
    )


def validate(
    env: VectorEnv, policy: Policy, episodes: int, objective: str, seeds: Sequence[int] | None = None
) -> dict[str, float]:
    """Run ``episodes`` greedy episodes of ``policy`` on the batched ``env`` (its bias descends ``objective``);
    return :func:`episode_metrics`."""
    return episode_metrics(validation_episodes(env, policy, episodes, seeds), objective)
