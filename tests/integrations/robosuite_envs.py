"""robosuite envs as the integration tests build them (import only where robosuite is installed)."""

from __future__ import annotations

import robosuite as suite

import psrab
from psrab.integrations.robosuite import joint_velocity_config


def robosuite_env(robots: str | list[str], task: str = "Lift"):
    """``task`` with ``robots`` under JOINT_VELOCITY at 20 Hz, no initialization noise, no cameras, inside
    robosuite's ``GymWrapper`` (``psrab.integrations.robosuite.gym_env``)."""
    env = suite.make(
        task,
        robots=robots,
        controller_configs=joint_velocity_config(robots if isinstance(robots, str) else robots[0]),
        has_renderer=False,
        has_offscreen_renderer=False,
        use_camera_obs=False,
        initialization_noise=None,
        control_freq=20,
    )
    return psrab.integrations.robosuite.gym_env(env)
