"""The bias's joint-limit guard (``RedundantActionBias``'s ``limit_margin``): the bias never drives a joint within the
margin of its limit, stays in the nullspace (one s for the whole vector), and costs the scripted reacher nothing."""

from __future__ import annotations

import dataclasses

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from benchmarks.reach_near_limits import reference_near_limit, scripted_reach
from psrab.bias import RedundantActionBias, bias_action, bias_scale
from psrab.bias.wrapper import LIMIT_MARGIN, LIMIT_RATE, BatchedRedundantActionBias
from psrab.envs import BatchedArmEnv
from psrab.envs.factory import make_arm_env
from psrab.robot import IIWA14, PANDA, Robot
from psrab.robot.arm import ArmDescription

JOINT = 3
"""The Panda's joint 4 (upper limit -0.07 rad), started near its upper limit."""


def near_limit_panda(distance: float) -> tuple[Robot, np.ndarray]:
    """The Panda started with joint 4 ``distance`` rad below its upper limit, and a reference pose with joint 4 on
    that limit (the rest the start pose): L1 pulls the joint onto its stop."""
    start = PANDA.start_pose.copy()
    start[JOINT] = PANDA.q_max[JOINT] - distance
    q_ref = start.copy()
    q_ref[JOINT] = PANDA.q_max[JOINT]
    return dataclasses.replace(PANDA, name="panda-near-limit", start_pose=start), q_ref


def zero_action_rollout(
    limit_margin: float | None, foreign: bool = False, steps: int = 80
) -> tuple[np.ndarray, np.ndarray, list[float]]:
    """Zero policy actions with the L1 bias (alpha 2) towards joint 4's stop: joint 4's distance to its upper limit
    (rad) and the tip's offset from its start (m) after each step, and the bias scales s. ``foreign``: the env read
    as someone else's (its arm described, ``MjDataReadout``), as ``psrab.wrap`` reads robosuite's."""
    robot, q_ref = near_limit_panda(0.3)
    arm = dataclasses.replace(ArmDescription.of_robot(robot), qd_max=None) if foreign else None
    env = RedundantActionBias(
        gym.make("psrab/PandaReach-v0", robot=robot),
        step_size=2.0,
        reference_pose=q_ref,
        limit_margin=limit_margin,
        arm=arm,
    )
    _, info = env.reset(seed=0)
    start_tip, distance, offset, scales = info["tip_position"], [], [], []
    for _ in range(steps):
        _, _, _, _, info = env.step(np.append(np.zeros(7), -1.0))
        q = env.unwrapped.sim.arm_q[0]
        distance.append(PANDA.q_max[JOINT] - q[JOINT])
        offset.append(np.linalg.norm(info["tip_position"] - start_tip))
        scales.append(info["bias_scale"])
    env.close()
    return np.array(distance), np.array(offset), scales


@pytest.mark.parametrize("foreign", [False, True], ids=["psrab-env", "described-arm"])
def test_the_guarded_bias_keeps_a_joint_outside_the_margin_while_the_tip_stays_put(foreign):
    bare_distance, bare_offset, _ = zero_action_rollout(None, foreign)
    distance, offset, scales = zero_action_rollout(LIMIT_MARGIN, foreign)
    print(
        f"joint 4 to its limit: unguarded min {bare_distance.min():.4f} rad, guarded min {distance.min():.4f} rad "
        f"(margin {LIMIT_MARGIN}), final {distance[-1]:.4f}; tip offset guarded max {offset.max() * 1e3:.2f} mm, "
        f"unguarded {bare_offset.max() * 1e3:.2f} mm; last s {scales[-1]:.3g}"
    )
    assert bare_distance.min() < LIMIT_MARGIN - 0.02  # unguarded, L1 drives the joint well into the margin
    assert distance.min() >= LIMIT_MARGIN - 1e-9  # guarded, never within the margin over 80 steps (but rounding)
    assert distance[-1] < LIMIT_MARGIN + 0.02  # and yet the bias went as far as the margin allows
    assert offset.max() < 0.01  # one s for the whole b: the tip stays put as without the guard
    assert bare_offset.max() < 0.01


def test_bias_scale_with_the_guard_by_hand():
    rate = LIMIT_RATE
    q = PANDA.upright_pose.copy()
    q[JOINT] = PANDA.q_max[JOINT] - 0.15  # 0.05 rad from the margin: the guard allows rate * 0.05 rad/s towards it
    actions, bias = np.zeros(8), np.zeros(8)
    actions[JOINT], bias[JOINT], bias[0] = 0.2, 1.0, -0.3
    allowed = rate * 0.05 - 0.2  # the policy's 0.2 rad/s takes part of the room
    assert bias_scale(actions, bias, PANDA, q=q, limit_margin=0.1) == pytest.approx(allowed / 1.0)
    assert bias_scale(actions, bias, PANDA) == 1.0  # unguarded: nothing binds
    inside = q.copy()
    inside[JOINT] = PANDA.q_max[JOINT] - 0.05  # within the margin: no bias towards the limit at all
    assert bias_scale(actions, bias, PANDA, q=inside, limit_margin=0.1) == 0.0
    away = -bias  # a bias heading away from the limit is not limited (joint 1 is far from its limits)
    assert bias_scale(actions, away, PANDA, q=inside, limit_margin=0.1) == 1.0
    for bad in (-0.1, np.nan, np.inf):
        with pytest.raises(ValueError, match="limit_margin must be finite and >= 0"):
            bias_scale(actions, bias, PANDA, q=q, limit_margin=bad)
    with pytest.raises(ValueError, match="give q"):
        bias_scale(actions, bias, PANDA, limit_margin=0.1)


