"""Hindsight relabelling of goals for TD3's replay buffer (hindsight experience replay, Andrychowicz et al. 2017).

A goal-conditioned task puts its goal in the observation (pick-and-lift: the lift target) and pays for reaching it
with something the episode achieves (the cube's position). :class:`HindsightWriter` keeps each of B lockstep workers'
episode and, when it ends, writes ``k`` relabelled copies of each of its transitions into the replay buffer, beside
the transitions as they came (written by the collector's own writer): copy ``j`` of step ``t`` takes as its goal
what the episode achieved at a step ``f`` drawn uniformly from ``t .. T - 1`` (HER's "future" strategy), in both
observations, and the reward the task would have paid for that goal (:class:`GoalRelabel`). So every episode, also
one that never came near its own goal, shows the critic what reaching a goal is worth.

The draws are seeded by the writer's seed and the episode's reset seed, so a run is reproducible and a resumed one
needs no writer state; an episode in progress when a collector is restored is lost with the episode itself, as in
:class:`~psrab.learn.n_step.NStepWriter`. One-step transitions only (``n_step`` 1).
"""

from __future__ import annotations

from typing import Protocol

import numpy as np
import numpy.typing as npt

from psrab.learn.n_step import check_worker_step
from psrab.learn.replay import ReplayBuffer


class GoalRelabel(Protocol):
    """How a goal-conditioned task's observations and rewards change with the goal (e.g.
    ``psrab.envs.pick_and_lift.LiftTargetRelabel``); observations are flat, (N, obs_dim)."""

    def achieved(self, obs: np.ndarray) -> np.ndarray:
        """The goal (N, goal_dim) that the state of each observation achieves."""
        ...

    def with_goal(self, obs: np.ndarray, goal: np.ndarray) -> np.ndarray:
        """Copies of the observations (N, obs_dim) with their goal part replaced by ``goal`` (N, goal_dim)."""
        ...

    def reward(self, reward: np.ndarray, next_obs: np.ndarray, goal: np.ndarray) -> np.ndarray:
        """The rewards (N,) that the steps ending in ``next_obs`` (with their own goal) and paid ``reward`` would
        have paid for ``goal`` (N, goal_dim) instead."""
        ...


class HindsightWriter:
    """Writes ``goals_per_transition`` relabelled copies of each ended episode's transitions into ``buffer``.

    Args:
        buffer: the replay buffer that receives the relabelled transitions.
        relabel: the task's goal relabelling.
        num_envs: B, the workers whose transitions :meth:`add` takes at each step.
        goals_per_transition: k >= 1 relabelled copies per transition (HER's k; Andrychowicz et al. used 4).
        seed: seed of the goal draws (with each episode's reset seed).
    """

    def __init__(
        self, buffer: ReplayBuffer, relabel: GoalRelabel, num_envs: int, goals_per_transition: int, seed: int
    ) -> None:
        if int(goals_per_transition) != goals_per_transition or goals_per_transition < 1:
            raise ValueError(f"goals_per_transition must be an integer >= 1, got {goals_per_transition!r}")
        self.buffer, self.relabel = buffer, relabel
        self.num_envs = int(num_envs)
        self.goals_per_transition = int(goals_per_transition)
        self.seed = int(seed)
        self._episodes: list[list[tuple[np.ndarray, ...]]] = [[] for _ in range(self.num_envs)]
        """Per worker, its episode's transitions so far: (obs, action, reward, next_obs, terminated)."""

    def add(
        self,
        obs: npt.ArrayLike,
        action: npt.ArrayLike,
        reward: npt.ArrayLike,
        next_obs: npt.ArrayLike,
        terminated: npt.ArrayLike,
        ended: npt.ArrayLike,
        episode_seeds: npt.ArrayLike,
    ) -> None:
        """Take one env step of all B workers; write the relabelled copies of the episodes that ended at it.

        Args:
            obs, action, reward, next_obs, terminated: the step's one-step transitions, as
                :meth:`ReplayBuffer.add_batch` takes them (B rows each).
            ended: ``(B,)`` bools: the episode ended at this step (terminated or truncated).
            episode_seeds: ``(B,)`` ints: the reset seed of each worker's episode (seeds its goal draws).

        Raises:
            ValueError: on arrays of other shapes (:func:`~psrab.learn.n_step.check_worker_step`), a non-finite
                value, or a worker ``terminated`` but not ``ended``; nothing is then taken or written.
        """
        arrays = {
            "obs": np.asarray(obs, np.float32),
            "action": np.asarray(action, np.float32),
            "reward": np.asarray(reward, np.float64),
            "next_obs": np.asarray(next_obs, np.float32),
            "terminated": np.asarray(terminated, bool),
            "ended": np.asarray(ended, bool),
            "episode_seeds": np.asarray(episode_seeds, np.int64),
        }
        check_worker_step(self.buffer, self.num_envs, **arrays)
        step = [arrays[name] for name in ("obs", "action", "reward", "next_obs", "terminated")]
        for i, episode in enumerate(self._episodes):
            episode.append(tuple(part[i] for part in step))
            if arrays["ended"][i]:
                self._write(episode, int(arrays["episode_seeds"][i]))
                episode.clear()

    def _write(self, episode: list[tuple[np.ndarray, ...]], episode_seed: int) -> None:
        """Write the relabelled copies of one ended episode's transitions."""
        obs, action, reward, next_obs, terminated = (np.stack(part) for part in zip(*episode, strict=True))
        steps, k = len(episode), self.goals_per_transition
        rng = np.random.default_rng([self.seed, episode_seed])
        t = np.repeat(np.arange(steps), k)
        future = rng.integers(t, steps)  # uniform over t .. T - 1
        goal = self.relabel.achieved(next_obs[future])
        self.buffer.add_batch(
            self.relabel.with_goal(obs[t], goal),
            action[t],
            self.relabel.reward(reward[t], next_obs[t], goal),
            self.relabel.with_goal(next_obs[t], goal),
            terminated[t],
        )

    def clear(self) -> None:
        """Drop every episode in progress (the workers' episodes are abandoned, e.g. by a restored collector)."""
        for episode in self._episodes:
            episode.clear()
