"""Helpers for the batched lockstep environments the learners drive (no MuJoCo here).

Both learners of "Policy search with redundant action bias" (CoRL 2021) step B environments at once:
TD3 with B collection workers feeding one replay buffer, OpenAI-ES (Salimans et al. 2017) with B
offspring episodes at a time. The env is a ``gymnasium.vector.VectorEnv`` with autoreset DISABLED
(``gymnasium.vector.AutoresetMode.DISABLED``): ``reset(seed=[B ints])`` -> ``(obs (B, obs_dim), info)``;
``step(actions (B, act_dim))`` -> ``(obs, reward (B,), terminated (B,), truncated (B,), info)``, with
``info`` a dict of ``(B,)`` arrays (Gymnasium adds boolean ``"_key"`` masks saying which entries are set).
Sub-environments that ended are reset with ``options={"reset_mask": mask}`` (Gymnasium >= 1.1). The episodes that
ended are reported to the training loop as :data:`EpisodeResults` (:func:`episode_table`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any, Protocol

import numpy as np
import numpy.typing as npt

EpisodeResults = list[dict[str, np.ndarray]]
"""Training episodes that ended, as tables of ``(E,)`` arrays: ``returns``, ``final_<key>``, ``any_<key>``,
``sum_<key>`` (:func:`episode_table`)."""


class LockstepVectorEnv(Protocol):
    """What the learners use of a batched env: a ``gymnasium.vector.VectorEnv`` with autoreset disabled
    (see the module docstring), e.g. ``psrab.envs.BatchedArmEnv`` in its wrappers."""

    num_envs: int
    """B, the episodes stepped together."""
    single_observation_space: Any
    """Box of one observation, shape ``(obs_dim,)``."""
    single_action_space: Any
    """Box(-1, 1) of one action, shape ``(act_dim,)``."""

    def reset(
        self, *, seed: int | list[int] | list[int | None] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Any, dict[str, Any]]:
        """``(obs (B, obs_dim), info)``; ``options={"reset_mask": mask}`` resets only the masked envs."""
        ...

    def step(self, actions: Any) -> tuple[Any, Any, Any, Any, dict[str, Any]]:
        """``(obs, reward (B,), terminated (B,), truncated (B,), info)`` for actions ``(B, act_dim)``."""
        ...


def info_column(info: Mapping[str, Any], key: str, num_envs: int) -> npt.NDArray[np.float64] | None:
    """``info[key]`` as a float ``(num_envs,)`` array with NaN where Gymnasium's ``"_key"`` mask is False.

    Returns ``None`` when the key is absent. Booleans become 0.0 / 1.0.
    """
    if key not in info:
        return None
    values = np.asarray(info[key], dtype=np.float64).reshape(num_envs, -1)[:, 0]
    mask = info.get(f"_{key}")
    if mask is not None:
        values = np.where(np.asarray(mask, dtype=bool), values, np.nan)
    return values


def reset_ended(env: LockstepVectorEnv, ended: npt.NDArray[np.bool_], seeds: Sequence[int]) -> npt.NDArray[np.float32]:
    """Reset the sub-environments where ``ended`` is True, with ``seeds`` (one per ended env, in order).

    Resets all with ``reset(seed=[B ints])`` when all ended, otherwise with Gymnasium's
    ``options={"reset_mask": ended}`` (unmasked seeds are ``None``).

    Returns:
        The new batched observation ``(B, obs_dim)`` float32 (unchanged rows for envs not reset).
    """
    ended = np.asarray(ended, dtype=bool)
    if len(seeds) != int(ended.sum()):
        raise ValueError(f"need one seed per ended env ({int(ended.sum())}), got {len(seeds)}")
    if ended.all():
        obs, _ = env.reset(seed=[int(s) for s in seeds])
    else:
        seed_list: list[int | None] = [None] * ended.size
        for i, s in zip(np.flatnonzero(ended), seeds, strict=True):
            seed_list[i] = int(s)
        obs, _ = env.reset(seed=seed_list, options={"reset_mask": ended})
    return np.asarray(obs, dtype=np.float32)


class EpisodeInfoTracker:
    """Per-env aggregates of ``info`` keys over the episodes in progress of a batched env.

    For each key of ``final_keys`` present in ``info``: its value at each episode's last step (NaN until
    set); for each key of ``any_keys`` present: 1.0 where it was truthy at any counted step; for each key of
    ``sum_keys`` present: the sum of its values over the counted steps (an entry Gymnasium's ``"_key"`` mask leaves
    unset adds nothing). A key the env never reports gets no aggregate.

    Args:
        num_envs: B.
        final_keys: e.g. :data:`psrab.learn.metrics.FINAL_INFO_KEYS`.
        any_keys: e.g. :data:`psrab.learn.metrics.ANY_INFO_KEYS`.
        sum_keys: e.g. :data:`psrab.learn.metrics.SUM_INFO_KEYS`.
    """

    def __init__(
        self, num_envs: int, final_keys: Sequence[str], any_keys: Sequence[str], sum_keys: Sequence[str] = ()
    ) -> None:
        self.num_envs = int(num_envs)
        self.final_keys = tuple(final_keys)
        self.any_keys = tuple(any_keys)
        self.sum_keys = tuple(sum_keys)
        self.final: dict[str, npt.NDArray[np.float64]] = {}
        """``(B,)`` per key seen: value at the step an episode ended."""
        self.any: dict[str, npt.NDArray[np.float64]] = {}
        """``(B,)`` per key seen: 1.0 where truthy at any counted step of the episode."""
        self.sum: dict[str, npt.NDArray[np.float64]] = {}
        """``(B,)`` per key seen: sum over the counted steps of the episode so far."""

    def update(self, info: Mapping[str, Any], counted: npt.NDArray[np.bool_], ending: npt.NDArray[np.bool_]) -> None:
        """Fold in one step's ``info``.

        Args:
            info: the step's info dict of ``(B,)`` arrays.
            counted: ``(B,)`` envs whose current episode this step belongs to (False after its own end).
            ending: ``(B,)`` envs whose episode ends at this step.
        """
        for key in self.any_keys:
            column = info_column(info, key, self.num_envs)
            if column is not None:
                seen = self.any.setdefault(key, np.zeros(self.num_envs))
                np.maximum(seen, counted & (np.nan_to_num(column) != 0), out=seen)
        for key in self.final_keys:
            column = info_column(info, key, self.num_envs)
            if column is not None:
                self.final.setdefault(key, np.full(self.num_envs, np.nan))[ending] = column[ending]
        for key in self.sum_keys:
            column = info_column(info, key, self.num_envs)
            if column is not None:
                self.sum.setdefault(key, np.zeros(self.num_envs))[counted] += np.nan_to_num(column[counted])

    def take(
        self, envs: npt.ArrayLike
    ) -> tuple[
        dict[str, npt.NDArray[np.float64]], dict[str, npt.NDArray[np.float64]], dict[str, npt.NDArray[np.float64]]
    ]:
        """``(final, any, sum)`` aggregates of the episodes of ``envs`` (indices or mask), as copies."""

        def copies(table: dict[str, npt.NDArray[np.float64]]) -> dict[str, npt.NDArray[np.float64]]:
            return {key: values[envs].copy() for key, values in table.items()}

        return copies(self.final), copies(self.any), copies(self.sum)

    def clear(self, envs: npt.ArrayLike) -> None:
        """Forget the aggregates of ``envs`` (their new episodes start)."""
        for values in self.final.values():
            values[envs] = np.nan
        for table in (self.any, self.sum):
            for values in table.values():
                values[envs] = 0.0


def episode_table(
    returns: npt.ArrayLike,
    final_info: Mapping[str, npt.ArrayLike],
    any_info: Mapping[str, npt.ArrayLike],
    sum_info: Mapping[str, npt.ArrayLike],
) -> EpisodeResults:
    """Ended episodes as :data:`EpisodeResults`: their ``returns`` and the aggregates of an
    :class:`EpisodeInfoTracker` (``final``, ``any`` and ``sum``, by key), each flattened to ``(E,)``."""
    return [
        {
            "returns": np.ravel(returns),
            **{f"final_{key}": np.ravel(value) for key, value in final_info.items()},
            **{f"any_{key}": np.ravel(value) for key, value in any_info.items()},
            **{f"sum_{key}": np.ravel(value) for key, value in sum_info.items()},
        }
    ]
