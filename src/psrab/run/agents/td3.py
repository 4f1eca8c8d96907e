"""The TD3 agent of a training run: ``num_envs`` workers feeding one replay buffer, scripted demonstrations at its
head, and optionally the update of one step in a second thread while the next step runs.

Its train state: the TD3 networks and optimisers (:class:`psrab.learn.td3.TD3State`), the actor the workers act
with while an update runs, the replay buffer, the collector (worker RNGs, episode counters, env states) and the
batch-sampling RNG. :meth:`TD3Learner.checkpoint_state` and :meth:`TD3Learner.restore` are its one serializer.

With ``bias.critic`` (ours, the paper's proposal) every step after the warm-up hands the env's bias the online
critic's gradient g = grad_a Q1(s, a) at the action about to be stepped, as a constraint row
(``RedundantActionBias.constrain_next_step``): the executed action's Q1 then equals Q1(s, a) to first order. The
warm-up, the demonstrations and every env outside training (validation, evaluation) have the kinematic bias.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from gymnasium.vector import VectorEnv

from psrab.bias.wrapper import bias_wrapper_of
from psrab.learn.networks import flatten_mlp, pytree_from_arrays, pytree_to_arrays
from psrab.learn.replay import ReplayBuffer
from psrab.learn.td3 import (
    HIDDEN_ACTIVATION,
    TD3State,
    act,
    critic_action_gradient,
    critic_apply,
    epsilon_schedule,
    td3_init,
    td3_state_from_arrays,
    td3_state_to_arrays,
    td3_update_steps,
)
from psrab.learn.td3_collect import ExperienceCollector
from psrab.learn.vector_env import EpisodeResults, episode_table
from psrab.run.agents.protocol import CheckpointParts
from psrab.run.backend import backend_of
from psrab.run.checkpoint import CheckpointError
from psrab.run.config import TrainConfig
from psrab.run.demonstrations import add_demonstrations
from psrab.run.policy import Policy
from psrab.run.seeds import demonstration_seeds, training_seeds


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
        self.demo_transitions = td3.demo_episodes * config.episode_steps
        """Transitions of scripted demonstrations at the head of the buffer (episodes run full length)."""
        protected = self.demo_transitions if td3.bc_weight else 0  # behaviour cloning samples them to the end
        self.buffer = ReplayBuffer(td3.buffer_capacity, self.obs_dim, self.act_dim, protected)
        self.warmup_size = td3.warmup_steps + self.demo_transitions
        """Buffer size at which the random warm-up ends and the updates begin."""
        collector_args: dict[str, Any] = {
            "seed": config.seed + 1,
            "warmup_steps": self.warmup_size,
            "first_episode_seed": training_seeds(config.seed).start,
        }
        if config.bias.critic:
            collector_args["action_hook"] = self._critic_row_hook(env)
        if td3.hindsight_goals:  # the config has checked: a psrab task with a goal, the local backend
            sim = env.unwrapped.sim
            collector_args["goal_relabel"] = sim.task.goal_relabel(sim.observation_layout)
        backend = backend_of(config)
        self.collector: ExperienceCollector = backend.td3_collector(config, env, self.buffer, **collector_args)
        self.rng = np.random.default_rng(config.seed + 2)
        self.episodes = 0
        self.total_steps = config.total_episodes * config.episode_steps
        self._updates = ThreadPoolExecutor(1, "td3-update") if td3.act_while_updating else None
        self.acting_actor = _copy_tree(self.state.actor) if self._updates else None
        """With ``td3.act_while_updating``, the actor the envs act with while an update runs (else None)."""
        self._pending: Future[TD3State] | None = None

    def _critic_row_hook(self, env: VectorEnv) -> Callable[[np.ndarray, np.ndarray], None]:
        """The collector's action hook of ``bias.critic``: hands the bias of ``env`` the row g = grad_a Q1(s, a)
        (B, 1, act_dim) of the online critic (the config refuses ``act_while_updating``: it is the acting actor's)."""
        bias = bias_wrapper_of(env)
        if bias is None:
            raise ValueError("bias.critic needs a biased env; this run's env has no bias wrapper")

        def hand_critic_row(obs: np.ndarray, action: np.ndarray) -> None:
            gradient = critic_action_gradient(self.state.critics[0], obs, action, self.config.td3.critic_symlog)
            bias.constrain_next_step(np.asarray(gradient, dtype=float)[:, None, :])

        return hand_critic_row

    def _settle(self) -> TD3State:
        """The state after every update started so far (waits for the running one)."""
        if self._pending is not None:
            self.state, self._pending = self._pending.result(), None
        return self.state

    @property
    def env_steps(self) -> int:
        return self.collector.env_steps

    def prepare(self) -> str | None:
        """Fill the head of the buffer with ``td3.demo_episodes`` successful scripted episodes (a fresh run only);
        say how many were put in and how many were run."""
        td3 = self.config.td3
        if not td3.demo_episodes:
            return None
        seed = demonstration_seeds(self.config.seed).start
        attempts = add_demonstrations(self.env, self.buffer, self.config.task, td3, seed)
        return (
            f"{self.demo_transitions} transitions of {td3.demo_episodes} successful scripted episodes "
            f"(of {attempts} run) put in the replay buffer"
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
        return episode_table(completed.returns, completed.final_info, completed.any_info, completed.sum_info)

    def _updates_due(self) -> int:
        """Updates for the step just taken: ``floor(r * steps) - floor(r * (steps - B))`` at r updates per transition
        (B for r = 1), a function of the step count alone, so a resumed run updates exactly as an uninterrupted one."""
        ratio, steps = self.config.td3.updates_per_transition, self.collector.env_steps
        return math.floor(ratio * steps) - math.floor(ratio * (steps - self.collector.num_envs))

    def critic_value(self, obs: np.ndarray) -> np.ndarray:
        """``Q1(s, pi(s))``: what the online critic says the greedy policy earns from observations (E, obs_dim) ->
        (E,), in the task's reward units discounted by gamma."""
        state = self._settle()
        obs = jnp.asarray(obs, jnp.float32)
        return np.asarray(critic_apply(state.critics[0], obs, act(state.actor, obs), self.config.td3.critic_symlog))

    def policy(self) -> Policy:
        sizes = (self.obs_dim, *self.config.td3.hidden_sizes, self.act_dim)
        return Policy(np.asarray(flatten_mlp(self._settle().actor)), sizes, HIDDEN_ACTIVATION)

    def checkpoint_state(self) -> tuple[CheckpointParts, dict[str, Any]]:
        parts = {
            "td3": td3_state_to_arrays(self._settle()),
            "buffer": {k: np.asarray(v) for k, v in self.buffer.state_dict().items()},
            "collector": {k: np.asarray(v) for k, v in self.collector.state_dict().items()},
        }
        if self._updates is not None:
            parts["acting_actor"] = pytree_to_arrays(self.acting_actor)
        return parts, {"episodes": self.episodes, "sampling_rng": self.rng.bit_generator.state}

    def restore(self, parts: CheckpointParts, header: dict[str, Any]) -> None:
        wanted = {"td3", "buffer", "collector"} | ({"acting_actor"} if self._updates is not None else set())
        if missing := sorted(wanted - set(parts)):
            raise CheckpointError(f"TD3 checkpoint lacks the part(s) {missing}; it has {sorted(parts)}")
        self.state = td3_state_from_arrays(parts["td3"], self.obs_dim, self.act_dim, self.config.td3)
        if self._updates is not None:
            self.acting_actor = pytree_from_arrays(parts["acting_actor"], self.state.actor)
        self.buffer.load_state_dict(parts["buffer"])
        self.collector.load_state_dict(parts["collector"])
        self.rng.bit_generator.state = header["sampling_rng"]
        self.episodes = int(header["episodes"])


@jax.jit
def _copy_tree(tree: Any) -> Any:
    """A copy of a pytree of arrays in new buffers (the original may then be donated)."""
    return jax.tree_util.tree_map(jnp.copy, tree)
