"""What the final evaluation stores beside final_episodes.npz: hand angles by hand, and the measures of the same
episodes as the final episodes (final joint positions give their L1), with and without a policy."""

from __future__ import annotations

import json

import numpy as np
import pytest
from hand_rotations import HAND_DOWN, rotation_about_x

from psrab.envs import BatchedArmEnv, make_task
from psrab.report.hand_flip import FLIPPED_ANGLE
from psrab.run.config import preset, replace, to_dict
from psrab.run.evaluate import episode_env
from psrab.run.experiment import FINAL_EPISODES_FILE, finish_run, measure_finished_run
from psrab.run.final_measures import FINAL_MEASURES_FILE, approach_tilt, down_angle, measure_final_episodes
from psrab.run.policy import Policy
from psrab.run.seeds import VALIDATION_SEED


def zero_policy(observations: int, actions: int, activation: str) -> Policy:
    """A policy whose actions are all zero: the arm holds still and the gripper never closes."""
    sizes = (observations, 8, actions)
    return Policy(np.zeros(observations * 8 + 8 + 8 * actions + actions, np.float32), sizes, activation)


def test_down_angle_by_hand():
    down = HAND_DOWN
    assert down_angle(down) == pytest.approx(0.0)
    assert down_angle(rotation_about_x(30) @ down) == pytest.approx(30.0)
    assert down_angle(rotation_about_x(-120) @ down) == pytest.approx(120.0)  # fingertips above the horizontal
    assert down_angle(np.eye(3)) == pytest.approx(180.0)  # straight up
    np.testing.assert_allclose(down_angle(np.stack([down, np.eye(3)])), [0.0, 180.0], atol=1e-6)
    assert 0 < FLIPPED_ANGLE < 180


def test_approach_tilt_by_hand():
    down = HAND_DOWN
    assert approach_tilt(down) == pytest.approx(0.0)
    # Turning the hand by 30 deg about x swings its approach axis from -z towards +y: it comes from the right.
    tilted = rotation_about_x(30) @ down
    np.testing.assert_allclose(tilted[:, 2], [0, 0.5, -np.sqrt(3) / 2], atol=1e-12)
    assert approach_tilt(tilted) == pytest.approx(30.0)
    assert approach_tilt(rotation_about_x(-45) @ down) == pytest.approx(-45.0)
    np.testing.assert_allclose(approach_tilt(np.stack([down, tilted])), [0.0, 30.0], atol=1e-9)


def test_a_policy_that_holds_still_ends_where_the_episode_started():
    """All-zero joint velocities: the hand stays in the start pose, whose angle the simulator gives directly."""
    config = replace(preset("quick", "es", "reach"), nthread=0)
    measures = measure_final_episodes(config, zero_policy(27, 8, "tanh"), 3)
    env = episode_env(config)
    env.reset(seed=0)
    start = down_angle(env.unwrapped.sim.tip_rotation(0))
    assert sorted(measures) == ["final_down_angle", "final_qpos", "seeds"]
    np.testing.assert_array_equal(measures["seeds"], VALIDATION_SEED + np.arange(3))
    np.testing.assert_allclose(measures["final_down_angle"], start, atol=1.0)  # the servo sags a little under gravity
    assert 10 < start < 20  # the Panda's start pose: 14 deg
    np.testing.assert_allclose(measures["final_qpos"], np.tile(config.robot_description.start_pose, (3, 1)), atol=0.05)


def test_pick_and_lift_measures_a_grasp_never_made_as_nan_and_the_cubes_of_each_seeds_own_episode():
    config = replace(preset("quick", "td3", "pick-and-lift"), nthread=0)
    measures = measure_final_episodes(config, zero_policy(35, 8, "relu"), 3, first_seed=77)
    assert np.isnan(measures["grasp_tilt"]).all()
    # The episode of seed 79 alone, in another env: the same cube, so the same distance.
    env = BatchedArmEnv(make_task("pick-and-lift", config.robot, grasp=config.grasp), 1)
    env.reset(seed=[79])
    cube = np.asarray(env.sim.layout["cube"])[0]
    assert measures["cube_distance"][2] == pytest.approx(np.hypot(cube[0], cube[1]), abs=1e-12)
    without_policy = measure_final_episodes(config, None, 3, first_seed=77)
    assert sorted(without_policy) == ["cube_distance", "seeds"]  # the layout needs no policy
    np.testing.assert_array_equal(without_policy["cube_distance"], measures["cube_distance"])
    with pytest.raises(ValueError, match="episodes must be >= 1, got 0"):
        measure_final_episodes(config, None, 0)


def test_the_stored_final_joint_positions_are_the_final_episodes_own(tmp_path):
    """finish_run measures the same episodes as final_episodes.npz: L1 at the stored final q is their final L1; the
    stored measures are those of a re-measure, and a run without its policy keeps the layout's measures only."""
    config = replace(
        preset("quick", "td3", "pick-and-lift"), runs_dir=str(tmp_path), run_name="run", nthread=0, num_envs=4
    )
    run = tmp_path / "run"
    run.mkdir()
    (run / "config.json").write_text(json.dumps(to_dict(config)))
    rng = np.random.default_rng(0)
    Policy(rng.normal(0, 0.3, 35 * 8 + 8 + 8 * 8 + 8).astype(np.float32), (35, 8, 8), "relu").save(
        run / "policy.npz", {}
    )
    finish_run(config, 6)
    with np.load(run / FINAL_EPISODES_FILE) as final, np.load(run / FINAL_MEASURES_FILE) as stored:
        final_l1, stored = final["final_l1"], dict(stored)
    q_ref = config.robot_description.upright_pose
    np.testing.assert_allclose(0.5 * ((stored["final_qpos"] - q_ref) ** 2).sum(axis=1), final_l1, rtol=1e-12)
    assert np.ptp(final_l1) > 0  # the episodes differ, so the match is episode by episode
    measure_finished_run(run)
    with np.load(run / FINAL_MEASURES_FILE) as again:
        assert all(np.array_equal(again[key], stored[key], equal_nan=True) for key in stored)
    (run / "policy.npz").unlink()
    measure_finished_run(run)
    with np.load(run / FINAL_MEASURES_FILE) as layouts_only:
        assert sorted(layouts_only.files) == ["cube_distance", "seeds"]
        np.testing.assert_array_equal(layouts_only["cube_distance"], stored["cube_distance"])
