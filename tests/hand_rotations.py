"""Hand rotations for the tests of the hand's orientation measures (grasp tilt, down angle)."""

from __future__ import annotations

import numpy as np

HAND_DOWN = np.diag([1.0, -1.0, -1.0])
"""The hand pointing straight down: its approach axis (z) along -z of the world."""


def rotation_about_x(degrees: float) -> np.ndarray:
    """The world-frame rotation (3, 3) by ``degrees`` about the world x axis."""
    angle = np.radians(degrees)
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])