def test_an_infinite_limit_limits_nothing():
    unlimited = dataclasses.replace(
        PANDA,
        name="panda-unlimited-4",
        q_min=np.where(np.arange(7) == JOINT, -np.inf, PANDA.q_min),
        q_max=np.where(np.arange(7) == JOINT, np.inf, PANDA.q_max),
    )
    q = PANDA.upright_pose.copy()
    q[JOINT] = 1e6  # far beyond any finite limit
    actions, bias = np.zeros(8), np.zeros(8)
    bias[JOINT] = 1.0
    assert bias_scale(actions, bias, unlimited, q=q, limit_margin=0.1) == 1.0
    assert bias_scale(actions, -bias, unlimited, q=q, limit_margin=0.1) == 1.0


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 2**32 - 1))
def test_the_guarded_scale_is_bit_identical_alone_and_in_a_batch_and_keeps_the_margin(seed):
    rng = np.random.default_rng(seed)
    jacobian, gradient = rng.normal(0, 0.3, (16, 3, 7)), rng.normal(0, 3, (16, 7))
    q = rng.uniform(PANDA.q_min - 0.02, PANDA.q_max + 0.02, (16, 7))  # some within the margin, some beyond a limit
    actions = rng.uniform(-1.0, 1.0, (16, 8))
    bias = bias_action(jacobian, gradient, PANDA)
    scale = bias_scale(actions, bias, PANDA, q=q, limit_margin=LIMIT_MARGIN)
    for i in range(16):
        assert bias_scale(actions[i], bias[i], PANDA, q=q[i], limit_margin=LIMIT_MARGIN) == scale[i]
    executed = actions[:, :7] + scale[:, None] * bias[:, :7]
    towards_high, towards_low = bias[:, :7] > 0, bias[:, :7] < 0
    high_room = np.maximum(LIMIT_RATE * (PANDA.q_max - LIMIT_MARGIN - q), actions[:, :7])
    low_room = np.minimum(-LIMIT_RATE * (q - PANDA.q_min - LIMIT_MARGIN), actions[:, :7])
    assert np.all(executed[towards_high] <= high_room[towards_high] + 1e-12)
    assert np.all(executed[towards_low] >= low_room[towards_low] - 1e-12)
    assert np.all(scale <= bias_scale(actions, bias, PANDA))


def test_the_batched_guard_is_the_single_envs_bit_for_bit():
    robot, q_ref = near_limit_panda(0.15)
    single = [RedundantActionBias(gym.make("psrab/PandaReach-v0", robot=robot), reference_pose=q_ref) for _ in "ab"]
    batch = BatchedRedundantActionBias(
        BatchedArmEnv("reach", 2, robot=robot, reference_pose=q_ref), reference_pose=q_ref
    )
    batch.reset(seed=[0, 1])
    for i, env in enumerate(single):
        env.reset(seed=i)
    rng = np.random.default_rng(0)
    shortened = 0
    for _ in range(20):
        actions = np.concatenate([rng.uniform(-0.3, 0.3, (2, 7)), -np.ones((2, 1))], axis=1)
        _, _, _, _, infos = batch.step(actions)
        for i, env in enumerate(single):
            _, _, _, _, info = env.step(actions[i])
            np.testing.assert_array_equal(info["bias"], infos["bias"][i])
            assert info["bias_scale"] == infos["bias_scale"][i]
        shortened += int(np.sum(infos["bias_scale"] < 1))
    assert shortened > 0  # the guard bound in some steps
    for env in [*single, batch]:
        env.close()


def test_make_arm_env_leaves_the_guard_off_unless_asked():
    off = make_arm_env("reach", None, bias="reference")
    on = make_arm_env("reach", None, bias="reference", bias_limit_margin=0.2)
    assert off.bias.guard is None and on.bias.guard[-1] == 0.2
    assert RedundantActionBias(gym.make("psrab/PandaReach-v0")).bias.guard[-1] == LIMIT_MARGIN
    with pytest.raises(ValueError, match="limit_margin must be finite and >= 0 rad"):
        RedundantActionBias(gym.make("psrab/PandaReach-v0"), limit_margin=-1.0)
    for env in (off, on):
        env.close()


@pytest.mark.parametrize("robot", [PANDA, IIWA14], ids=lambda robot: robot.name)
def test_the_scripted_reacher_succeeds_as_often_with_the_guarded_bias_towards_a_limit(robot):
    episodes = 30
    unbiased = scripted_reach(robot, None, None, episodes)
    for joint in range(robot.dof):
        q_ref = reference_near_limit(robot, joint, 0.05)
        guarded = scripted_reach(robot, q_ref, LIMIT_MARGIN, episodes)
        print(
            f"{robot.name} joint {joint + 1}: reach {unbiased.success:.2f} without the bias, {guarded.success:.2f} "
            f"with it (guarded); joint {joint + 1}'s closest to a limit {guarded.closest[joint]:.3f} rad"
        )
        assert guarded.success >= unbiased.success
        assert guarded.closest[joint] > 0.5 * LIMIT_MARGIN  # off its stop (the reacher may move it into the margin)
