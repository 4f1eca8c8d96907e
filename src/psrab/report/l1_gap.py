"""The L1 optimality gap of a run's final episodes (issue 23): how far the bias left L1 above the least L1 that the
final tip positions allow.

Per run: ``mean L1(q_final) / mean L1(q_min)`` over its final episodes, where q_min is the nullspace minimum of the
env's L1 (the run's reference pose, W = I: the L1 every report shows) from the stored final joint positions
(``final_qpos``), the tip held (:func:`psrab.report.nullspace_minimum.nullspace_minimum`). 1: the bias reached the
nullspace minimum; 2: L1 ends at twice what the tip positions allow.
"""

from __future__ import annotations

import numpy as np

from psrab.bias import ReferencePose
from psrab.report.nullspace_minimum import nullspace_minimum
from psrab.run.config import TrainConfig


def run_gap(config: TrainConfig, final_qpos: np.ndarray) -> dict[str, float]:
    """Of one run's final joint positions (episodes, n) in rad: the mean final L1 and the mean nullspace-minimum L1
    (rad^2), their ratio, the share of episodes whose descent converged and the largest tip drift (m). The descent
    starts from q clipped to the joint limits (the simulator's are soft: a final q may pass one by a few mrad)."""
    robot = config.robot_description
    l1 = ReferencePose(config.reference_pose, robot=robot)
    result = nullspace_minimum(robot, l1, np.clip(final_qpos, robot.q_min, robot.q_max))
    final, least = float(l1(final_qpos)[0].mean()), float(result.loss.mean())
    return {
        "final_l1": final,
        "nullspace_min_l1": least,
        "ratio": final / least if least > 0 else float("nan"),
        "converged_share": float(result.converged.mean()),
        "largest_tip_drift_m": float(result.tip_drift.max()),
    }
