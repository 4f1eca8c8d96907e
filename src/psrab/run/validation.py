"""Greedy validation episodes and the numbers each point of the paper's Fig. 2 shows."""

from __future__ import annotations

from collections.abc import Sequence

import jax.numpy as jnp
import numpy as np
from gymnasium.vector import VectorEnv

from psrab.learn.population import PopulationEvaluation, evaluate_population
from psrab.run.policy import Policy
from psrab.run.seeds import VALIDATION_SEED

METRICS = (
    "success_rate",
    "final_success_rate",
    "grasp_rate",
    "episode_return",
    "reward_per_step",
    "l1",
    "secondary_loss",
    "table_contact_rate",
    "arm_table_contact_rate",
    "obstacle_contact_rate",
)
"""What a validation reports, each a mean over its episodes (NaN where the task lacks it)."""


def episode_metrics(evaluation: PopulationEvaluation) -> dict[str, float]:
    """Means over all episodes of an evaluation: success at any step and at the last, a grasp at any step
    (pick-and-lift), return,
    reward per step, L1 and the objective's loss at the last step, shares with table contact (any robot geom,
    and the hand or links without the finger pads) and obstacle contact."""

    def mean(table: dict[str, np.ndarray], key: str) -> float:
        return float(np.nanmean(table[key])) if key in table else float("nan")

    return {
        "success_rate": mean(evaluation.any_info, "is_success"),
        "final_success_rate": mean(evaluation.final_info, "is_success"),
        "grasp_rate": mean(evaluation.any_info, "grasped"),
        "episode_return": float(evaluation.returns.mean()),
        "reward_per_step": float((evaluation.returns / np.maximum(evaluation.lengths, 1)).mean()),
        "l1": mean(evaluation.final_info, "l1"),
        "secondary_loss": mean(evaluation.final_info, "secondary_loss"),
        "table_contact_rate": mean(evaluation.any_info, "table_contact"),
        "arm_table_contact_rate": mean(evaluation.any_info, "arm_table_contact"),
        "obstacle_contact_rate": mean(evaluation.any_info, "obstacle_contact"),
    }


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


def validate(env: VectorEnv, policy: Policy, episodes: int, seeds: Sequence[int] | None = None) -> dict[str, float]:
    """Run ``episodes`` greedy episodes of ``policy`` on the batched ``env``; return :data:`METRICS`."""
    return episode_metrics(validation_episodes(env, policy, episodes, seeds))
