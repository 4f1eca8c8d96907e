"""The Panda environments: ``psrab/PandaReach-v0``, ``psrab/PandaPickAndLift-v0``, ``psrab/PandaReachObstacle-v0``."""

from psrab.envs.batched import BatchedPandaEnv
from psrab.envs.panda_env import PandaEnv
from psrab.envs.registration import ENV_IDS, TASKS, make_task, register_envs

register_envs()

__all__ = ["ENV_IDS", "TASKS", "BatchedPandaEnv", "PandaEnv", "make_task", "register_envs"]
