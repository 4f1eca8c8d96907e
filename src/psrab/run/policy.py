"""A trained policy as a flat parameter vector plus its layout: saved, loaded and applied; the policies a run keeps."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import jax.numpy as jnp
import numpy as np

from psrab.learn.networks import Activation, actor_apply, unflatten_mlp
from psrab.run.checkpoint import load_checkpoint, save_checkpoint

PolicyChoice = Literal["last", "best"]
POLICY_FILES: dict[PolicyChoice, str] = {"last": "policy.npz", "best": "policy_best.npz"}
"""The policies a run folder keeps: the last one (written when training ends) and the best validated one so far
(written at each validation that beats it, :mod:`psrab.run.best_policy`)."""


@dataclass(frozen=True)
class Policy:
    """A deterministic tanh-output MLP policy.

    Attributes:
        flat: parameters, shape (n_params,), float32 (layout of ``psrab.learn.networks.flatten_mlp``).
        layer_sizes: (obs_dim, *hidden, act_dim).
        activation: hidden activation, "relu" (TD3) or "tanh" (ES).
    """

    flat: np.ndarray
    layer_sizes: tuple[int, ...]
    activation: Activation

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        """Actions (..., act_dim) in [-1, 1] for observations (..., obs_dim)."""
        params = unflatten_mlp(jnp.asarray(self.flat), self.layer_sizes)
        return np.asarray(actor_apply(params, jnp.asarray(obs, jnp.float32), self.activation))

    def save(self, path: str | Path, header: dict[str, Any]) -> None:
        """Write ``policy.npz`` (no pickle) with ``header`` (task, bias, ...) beside the layout."""
        layout = {"layer_sizes": list(self.layer_sizes), "activation": self.activation}
        save_checkpoint(path, {"flat": np.asarray(self.flat)}, {**header, **layout})

    @classmethod
    def load(cls, path: str | Path) -> tuple[Policy, dict[str, Any]]:
        """Read a ``policy.npz``; returns the policy and its header."""
        arrays, header = load_checkpoint(path)
        policy = cls(np.asarray(arrays["flat"], np.float32), tuple(header["layer_sizes"]), header["activation"])
        return policy, header
