"""The environments: every task on every robot that can do it (``psrab/PandaReach-v0``, ``psrab/IiwaReach-v0``, ...)."""

from psrab.envs.arm_env import ArmEnv
from psrab.envs.batched import BatchedArmEnv
from psrab.envs.registration import ENV_IDS, ROBOT_ENV_IDS, TASKS, env_id, make_task, register_envs

register_envs()

__all__ = ["ENV_IDS", "ROBOT_ENV_IDS", "TASKS", "ArmEnv", "BatchedArmEnv", "env_id", "make_task", "register_envs"]
