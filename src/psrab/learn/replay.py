"""Ring-buffer experience replay for off-policy learners (TD3).

"Policy search with redundant action bias" (CoRL 2021, sec. 3) trains TD3 from a replay buffer of
1e6 transitions. The buffer stores whatever action the learner passes: the UNBIASED policy action
``a``, never the executed ``a_hat = a + b`` (the bias is part of the environment from the learner's
point of view). Only ``terminated`` is stored: time-limit truncation is not a terminal state and
must not cut the bootstrap. Each transition also stores its ``horizon``, the env steps from s to s' (1, or up to n
with n-step returns, :mod:`psrab.learn.n_step`).

The buffer is plain numpy; :meth:`ReplayBuffer.state_dict` gives numpy arrays and ints only, ready for
``np.savez`` (no pickle).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import numpy.typing as npt


class Batch(NamedTuple):
    """A batch of transitions; leading axes ``(...)``: ``(batch_size,)`` or ``(num_batches, batch_size)``."""

    obs: npt.NDArray[np.float32]
    """Observations s, shape ``(..., obs_dim)``."""
    action: npt.NDArray[np.float32]
    """Unbiased actions a in [-1, 1], shape ``(..., act_dim)``."""
    reward: npt.NDArray[np.float32]
    """Rewards r, shape ``(...)``."""
    next_obs: npt.NDArray[np.float32]
    """Next observations s', shape ``(..., obs_dim)``."""
    terminated: npt.NDArray[np.float32]
    """1.0 where s' is terminal (never for truncation), else 0.0, shape ``(...)``."""
    horizon: npt.NDArray[np.float32]
    """Env steps from s to s' (1 for a one-step transition; r is then their discounted sum), shape ``(...)``."""


_FIELDS = Batch._fields


