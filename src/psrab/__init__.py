"""psrab: policy search with redundant action bias for a 7-DoF Franka Panda in MuJoCo.

Importing the package registers ``psrab/PandaReach-v0``, ``psrab/PandaPickAndLift-v0`` and
``psrab/PandaReachObstacle-v0`` with Gymnasium.
"""

from psrab import envs  # noqa: F401  (registers the environments)

__version__ = "0.1.0"
