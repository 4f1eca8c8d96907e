"""Whether the hand ends an episode flipped (paper Fig. 3: ES without the bias learned to reach the target box
fast and then flip the gripper to reach the target, which its high L1 shows; with the bias it reaches upright).

The number is the hand's *down angle* at the episode's last step (:func:`psrab.run.final_measures.down_angle`,
stored as ``final_down_angle`` when the run is evaluated). The Panda's upright reference pose holds the hand at
24 deg, its start pose at 14 deg; beyond :data:`FLIPPED_ANGLE` the fingertips point upwards: the hand is flipped.
"""

from __future__ import annotations

import numpy as np

FLIPPED_ANGLE = 90.0
"""Down angle (degrees) beyond which the hand counts as flipped: its fingertips point above the horizontal."""


def flip_numbers(angles: np.ndarray) -> tuple[float, float]:
    """Of one run's final down angles (episodes,) in degrees: the share flipped and the median angle (degrees)."""
    angles = np.asarray(angles, dtype=float)
    return float(np.mean(angles > FLIPPED_ANGLE)), float(np.median(angles))
