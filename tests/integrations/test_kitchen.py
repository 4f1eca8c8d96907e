"""The bias on Gymnasium-Robotics' FrankaKitchen-v1 (position servos integrating a velocity): run in a venv with the
``[kitchen]`` extra (.ci/run). ``benchmarks/kitchen_hold.py`` prints the table of the hold check."""

from __future__ import annotations

import numpy as np
import pytest

gym_robotics = pytest.importorskip(
    "gymnasium_robotics", reason="Franka Kitchen is tested in its own venv: pip install -e '.[kitchen]'"
)

import gymnasium as gym  # noqa: E402

import psrab  # noqa: E402
from benchmarks.kitchen_hold import OFFSET, SEEDS, TIP_LIMIT, hold, move_reset_pose  # noqa: E402
from psrab.bias.arm import MjDataReadout  # noqa: E402
from psrab.integrations import describe  # noqa: E402
from psrab.integrations.kitchen import CONTROL_PERIOD, holding_action, kitchen_panda  # noqa: E402
from psrab.integrations.measure import delivered_fraction  # noqa: E402
from psrab.robot.arm import PositionServo  # noqa: E402
from tests.integrations.link_positions import link_positions  # noqa: E402
from tests.integrations.zero_action_check import zero_action_check  # noqa: E402

gym.register_envs(gym_robotics)


def _kitchen() -> gym.Env:
    return gym.make("FrankaKitchen-v1")


def _arm():
    return kitchen_panda(_kitchen().unwrapped.model)


def test_kitchen_is_recognised_with_the_servos_of_its_model():
    arm = describe(_kitchen())
    assert arm.name == "kitchen-panda"
    assert arm.control == PositionServo(
        (870.0,) * 4 + (120.0,) * 3, (100.0,) * 4 + (10.0,) * 3, (87.0,) * 4 + (12.0,) * 3, 0.08
    )
    np.testing.assert_allclose(arm.control.command_range(arm.action_scale), 0.625)


def test_the_servos_first_order_fractions_are_those_measured_on_the_env():
    arm = _arm()
    measured = delivered_fraction(_kitchen, arm, CONTROL_PERIOD)
    free = [0, 2, 3, 4, 5, 6]  # joint 2 rests on its limit at the reset
    np.testing.assert_allclose(measured[free], arm.control.fraction()[free], atol=0.01)
    assert measured[1] < 0.05


def _steps_with_extra(arm, extra, steps=5):
    """Joint positions (n,) and tip (3,) after ``steps`` steps of the holding action plus ``extra`` on the arm's
    entries, from the reset pose moved off the joints' limits (Kitchen's own has joint 2 on its lower limit)."""
    env = _kitchen()
    move_reset_pose(env, 1, OFFSET)
    env.reset(seed=0)
    readout = MjDataReadout(arm, env.unwrapped)
    for _ in range(steps):
        action = holding_action(env, arm)
        action[:7] += extra
        env.step(action)
    return readout.q(), readout.tip_jacobians()[0]


def test_the_servo_model_moves_the_joints_in_the_nullspace():
    """A steady extra command b = S^-1 v for a nullspace velocity v (0.1 rad/s, S the servos' linear response with the
    arm's inertia and gravity stiffness), against the same 5 steps without it: the joints move by v (to 4% per joint;
    the first period, from rest, delivers less) and the tip stays within 0.3 mm, while b = v / (f u) of the delivered
    fractions alone moves it more than twice as far."""
    arm = _arm()
    env = _kitchen()
    move_reset_pose(env, 1, OFFSET)
    env.reset(seed=0)
    readout = MjDataReadout(arm, env.unwrapped)
    qpos = env.unwrapped.data.qpos
    speed = arm.control.delivered_speed(
        readout.mass_matrix(), arm.action_scale, readout.kinematics.gravity_stiffness(qpos)
    )
    rows = readout.task_rows("position")
    wanted = np.eye(7)[1] - np.linalg.pinv(rows) @ rows[:, 1]  # joint 2's direction, projected onto the nullspace
    wanted *= 0.1 / np.linalg.norm(wanted)
    q0, tip0 = _steps_with_extra(arm, np.zeros(7))
    q1, tip1 = _steps_with_extra(arm, np.linalg.solve(speed, wanted))
    _, tip2 = _steps_with_extra(arm, wanted / arm.control.joint_speed(arm.action_scale))
    delivered = (q1 - q0) / (5 * CONTROL_PERIOD)
    drift, first_order_drift = np.linalg.norm(tip1 - tip0), np.linalg.norm(tip2 - tip0)
    print(
        f"delivered / wanted: {delivered / wanted}; tip {1e3 * drift:.3f} mm, first order {1e3 * first_order_drift:.3f}"
    )
    np.testing.assert_allclose(delivered, wanted, rtol=0.04, atol=2e-3)
    assert drift < 3e-4
    assert first_order_drift > 2 * drift


