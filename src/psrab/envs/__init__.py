"""The environments: every task under a robot-neutral id that takes ``robot=`` (``psrab/Reach-v0``,
``psrab/PickAndLift-v0``, ``psrab/ReachObstacle-v0``), and the shipped robots' aliases (``psrab/PandaReach-v0``,
``psrab/IiwaReach-v0``, ...)."""

from psrab.envs.arm_env import ArmEnv
from psrab.envs.batched import BatchedArmEnv
from psrab.envs.registration import ENV_IDS, ROBOT_ENV_IDS, TASKS, env_id, make_task, register_envs

register_envs()

__all__ = ["ENV_IDS", "ROBOT_ENV_IDS", "TASKS", "ArmEnv", "BatchedArmEnv", "env_id", "make_task", "register_envs"]
