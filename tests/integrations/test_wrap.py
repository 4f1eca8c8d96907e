"""psrab.wrap: psrab's own envs bit-identical to RedundantActionBias, a described arm, and the errors."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import gymnasium as gym
import numpy as np
import pytest

import psrab
from psrab.bias import RedundantActionBias, ReferencePose
from psrab.integrations.gymnasium_mujoco import PUSHER
from psrab.robot import PANDA
from psrab.robot.arm import ArmDescription, JointVelocity
from tests.integrations.zero_action_check import zero_action_check

PANDA_ARM = ArmDescription(
    name="psrab-panda",
    model_data=lambda env: (env.model, env.data),
    arm_joints=PANDA.arm_joints,
    tip=PANDA.tip_site,
    control=JointVelocity(),
    action_scale=PANDA.action_scale,
    action_slice=slice(0, 7),
    gripper_slice=slice(7, 8),
    upright_pose=PANDA.upright_pose,
)
"""psrab's own Panda env described as a third-party arm would be."""


def _rollout(env: gym.Env, steps: int = 30) -> list:
    rng = np.random.default_rng(3)
    out = [env.reset(seed=5)]
    for _ in range(steps):
        out.append(env.step(np.append(rng.uniform(-1, 1, 7), rng.uniform(-1, 1))))
    return out


def _same(a, b) -> bool:
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, tuple | list):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b, strict=True))
    return np.array_equal(np.asarray(a), np.asarray(b))


@pytest.mark.parametrize("objective", ["reference", "joint-limits"])
def test_psrabs_own_env_goes_through_redundant_action_bias_bit_for_bit(objective):
    wrapped = psrab.wrap(gym.make("psrab/PandaReach-v0"), objective, step_size=0.7)
    assert isinstance(wrapped, RedundantActionBias)
    plain = RedundantActionBias(gym.make("psrab/PandaReach-v0"), objective, step_size=0.7)
    assert _same(_rollout(wrapped), _rollout(plain))


def test_a_reference_pose_on_psrabs_env_is_the_objectives_q_ref():
    q_ref = PANDA.upright_pose + 0.1
    wrapped = psrab.wrap(gym.make("psrab/PandaReach-v0"), reference_pose=q_ref)
    plain = RedundantActionBias(gym.make("psrab/PandaReach-v0"), ReferencePose(q_ref=q_ref), reference_pose=q_ref)
    assert _same(_rollout(wrapped), _rollout(plain))


def test_psrabs_env_described_as_a_third_party_arm_gets_the_same_bias():
    described = psrab.wrap(gym.make("psrab/PandaReach-v0"), arm=PANDA_ARM, step_size=0.5)
    assert isinstance(described, RedundantActionBias)
    plain = RedundantActionBias(gym.make("psrab/PandaReach-v0"), step_size=0.5)
    described.reset(seed=2)
    plain.reset(seed=2)
    for _ in range(20):  # a zero policy action: no limit binds in either
        _, _, _, _, ours = described.step(np.zeros(8))
        _, _, _, _, theirs = plain.step(np.zeros(8))
        assert np.allclose(ours["bias"], theirs["bias"], rtol=0, atol=1e-12)
        assert ours["secondary_loss"] == pytest.approx(theirs["secondary_loss"], abs=1e-12)
    assert ours["bias"][7] == 0  # the gripper is never biased


def test_a_described_velocity_arm_keeps_its_tip_while_l1_falls():
    q_ref = PANDA.start_pose + np.array([0.3, -0.3, 0.3, -0.3, 0.3, 0.3, -0.3])
    check = zero_action_check(lambda: gym.make("psrab/PandaReach-v0"), PANDA_ARM, q_ref)
    assert check.tip_offset < 0.01
    assert check.l1_drop >= 0.2
    assert check.unprojected_tip_offset >= 0.05


def test_the_bias_stays_in_the_box_and_only_the_bias_is_shortened():
    env = psrab.wrap(gym.make("psrab/PandaReach-v0"), arm=PANDA_ARM, step_size=20.0)
    env.reset(seed=0)
    action = np.array([0.99, -0.99, 0.99, -0.99, 0.99, -0.99, 0.99, 1.0])
    _, _, _, _, info = env.step(action)
    executed = action[:7] + info["bias"][:7]
    assert 0 <= info["bias_scale"] < 1
    assert np.max(np.abs(executed)) == pytest.approx(1.0, abs=1e-12)


