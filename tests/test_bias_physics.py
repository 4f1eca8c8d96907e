"""The redundant action bias in the real physics: the tip stays put while the posture improves."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from psrab.bias import RedundantActionBias, bias_action

TIP_DRIFT_ONE_STEP = 2e-3
"""Largest tip offset (m) between a step with a and one with a + b from the same state."""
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
        bias = bias_action(sim.jacobian, gradient)[0]
        tips, joints = [], []
        for executed in (action, action + bias):
            sim.state[:] = start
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
