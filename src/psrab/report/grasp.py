"""From which side the hand grasps the cube (paper Fig. 5: an inclined reference pose makes the agent grasp
from the right).

The number is the hand's *approach tilt* at the first grasped step of an episode: the angle (degrees) of the
hand's approach axis (its z axis, from the wrist towards the fingertips) from straight down, measured about
the world x axis (the robot looks along +x). 0 is a vertical grasp from above; a positive tilt means the
approach axis points towards +y, so the hand reaches the cube from the robot's right (-y) side; negative:
from its left.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from psrab.run.config import TrainConfig
from psrab.run.evaluate import greedy_episodes
from psrab.run.policy import Policy
from psrab.run.validation import VALIDATION_SEED


def approach_tilt(rotation: np.ndarray) -> np.ndarray:
    """Approach tilts (degrees, (...)) of hand rotations (..., 3, 3) (columns: the hand's axes in the world)."""
    approach = np.asarray(rotation)[..., :, 2]
    return np.degrees(np.arctan2(approach[..., 1], -approach[..., 2]))


def note_first_grasp_tilts(sim: Any, grasped: np.ndarray, tilts: np.ndarray) -> None:
    """Fill ``tilts[i]`` (degrees; NaN while env i has not grasped) with env i's approach tilt where it grasps for
    the first time at this step (``grasped``: (B,) bool, ``info["grasped"]``) of a pick-and-lift ``ArmSimulation``."""
    for i in np.flatnonzero(np.asarray(grasped) & np.isnan(tilts)):
        tilts[i] = approach_tilt(sim.tip_rotation(i))


def grasp_tilts(config: TrainConfig, policy: Policy, episodes: int, first_seed: int = VALIDATION_SEED) -> np.ndarray:
    """The approach tilt at the first grasped step of each of ``episodes`` greedy pick-and-lift episodes.

    Returns:
        (episodes,) degrees, NaN for an episode without a grasp. Episode i uses task seed ``first_seed + i``
        (default: the validation seeds, the same layouts for every run).
    """
    if config.task != "pick-and-lift":
        raise ValueError(f"grasp tilts need the pick-and-lift task, not {config.task!r}")
    tilts = np.full(episodes, np.nan)
    greedy_episodes(
        config, policy, episodes, lambda sim, info, _: note_first_grasp_tilts(sim, info["grasped"], tilts), first_seed
    )
    return tilts
