"""The Franka Emika Panda: our MJCF with its names, limits and poses (Franka convention).

All figures are the published ones collected, with their sources, in ``docs/robots/panda.md`` (Franka's FCI
documentation, franka_ros, Gaz et al. 2019, RLBench, the PSRAB authors' code). Angles in rad, velocities in rad/s,
torques in N m, lengths in m. ``panda.xml`` includes the table (``table.xml``) and has the sensors, so
``PANDA.load_spec()`` adds only the stage (``psrab.robot.stage``).
"""

from __future__ import annotations

from pathlib import Path

from psrab.robot.description import Gripper, Robot

PANDA = Robot.from_mjcf(
    Path(__file__).with_name("panda.xml"),
    arm_joints=tuple(f"joint{i}" for i in range(1, 8)),
    tip_site="tip",
    name="panda",
    id_name="Panda",
    q_min=[-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973],
    q_max=[2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973],
    qd_max=[2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61],
    tau_max=[87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0],
    # RLBench's start pose in Franka convention, hand open.
    start_pose=[0.0, 0.1745, 0.0, -0.8029, 0.0, 1.2217, 0.7854],
    # The PSRAB authors' upright reference pose for L1.
    upright_pose=[0.0, -0.82, 0.0, -2.15, 0.0, 1.75, 0.75],
    base_body="link0",
    # link0 and link1 never reach the table; the fingers' only colliding geoms are the pads.
    arm_contact_bodies=[*(f"link{i}" for i in range(2, 8)), "hand"],
    link_geoms=[*(f"link{i}_c" for i in range(6)), "link5b_c", "link6_c", "link7_c", "link7b_c", "hand_c"],
    gripper=Gripper(
        finger_joints=("finger_joint1", "finger_joint2"),
        finger_actuators=("finger1", "finger2"),
        open_width=0.04,
        speed=0.2,  # as RLBench's simulated hand
        pad_geoms=("left_pad", "right_pad"),
        hand_body="hand",
    ),
    action_scale=1.0,  # the policy commands +-1 rad/s (PSRAB authors)
)
"""The Panda on the table, hand open at the start; its actions are 7 joint velocities and the gripper."""