def test_a_non_mujoco_env_is_refused():
    with pytest.raises(TypeError, match=r"psrab\.wrap needs a MuJoCo env: CartPoleEnv"):
        psrab.wrap(gym.make("CartPole-v1"))


def test_an_unknown_mujoco_env_without_a_description_is_refused():
    with pytest.raises(
        ValueError, match=r"psrab does not know the arm of ReacherEnv .*arm=psrab.robot.arm.ArmDescription"
    ):
        psrab.wrap(gym.make("Reacher-v5"))


def test_an_arm_of_fewer_than_4_joints_is_refused():
    with pytest.raises(ValueError, match="need at least 4 arm joints"):
        dataclasses.replace(PUSHER, arm_joints=PUSHER.arm_joints[:3], action_slice=slice(0, 3))


def test_an_unknown_tip_is_refused_with_the_models_names():
    arm = dataclasses.replace(PUSHER, tip="gripper")
    with pytest.raises(ValueError, match=r"no site or body 'gripper' for the tip; .*'tips_arm'"):
        psrab.wrap(gym.make("Pusher-v5"), arm=arm, reference_pose=np.zeros(7) - 0.1)


def test_an_unknown_joint_is_refused_with_the_models_names():
    arm = dataclasses.replace(PUSHER, arm_joints=("j1", *PUSHER.arm_joints[1:]))
    with pytest.raises(ValueError, match=r"no joint 'j1'; its joints are \['r_shoulder_pan_joint'"):
        psrab.wrap(gym.make("Pusher-v5"), arm=arm, reference_pose=np.zeros(7) - 0.1)


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"action_scale": np.ones(6)}, r"action_scale must be a scalar or 7 values \(one per arm joint\), got shape"),
        ({"action_scale": [[1.0] * 7] * 2}, r"action_scale must be a scalar or 7 values .*got shape \(2, 7\)"),
        ({"action_scale": "fast"}, "action_scale of arm 'pusher' must be numbers, got 'fast'"),
        ({"gripper_slice": slice(5, 7)}, "gripper_slice must select entries of the env's 7-entry action outside"),
        ({"gripper_slice": slice(7, 9)}, "gripper_slice must select entries of the env's 7-entry action outside"),
        ({"q_min": np.full(7, -np.inf), "q_max": np.full(7, 2.0)}, "limits .-inf, 2.0. rad are .*half open"),
    ],
)
def test_an_arm_that_does_not_fit_is_refused_naming_what_to_pass(change, message):
    with pytest.raises(ValueError, match=message):
        psrab.wrap(gym.make("Pusher-v5"), arm=dataclasses.replace(PUSHER, **change), reference_pose=np.zeros(7) - 0.1)


def _l1_after_steps(env: gym.Env, q_of: Callable[[gym.Env], np.ndarray], steps: int = 3) -> tuple[list, list]:
    """``info["l1"]`` after a reset and ``steps`` zero-action steps, and the arm's q after each."""
    _, info = env.reset(seed=4)
    reported, q = [info.get("l1")], [q_of(env)]
    for _ in range(steps):
        _, _, _, _, info = env.step(np.zeros(env.action_space.shape))
        reported.append(info["l1"])
        q.append(q_of(env))
    return reported, q


@pytest.mark.parametrize("objective", ["reference", "joint-limits"])
def test_l1_is_to_the_reference_pose_given_on_psrabs_envs_as_on_others(objective):
    q_ref = PANDA.upright_pose + 0.1
    env = psrab.wrap(gym.make("psrab/PandaReach-v0"), objective, reference_pose=q_ref)
    reported, q = _l1_after_steps(env, lambda e: e.unwrapped.sim.arm_q[0])
    for l1, qi in zip(reported[1:], q[1:], strict=True):
        assert float(l1) == pytest.approx(0.5 * np.sum((qi - q_ref) ** 2), rel=1e-12)
    pusher_ref = np.array([0.3, 0.3, 0.3, -0.5, 0.3, -0.5, 0.3])
    pusher = psrab.wrap(gym.make("Pusher-v5"), objective, reference_pose=pusher_ref)
    reported, q = _l1_after_steps(pusher, lambda e: e.unwrapped.data.qpos[:7].copy())
    for l1, qi in zip(reported, q, strict=True):
        assert float(l1) == pytest.approx(0.5 * np.sum((qi - pusher_ref) ** 2), rel=1e-12)


