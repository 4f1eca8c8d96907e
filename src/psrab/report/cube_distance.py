"""Where on the table pick-and-lift succeeds: final success and table contact by the cube's distance from the base.

The upright reference pose holds the tip 0.34 m in front of the base, well above the table. Grasping a cube
less than about 0.5 m from the base folds the arm more than 1 rad away from that pose (about 1.5 rad for a cube
0.4 m away), where the paper's bias (alpha = 1: ``|qd_0| ~ |q - q_ref|`` rad/s) is as fast as the whole
+-1 rad/s action range, so the policy cannot hold the pose against it. Binning the final episodes by that
distance (stored as ``cube_distance`` when the run is evaluated, :mod:`psrab.run.final_measures`) shows whether a
condition's failures (and its table contacts) are such layouts.
"""

from __future__ import annotations

import itertools

import numpy as np

DISTANCE_EDGES = (0.0, 0.35, 0.5, 0.65, np.inf)
"""Bin edges (m) of the cube's horizontal distance from the robot base."""


def means_by_distance(
    distances: np.ndarray, values: np.ndarray, edges: tuple[float, ...] = DISTANCE_EDGES
) -> list[tuple[int, float]]:
    """(episodes, mean value) per distance bin ``[edges[k], edges[k + 1])``, from distances (n,) in m and
    per-episode values (n,) such as success or table contact (0 or 1); a bin without episodes has mean NaN."""
    distances, values = np.asarray(distances), np.asarray(values, dtype=float)
    if distances.shape != values.shape:
        raise ValueError(f"distances {distances.shape} and values {values.shape} must have one shape")
    bins = []
    for low, high in itertools.pairwise(edges):
        inside = (distances >= low) & (distances < high)
        bins.append((int(inside.sum()), float(values[inside].mean()) if inside.any() else float("nan")))
    return bins


def bin_labels(edges: tuple[float, ...] = DISTANCE_EDGES) -> list[str]:
    """Column labels of the bins, e.g. ``0.35-0.5 m`` and ``>= 0.65 m``."""
    return [f">= {low:g} m" if np.isinf(high) else f"{low:g}-{high:g} m" for low, high in itertools.pairwise(edges)]
