"""Secondary objectives: values by hand, gradients against finite differences, bad input refused."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from finite_differences import central_difference
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from psrab.bias import JointLimitAvoidance, ObstacleClearance, ReferencePose, make_objective
from psrab.robot import PANDA

Q_MIN, Q_MAX, START_POSE, UPRIGHT_POSE = PANDA.q_min, PANDA.q_max, PANDA.start_pose, PANDA.upright_pose

joint_positions = arrays(np.float64, 7, elements=st.floats(0.02, 0.98)).map(lambda u: Q_MIN + u * (Q_MAX - Q_MIN))


def test_reference_pose_loss_by_hand():
    weights = np.array([1, 2, 1, 1, 0.5, 1, 3.0])
    objective = ReferencePose(UPRIGHT_POSE, weights, PANDA)
    q = UPRIGHT_POSE + np.array([0.1, 0, 0, -0.2, 0, 0, 0.3])
    loss, gradient = objective(q)
    assert loss == pytest.approx(0.5 * (0.01 + 0.04 + 3 * 0.09))
    np.testing.assert_allclose(gradient, weights * (q - UPRIGHT_POSE))
    assert ReferencePose(robot=PANDA)(START_POSE)[0] == pytest.approx(0.5 * np.sum((START_POSE - UPRIGHT_POSE) ** 2))


@settings(max_examples=40, deadline=None)
@given(joint_positions)
def test_reference_pose_and_joint_limit_gradients_match_finite_differences(q):
    for objective in (
        ReferencePose(UPRIGHT_POSE, np.arange(1.0, 8.0), PANDA),
        JointLimitAvoidance(np.linspace(0.5, 2, 7), PANDA),
    ):
        numeric = central_difference(lambda x, objective=objective: objective(x)[0], q)
        np.testing.assert_allclose(objective(q)[1], numeric, atol=1e-7)


def test_joint_limit_avoidance_is_zero_mid_range_and_one_over_2n_at_a_limit():
    objective = JointLimitAvoidance(robot=PANDA)
    assert objective((Q_MIN + Q_MAX) / 2)[0] == pytest.approx(0)
    assert objective(Q_MAX)[0] == pytest.approx(7 * 0.25 / 14)


def test_obstacle_clearance_gradient_matches_finite_differences(obstacle_model):
    objective = ObstacleClearance(obstacle_model, robot=PANDA)
    rng = np.random.default_rng(3)
    checked = 0
    for _ in range(30):
        q = rng.uniform(Q_MIN + 0.1, Q_MAX - 0.1)
        if objective.distances(q).min() < 0.02:
            continue  # near contact the floor makes L2 non-smooth
        _, gradient = objective(q)
        numeric = central_difference(lambda x: objective(x)[0], q, h=1e-6)
        np.testing.assert_allclose(gradient, numeric, rtol=1e-4, atol=1e-4 * max(1.0, np.abs(numeric).max()))
        checked += 1
    assert checked >= 10


def test_obstacle_distances_are_the_simulators(obstacle_model):
    objective = ObstacleClearance(obstacle_model, robot=PANDA)
    data = mujoco.MjData(obstacle_model)
    data.qpos[:7] = START_POSE
    mujoco.mj_kinematics(obstacle_model, data)
    hand = obstacle_model.geom("hand_c").id
    obstacle = obstacle_model.geom("obstacle").id
    expected = mujoco.mj_geomDistance(obstacle_model, data, hand, obstacle, 10.0, None)
    distances = objective.distances(START_POSE)
    assert distances[objective.link_ids.index(hand), 0] == pytest.approx(expected)
    # Sphere minus capsule by hand: the hand capsule's axis is horizontal at the hand, radius 0.04.
    assert objective(START_POSE)[0] == pytest.approx(np.sum(1 / np.maximum(distances, 0.01)))


def test_batched_objectives_equal_one_at_a_time(obstacle_model):
    q = np.random.default_rng(0).uniform(Q_MIN, Q_MAX, (3, 2, 7))
    for objective in (
        ReferencePose(robot=PANDA),
        JointLimitAvoidance(robot=PANDA),
        ObstacleClearance(obstacle_model, robot=PANDA),
    ):
        loss, gradient = objective(q)
        assert loss.shape == (3, 2) and gradient.shape == (3, 2, 7)
        one_loss, one_gradient = objective(q[1, 1])
        assert loss[1, 1] == pytest.approx(one_loss)
        np.testing.assert_allclose(gradient[1, 1], one_gradient)


def test_bad_reference_poses_and_names_are_refused(reach_model):
    with pytest.raises(ValueError, match="7 joint positions"):
        ReferencePose(np.zeros(6), robot=PANDA)
    with pytest.raises(ValueError, match=r"joint4 = 0\.5000 rad is outside its limits \[-3\.0718, -0\.0698\]"):
        ReferencePose(np.array([0, 0, 0, 0.5, 0, 1, 0]), robot=PANDA)
    with pytest.raises(ValueError, match="finite"):
        ReferencePose(np.array([0, 0, 0, np.nan, 0, 1, 0]), robot=PANDA)
    with pytest.raises(ValueError, match=">= 0"):
        ReferencePose(weights=-1.0, robot=PANDA)
    with pytest.raises(ValueError, match=r"unknown secondary objective 'upright'; choose one of \['reference'"):
        make_objective("upright", reach_model, PANDA)
    with pytest.raises(ValueError, match="at least one obstacle geom"):
        ObstacleClearance(reach_model, robot=PANDA)
    with pytest.raises(ValueError, match="unknown geom 'wall'"):
        ObstacleClearance(reach_model, obstacle_geoms=["wall"], robot=PANDA)


def test_a_bias_to_the_envs_reference_pose_reuses_the_envs_l1():
    import gymnasium as gym

    from psrab.bias import RedundantActionBias

    env = gym.make("psrab/PandaReach-v0")
    sim = env.unwrapped.sim
    same = RedundantActionBias(env, ReferencePose(PANDA.upright_pose.copy()))
    assert same.objective is sim.l1  # computed once per step, by the env
    other_pose = PANDA.upright_pose + np.array([0.1, 0, 0, 0, 0, 0, 0])
    assert RedundantActionBias(env, ReferencePose(other_pose)).objective is not sim.l1
    assert RedundantActionBias(env, ReferencePose(weights=2.0)).objective is not sim.l1
    same.reset(seed=3)
    _, _, _, _, info = same.step(np.full(8, 0.3, np.float32))
    loss, gradient = ReferencePose(robot=PANDA)(sim.arm_q[0])
    assert info["secondary_loss"] == info["l1"] == loss
    np.testing.assert_array_equal(same.bias.gradient, gradient)


def test_an_objective_without_a_robot_is_bound_to_the_envs_robot():
    """The README's pattern on the iiwa: ``ReferencePose()`` descends the iiwa's upright pose, not the Panda's."""
    import gymnasium as gym

    from psrab.bias import RedundantActionBias
    from psrab.robot import IIWA14

    env = RedundantActionBias(gym.make("psrab/IiwaReach-v0"), ReferencePose())
    assert env.objective.robot is IIWA14
    np.testing.assert_array_equal(env.objective.q_ref, IIWA14.upright_pose)
    sim = env.unwrapped.sim
    _, info = env.reset(seed=0)
    start_loss = info["secondary_loss"]
    assert start_loss == pytest.approx(0.5 * np.sum((sim.arm_q[0] - IIWA14.upright_pose) ** 2))
    for _ in range(40):
        _, _, _, _, info = env.step(np.zeros(7))
        assert info["secondary_loss"] == info["l1"]
    print(f"iiwa, ReferencePose(): L1 to its upright pose {start_loss:.3f} -> {info['l1']:.3f}")
    assert info["l1"] < 0.5 * start_loss  # pulled toward IIWA14.upright_pose


