"""From which side the hand grasps the cube (paper Fig. 5: an inclined reference pose makes the agent grasp
from the right).

The number is the hand's *approach tilt* at the first grasped step of an episode
(:func:`psrab.run.final_measures.approach_tilt`, stored as ``grasp_tilt`` when the run is evaluated): 0 is a
vertical grasp from above; > 0: the hand reaches the cube from the robot's right (-y) side; < 0: from its left.
"""

from __future__ import annotations

import numpy as np

SIDE_TILT = 10.0
"""Tilt (degrees) beyond which a grasp counts as one from a side."""


def tilt_numbers(tilts: np.ndarray) -> dict[str, float]:
    """Of approach tilts (episodes,) in degrees (NaN: no grasp): the episodes, how many grasped, the median tilt
    and the shares of the grasps from the left (< -SIDE_TILT) and from the right (> SIDE_TILT)."""
    tilts = np.asarray(tilts, dtype=float)
    grasped = tilts[np.isfinite(tilts)]
    return {
        "episodes": int(tilts.size),
        "grasped": int(grasped.size),
        "median": float(np.median(grasped)) if grasped.size else float("nan"),
        "left_share": float(np.mean(grasped < -SIDE_TILT)) if grasped.size else float("nan"),
        "right_share": float(np.mean(grasped > SIDE_TILT)) if grasped.size else float("nan"),
    }
