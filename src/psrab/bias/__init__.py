"""The redundant action bias: nullspace projector, secondary objectives and the wrappers."""

from psrab.bias.nullspace import damped_pinv, nullspace_projector
from psrab.bias.objectives import (
    OBJECTIVES,
    JointLimitAvoidance,
    ObstacleClearance,
    ReferencePose,
    RobotObjective,
    SecondaryObjective,
    make_objective,
)
from psrab.bias.wrapper import BatchedRedundantActionBias, RedundantActionBias, bias_action, bias_scale

__all__ = [
    "OBJECTIVES",
    "BatchedRedundantActionBias",
    "JointLimitAvoidance",
    "ObstacleClearance",
    "RedundantActionBias",
    "ReferencePose",
    "RobotObjective",
    "SecondaryObjective",
    "bias_action",
    "bias_scale",
    "damped_pinv",
    "make_objective",
    "nullspace_projector",
]
