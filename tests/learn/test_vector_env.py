"""The ended episodes' table: a batched env's info folded per episode by EpisodeInfoTracker, then episode_table."""

from __future__ import annotations

import numpy as np

from psrab.learn.vector_env import EpisodeInfoTracker, episode_table


def test_ended_episodes_table_holds_returns_final_and_any_columns():
    tracker = EpisodeInfoTracker(3, final_keys=("distance",), any_keys=("contact",))
    counted = np.ones(3, dtype=bool)
    tracker.update({"distance": np.array([0.5, 0.4, 0.3]), "contact": np.array([0, 1, 0])}, counted, np.zeros(3, bool))
    ending = np.array([True, False, True])
    tracker.update({"distance": np.array([0.2, 0.1, 0.05]), "contact": np.array([0, 0, 1])}, counted, ending)
    final, any_ = tracker.take(ending)
    table = episode_table(np.array([[-1.5], [-0.25]]), final, any_)
    assert len(table) == 1
    assert sorted(table[0]) == ["any_contact", "final_distance", "returns"]
    np.testing.assert_array_equal(table[0]["returns"], [-1.5, -0.25])
    np.testing.assert_array_equal(table[0]["final_distance"], [0.2, 0.05])
    np.testing.assert_array_equal(table[0]["any_contact"], [0.0, 1.0])
