"""The OpenAI-ES agent of a training run: one ``advance`` is one generation, its offspring evaluated in this
process or on Ray actors (:mod:`psrab.run.backend`).

Its train state: the search distribution with its optimiser and observation moments
(:class:`psrab.learn.openai_es.ESState`) and the episode and step counters. :meth:`ESLearner.checkpoint_state` and
:meth:`ESLearner.restore` are its one serializer.
"""

from __future__ import annotations

from typing import Any

import jax
import numpy as np
from gymnasium.vector import VectorEnv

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
from psrab.learn.vector_env import EpisodeResults, episode_table
from psrab.run.agents.protocol import CheckpointParts
from psrab.run.backend import backend_of
from psrab.run.checkpoint import CheckpointError
from psrab.run.config import TrainConfig
from psrab.run.policy import Policy
from psrab.run.seeds import training_seeds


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

    def prepare(self) -> str | None:
        """Nothing to prepare: a fresh ES run starts from its initial search distribution."""
        return None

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
        return episode_table(evaluation.returns, evaluation.final_info, evaluation.any_info, evaluation.sum_info)

    def policy(self) -> Policy:
        theta = acting_params(self.state, self.state.theta, self.layer_sizes)
        return Policy(np.asarray(theta), self.layer_sizes, self.config.es.hidden_activation)

    def checkpoint_state(self) -> tuple[CheckpointParts, dict[str, Any]]:
        return {"es": es_state_to_arrays(self.state)}, {"episodes": self.episodes, "env_steps": self.env_steps}

    def restore(self, parts: CheckpointParts, header: dict[str, Any]) -> None:
        if "es" not in parts:
            raise CheckpointError(f"ES checkpoint lacks the part 'es'; it has {sorted(parts)}")
        state = es_state_from_arrays(parts["es"])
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
