"""The environment of a run: the batched task env, the redundant action bias and the reward-shaping baseline."""

from __future__ import annotations

from typing import Any

import mujoco
import numpy as np
from gymnasium.vector import VectorEnv

from psrab.bias import BatchedRedundantActionBias, ReferencePose, SecondaryObjective, make_objective
from psrab.envs import BatchedArmEnv, make_task
from psrab.envs.reward_shaping import L1RewardPenalty
from psrab.run.config import TrainConfig


def run_objective(config: TrainConfig, model: mujoco.MjModel) -> SecondaryObjective:
    """The secondary objective of a biased run (``config.bias.objective`` != "none") for the scene ``model``."""
    if config.bias.objective == "reference":
        weights = np.array(config.bias.weights or 1.0)  # empty: 1 for every joint
        return ReferencePose(config.reference_pose, weights, robot=config.robot_description)
    return make_objective(config.bias.objective, model, config.robot_description)


def bias_options(config: TrainConfig) -> dict[str, Any]:
    """The bias wrapper's keyword arguments of a run: its step size, whether it descends log L, its speed cap."""
    bias = config.bias
    max_speed = np.inf if bias.max_speed is None else bias.max_speed
    return {"step_size": bias.step_size, "log_loss": bias.log_loss, "max_speed": max_speed}


def task_options(config: TrainConfig) -> dict[str, Any]:
    """The task's own options of a run (pick-and-lift's ``grasp``), as keyword arguments."""
    return {"grasp": config.grasp} if config.task == "pick-and-lift" else {}


def make_env(config: TrainConfig, num_envs: int, shaped: bool = True) -> VectorEnv:
    """The batched environment of a run: the task, the bias (if any) and, if ``shaped``, the L1 penalty (if any).

    Training uses the shaped env; validation and final evaluations use ``shaped=False``, so that every run's
    returns are the task reward, comparable between shaped and unshaped runs.
    """
    env = BatchedArmEnv(
        make_task(config.task, config.robot, **task_options(config)),
        num_envs,
        nthread=config.nthread,
        reference_pose=config.reference_pose,
    )
    if config.bias.objective != "none":
        env = BatchedRedundantActionBias(env, run_objective(config, env.sim.model), **bias_options(config))
    if shaped and config.l1_penalty > 0:
        env = L1RewardPenalty(env, config.l1_penalty)
    return env
