"""Shared fixtures: compiled scenes and environments of every task."""

from __future__ import annotations

import dataclasses
import json
import os
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco
import numpy as np
import pytest

import psrab  # noqa: F401  (registers the environments)
from psrab.envs.registration import make_task
from psrab.envs.simulation import build_model
from psrab.learn.networks import num_mlp_params
from psrab.robot.panda import PANDA
from psrab.run.config import preset, replace, to_dict
from psrab.run.policy import Policy


@pytest.fixture(scope="session")
def reach_model() -> mujoco.MjModel:
    return build_model(make_task("reach", PANDA))


@pytest.fixture(scope="session")
def obstacle_model() -> mujoco.MjModel:
    return build_model(make_task("reach-obstacle", PANDA))


@pytest.fixture
def make_run(tmp_path):
    """A function writing a finished-looking run folder: the quick preset's config and a random policy."""

    def write(name: str, objective: str = "none", task: str = "reach", seed: int = 0) -> Path:
        config = preset("quick", "td3", task)
        config = replace(config, seed=seed, bias=dataclasses.replace(config.bias, objective=objective))
        folder = tmp_path / name
        folder.mkdir()
        (folder / "config.json").write_text(json.dumps(to_dict(config)))
        sizes = (PANDA.observation_size + make_task(task, PANDA).observation_size, 16, 16, PANDA.action_size)
        flat = np.random.default_rng(seed).normal(0.0, 0.3, num_mlp_params(sizes)).astype(np.float32)
        Policy(flat, sizes, "relu").save(folder / "policy.npz", {"task": task})
        return folder

    return write
