"""The redundant action bias in the real physics: the tip stays put while the posture improves."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from psrab.bias import RedundantActionBias, ReferencePose, bias_action
from psrab.robot import PANDA

QD_MAX = PANDA.qd_max

TIP_DRIFT_ONE_STEP = 2e-3
"""Largest tip offset (m) between a step with a and one with a + b from the same state."""
TIP_DRIFT_PER_BIAS_RAD = 0.08
"""Largest tip offset (m) per rad of joint motion the bias adds in one step, from the same state: the first-order
nullspace motion leaves a residue (servo lag, curvature) of 2-6% in unclipped steps (measured: median 22, max 55
mm/rad over 600 random-action steps with L2 at alpha = 1)."""
TIP_DRIFT_EPISODE = 0.01
"""Largest tip displacement (m) over a whole episode of zero policy action with the bias on."""


def test_one_step_with_and_without_the_bias_reaches_almost_the_same_tip_position():
    env = gym.make("psrab/PandaReach-v0")
    rng = np.random.default_rng(0)
    worst_drift, smallest_joint_change = 0.0, np.inf
    for seed in range(10):
        env.reset(seed=seed)
        sim = env.unwrapped.sim
        for _ in range(5):  # move somewhere first, so the bias meets varied postures and velocities
            env.step(np.append(rng.uniform(-0.5, 0.5, 7), -1))
        start = sim.state.copy()
        action = np.append(rng.uniform(-0.5, 0.5, 7), -1)
        _, gradient = sim.l1(sim.arm_q)
        bias = bias_action(sim.jacobian, gradient, PANDA)[0]
        tips, joints = [], []
        for executed in (action, action + bias):
            sim.restore(start)
            _, _, _, _, info = env.step(executed)
            tips.append(info["tip_position"])
            joints.append(sim.arm_q[0].copy())
        worst_drift = max(worst_drift, np.linalg.norm(tips[1] - tips[0]))
        smallest_joint_change = min(smallest_joint_change, np.linalg.norm(joints[1] - joints[0]))
    print(
        f"one-step tip drift with vs without the bias: max {worst_drift * 1e3:.3f} mm; "
        f"joint difference at least {smallest_joint_change:.4f} rad"
    )
    assert worst_drift < TIP_DRIFT_ONE_STEP
    assert smallest_joint_change > 0.01


@pytest.mark.parametrize(("objective", "step_size"), [("reference", 1.0), ("joint-limits", 100.0)])
def test_zero_action_with_the_bias_lowers_the_loss_while_the_tip_stays_put(objective, step_size):
    # The joint-limit loss is ~100x smaller in scale than L1 (it divides by 2n and the squared range).
    env = RedundantActionBias(gym.make("psrab/PandaReach-v0"), objective, step_size=step_size)
    _, info = env.reset(seed=4)
    start_tip, start_loss = info["tip_position"], info["secondary_loss"]
    losses, tips = [], []
    for _ in range(40):
        _, _, _, truncated, info = env.step(np.zeros(8))
        losses.append(info["secondary_loss"])
        tips.append(info["tip_position"])
        assert info["bias"][7] == 0  # the gripper is never biased
    drift = max(np.linalg.norm(tip - start_tip) for tip in tips)
    print(f"{objective}: loss {start_loss:.4f} -> {losses[-1]:.4f}, max tip drift {drift * 1e3:.2f} mm")
    assert truncated
    assert losses[-1] < 0.5 * start_loss
    assert np.all(np.diff(losses) <= 1e-9)  # descends monotonically
    assert drift < TIP_DRIFT_EPISODE


def test_obstacle_bias_increases_clearance():
    env = RedundantActionBias(gym.make("psrab/PandaReachObstacle-v0"), "obstacle")
    _, info = env.reset(seed=0)
    start_loss = info["secondary_loss"]
    distances = env.objective.distances
    start_clearance = distances(env.unwrapped.sim.arm_q[0]).min()
    for _ in range(40):
        _, _, _, _, info = env.step(np.zeros(8))
    clearance = distances(env.unwrapped.sim.arm_q[0]).min()
    print(
        f"obstacle: L2 {start_loss:.2f} -> {info['secondary_loss']:.2f}, clearance {start_clearance:.3f} -> "
        f"{clearance:.3f} m"
    )
    assert info["secondary_loss"] < start_loss
    assert clearance > start_clearance


def test_the_learner_keeps_its_unbiased_action():
    env = RedundantActionBias(gym.make("psrab/PandaReach-v0"))
    env.reset(seed=1)
    action = np.full(8, 0.1)
    kept = action.copy()
    _, _, _, _, info = env.step(action)
    np.testing.assert_array_equal(action, kept)
    assert np.linalg.norm(info["bias"][:7]) > 0.1


def test_bias_scale_keeps_every_joint_within_its_limit_and_shortens_only_the_bias():
    from psrab.bias import bias_scale

    actions = np.array(
        [[0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0], [2.0, 0, 0, 0, 0, 0, 0, -1], [3.0, 0, 0, 0, 0, 0, 0, 0]]
    )
    bias = np.array([[0.5, -0.5, 0, 0, 0, 0, 0, 0], [1.0, 0, 0, 0, 0, 0, 0, 0], [-0.5, 0.1, 0, 0, 0, 0, 0, 0]])
    # Row 0 fits (s = 1). Row 1: 2.175 - 2.0 = 0.175 of room for a push of 1.0. Row 2: the policy's 3.0 is clipped to
    # 2.175 as without the bias, and the bias pulls back inside, so it fits too.
    np.testing.assert_allclose(bias_scale(actions, bias, PANDA), [1.0, 0.175, 1.0])
    rng = np.random.default_rng(0)
    actions, bias = rng.uniform(-1, 1, (1000, 8)), rng.normal(0, 2, (1000, 8))
    scale = bias_scale(actions, bias, PANDA)
    executed = actions[:, :7] + scale[:, None] * bias[:, :7]
    assert np.all((scale >= 0) & (scale <= 1)) and np.mean(scale < 1) > 0.3
    assert np.all(np.abs(executed) <= QD_MAX + 1e-12)
    tight = scale < 1  # where shortened, some joint sits exactly at its limit (s is the largest that fits)
    np.testing.assert_allclose(np.max(np.abs(executed[tight]) / QD_MAX, axis=1), 1.0)


@settings(max_examples=50, deadline=None)
@given(st.integers(0, 2**32 - 1), st.floats(0.05, 3.0))
def test_a_capped_bias_keeps_its_direction_within_the_cap_and_the_limits(seed, max_speed):
    """For any actions, biases and cap: ``s b`` stays within the cap and the limits, is the uncapped ``s b``
    shortened (never longer, same direction), and is as long as the cap and limits allow."""
    from psrab.bias import bias_scale

    rng = np.random.default_rng(seed)
    actions, bias = rng.uniform(-1.2, 1.2, (64, 8)), rng.normal(0, 1.5, (64, 8))
    capped, uncapped = bias_scale(actions, bias, PANDA, max_speed=max_speed), bias_scale(actions, bias, PANDA)
    shortened = capped[:, None] * bias[:, :7]
    assert np.all(np.abs(shortened) <= max_speed + 1e-12)
    assert np.all(np.abs(np.clip(actions[:, :7], -QD_MAX, QD_MAX) + shortened) <= QD_MAX + 1e-12)
    assert np.all((capped >= 0) & (capped <= uncapped))
    binding = capped < uncapped  # the cap binds: the largest joint of s b sits exactly at it
    np.testing.assert_allclose(np.abs(shortened[binding]).max(axis=1), max_speed)


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 2**32 - 1), st.sampled_from([np.inf, 0.3]))
def test_one_bias_is_bit_identical_alone_and_in_a_batch(seed, max_speed):
    """One env's bias runs on Python floats, a batch's on arrays: each env gets the same bits either way."""
    from psrab.bias import bias_scale

    rng = np.random.default_rng(seed)
    jacobian, gradient = rng.normal(0, 0.3, (16, 3, 7)), rng.normal(0, 1, (16, 7))
    jacobian[:4] *= 0.01  # damped poses too
    actions = rng.uniform(-2.5, 2.5, (16, 8))
    bias = bias_action(jacobian, gradient, PANDA, step_size=1.7)
    scale = bias_scale(actions, bias, PANDA, max_speed=max_speed)
    for i in range(16):
        np.testing.assert_array_equal(bias_action(jacobian[i], gradient[i], PANDA, step_size=1.7), bias[i])
        assert bias_scale(actions[i], bias[i], PANDA, max_speed=max_speed) == scale[i]
    assert np.mean(scale < 1) > 0.2


def test_bias_scale_with_a_cap_by_hand():
    from psrab.bias import bias_scale

    actions = np.zeros((2, 8))
    bias = np.array([[0.8, -0.4, 0, 0, 0, 0, 0, 0], [0.2, 0.1, 0, 0, 0, 0, 0, 0]])
    # Row 0: the largest entry 0.8 rad/s is shortened to the cap 0.5 (s = 0.625); row 1 is slower than the cap.
    np.testing.assert_allclose(bias_scale(actions, bias, PANDA, max_speed=0.5), [0.625, 1.0])
    np.testing.assert_allclose(bias_scale(actions, bias, PANDA), [1.0, 1.0])


def test_a_capped_bias_in_the_physics_is_the_raw_bias_shortened_to_the_cap():
    """Far from the reference (RLBench's start pose, L1 at alpha = 1), the raw bias is faster than 0.3 rad/s; the
    capped wrapper executes it shortened to 0.3 rad/s: the same direction, so the same nullspace."""
    env = RedundantActionBias(gym.make("psrab/PandaReach-v0"), "reference", step_size=1.0, max_speed=0.3)
    sim = env.unwrapped.sim
    env.reset(seed=0)
    raw = bias_action(sim.jacobian, env.objective(sim.arm_q)[1], PANDA)[0]
    assert np.abs(raw[:7]).max() > 0.3
    _, _, _, _, info = env.step(np.zeros(8))
    np.testing.assert_allclose(np.abs(info["bias"][:7]).max(), 0.3)
    np.testing.assert_allclose(info["bias"], info["bias_scale"] * raw, atol=1e-12)
    with pytest.raises(ValueError, match="max_speed must be > 0 rad/s"):
        RedundantActionBias(gym.make("psrab/PandaReach-v0"), "reference", max_speed=0.0)


def test_obstacle_bias_at_alpha_1_stays_in_the_nullspace_when_velocity_limits_bind():
    """Random actions, L2 at alpha = 1: the raw bias pushes some joint past its velocity limit on most steps.
    From the same state, the tip offset the bias causes (a + s b vs a alone) stays, on every step, within the
    bound that unclipped steps obey, TIP_DRIFT_PER_BIAS_RAD per rad of joint motion the bias adds; the old
    per-joint clipping of a + b breaks that bound."""
    env = RedundantActionBias(gym.make("psrab/PandaReachObstacle-v0"), "obstacle", step_size=1.0)
    sim, dt = env.unwrapped.sim, env.unwrapped.sim.model.opt.timestep * env.unwrapped.sim.substeps
    rng = np.random.default_rng(1)
    scales, ratios, clipped_ratios = [], [], []
    for seed in range(8):
        env.reset(seed=seed)
        for _ in range(15):
            action = np.append(rng.uniform(-1, 1, 7), -1)
            start = sim.state.copy()
            raw = bias_action(sim.jacobian, env.objective(sim.arm_q)[1], PANDA)[0]
            tips = {}
            for name, executed in (("plain", action), ("clipped", action + raw)):
                sim.restore(start)
                tips[name] = env.unwrapped.step(executed)[4]["tip_position"]
            sim.restore(start)
            _, _, _, _, info = env.step(action)  # a + s b, and the trajectory goes on from here
            scales.append(float(info["bias_scale"]))
            np.testing.assert_allclose(info["bias"], info["bias_scale"] * raw, atol=1e-12)
            executed_clipped = np.clip(action[:7] + raw[:7], -QD_MAX, QD_MAX) - action[:7]
            for store, tip, bias in (
                (ratios, info["tip_position"], info["bias"][:7]),
                (clipped_ratios, tips["clipped"], executed_clipped),
            ):
                store.append(np.linalg.norm(tip - tips["plain"]) / max(np.linalg.norm(bias) * dt, 1e-9))
    scales, ratios, clipped_ratios = np.array(scales), np.array(ratios), np.array(clipped_ratios)
    print(
        f"L2, alpha 1: bias shortened on {np.mean(scales < 1):.0%} of steps; tip offset per rad of bias motion: "
        f"max {ratios.max() * 1e3:.0f} mm/rad scaled, {clipped_ratios.max() * 1e3:.0f} mm/rad clipped"
    )
    assert np.mean(scales < 1) > 0.5  # the limits really bind in this test
    assert np.all(ratios < TIP_DRIFT_PER_BIAS_RAD)
    assert np.mean(clipped_ratios > TIP_DRIFT_PER_BIAS_RAD) > 0.2  # what the scale prevents


@settings(max_examples=10, deadline=None)
@given(st.floats(1e-3, 1e3))
def test_the_log_loss_bias_is_the_same_for_the_loss_scaled_by_any_constant(factor):
    """Descending log L: W = factor * I scales L1 by ``factor`` and leaves the executed step unchanged, and the
    step is the plain bias with alpha / L."""
    infos = {}
    for name, weights, log_loss in [("log", 1.0, True), ("log, scaled", factor, True), ("plain", 1.0, False)]:
        env = RedundantActionBias(gym.make("psrab/PandaReach-v0"), ReferencePose(weights=weights), log_loss=log_loss)
        start_loss = env.reset(seed=3)[1]["secondary_loss"]
        if not log_loss:
            env.bias.step_size = 1.0 / start_loss
        infos[name] = env.step(np.full(8, 0.1))[4]
    np.testing.assert_allclose(infos["log, scaled"]["bias"], infos["log"]["bias"], rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(infos["plain"]["bias"], infos["log"]["bias"], rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(infos["log, scaled"]["secondary_loss"], factor * infos["log"]["secondary_loss"])


def test_the_log_loss_obstacle_bias_at_alpha_1_clears_the_obstacle_without_binding_a_limit():
    """L2's gradient is of order 1/d^2 (bias at the velocity limits at alpha = 1); descending log L2 at the same alpha
    gives a step of L1's order, that still increases clearance while the tip stays put."""
    env = RedundantActionBias(gym.make("psrab/PandaReachObstacle-v0"), "obstacle", step_size=1.0, log_loss=True)
    _, info = env.reset(seed=0)
    start_tip, start_loss = info["tip_position"], info["secondary_loss"]
    clearance = env.objective.distances(env.unwrapped.sim.arm_q[0]).min()
    drift, scales = 0.0, []
    for _ in range(40):
        _, _, _, _, info = env.step(np.zeros(8))
        drift = max(drift, np.linalg.norm(info["tip_position"] - start_tip))
        scales.append(info["bias_scale"])
    new_clearance = env.objective.distances(env.unwrapped.sim.arm_q[0]).min()
    print(
        f"log L2: L2 {start_loss:.2f} -> {info['secondary_loss']:.2f}, "
        f"clearance {clearance:.3f} -> {new_clearance:.3f} m"
    )
    assert info["secondary_loss"] < start_loss
    assert new_clearance > clearance
    assert drift < TIP_DRIFT_EPISODE
    assert min(scales) == 1.0


def test_where_the_speed_limit_is_below_the_action_scale_the_executed_bias_stays_in_the_nullspace():
    """An arm whose qd_max (0.4 rad/s) is below a unit action (1 rad/s): where the policy's action is beyond a limit
    and the bias pulls back inside, the env executes exactly ``clip(a) + s b``. The executed joint velocities (the
    simulator's ctrl) with and without the bias, from the same state, differ by ``info["bias"]``, in the nullspace."""
    import dataclasses

    from psrab.envs.arm_env import ArmEnv
    from psrab.envs.registration import make_task

    slow = dataclasses.replace(PANDA, name="slow-panda", qd_max=np.full(7, 0.4))
    env = RedundantActionBias(ArmEnv(make_task("reach", slow)), "reference")
    plain, sim = env.unwrapped, env.unwrapped.sim
    arm = [plain.model.actuator(i).id for i in range(7)]
    rng = np.random.default_rng(5)
    env.reset(seed=2)
    shortened = 0
    for _ in range(20):
        start, jacobian = sim.state.copy(), sim.jacobian[0].copy()
        raw = bias_action(jacobian, env.objective(sim.arm_q[0])[1], slow)
        action = np.append(rng.uniform(-0.3, 0.3, 7), -1)
        action[:3] = -0.9 * np.sign(raw[:3])  # beyond the limit, the bias pulling back inside
        plain.step(action)
        unbiased = plain.data.ctrl[arm].copy()
        sim.restore(start)
        _, _, _, _, info = env.step(action)
        executed = plain.data.ctrl[arm] - unbiased
        assert np.all(np.abs(plain.data.ctrl[arm]) <= slow.qd_max)
        np.testing.assert_allclose(executed, info["bias"][:7] * slow.action_scale, rtol=0, atol=1e-12)
        np.testing.assert_allclose(jacobian @ executed, 0.0, atol=1e-9)
        assert info["bias_scale"] > 0 and np.abs(info["bias"][:3]).min() > 0
        shortened += info["bias_scale"] < 1
    assert shortened > 0


ROTATION_DRIFT_PER_BIAS_RAD = 0.06
"""Largest hand rotation (rad) per rad of joint motion the bias adds in one step, from the same state, about the axes
its task space holds (the world z axis for position-yaw, all three for pose): as for the tip, the first-order
nullspace motion leaves a residue (measured: max 0.041 rad/rad for pose, 0.018 for the yaw of position-yaw, against
median 0.64 and 0.57 with the position task space, over 60 random-action steps, a q_ref that turns joint 7)."""


def rotation_vector(rotation: np.ndarray) -> np.ndarray:
    """The axis times the angle (rad) of a rotation matrix (3, 3), in the frame it is written in."""
    angle = np.arccos(np.clip((np.trace(rotation) - 1) / 2, -1, 1))
    axis = np.array([rotation[2, 1] - rotation[1, 2], rotation[0, 2] - rotation[2, 0], rotation[1, 0] - rotation[0, 1]])
    return axis * (angle / (2 * np.sin(angle))) if angle > 1e-12 else axis / 2


def hand_offsets_per_bias_rad(task_space: str) -> dict[str, np.ndarray]:
    """From the same states, one step with a and one with a + s b: the hand's rotation between the two (about world
    z, and its whole angle) and the tip's offset, each per rad of joint motion the bias adds. The reference pose turns
    joint 7 (the hand's yaw, for a hand pointing down) far from the start pose, so the position bias yaws the hand."""
    reference = PANDA.upright_pose.copy()
    reference[6] = 2.5
    env = RedundantActionBias(gym.make("psrab/PandaReach-v0"), ReferencePose(reference), task_space=task_space)
    sim, dt = env.unwrapped.sim, env.unwrapped.sim.model.opt.timestep * env.unwrapped.sim.substeps
    rng = np.random.default_rng(0)
    offsets: dict[str, list[float]] = {"yaw": [], "rotation": [], "tip": []}
    for seed in range(6):
        env.reset(seed=seed)
        for _ in range(5):  # move somewhere first, so the bias meets varied postures and velocities
            env.step(np.append(rng.uniform(-0.5, 0.5, 7), -1))
        for _ in range(5):
            start, action = sim.state.copy(), np.append(rng.uniform(-0.5, 0.5, 7), -1)
            env.unwrapped.step(action)
            rotation, tip = sim.tip_rotation().copy(), sim.tip[0].copy()
            sim.restore(start)
            _, _, _, _, info = env.step(action)
            motion = np.linalg.norm(info["bias"][:7]) * dt
            turn = rotation_vector(sim.tip_rotation() @ rotation.T)  # world frame
            offsets["yaw"].append(abs(turn[2]) / motion)
            offsets["rotation"].append(np.linalg.norm(turn) / motion)
            offsets["tip"].append(np.linalg.norm(sim.tip[0] - tip) / motion)
    return {name: np.array(values) for name, values in offsets.items()}


def test_the_task_space_bias_leaves_the_hand_orientation_it_holds_unchanged_to_first_order():
    """pose: the hand's whole orientation holds; position-yaw: its yaw holds, its tilt may change; position (the
    paper's): the bias turns the hand. The tip holds in every task space."""
    offsets = {space: hand_offsets_per_bias_rad(space) for space in ("position", "position-yaw", "pose")}
    for space, measured in offsets.items():
        print(
            f"{space}: per rad of bias motion, hand yaw max {measured['yaw'].max():.3f}, rotation max "
            f"{measured['rotation'].max():.3f} (median {np.median(measured['rotation']):.3f}) rad, tip max "
            f"{measured['tip'].max() * 1e3:.0f} mm"
        )
        assert np.all(measured["tip"] < TIP_DRIFT_PER_BIAS_RAD)
    assert np.all(offsets["pose"]["rotation"] < ROTATION_DRIFT_PER_BIAS_RAD)
    assert np.all(offsets["position-yaw"]["yaw"] < ROTATION_DRIFT_PER_BIAS_RAD)
    assert np.median(offsets["position-yaw"]["rotation"]) > 3 * ROTATION_DRIFT_PER_BIAS_RAD  # it tilts the hand
    assert np.median(offsets["position"]["yaw"]) > 5 * ROTATION_DRIFT_PER_BIAS_RAD  # it turns the hand


@pytest.mark.parametrize("task_space", ["position", "position-yaw", "pose"])
def test_the_task_space_bias_is_bit_identical_alone_and_in_a_batch(task_space):
    """Three single envs and one batch of three, the same seeds and actions, constraint rows on some steps: the same
    executed biases, bit for bit, in the nullspace of the task Jacobian (and of the rows)."""
    from psrab.bias import BatchedRedundantActionBias
    from psrab.bias.readout import task_jacobian
    from psrab.envs import BatchedArmEnv

    seeds, steps = [21, 22, 23], 8
    rng = np.random.default_rng(3)
    actions, rows = rng.uniform(-1, 1, (steps, 3, 8)), rng.normal(size=(steps, 3, 1, 8))
    constrained = task_space != "pose"  # pose leaves a 7-DoF arm a 1-D nullspace: no room for a further row
    batched = BatchedRedundantActionBias(BatchedArmEnv("reach", 3), "reference", task_space=task_space)
    singles = [RedundantActionBias(gym.make("psrab/PandaReach-v0"), "reference", task_space=task_space) for _ in seeds]
    batched.reset(seed=seeds)
    for env, seed in zip(singles, seeds, strict=True):
        env.reset(seed=seed)
    for t in range(steps):
        sim = batched.unwrapped.sim
        jacobian = task_jacobian(sim.jacobian, sim.angular_jacobian, task_space)
        if constrained and t % 2:
            batched.constrain_next_step(rows[t])
            for i, env in enumerate(singles):
                env.constrain_next_step(rows[t, i])
        infos = batched.step(actions[t])[4]
        for i, env in enumerate(singles):
            np.testing.assert_array_equal(env.step(actions[t, i])[4]["bias"], infos["bias"][i])
        bias = infos["bias"][:, :7]
        np.testing.assert_allclose(np.einsum("bkn,bn->bk", jacobian, bias), 0.0, atol=1e-9)
        if constrained and t % 2:
            np.testing.assert_allclose(np.einsum("bn,bn->b", rows[t, :, 0, :7], bias), 0.0, atol=1e-9)
        assert np.abs(bias).max() > 1e-3


def test_constraint_rows_hold_for_one_step_and_are_checked():
    """The rows shape the next step's bias only; a wrong shape, NaN, or rows that leave no nullspace are refused."""
    env = RedundantActionBias(gym.make("psrab/PandaReach-v0"), "reference", task_space="position-yaw")
    row = np.random.default_rng(0).normal(size=(1, 8))
    env.reset(seed=5)
    free = env.step(np.zeros(8))[4]["bias"]
    env.reset(seed=5)
    env.constrain_next_step(100.0 * row)  # any length: only the direction counts
    constrained = env.step(np.zeros(8))[4]["bias"]
    assert abs(row[0, :7] @ constrained[:7]) < 1e-12 * np.linalg.norm(row) and abs(row[0, :7] @ free[:7]) > 1e-3
    env.reset(seed=5)
    np.testing.assert_array_equal(env.step(np.zeros(8))[4]["bias"], free)  # dropped after its step
    with pytest.raises(ValueError, match=r"constraint rows must have shape \(\'c\', 8\), got shape \(8,\)"):
        env.constrain_next_step(row[0])
    with pytest.raises(ValueError, match="NaN or inf"):
        env.constrain_next_step(np.full((1, 8), np.nan))
    with pytest.raises(ValueError, match=r"'position-yaw' \(4 rows\) and 3 constraint row\(s\) leave no nullspace"):
        env.constrain_next_step(np.ones((3, 8)))
    with pytest.raises(ValueError, match="unknown task space 'yaw'"):
        RedundantActionBias(gym.make("psrab/PandaReach-v0"), "reference", task_space="yaw")


def test_alpha_set_between_steps_switches_the_bias_and_a_bad_one_is_refused_keeping_the_old():
    env = RedundantActionBias(gym.make("psrab/PandaReach-v0"), "reference", step_size=1.0)
    env.reset(seed=0)
    action = np.zeros(env.action_space.shape)
    assert np.abs(env.step(action)[4]["bias"]).max() > 1e-3
    env.step_size = 0.0
    _, _, _, _, info = env.step(action)
    assert np.all(info["bias"] == 0.0) and info["secondary_loss"] > 0  # off: no bias, the loss still reported
    with pytest.raises(ValueError, match="step_size"):
        env.step_size = float("nan")
    assert env.step_size == 0.0
    env.close()
