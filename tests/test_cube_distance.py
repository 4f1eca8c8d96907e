"""Pick-and-lift success by the cube's distance from the robot base: bins by hand (the stored distances:
test_final_measures.py; the report's table: test_report.py)."""

from __future__ import annotations

import numpy as np
import pytest

from psrab.report.cube_distance import bin_labels, means_by_distance


def test_means_by_distance_by_hand():
    distances = np.array([0.30, 0.40, 0.45, 0.49, 0.50, 0.70])
    success = np.array([0, 1, 1, 0, 1, 1])
    assert means_by_distance(distances, success, (0.0, 0.35, 0.5, np.inf)) == [(1, 0.0), (3, 2 / 3), (2, 1.0)]
    counts = means_by_distance(distances, success, (0.0, 0.2, 0.35))
    assert counts[0][0] == 0 and np.isnan(counts[0][1]) and counts[1] == (1, 0.0)
    assert bin_labels((0.0, 0.35, np.inf)) == ["0-0.35 m", ">= 0.35 m"]
    with pytest.raises(ValueError, match=r"distances \(6,\) and values \(5,\) must have one shape"):
        means_by_distance(distances, success[:5])
