"""The KUKA LBR iiwa 14 R820: our MJCF with its names, limits and poses, reach only (no gripper).

Every figure and where it comes from is in ``docs/robots/iiwa14.md`` (KUKA's specification of the LBR
iiwa 7 R800 / 14 R820 for limits; the poses are ours). Angles in rad, velocities in rad/s, torques in N m.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from psrab.robot.description import Robot

IIWA14 = Robot.from_mjcf(
    Path(__file__).with_name("iiwa14.xml"),
    arm_joints=tuple(f"joint{i}" for i in range(1, 8)),
    tip_site="tip",
    name="iiwa14",
    id_name="Iiwa",
    # Position limits: the MJCF's joint ranges, +-170, 120, 170, 120, 170, 120, 175 deg (KUKA).
    qd_max=np.deg2rad([85.0, 85.0, 100.0, 75.0, 130.0, 135.0, 135.0]),
    tau_max=[320.0, 320.0, 176.0, 176.0, 110.0, 40.0, 40.0],
    # Tip 0.5 m in front of the base and 0.5 m above the table, the pointer straight down (ours).
    start_pose=[0.0, 0.25, 0.0, -1.43, 0.0, 1.47, 0.0],
    # Shoulder tilted back, elbow high and folded (ours, in the spirit of the Panda's upright pose).
    upright_pose=[0.0, -0.3, 0.0, -1.8, 0.0, 1.2, 0.0],
)
"""The iiwa 14 on the table with a 0.1 m pointer tool; its actions are 7 joint velocities."""