@pytest.mark.parametrize("offset", [0.0, OFFSET], ids=["kitchens-reset", "pose-moved"])
@pytest.mark.parametrize("seed", range(SEEDS))
def test_the_readme_wrap_holds_the_tip_while_l1_falls(seed, offset):
    """``psrab.wrap(gym.make("FrankaKitchen-v1"))`` as the README writes it, a policy that holds the arm against
    gravity in both runs, 40 steps: the tips <= 1 cm apart and L1 below its start (measured 0.04-0.53 cm, L1 -42% to
    -71%), from Kitchen's reset with 5 seeds and from 5 reset poses moved by up to 0.2 rad per joint."""
    check = hold(seed, offset)
    print(f"Kitchen, seed {seed}, reset pose moved <= {offset} rad: {check}")
    assert check.unbiased_drift < 0.005  # the policy holds the arm
    assert check.tip_offset <= TIP_LIMIT
    assert check.l1_biased < 0.7 * check.l1_start


def test_under_the_first_order_description_the_tip_leaves_the_bound():
    """The previous description (delivered fractions, no force range) on the same check: 2.4-2.9 cm at Kitchen's
    reset, so the check above can fail."""
    assert hold(0, first=True).tip_offset > 2 * TIP_LIMIT


def _kitchen_without_gravity() -> gym.Env:
    env = _kitchen()
    env.unwrapped.model.opt.gravity[:] = 0.0
    return env


@pytest.mark.parametrize("delivery_check", [True, False], ids=["checked", "unchecked"])
def test_zero_action_without_gravity_holds_the_tip(delivery_check):
    """At a zero action nothing holds the arm against gravity, and the bias's posture sags otherwise than the unbiased
    one (9.7 cm apart after 40 steps, L1 -26%, q_ref 0.3 rad from the reset pose; docs/integrations.md): without
    gravity, the same check holds the tip to 0.16 cm with L1 -47%, the servo model alone."""
    env = _kitchen_without_gravity()
    env.reset(seed=0)
    q_ref = MjDataReadout(_arm(), env.unwrapped).q() + np.array([0.3, 0.3, -0.3, 0.3, -0.3, 0.3, -0.3])
    check = zero_action_check(_kitchen_without_gravity, _arm(), q_ref, delivery_check=delivery_check)
    print(f"Kitchen without gravity, delivery check {delivery_check}: {check}")
    assert check.tip_offset < 0.002
    assert check.l1_drop >= 0.4
    assert check.unprojected_tip_offset >= 100 * check.tip_offset


def test_the_default_reference_is_the_frankas_upright_pose_in_kitchens_joint_conventions():
    from psrab.robot.panda import PANDA

    links = [f"link{i}" for i in range(2, 8)]
    upright = link_positions(PANDA.load_model(), PANDA.arm_joints, PANDA.upright_pose, "link0", links)
    kitchen_links = [f"panda0_{link}" for link in links]
    model = _kitchen().unwrapped.model
    in_kitchen = link_positions(model, _arm().arm_joints, _arm().upright_pose, "panda0_link0", kitchen_links)
    np.testing.assert_allclose(in_kitchen, upright, atol=1e-3)  # every link where the Panda's upright pose puts it


def test_a_joint_left_out_by_the_delivery_check_gets_no_bias():
    """A joint the delivery check found stuck gets b_i = 0 (the servos' S couples the joints: b = S^-1 qd_0 over all
    of them would still command it), and the others' commanded motion S_mm b_m stays in the nullspace of their
    columns of J_v (that of the midpoint rows: 1.2% off J_v at q)."""
    env = psrab.wrap(_kitchen())
    env.reset(seed=0)
    arm, readout = env.bias.readout.arm, env.bias.readout
    stuck = np.zeros(7, dtype=bool)
    stuck[3] = True
    env.bias.stuck = stuck
    qpos = env.unwrapped.data.qpos.copy()
    speed = arm.control.delivered_speed(
        readout.mass_matrix(), arm.action_scale, readout.kinematics.gravity_stiffness(qpos)
    )
    rows = readout.task_rows("position")
    _, _, _, _, info = env.step(holding_action(env, arm))
    bias = info["bias"][:7]
    assert bias[3] == 0.0 and np.abs(bias).max() > 0.01
    moving = ~stuck
    motion = speed[np.ix_(moving, moving)] @ bias[moving]
    assert np.linalg.norm(rows[:, moving] @ motion) < 0.02 * np.linalg.norm(motion)  # J_mid's nullspace, not J(q)'s
