"""The bias's delivery check (``RedundantActionBias``'s ``delivery_check``): a joint that does not deliver its
commanded velocity (here the Panda's joint 4 resting on its hard stop, pulled past it) is left out of the next step's
nullspace, so the tip stays put under a zero policy action; bit for bit alone and in a batch; off in make_arm_env."""

from __future__ import annotations

import dataclasses

import gymnasium as gym
import mujoco
import numpy as np
import pytest

from psrab.bias import RedundantActionBias
from psrab.bias.wrapper import (
    DELIVERY_FLOOR,
    DELIVERY_SHARE,
    BatchedRedundantActionBias,
    SelfContacts,
    undelivered,
)
from psrab.envs import BatchedArmEnv
from psrab.envs.factory import make_arm_env
from psrab.robot import PANDA, Robot

JOINT = 3
"""The Panda's joint 4, started on its hard stop (the MJCF's upper limit, -0.07 rad)."""
STEPS = 40


def panda_on_its_stop() -> tuple[Robot, np.ndarray]:
    """The Panda started with joint 4 on its MJCF stop, described with a wider upper limit (0.6 rad) so that the
    reference pose may lie beyond the stop: L1 pulls joint 4 into the stop, which delivers nothing, and the other
    joints away from the start pose."""
    start = PANDA.start_pose.copy()
    start[JOINT] = PANDA.q_max[JOINT]
    q_max = PANDA.q_max.copy()
    q_max[JOINT] = 0.6
    q_ref = start + np.array([0.3, -0.3, 0.3, 0.5, 0.3, -0.3, 0.3])
    return dataclasses.replace(PANDA, name="panda-on-its-stop", start_pose=start, q_max=q_max), q_ref


def zero_action_rollout(delivery_check: bool) -> tuple[float, float, float, np.ndarray]:
    """Zero policy actions with the L1 bias (guard off) for ``STEPS`` steps: the tip's offset from its start (m),
    L1 at the start and after, and the stuck joints after the last step (all False without the check)."""
    robot, q_ref = panda_on_its_stop()
    env = RedundantActionBias(
        gym.make("psrab/PandaReach-v0", robot=robot),
        reference_pose=q_ref,
        limit_margin=None,
        delivery_check=delivery_check,
    )
    _, info = env.reset(seed=0)
    start_tip, start_l1 = info["tip_position"], info["l1"]
    for _ in range(STEPS):
        _, _, _, _, info = env.step(np.append(np.zeros(7), -1.0))
    env.close()
    stuck = info.get("stuck_joints", np.zeros(7, dtype=bool))
    return float(np.linalg.norm(info["tip_position"] - start_tip)), start_l1, info["l1"], stuck


def test_a_joint_on_its_stop_is_left_out_and_the_tip_stays_put():
    bare_offset, _, bare_l1, _ = zero_action_rollout(False)
    offset, start_l1, l1, stuck = zero_action_rollout(True)
    print(f"tip offset: without the check {bare_offset * 1e3:.1f} mm, with {offset * 1e3:.2f} mm; L1 {start_l1:.4f}")
    print(f"-> without {bare_l1:.4f}, with {l1:.4f}; stuck {stuck}")
    assert bare_offset > 0.1  # joint 4 does not move, the others do as if it did: the tip wanders off
    assert offset < 0.01  # one step's drift (the step that finds joint 4 stuck) and the stop's rebound
    assert np.array_equal(stuck, np.arange(7) == JOINT)
    assert l1 < 0.9 * start_l1 and bare_l1 > start_l1  # the other joints still descend L1


