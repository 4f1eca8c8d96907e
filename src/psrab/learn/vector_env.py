"""Helpers for the batched lockstep environments the learners drive (no MuJoCo here).

Both learners of "Policy search with redundant action bias" (CoRL 2021) step B environments at once:
TD3 with B collection workers feeding one replay buffer, OpenAI-ES (Salimans et al. 2017) with B
offspring episodes at a time. The env is a ``gymnasium.vector.VectorEnv`` with autoreset DISABLED
(``gymnasium.vector.AutoresetMode.DISABLED``): ``reset(seed=[B ints])`` -> ``(obs (B, obs_dim), info)``;
``step(actions (B, act_dim))`` -> ``(obs, reward (B,), terminated (B,), truncated (B,), info)``, with
``info`` a dict of ``(B,)`` arrays (Gymnasium adds boolean ``"_key"`` masks saying which entries are set).
Sub-environments that ended are reset with ``options={"reset_mask": mask}`` (Gymnasium >= 1.1).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import numpy.typing as npt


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


def reset_ended(env: Any, ended: npt.NDArray[np.bool_], seeds: Sequence[int]) -> npt.NDArray[np.float32]:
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
