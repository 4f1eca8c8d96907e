"""The nullspace minimum of L1: the tip held within 1 mm, the projected gradient ~0, and no nullspace move lowers it."""

from __future__ import annotations

import numpy as np
import pytest

from psrab.bias import ReferencePose
from psrab.bias.nullspace import damped_pinv, nullspace_projector
from psrab.report.nullspace_minimum import nullspace_minimum
from psrab.robot import IIWA14, PANDA
from psrab.robot.kinematics import ArmKinematics


def final_like_poses(robot, count: int, seed: int = 0) -> np.ndarray:
    """Poses (count, n) up to 0.6 rad per joint from the upright pose, as an episode without the bias may end."""
    rng = np.random.default_rng(seed)
    poses = robot.upright_pose + rng.uniform(-0.6, 0.6, (count, robot.dof))
    return np.clip(poses, robot.q_min + 0.2, robot.q_max - 0.2)


@pytest.mark.parametrize("robot", [PANDA, IIWA14], ids=lambda robot: robot.name)
def test_the_minimum_holds_the_tip_and_has_no_descent_left_in_the_nullspace(robot):
    start = final_like_poses(robot, 6)
    l1 = ReferencePose(robot=robot)
    result = nullspace_minimum(robot, l1, start)
    kinematics = ArmKinematics(robot.load_model(), robot)
    assert result.converged.all()
    assert np.linalg.norm(kinematics.tip_position(result.q) - kinematics.tip_position(start), axis=1).max() < 1e-3
    assert result.tip_drift.max() < 1e-6  # measured: the Gauss-Newton correction holds the tip far tighter
    assert result.projected_gradient.max() < 1e-6
    np.testing.assert_allclose(result.start_loss, l1(start)[0])
    np.testing.assert_allclose(result.loss, l1(result.q)[0])
    assert (result.loss < 0.9 * result.start_loss).all()  # the start poses are not minima: L1 falls


def test_no_small_nullspace_move_with_the_tip_held_lowers_the_minimum():
    robot = PANDA
    l1 = ReferencePose(robot=robot)
    result = nullspace_minimum(robot, l1, final_like_poses(robot, 1, seed=3))
    kinematics = ArmKinematics(robot.load_model(), robot)
    q_min, tip = result.q[0], kinematics.tip_position(result.q[0])
    rng = np.random.default_rng(1)
    for _ in range(20):
        _, jacobian = kinematics.tip_jacobian(q_min)
        moved = q_min + 1e-3 * nullspace_projector(jacobian) @ rng.normal(size=robot.dof)
        for _ in range(5):  # back onto the tip position (second-order drift of a nullspace move)
            position, jacobian = kinematics.tip_jacobian(moved)
            moved = moved + damped_pinv(jacobian) @ (tip - position)
        assert np.linalg.norm(kinematics.tip_position(moved) - tip) < 1e-9
        assert l1(moved)[0] >= result.loss[0] - 1e-12


def test_a_start_at_the_reference_pose_stays_there_and_bad_input_is_refused():
    robot = PANDA
    result = nullspace_minimum(robot, ReferencePose(robot=robot), robot.upright_pose)
    np.testing.assert_allclose(result.q[0], robot.upright_pose, atol=1e-12)
    assert result.loss[0] == pytest.approx(0.0, abs=1e-20)
    with pytest.raises(ValueError, match="outside its limits"):
        nullspace_minimum(robot, ReferencePose(robot=robot), robot.q_max + 0.1)
    with pytest.raises(ValueError, match="step_size must be finite and > 0, got 0"):
        nullspace_minimum(robot, ReferencePose(robot=robot), robot.upright_pose, step_size=0)


def test_a_joint_limit_holds_its_joint_and_the_others_keep_the_tip():
    robot = PANDA
    rng = np.random.default_rng(0)
    start = np.clip(robot.upright_pose + rng.uniform(-0.8, 0.8, (200, robot.dof)), robot.q_min, robot.q_max)
    result = nullspace_minimum(robot, ReferencePose(robot=robot), start)
    at_limit = (result.q == robot.q_min) | (result.q == robot.q_max)
    assert at_limit.any(axis=1).sum() >= 2  # measured: 2 of the 200 minima lie on a limit
    assert result.converged.all()
    assert result.tip_drift.max() < 1e-6
    assert result.projected_gradient.max() < 1e-6  # over the joints the limits leave free


def test_the_reports_gap_starts_within_the_limits_from_a_final_q_that_passed_one():
    """The simulator's joint limits are soft: published final q pass them by up to 8 mrad (measured)."""
    from psrab.report.l1_gap import run_gap
    from psrab.run.config import preset

    config = preset("quick", "td3", "reach")
    robot = config.robot_description
    final_q = final_like_poses(robot, 3)
    final_q[0, 1] = robot.q_max[1] + 0.008
    gap = run_gap(config, final_q)
    assert gap["final_l1"] == pytest.approx(ReferencePose(robot=robot)(final_q)[0].mean())
    assert gap["converged_share"] == 1.0 and gap["largest_tip_drift_m"] < 0.01
    assert gap["ratio"] > 1
