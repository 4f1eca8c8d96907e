"""n-step returns for TD3's replay buffer (Sutton 1988; in deterministic policy gradients, Barth-Maron et al. 2018).

:class:`NStepWriter` sits between B lockstep env workers and a :class:`~psrab.learn.replay.ReplayBuffer`. It turns each
worker's stream of one-step transitions ``(s_t, a_t, r_t, s_{t+1})`` into transitions over ``m`` env steps,

    ``(s_t, a_t, R = sum_{k<m} gamma^k r_{t+k}, s_{t+m}, terminated, horizon = m)``,

with ``m = n`` inside an episode and fewer at its end: when an episode ends (terminated or truncated) every transition
still waiting is written with the steps it has, and bootstraps from the episode's final observation with
``gamma^m`` (``psrab.learn.td3.td3_target``), or not at all if the episode terminated. With ``n = 1`` it writes every
transition as it comes, unchanged (horizon 1). As in the paper's TD3, ``terminated`` is the only cut: truncation
still bootstraps.

The transitions an episode still has waiting when a collector is restored from a checkpoint are lost with the episode
itself (a restored collector starts new episodes); a checkpoint taken between two rounds of episodes has none.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from psrab.learn.replay import ReplayBuffer


def check_worker_step(buffer: ReplayBuffer, num_envs: int, **arrays: np.ndarray) -> None:
    """Check one env step's arrays of B = ``num_envs`` lockstep workers, by name, before a writer keeps any of it:
    ``obs`` and ``next_obs`` must have shape (B, ``buffer.obs_dim``), ``action`` (B, ``buffer.act_dim``), every
    other one (B,), among them the bools ``terminated`` and ``ended``; all values finite; and ``terminated`` only
    where ``ended``: a terminal state ends its episode (a transition kept waiting past it would bootstrap across
    it).

    Raises:
        ValueError: naming the first array that is not so, with its shape or its non-finite values, or the workers
            that terminated without their episode ending.
    """
    widths = {"obs": (buffer.obs_dim,), "next_obs": (buffer.obs_dim,), "action": (buffer.act_dim,)}
    for name, value in arrays.items():
        shape = (num_envs, *widths.get(name, ()))
        if value.shape != shape:
            raise ValueError(f"{name} must have shape {shape} (B = {num_envs} workers), got {value.shape}")
        if not np.all(np.isfinite(value)):
            raise ValueError(f"{name} contains non-finite values")
    cut = np.flatnonzero(arrays["terminated"] & ~arrays["ended"])
    if cut.size:
        raise ValueError(
            f"terminated without ended at worker(s) {cut.tolist()}: a terminal state ends the episode, so ended must "
            "be True wherever terminated is"
        )


_Waiting = tuple[np.ndarray, np.ndarray, float, int]
"""A transition waiting for its horizon: (obs, action, discounted return so far, env steps so far)."""


class NStepWriter:
    """Writes the n-step transitions of B env workers into ``buffer``.

    Args:
        buffer: the replay buffer that receives the transitions.
        num_envs: B, the workers whose one-step transitions :meth:`add` takes at each step.
        n_step: n >= 1, the env steps each transition spans inside an episode.
        gamma: the discount of the rewards summed into one transition, in [0, 1].
    """

    def __init__(self, buffer: ReplayBuffer, num_envs: int, n_step: int, gamma: float) -> None:
        if int(n_step) != n_step or n_step < 1:
            raise ValueError(f"n_step must be an integer >= 1 env step, got {n_step!r}")
        if not 0.0 <= gamma <= 1.0:
            raise ValueError(f"gamma must be in [0, 1], got {gamma}")
        self.buffer = buffer
        self.num_envs = int(num_envs)
        self.n_step = int(n_step)
        self.gamma = float(gamma)
        self._waiting: list[list[_Waiting]] = [[] for _ in range(self.num_envs)]
        """Per worker, its transitions not yet written, oldest first."""

    def add(
        self,
        obs: npt.ArrayLike,
        action: npt.ArrayLike,
        reward: npt.ArrayLike,
        next_obs: npt.ArrayLike,
        terminated: npt.ArrayLike,
        ended: npt.ArrayLike,
    ) -> None:
        """Take one env step of all B workers and write the transitions it completes.

        Args:
            obs: ``(B, obs_dim)``, the observations the actions were taken in.
            action: ``(B, act_dim)``, the unbiased actions.
            reward: ``(B,)``.
            next_obs: ``(B, obs_dim)``, the observations after the step (the final one at an episode's end).
            terminated: ``(B,)`` bools: a true terminal state (never truncation).
            ended: ``(B,)`` bools: the episode ended at this step (terminated or truncated); its waiting transitions
                are written and the worker starts afresh.

        Raises:
            ValueError: on arrays of other shapes (:func:`check_worker_step`), a non-finite value, or a worker
                ``terminated`` but not ``ended``; nothing is then taken or written.
        """
        obs, action, next_obs = (np.asarray(v, np.float32) for v in (obs, action, next_obs))
        reward = np.asarray(reward, np.float64)
        terminated, ended = np.asarray(terminated, bool), np.asarray(ended, bool)
        check_worker_step(self.buffer, self.num_envs, obs=obs, action=action, reward=reward, next_obs=next_obs,
                          terminated=terminated, ended=ended)  # fmt: skip
        if self.n_step == 1:  # one-step transitions as they come
            self.buffer.add_batch(obs, action, reward, next_obs, terminated)
            return
        workers: list[int] = []
        written: list[_Waiting] = []
        waiting_after: list[list[_Waiting]] = []
        for i, waiting in enumerate(self._waiting):
            entries = [
                (first_obs, first_action, ret + self.gamma**steps * reward[i], steps + 1)
                for first_obs, first_action, ret, steps in (*waiting, (obs[i], action[i], 0.0, 0))
            ]
            done = len(entries) if ended[i] else int(entries[0][3] == self.n_step)
            workers += [i] * done
            written += entries[:done]
            waiting_after.append(entries[done:])
        rows = np.array(workers, np.int64)
        self.buffer.add_batch(  # also when empty: a Ray worker's scratch buffer then has this step's empty part
            np.array([entry[0] for entry in written], np.float32).reshape(-1, obs.shape[1]),
            np.array([entry[1] for entry in written], np.float32).reshape(-1, action.shape[1]),
            np.array([entry[2] for entry in written]),
            next_obs[rows],
            terminated[rows],
            np.array([entry[3] for entry in written], np.float32),
        )
        self._waiting = waiting_after  # only once the buffer took the step's transitions

    def clear(self) -> None:
        """Drop every waiting transition (the workers' episodes are abandoned, e.g. by a restored collector)."""
        self._waiting = [[] for _ in range(self.num_envs)]
