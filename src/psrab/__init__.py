"""psrab: policy search with redundant action bias for a redundant arm in MuJoCo (a 7-DoF Franka Panda, a
KUKA LBR iiwa 14, or your own: ``psrab.robot.Robot.from_mjcf``).

Importing the package registers every task with Gymnasium under a robot-neutral id that takes ``robot=`` (a name
or a ``psrab.robot.Robot``; default the Panda): ``psrab/Reach-v0``, ``psrab/PickAndLift-v0`` and
``psrab/ReachObstacle-v0``, e.g. ``gymnasium.make("psrab/Reach-v0", robot="iiwa14")``. The shipped robots' aliases
stay registered: ``psrab/PandaReach-v0``, ``psrab/PandaPickAndLift-v0``, ``psrab/PandaReachObstacle-v0``,
``psrab/IiwaReach-v0`` and ``psrab/IiwaReachObstacle-v0``.
"""

from psrab.offscreen import choose_offscreen_backend

choose_offscreen_backend()  # before the first import of mujoco, which reads MUJOCO_GL once

from psrab import envs  # noqa: E402, F401  (registers the environments)
from psrab.integrations import wrap  # noqa: E402

__version__ = "0.1.0"
__all__ = ["wrap"]
