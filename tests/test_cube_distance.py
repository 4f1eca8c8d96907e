"""Pick-and-lift success by the cube's distance from the robot base: layouts from the seeds, bins by hand."""

from __future__ import annotations

import numpy as np
import pytest

from psrab.envs import BatchedArmEnv, make_task
from psrab.report.cube_distance import bin_labels, cube_distances, means_by_distance
from psrab.run.config import preset, replace


def test_means_by_distance_by_hand():
    distances = np.array([0.30, 0.40, 0.45, 0.49, 0.50, 0.70])
    success = np.array([0, 1, 1, 0, 1, 1])
    assert means_by_distance(distances, success, (0.0, 0.35, 0.5, np.inf)) == [(1, 0.0), (3, 2 / 3), (2, 1.0)]
    counts = means_by_distance(distances, success, (0.0, 0.2, 0.35))
    assert counts[0][0] == 0 and np.isnan(counts[0][1]) and counts[1] == (1, 0.0)
    assert bin_labels((0.0, 0.35, np.inf)) == ["0-0.35 m", ">= 0.35 m"]
    with pytest.raises(ValueError, match=r"distances \(6,\) and values \(5,\) must have one shape"):
        means_by_distance(distances, success[:5])


def test_cube_distances_are_those_of_each_seeds_own_episode():
    config = preset("quick", "td3", "pick-and-lift")
    distances = cube_distances(config, 5, first_seed=77)
    assert distances.shape == (5,)
    # The episode of seed 79 alone, in another env: the same cube, so the same distance.
    env = BatchedArmEnv(make_task("pick-and-lift", config.robot, grasp=config.grasp), 1)
    env.reset(seed=[79])
    cube = np.asarray(env.sim.layout["cube"])[0]
    assert distances[2] == pytest.approx(np.hypot(cube[0], cube[1]), abs=1e-12)
    # The spawn area: x 0.23-0.66 m in front of the base, y +-0.2825 m; so distances lie in 0.23-0.718 m.
    assert np.all((distances >= 0.23) & (distances <= np.hypot(0.66, 0.2825)))
    with pytest.raises(ValueError, match="cube distances need the pick-and-lift task, not 'reach'"):
        cube_distances(preset("quick", "td3", "reach"), 1)


def test_the_reports_distance_table_pools_seeds_per_condition(tmp_path):
    from psrab.report.report import Run, distance_table

    config = preset("quick", "td3", "pick-and-lift")
    distances = cube_distances(config, 4)  # the validation layouts the final episodes use
    final = {"any_is_success": np.array([1, 0, 1, 1]), "any_table_contact": np.array([0, 1, 0, 0])}
    runs = [Run(tmp_path / f"seed{seed}", replace(config, seed=seed), {}, final) for seed in (0, 1)]
    lines = distance_table(runs)
    # By hand: the first 4 validation cubes lie 0.641, 0.424, 0.448 and 0.652 m from the base.
    np.testing.assert_allclose(distances, [0.6406, 0.4239, 0.4476, 0.6517], atol=1e-4)
    assert lines[2] == "| condition | 0-0.35 m | 0.35-0.5 m | 0.5-0.65 m | >= 0.65 m |"
    assert lines[4:] == [f"| {runs[0].condition} | 0: - | 4: 0.50 / 0.50 | 2: 1.00 / 0.00 | 2: 1.00 / 0.00 |"]
