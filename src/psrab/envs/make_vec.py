"""Vector entry points: ``gymnasium.make_vec(id, num_envs=B, **kwargs)`` gives the batched env of the task.

Each registered id names one of the functions below as its ``vector_entry_point``, so Gymnasium's
default vectorisation mode builds a :class:`~psrab.envs.batched.BatchedArmEnv` (B episodes stepped
together in MuJoCo's native threads) rather than B Python copies, optionally wrapped in the batched
redundant action bias::

    envs = gymnasium.make_vec("psrab/PandaReach-v0", num_envs=64, nthread=4, bias="reference")

The env is built by :func:`psrab.envs.factory.make_arm_env`, the one env builder (that of ``psrab train``'s runs
too), with the same keyword arguments.
Autoreset is disabled (``envs.metadata["autoreset_mode"]``): every episode of a task has the same
length, so the batch ends together and is reset by the caller.
"""

from __future__ import annotations

from typing import Any

from gymnasium.vector import VectorEnv

from psrab.envs.factory import make_arm_env


def reach(num_envs: int = 1, nthread: int = 1, **kwargs: Any) -> VectorEnv:
    """Vector entry point of ``psrab/Reach-v0`` and its aliases; ``kwargs`` as :func:`make_arm_env`."""
    return make_arm_env("reach", num_envs, nthread=nthread, **kwargs)


def pick_and_lift(num_envs: int = 1, nthread: int = 1, **kwargs: Any) -> VectorEnv:
    """Vector entry point of ``psrab/PickAndLift-v0`` and its alias; ``kwargs`` as :func:`make_arm_env`."""
    return make_arm_env("pick-and-lift", num_envs, nthread=nthread, **kwargs)


def reach_obstacle(num_envs: int = 1, nthread: int = 1, **kwargs: Any) -> VectorEnv:
    """Vector entry point of ``psrab/ReachObstacle-v0`` and its aliases; ``kwargs`` as :func:`make_arm_env`."""
    return make_arm_env("reach-obstacle", num_envs, nthread=nthread, **kwargs)
