"""Shared fixtures: compiled scenes and environments of every task."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco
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