@pytest.mark.parametrize(
    "build", [lambda model: ReferencePose(), lambda model: JointLimitAvoidance(), ObstacleClearance]
)
def test_every_objective_built_without_a_robot_binds_to_the_iiwa(build):
    import gymnasium as gym

    from psrab.bias import RedundantActionBias
    from psrab.robot import IIWA14

    inner = gym.make("psrab/IiwaReachObstacle-v0")
    unbound = build(inner.unwrapped.model)
    assert unbound.robot is None
    env = RedundantActionBias(inner, unbound)
    assert env.objective.robot is IIWA14 and unbound.robot is None
    env.reset(seed=1)
    _, _, _, _, info = env.step(np.zeros(7))
    assert np.isfinite(info["secondary_loss"]) and np.abs(info["bias"]).max() > 0


def test_an_objective_of_another_robot_is_refused_and_an_unbound_one_cannot_be_called(obstacle_model):
    import gymnasium as gym

    from psrab.bias import RedundantActionBias

    with pytest.raises(ValueError, match=r"ReferencePose was built for robot 'panda'.*env's robot is 'iiwa14'"):
        RedundantActionBias(gym.make("psrab/IiwaReach-v0"), ReferencePose(robot=PANDA))
    for unbound in (ReferencePose(), JointLimitAvoidance(), ObstacleClearance(obstacle_model)):
        with pytest.raises(ValueError, match=rf"{type(unbound).__name__} has no robot: .*bind\(robot\)"):
            unbound(START_POSE)
    assert ReferencePose(robot=PANDA).bind(PANDA).robot is PANDA


def test_bias_weights_follow_the_robot_and_published_configs_read_back_the_same():
    """``BiasConfig.weights`` empty means 1 for every joint of the run's robot; the published runs' explicit
    [1, ..., 1] (7 of them) build the same objective, bit for bit."""
    import dataclasses
    from pathlib import Path

    from psrab.run.config import TrainConfig, preset, read_run_config, replace
    from psrab.run.env_from_config import make_env

    def run_objective(config: TrainConfig) -> ReferencePose:
        env = make_env(config, None)
        env.close()
        return env.objective

    # a run of Fig. 2 as published (runs trained since write the empty default)
    config = read_run_config(Path(__file__).parents[1] / "docs/results/raw/fig2-reach/td3-reach-reference-pen0-seed0")
    assert config.bias.weights == (1.0,) * 7
    default = replace(config, bias=dataclasses.replace(config.bias, weights=()))
    for objective in (run_objective(config), run_objective(default)):
        np.testing.assert_array_equal(objective.weights, np.ones(7))
        np.testing.assert_array_equal(objective.q_ref, config.reference_pose)
    assert TrainConfig().bias.weights == ()
    iiwa = replace(preset("quick", "td3", "reach"), robot="iiwa14", bias=dataclasses.replace(config.bias))
    assert run_objective(iiwa).robot.name == "iiwa14"
    with pytest.raises(ValueError, match=r"bias.weights must be 7 values >= 0 \(or empty: all 1\), got \(1.0, 1.0\)"):
        replace(config, bias=dataclasses.replace(config.bias, weights=(1.0, 1.0)))