def test_the_batched_check_is_the_single_envs_bit_for_bit():
    robot, q_ref = panda_on_its_stop()
    options = {"reference_pose": q_ref, "limit_margin": None}
    single = [RedundantActionBias(gym.make("psrab/PandaReach-v0", robot=robot), **options) for _ in "ab"]
    batch = BatchedRedundantActionBias(BatchedArmEnv("reach", 2, robot=robot, reference_pose=q_ref), **options)
    batch.reset(seed=[0, 1])
    for i, env in enumerate(single):
        env.reset(seed=i)
    rng = np.random.default_rng(0)
    for _ in range(15):
        actions = np.concatenate([rng.uniform(-0.05, 0.05, (2, 7)), -np.ones((2, 1))], axis=1)
        _, _, _, _, infos = batch.step(actions)
        for i, env in enumerate(single):
            _, _, _, _, info = env.step(actions[i])
            np.testing.assert_array_equal(info["bias"], infos["bias"][i])
            np.testing.assert_array_equal(info["stuck_joints"], infos["stuck_joints"][i])
    assert infos["stuck_joints"][:, JOINT].all()
    batch.reset(seed=[5, 6], options={"reset_mask": np.array([False, True])})  # only env 1 forgets
    assert batch.bias.stuck is not None
    np.testing.assert_array_equal(batch.bias.stuck, [infos["stuck_joints"][0], np.zeros(7, dtype=bool)])
    for env in [*single, batch]:
        env.close()


def test_undelivered_by_hand():
    share, floor = DELIVERY_SHARE, DELIVERY_FLOOR
    commanded = np.array([0.2, -0.2, 0.2, 0.5 * floor, 0.5 * floor, 0.2, 0.2, 0.2])
    previous = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, -1.0, 0.2])
    delivered = np.array([0.2 * share * 1.01, -0.2 * share * 0.99, -0.01, 0.0, 0.0, 0.3, 0.05, 0.05])
    before = np.array([True, False, False, True, False, True, False, False])
    # 0: from rest, just over the share; 1: just under; 2: the other way; 3, 4: too slow a command to tell, each keeps
    # its state; 5: more than commanded, freed; 6: short of c but most of the way from p = -1 (a servo's lag); 7: at
    # c before the step, a quarter of it after
    expected = [False, True, True, True, False, False, False, True]
    np.testing.assert_array_equal(undelivered(commanded, previous, delivered, before), expected)
    expected[3] = False
    np.testing.assert_array_equal(undelivered(commanded, previous, delivered, None), expected)
    # pinned by a self-contact: stuck where the command gives no evidence (4), the evidence wins where it does (0, 5)
    pinned = np.array([True, False, False, False, True, True, False, False])
    expected[4] = True
    np.testing.assert_array_equal(undelivered(commanded, previous, delivered, None, pinned), expected)


def test_make_arm_env_leaves_the_check_off_unless_asked_and_bad_values_are_refused():
    assert not make_arm_env("reach", None, bias="reference").bias.delivery_check
    assert make_arm_env("reach", None, bias="reference", bias_delivery_check=True).bias.delivery_check
    assert RedundantActionBias(gym.make("psrab/PandaReach-v0")).bias.delivery_check
    with pytest.raises(TypeError, match="delivery_check must be True or False, got 'yes'"):
        RedundantActionBias(gym.make("psrab/PandaReach-v0"), delivery_check="yes")  # type: ignore[arg-type]


def _stuck_after_one_step(task_space: str) -> RedundantActionBias:
    """The Panda on its stop, biased in ``task_space`` (guard off), after one zero-action step: joint 4 found stuck."""
    robot, q_ref = panda_on_its_stop()
    env = RedundantActionBias(
        gym.make("psrab/PandaReach-v0", robot=robot),
        task_space=task_space,
        reference_pose=q_ref,
        limit_margin=None,
    )
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.append(np.zeros(7), -1.0))
    assert np.array_equal(info["stuck_joints"], np.arange(7) == JOINT)
    return env


def test_with_a_joint_stuck_the_bias_is_orthogonal_to_the_task_and_the_constraint_rows():
    env = _stuck_after_one_step("position")
    row = np.random.default_rng(0).normal(size=(1, 8))
    env.constrain_next_step(row)
    jacobian = env.unwrapped.sim.jacobian[0].copy()
    _, _, _, _, info = env.step(np.append(np.zeros(7), -1.0))
    bias = info["bias"][:7]
    assert bias[JOINT] == 0.0 and np.abs(bias).max() > 0.01
    np.testing.assert_allclose(jacobian @ bias, 0.0, atol=1e-12)  # over all 7 columns, the stuck one's included
    assert abs(row[0, :7] @ bias) < 1e-12
    env.close()


