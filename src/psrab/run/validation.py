"""Greedy validation episodes and the numbers each point of the paper's Fig. 2 shows."""

from __future__ import annotations

from collections.abc import Callable, Sequence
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
    env: VectorEnv,
    policy: Policy,
    episodes: int,
    seeds: Sequence[int] | None = None,
    discount: float | None = None,
) -> PopulationEvaluation:
    """Run ``episodes`` greedy episodes of ``policy`` on the batched ``env`` (default seeds: the validation set); with
    a ``discount``, also record each episode's first observation and discounted return."""
    seeds = list(range(VALIDATION_SEED, VALIDATION_SEED + episodes)) if seeds is None else list(seeds)
    return evaluate_population(
        env,
        jnp.asarray(policy.flat)[None],
        seeds,
        policy.layer_sizes,
        hidden_activation=policy.activation,
        discount=discount,
    )


def critic_against_returns(
    evaluation: PopulationEvaluation, critic_value: Callable[[np.ndarray], np.ndarray]
) -> dict[str, float]:
    """What a critic says its greedy policy earns against what the policy earned (issue 33's honesty check).

    Args:
        evaluation: greedy episodes run with a ``discount`` (:func:`validation_episodes`), gamma.
        critic_value: ``Q1(s, pi(s))`` of observations (E, obs_dim) -> (E,), the learner's critic and actor.
    Returns:
        ``critic_start_value``: the mean over the episodes of the critic's value of each first state;
        ``discounted_return``: the mean measured return ``sum_t gamma^t r_t`` from it. The episodes end at the time
        limit T, so the measure misses at most ``gamma^T max|V|`` of the infinite sum the critic estimates (0.6% at
        gamma 0.95 and T = 100); ``critic_over_return``: their ratio (NaN at a zero return).
    """
    if evaluation.start_observations is None or evaluation.discounted_returns is None:
        raise ValueError("the episodes were run without a discount: validation_episodes(..., discount=gamma)")
    values = np.asarray(
        critic_value(evaluation.start_observations.reshape(-1, evaluation.start_observations.shape[-1]))
    )
    estimate, measured = float(np.mean(values)), float(np.mean(evaluation.discounted_returns))
    return {
        "critic_start_value": estimate,
        "discounted_return": measured,
        "critic_over_return": estimate / measured if measured else float("nan"),
    }


def validate(
    env: VectorEnv, policy: Policy, episodes: int, objective: str, seeds: Sequence[int] | None = None
) -> dict[str, float]:
    """Run ``episodes`` greedy episodes of ``policy`` on the batched ``env`` (its bias descends ``objective``);
    return :func:`episode_metrics`."""
    return episode_metrics(validation_episodes(env, policy, episodes, seeds), objective)
