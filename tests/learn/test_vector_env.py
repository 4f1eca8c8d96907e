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
    final, any_, sums = tracker.take(ending)
    assert sums == {}  # no sum keys asked for
    table = episode_table(np.array([[-1.5], [-0.25]]), final, any_, sums)
    assert len(table) == 1
    assert sorted(table[0]) == ["any_contact", "final_distance", "returns"]
    np.testing.assert_array_equal(table[0]["returns"], [-1.5, -0.25])
    np.testing.assert_array_equal(table[0]["final_distance"], [0.2, 0.05])
    np.testing.assert_array_equal(table[0]["any_contact"], [0.0, 1.0])


def test_a_sum_key_is_summed_over_each_episodes_counted_steps_and_missing_keys_stay_missing():
    """reward_ctrl-like key: summed per env over the steps its episode counts (env 2's third step is after its own
    end, so it is not); a step where Gymnasium's mask leaves an entry unset adds nothing; cleared envs start at 0."""
    tracker = EpisodeInfoTracker(3, final_keys=(), any_keys=(), sum_keys=("cost", "absent"))
    steps = [
        ({"cost": np.array([-0.5, -0.25, -1.0])}, [True, True, True], [False, False, False]),
        ({"cost": np.array([-0.5, 9.0, -2.0]), "_cost": np.array([True, False, True])}, [True, True, True], [0, 0, 1]),
        ({"cost": np.array([-0.125, -0.25, -4.0])}, [True, True, False], [True, True, False]),
    ]
    for info, counted, ending in steps:
        tracker.update(info, np.array(counted, bool), np.array(ending, bool))
    final, any_, sums = tracker.take(np.arange(3))
    assert final == {} and any_ == {} and sorted(sums) == ["cost"]
    np.testing.assert_array_equal(sums["cost"], [-1.125, -0.5, -3.0])
    tracker.clear([0])
    np.testing.assert_array_equal(tracker.take([0, 1])[2]["cost"], [0.0, -0.5])
    table = episode_table(np.array([-2.0, -1.0]), {}, {}, {"cost": sums["cost"][:2]})
    assert sorted(table[0]) == ["returns", "sum_cost"]
    np.testing.assert_array_equal(table[0]["sum_cost"], [-1.125, -0.5])