def test_with_a_joint_stuck_too_few_joints_for_the_rows_get_no_bias():
    env = _stuck_after_one_step("position-yaw")
    env.constrain_next_step(np.random.default_rng(1).normal(size=(1, 2, 8)).reshape(2, 8))
    _, _, _, _, info = env.step(np.append(np.zeros(7), -1.0))  # 4 task rows and 2 constraint rows, 6 joints that move
    np.testing.assert_array_equal(info["bias"], np.zeros(8))
    env.constrain_next_step(np.random.default_rng(1).normal(size=(1, 8)))  # 5 rows: a 1-D nullspace again
    _, _, _, _, info = env.step(np.append(np.zeros(7), -1.0))
    assert info["bias"][JOINT] == 0.0 and np.abs(info["bias"]).max() > 0
    env.close()


PINNED_ARM = """
<mujoco>
  <worldbody>
    <geom name="floor" type="plane" size="1 1 0.1"/>
    <body name="table" pos="0.6 0 0.1"><geom type="box" size="0.1 0.1 0.1"/></body>
    <body name="base" pos="0 0 0.2">
      <geom type="cylinder" size="0.1 0.1"/>
      <body name="link0" pos="0 0 0.1">
        <joint name="j0" axis="0 0 1"/>
        <geom type="sphere" size="0.05" pos="0 0 -0.02"/>
        <body name="link1" pos="0 0 0.1">
          <joint name="j1" axis="0 1 0"/>
          <geom type="capsule" fromto="0 0 0 0 0 0.3" size="0.03"/>
          <body name="link2" pos="0 0 0.3">
            <joint name="j2" axis="0 1 0"/>
            <geom type="capsule" fromto="0 0 0 0 0 0.3" size="0.03"/>
            <body name="link3" pos="0 0 0.3">
              <joint name="j3" axis="0 1 0"/>
              <geom name="hand" type="sphere" size="0.03" pos="0 0 0.1"/>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
"""
"""A 4-joint arm on a base welded to the world, link0's sphere sunk 2 cm into the base's cylinder (as robosuite's
Sawyer's link0 in its base: MuJoCo's parent filter spares a parent welded to the world)."""


def _pinned_arm(q: list[float]) -> tuple[mujoco.MjModel, mujoco.MjData, list[int]]:
    model = mujoco.MjModel.from_xml_string(PINNED_ARM)
    data = mujoco.MjData(model)
    data.qpos[:] = q
    mujoco.mj_forward(model, data)
    return model, data, [model.joint(f"j{i}").id for i in range(4)]


def _contact_bodies(model: mujoco.MjModel, data: mujoco.MjData) -> set[frozenset[str]]:
    return {frozenset(model.body(model.geom_bodyid[g]).name for g in (c.geom1, c.geom2)) for c in data.contact}


@pytest.mark.parametrize(
    ("q", "touching", "pinned"),
    [
        ([0.0, 0.0, 0.0, 0.0], {"link0", "base"}, [True, False, False, False]),  # link0 in the base: joint 0
        ([0.0, 1.7, 2.1, 0.0], {"link2", "base"}, [True, True, True, False]),  # folded: every joint between them
        ([0.0, 1.1, 1.4, 0.0], {"link3", "table"}, [True, False, False, False]),  # on the table: none more
        ([0.0, 1.9, 0.9, 0.0], {"link3", "world"}, [True, False, False, False]),  # on the floor: none more
    ],
)
def test_a_joint_is_pinned_where_a_link_it_moves_touches_a_body_it_is_attached_to(q, touching, pinned):
    model, data, joints = _pinned_arm(q)
    assert touching in _contact_bodies(model, data)
    np.testing.assert_array_equal(SelfContacts(model, joints)(data), pinned)