class ReplayBuffer:
    """Fixed-capacity FIFO buffer of transitions; the oldest are overwritten when full.

    Args:
        capacity: maximum number of transitions held.
        obs_dim: observation size.
        act_dim: action size.
        protected: the first ``protected`` transitions ever added are never overwritten (e.g. demonstrations a
            learner keeps sampling on their own, see :meth:`sample`); the ring then cycles over the other slots.
    """

    def __init__(self, capacity: int, obs_dim: int, act_dim: int, protected: int = 0) -> None:
        for name, value in (("capacity", capacity), ("obs_dim", obs_dim), ("act_dim", act_dim)):
            if int(value) != value or value < 1:
                raise ValueError(f"{name} must be an integer >= 1, got {value!r}")
        if int(protected) != protected or not 0 <= protected < capacity:
            raise ValueError(f"protected must be an integer in [0, capacity = {capacity}), got {protected!r}")
        self.protected = int(protected)
        self.capacity = int(capacity)
        self.obs_dim = int(obs_dim)
        self.act_dim = int(act_dim)
        self._data = Batch(
            obs=np.zeros((self.capacity, self.obs_dim), np.float32),
            action=np.zeros((self.capacity, self.act_dim), np.float32),
            reward=np.zeros((self.capacity,), np.float32),
            next_obs=np.zeros((self.capacity, self.obs_dim), np.float32),
            terminated=np.zeros((self.capacity,), np.float32),
            horizon=np.ones((self.capacity,), np.float32),
        )
        self._position = 0  # next slot to write
        self._size = 0

    @property
    def size(self) -> int:
        """Number of transitions currently held (<= capacity)."""
        return self._size

    def __len__(self) -> int:
        return self._size

    def _field_shapes(self, batch: int) -> dict[str, tuple[int, ...]]:
        return {
            "obs": (batch, self.obs_dim),
            "action": (batch, self.act_dim),
            "reward": (batch,),
            "next_obs": (batch, self.obs_dim),
            "terminated": (batch,),
            "horizon": (batch,),
        }

    def add_batch(
        self,
        obs: npt.ArrayLike,
        action: npt.ArrayLike,
        reward: npt.ArrayLike,
        next_obs: npt.ArrayLike,
        terminated: npt.ArrayLike,
        horizon: npt.ArrayLike | None = None,
    ) -> None:
        """Append B transitions at once (one per env worker).

        Args:
            obs: ``(B, obs_dim)``.
            action: ``(B, act_dim)``, the unbiased action the learner chose.
            reward: ``(B,)``.
            next_obs: ``(B, obs_dim)``, the observation after the step (the real final observation at an
                episode end, not the one after a reset).
            terminated: ``(B,)`` bool or 0/1; truncation must be passed as False.
            horizon: ``(B,)`` env steps from obs to next_obs, each >= 1 (reward then sums their discounted rewards);
                None: 1 for all (one-step transitions).

        Raises:
            ValueError: on a wrong shape or a non-finite value; the buffer is then unchanged.
        """
        values = {
            "obs": np.asarray(obs, np.float32),
            "action": np.asarray(action, np.float32),
            "reward": np.asarray(reward, np.float32),
            "next_obs": np.asarray(next_obs, np.float32),
            "terminated": np.asarray(terminated, np.float32),
        }
        if values["reward"].ndim != 1:
            raise ValueError(f"reward must have shape (B,), got {values['reward'].shape}")
        batch = values["reward"].shape[0]
        values["horizon"] = np.ones(batch, np.float32) if horizon is None else np.asarray(horizon, np.float32)
        for name, shape in self._field_shapes(batch).items():
            if values[name].shape != shape:
                raise ValueError(f"{name} must have shape {shape}, got {values[name].shape}")
            if not np.all(np.isfinite(values[name])):
                raise ValueError(f"{name} contains non-finite values")
        if not np.all(values["horizon"] >= 1):
            raise ValueError(f"horizon must be >= 1 env step, got {values['horizon'][values['horizon'] < 1]}")
        writable = self.capacity - self.protected
        if batch > writable:  # only the newest ones survive
            values = {name: v[-writable:] for name, v in values.items()}
            batch = writable
        idx = self._slots(self._position + np.arange(batch + 1))
        for name in _FIELDS:
            getattr(self._data, name)[idx[:-1]] = values[name]
        self._position = int(idx[-1])
        self._size = min(self._size + batch, self.capacity)

    def _slots(self, raw: npt.NDArray[np.int64]) -> npt.NDArray[np.int64]:
        """Slots of write positions counted on from the current one: past the end, the ring restarts after the
        protected head."""
        ring = self.capacity - self.protected
        return np.where(raw < self.capacity, raw, self.protected + (raw - self.protected) % ring)

    def sample(
        self, rng: np.random.Generator, batch_size: int, num_batches: int | None = None, protected_only: bool = False
    ) -> Batch:
        """Sample transitions uniformly with replacement.

        Args:
            rng: numpy generator (e.g. ``np.random.default_rng([seed, step])`` for resumable determinism).
            batch_size: transitions per batch.
            num_batches: if given, return ``num_batches`` independent batches stacked on a leading axis
                (for several jitted updates in one call).
            protected_only: sample only the protected head (the demonstrations); it must be full.

        Returns:
            A :class:`Batch` with leading shape ``(batch_size,)`` or ``(num_batches, batch_size)``.
        """
        if self._size == 0:
            raise ValueError("cannot sample from an empty replay buffer")
        if protected_only and not 0 < self.protected <= self._size:
            raise ValueError(f"the protected head holds {min(self._size, self.protected)} of {self.protected} slots")
        shape = (batch_size,) if num_batches is None else (num_batches, batch_size)
        idx = rng.integers(0, self.protected if protected_only else self._size, size=shape)
        return Batch(*(getattr(self._data, name)[idx] for name in _FIELDS))

    def state_dict(self) -> dict[str, np.ndarray | int]:
        """Contents as plain numpy arrays and ints (only the filled part), for ``np.savez``."""
        state: dict[str, np.ndarray | int] = {name: getattr(self._data, name)[: self._size].copy() for name in _FIELDS}
        state.update(capacity=self.capacity, position=self._position, size=self._size, protected=self.protected)
        return state

    def load_state_dict(self, state: dict[str, npt.ArrayLike]) -> None:
        """Restore from :meth:`state_dict` output (or the arrays of an ``np.load``-ed ``.npz``).

        A state without ``horizon`` (saved before n-step returns existed) holds one-step transitions: horizon 1.

        Raises:
            ValueError: if capacity or array shapes do not match this buffer.
        """
        capacity, position, size = (int(np.asarray(state[k])) for k in ("capacity", "position", "size"))
        protected = int(np.asarray(state.get("protected", 0)))
        if (capacity, protected) != (self.capacity, self.protected):
            raise ValueError(
                f"state capacity {capacity} (protected {protected}) does not match buffer capacity {self.capacity} "
                f"(protected {self.protected})"
            )
        if not (0 <= size <= capacity and 0 <= position < capacity):
            raise ValueError(f"inconsistent state: size={size}, position={position}, capacity={capacity}")
        one_step = {"horizon": np.ones(size)} if "horizon" not in state else {}  # saved before n-step returns
        arrays = {name: np.asarray({**state, **one_step}[name], np.float32) for name in _FIELDS}
        for name, shape in self._field_shapes(size).items():
            if arrays[name].shape != shape:
                raise ValueError(f"state[{name!r}] must have shape {shape}, got {arrays[name].shape}")
        for name in _FIELDS:
            getattr(self._data, name)[:size] = arrays[name]
        self._position = position
        self._size = size
