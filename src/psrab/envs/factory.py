"""The one env builder: a task on a robot, single or batched, with the redundant action bias and the reward-shaping
baseline when asked for.

Training, validation, evaluation, videos, Ray workers (through ``psrab.run.environment.make_env``, which reads a
run's config) and ``gymnasium.make_vec`` (the vector entry points) all build their envs here, so an env of a run is
the same wherever it is made. This module imports only the envs, the bias and the robots: nothing of ``run`` or
``scale`` (the leaf env factory of the layout in docs/guide.md).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import mujoco
import numpy as np
from gymnasium.vector import VectorEnv

from psrab.bias.objectives import ReferencePose, SecondaryObjective, make_objective
from psrab.bias.wrapper import BatchedRedundantActionBias, RedundantActionBias
from psrab.envs.batched import BatchedArmEnv
from psrab.envs.registration import ENV_IDS, make_task
from psrab.envs.reward_shaping import L1RewardPenalty
from psrab.robot import Robot, get_robot


def bias_objective(
    bias: str | SecondaryObjective,
    model: mujoco.MjModel,
    robot: Robot,
    reference_pose: np.ndarray | None = None,
    weights: float | np.ndarray = 1.0,
) -> SecondaryObjective:
    """The objective ``bias`` names (``reference``, ``obstacle``, ``joint-limits``) for the scene ``model`` holding
    ``robot``, or ``bias`` itself when it is an objective. ``reference`` is L1 to ``reference_pose`` (rad, (n,);
    None: the robot's upright pose) with the diagonal ``weights`` of W (a scalar or (n,))."""
    if not isinstance(bias, str):
        return bias
    if bias == "reference":
        return ReferencePose(reference_pose, weights, robot=robot)
    return make_objective(bias, model, robot)


def make_arm_env(
    task: str,
    num_envs: int | None = None,
    *,
    robot: str | Robot = "panda",
    nthread: int = 0,
    reference_pose: np.ndarray | None = None,
    bias: str | SecondaryObjective | None = None,
    bias_weights: float | np.ndarray = 1.0,
    bias_step_size: float = 1.0,
    bias_log_loss: bool = False,
    bias_max_speed: float = np.inf,
    bias_task_space: str = "position",
    l1_penalty: float = 0.0,
    **options: Any,
) -> gym.Env | VectorEnv:
    """``task`` on ``robot``: one env (``num_envs`` None) or B = ``num_envs`` episodes stepped together.

    Args:
        task: ``reach``, ``pick-and-lift`` or ``reach-obstacle``.
        num_envs: None for a single ``gymnasium.make`` env (``ArmEnv`` inside Gymnasium's wrappers), else the batch
            size B of a ``BatchedArmEnv``.
        robot: the arm, a name in ``psrab.robot.ROBOTS`` or a ``Robot``.
        nthread: physics threads of a batched env (0: the calling thread).
        reference_pose: q_ref (n,) in rad of the L1 every step reports, and of the bias ``"reference"`` (None: the
            robot's upright pose).
        bias: None or ``"none"`` (no bias), an objective's name (see :func:`bias_objective`) or an objective.
        bias_weights: diagonal of W of the bias ``"reference"`` (a scalar or (n,)).
        bias_step_size: alpha of the bias (rad/s per unit gradient).
        bias_log_loss: the bias descends log L instead of L (see ``psrab.bias.wrapper``).
        bias_max_speed: the largest joint speed (rad/s) of the executed bias (inf: no cap).
        bias_task_space: the hand's velocities the bias leaves unchanged: ``position`` (the paper's), ``position-yaw``
            or ``pose`` (see ``psrab.bias.task_space``).
        l1_penalty: the reward-shaping baseline's weight of L1 in the reward (batched envs only; 0: none).
        options: the task's own options (pick-and-lift's ``grasp``) and, for a single env, ``ArmEnv``'s
            (``render_mode``, ``width``, ``height``, ``camera``).

    Returns:
        the env, inside the bias wrapper when biased (``RedundantActionBias`` or ``BatchedRedundantActionBias``)
        and, batched, inside ``L1RewardPenalty`` when ``l1_penalty`` > 0.
    """
    robot = get_robot(robot)
    if num_envs is None:
        if l1_penalty:
            raise ValueError(f"the L1 reward penalty wraps batched envs only; got l1_penalty={l1_penalty} for one env")
        env: Any = gym.make(ENV_IDS[task], robot=robot, reference_pose=reference_pose, **options)
    else:
        env = BatchedArmEnv(make_task(task, robot, **options), num_envs, nthread=nthread, reference_pose=reference_pose)
    try:
        if bias is not None and bias != "none":
            objective = bias_objective(bias, env.unwrapped.sim.model, robot, reference_pose, bias_weights)
            wrapper = RedundantActionBias if num_envs is None else BatchedRedundantActionBias
            env = wrapper(
                env,
                objective,
                step_size=bias_step_size,
                log_loss=bias_log_loss,
                max_speed=bias_max_speed,
                task_space=bias_task_space,
            )
        if l1_penalty > 0:
            env = L1RewardPenalty(env, l1_penalty)
    except (TypeError, ValueError):
        env.close()  # stop its physics threads before the error leaves
        raise
    return env
