"""Shared fixtures: compiled scenes and environments of every task."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco
import numpy as np
import pytest

import psrab  # noqa: F401  (registers the environments)
from psrab.envs.registration import make_task
from psrab.envs.simulation import build_model


@pytest.fixture(scope="session")
def reach_model() -> mujoco.MjModel:
    return build_model(make_task("reach"))


@pytest.fixture(scope="session")
def obstacle_model() -> mujoco.MjModel:
    return build_model(make_task("reach-obstacle"))


def central_difference(f, x: np.ndarray, h: float = 1e-6) -> np.ndarray:
    """d f / d x by central differences: f maps (n,) to (m,) or (); returns (m, n) or (n,)."""
    columns = []
    for i in range(len(x)):
        step = np.zeros_like(x)
        step[i] = h
        columns.append((np.asarray(f(x + step)) - np.asarray(f(x - step))) / (2 * h))
    return np.stack(columns, axis=-1)
