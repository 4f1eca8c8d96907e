"""Whether the hand ends an episode flipped (paper Fig. 3: ES without the bias learned to reach the target box
fast and then flip the gripper to reach the target, which its high L1 shows; with the bias it reaches upright).

The number is the hand's *down angle* at the episode's last step: the angle (degrees) between the hand's approach
axis (its z axis, from the wrist towards the fingertips) and straight down. The Panda's upright reference pose holds
the hand at 24 deg, its start pose at 14 deg; beyond :data:`FLIPPED_ANGLE` the fingertips point upwards: the hand is
flipped.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from psrab.run.config import TrainConfig
from psrab.run.evaluate import greedy_episodes
from psrab.run.policy import Policy
from psrab.run.validation import VALIDATION_SEED

FLIPPED_ANGLE = 90.0
"""Down angle (degrees) beyond which the hand counts as flipped: its fingertips point above the horizontal."""


def down_angle(rotation: np.ndarray) -> np.ndarray:
    """Down angles (degrees, (...)) of hand rotations (..., 3, 3) (columns: the hand's axes in the world)."""
    approach_z = np.asarray(rotation)[..., 2, 2]
    return np.degrees(np.arccos(np.clip(-approach_z, -1.0, 1.0)))


def final_down_angles(
    config: TrainConfig, policy: Policy, episodes: int, first_seed: int = VALIDATION_SEED
) -> np.ndarray:
    """The hand's down angle at the last step of each of ``episodes`` greedy episodes: (episodes,) degrees."""
    angles = np.full(episodes, np.nan)

    def note_ended(sim: Any, info: dict[str, Any], ended: np.ndarray) -> None:
        for i in np.flatnonzero(ended):
            angles[i] = down_angle(sim.tip_rotation(i))

    greedy_episodes(config, policy, episodes, note_ended, first_seed)
    return angles
