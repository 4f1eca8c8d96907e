"""Vector entry points: ``gymnasium.make_vec(id, num_envs=B, **kwargs)`` gives the batched env of the task.

Each registered id names one of the functions below as its ``vector_entry_point``, so Gymnasium's
default vectorisation mode builds a :class:`~psrab.envs.batched.BatchedArmEnv` (B episodes stepped
together in MuJoCo's native threads) rather than B Python copies, optionally wrapped in the batched
redundant action bias::

    envs = gymnasium.make_vec("psrab/PandaReach-v0", num_envs=64, nthread=4, bias="reference")

Autoreset is disabled (``envs.metadata["autoreset_mode"]``): every episode of a task has the same
length, so the batch ends together and is reset by the caller.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium.vector import VectorEnv

from psrab.bias.objectives import ReferencePose, SecondaryObjective
from psrab.bias.wrapper import BatchedRedundantActionBias
from psrab.envs.batched import BatchedArmEnv
from psrab.envs.registration import make_task
from psrab.robot import Robot, get_robot


def make_batched_env(
    task: str,
    num_envs: int = 1,
    nthread: int = 1,
    reference_pose: np.ndarray | None = None,
    bias: str | SecondaryObjective | None = None,
    bias_step_size: float = 1.0,
    bias_log_loss: bool = False,
    bias_max_speed: float = np.inf,
    robot: str | Robot = "panda",
    **task_options: Any,
) -> VectorEnv:
    """B episodes of ``task``, with the redundant action bias when ``bias`` is given.

    Args:
        task: ``reach``, ``pick-and-lift`` or ``reach-obstacle``.
        num_envs: batch size B.
        nthread: physics threads (0: the calling thread).
        reference_pose: q_ref (n,) in rad of the L1 in ``infos["l1"]``, and of the bias ``"reference"``
            (None: the robot's upright pose).
        bias: ``None`` or ``"none"`` (no bias), ``"reference"``, ``"obstacle"``, ``"joint-limits"``, or an
            objective (one built without a robot is bound to ``robot``).
        bias_step_size: alpha of the bias (rad/s per unit gradient).
        bias_log_loss: the bias descends log L instead of L (see ``psrab.bias.wrapper``).
        bias_max_speed: the largest joint speed (rad/s) of the executed bias (inf: no cap).
        robot: the arm (a name in ``psrab.robot.ROBOTS`` or a ``Robot``; the registered id passes its own).
        task_options: the task's own options, as for ``gymnasium.make`` (pick-and-lift's ``grasp``).

    Returns:
        a ``BatchedArmEnv``, inside a ``BatchedRedundantActionBias`` when biased.
    """
    robot = get_robot(robot)
    env = BatchedArmEnv(
        make_task(task, robot, **task_options), num_envs, nthread=nthread, reference_pose=reference_pose
    )
    if bias is None or bias == "none":
        return env
    try:
        objective = ReferencePose(reference_pose) if bias == "reference" else bias  # the wrapper binds it to the robot
        return BatchedRedundantActionBias(
            env, objective, step_size=bias_step_size, log_loss=bias_log_loss, max_speed=bias_max_speed
        )
    except (TypeError, ValueError):
        env.close()  # stop its physics threads before the error leaves
        raise


def reach(num_envs: int = 1, **kwargs: Any) -> VectorEnv:
    """Vector entry point of ``psrab/PandaReach-v0``; ``kwargs`` as :func:`make_batched_env`."""
    return make_batched_env("reach", num_envs, **kwargs)


def pick_and_lift(num_envs: int = 1, **kwargs: Any) -> VectorEnv:
    """Vector entry point of ``psrab/PandaPickAndLift-v0``; ``kwargs`` as :func:`make_batched_env`."""
    return make_batched_env("pick-and-lift", num_envs, **kwargs)


def reach_obstacle(num_envs: int = 1, **kwargs: Any) -> VectorEnv:
    """Vector entry point of ``psrab/PandaReachObstacle-v0``; ``kwargs`` as :func:`make_batched_env`."""
    return make_batched_env("reach-obstacle", num_envs, **kwargs)