def test_without_a_reference_pose_l1_stays_the_envs_own():
    q_env = PANDA.upright_pose - 0.1  # the env's own reference pose (make_arm_env's reference_pose)
    wrapped = psrab.wrap(gym.make("psrab/PandaReach-v0", reference_pose=q_env), "joint-limits", step_size=0.0)
    plain = gym.make("psrab/PandaReach-v0", reference_pose=q_env)
    ours, _ = _l1_after_steps(wrapped, lambda e: None)
    theirs, _ = _l1_after_steps(plain, lambda e: None)
    assert _same(ours[1:], theirs[1:])


@pytest.mark.parametrize(
    ("options", "critic"),
    [
        ({"task_space": "pose"}, False),
        ({"task_space": "position-yaw", "max_speed": 0.05}, True),
        ({"max_speed": 0.02}, True),
    ],
)
def test_every_option_on_a_described_arm_gives_psrabs_own_bias(options, critic):
    described = psrab.wrap(gym.make("psrab/PandaReach-v0"), arm=PANDA_ARM, step_size=0.5, **options)
    plain = RedundantActionBias(gym.make("psrab/PandaReach-v0"), step_size=0.5, **options)
    described.reset(seed=2)
    plain.reset(seed=2)
    row = np.array([[0.3, -0.2, 0.5, 0.1, -0.4, 0.2, 0.6, 0.9]])  # a critic's gradient, say
    for t in range(10):
        if critic and t % 2:
            described.constrain_next_step(row)
            plain.constrain_next_step(row)
        _, _, _, _, ours = described.step(np.zeros(8))
        _, _, _, _, theirs = plain.step(np.zeros(8))
        assert np.allclose(ours["bias"], theirs["bias"], rtol=0, atol=1e-12)
        assert ours["bias_scale"] == pytest.approx(theirs["bias_scale"], abs=1e-12)
        if critic and t % 2:
            assert abs(row[0] @ ours["bias"]) < 1e-12
    assert np.max(np.abs(ours["bias"])) > 1e-4  # the bias acted


def test_a_critic_row_and_a_task_space_on_a_torque_arm():
    q_ref = np.array([0.3, 0.3, 0.3, -0.5, 0.3, -0.5, 0.3])
    env = psrab.wrap(gym.make("Pusher-v5"), reference_pose=q_ref + 0.2, task_space="position-yaw")
    env.reset(seed=1)
    pusher = env.unwrapped  # away from the stretched (singular) reset pose, where the projector is damped
    qpos = pusher.data.qpos.copy()
    qpos[:7] = q_ref
    pusher.set_state(qpos, np.zeros(pusher.model.nv))
    env.step(np.zeros(7))
    pusher.set_state(pusher.data.qpos.copy(), np.zeros(pusher.model.nv))  # at rest: no nullspace motion to cancel
    row = np.array([[0.5, -0.1, 0.3, 0.2, -0.6, 0.1, 0.4]])
    env.constrain_next_step(row)
    readout = env.bias.readout
    jacobian, mass = readout.task_rows("position-yaw"), readout.mass_matrix()
    _, _, _, _, info = env.step(np.zeros(7))
    assert abs(row[0] @ info["bias"]) < 1e-9 * np.linalg.norm(info["bias"])
    assert np.max(np.abs(jacobian @ np.linalg.solve(mass, info["bias"]))) < 1e-9  # gear 1: b is the torque
    assert np.max(np.abs(info["bias"])) > 1e-3


def test_max_speed_on_a_torque_arm_is_refused_by_name():
    with pytest.raises(
        ValueError, match=r"max_speed caps the bias's joint speed, but arm 'pusher' is under JointTorque"
    ):
        psrab.wrap(gym.make("Pusher-v5"), reference_pose=np.zeros(7), max_speed=0.1)


@pytest.mark.parametrize(
    ("option", "message"),
    [
        ({"step_size": np.ones(7)}, r"step_size \(alpha\) must be one real number"),
        ({"max_speed": np.ones(3)}, "max_speed must be one real number"),
        ({"max_speed": "fast"}, "max_speed must be one real number"),
        ({"threshold": -1.0}, "threshold must be finite and > 0"),
        ({"max_damping": float("nan")}, "max_damping must be finite and >= 0"),
        ({"limit_margin": [0.1, 0.2]}, "limit_margin must be one real number"),
    ],
)
def test_a_bias_option_that_is_not_one_valid_number_is_refused_naming_it(option, message):
    env = gym.make("psrab/PandaReach-v0")
    with pytest.raises(ValueError, match=message):
        psrab.wrap(env, **option)
    env.close()
