"""The bias on Gymnasium's Pusher-v5 (7 joints under torques): a dynamically consistent nullspace torque that also
cancels what the nullspace motion adds to the tip's acceleration (the joints' damping, the velocity products)."""

from __future__ import annotations

import gymnasium as gym
import mujoco
import numpy as np
import pytest

import psrab
from psrab.bias.arm import MjDataReadout
from psrab.bias.control import torque_bias
from psrab.integrations import describe
from psrab.integrations.gymnasium_mujoco import PUSHER

Q_REF = np.array([0.3, 0.3, 0.3, -0.5, 0.3, -0.5, 0.3])
"""A reference a few tenths of a rad from Pusher's reset pose (all zeros)."""


def _pusher() -> gym.Env:
    return gym.make("Pusher-v5")


def test_pusher_is_recognised_without_a_description():
    assert describe(_pusher()) is PUSHER


def _tip_acceleration(model: mujoco.MjModel, qpos: np.ndarray, qvel: np.ndarray, torque: np.ndarray) -> np.ndarray:
    """MuJoCo's own tip acceleration (3,) m/s^2, ``J qacc + Jdot qd``, at the state (qpos, qvel) under the arm torque
    (7,) N m (forward dynamics on a fresh MjData: the joints' damping and the Coriolis forces included)."""
    data = mujoco.MjData(model)
    data.qpos[:], data.qvel[:], data.qfrc_applied[:7] = qpos, qvel, torque
    mujoco.mj_forward(model, data)
    assert not np.any(
        data.qfrc_constraint[:7]
    )  # no joint limit or contact acts on the arm (the object rests on the table)
    tip = model.body("tips_arm").id
    jacobian, rate = np.zeros((3, model.nv)), np.zeros((3, model.nv))
    mujoco.mj_jacBody(model, data, jacobian, None, tip)
    mujoco.mj_jacDot(model, data, rate, None, data.xpos[tip], tip)
    return jacobian @ data.qacc + rate @ data.qvel


@pytest.mark.parametrize(("stretched", "critic"), [(False, False), (True, False), (False, True)])
def test_the_bias_torque_gives_the_tip_the_acceleration_of_the_motion_without_its_nullspace_part(
    stretched: bool, critic: bool
):
    """tau_b of :func:`torque_bias` at a moving state: MuJoCo's tip acceleration under tau_b equals the one with no
    torque at the velocity qd_t = M^-1 J^T (J M^-1 J^T)^-1 J qd, which moves the tip as qd does, without qd's nullspace
    part. Around Q_REF (with a critic's torque row r too, ``r . tau_b = 0``), and at a stretched pose like Pusher's
    reset, where J M^-1 J^T is near singular (trace((J M^-1 J^T)^-1) ~ 3e6 kg, below ``TORQUE_SINGULAR_MASS``) and
    still inverted exactly."""
    env = psrab.wrap(_pusher(), reference_pose=Q_REF)
    env.reset(seed=1)
    pusher = env.unwrapped
    rng = np.random.default_rng(0)
    qpos, qvel = pusher.data.qpos.copy(), np.zeros(pusher.model.nv)
    if stretched:
        qpos[:7], qvel[:7] = rng.uniform(-1e-3, 0.0, 7), rng.uniform(-0.3, 0.3, 7)  # off the limits at 0
    else:
        qpos[:7], qvel[:7] = Q_REF + rng.uniform(-0.2, 0.2, 7), rng.normal(size=7)
    pusher.set_state(qpos, qvel)
    readout, level = env.bias.readout, PUSHER.control
    rows = readout.task_rows("position")
    gradient = qpos[:7] - Q_REF
    row = np.array([[0.5, -0.1, 0.3, 0.2, -0.6, 0.1, 0.4]]) if critic else None
    torque = torque_bias(level, readout, rows, gradient, 1.0, row, threshold=0.02, max_damping=0.02)
    if row is not None:
        assert abs(row[0] @ torque) < 1e-12 * np.linalg.norm(torque)
    mass = readout.mass_matrix()
    task_velocity = np.linalg.solve(mass, rows.T) @ np.linalg.solve(
        rows @ np.linalg.solve(mass, rows.T), rows @ qvel[:7]
    )
    plain = qvel.copy()
    plain[:7] = task_velocity
    wanted = _tip_acceleration(pusher.model, qpos, plain, np.zeros(7))
    reached = _tip_acceleration(pusher.model, qpos, qvel, torque)
    assert np.max(np.abs(reached - wanted)) < 1e-7 * max(1.0, np.max(np.abs(wanted)))
    assert np.max(np.abs(_tip_acceleration(pusher.model, qpos, qvel, np.zeros(7)) - wanted)) > 1e-3  # can fail
    assert np.max(np.abs(rows @ np.linalg.solve(mass, torque))) > 1e-3  # tau_b is no plain nullspace torque


def test_the_bias_torque_at_the_exactly_singular_reset_pose_is_finite_and_moves_no_tip():
    env = psrab.wrap(_pusher(), reference_pose=Q_REF)
    env.reset(seed=0)  # Pusher resets its arm to all zeros: J_v has no row along the stretched arm
    pusher = env.unwrapped
    pusher.set_state(pusher.data.qpos.copy(), np.zeros(pusher.model.nv))  # at rest: no drift to cancel (s = 0)
    readout = env.bias.readout
    rows = readout.task_rows("position")
    assert np.linalg.matrix_rank(rows) == 2
    torque = torque_bias(PUSHER.control, readout, rows, -Q_REF, 1.0, None, threshold=0.02, max_damping=0.02)
    assert np.all(np.isfinite(torque)) and 1e-3 < np.max(np.abs(torque)) < 2.0
    assert np.max(np.abs(rows @ np.linalg.solve(readout.mass_matrix(), torque))) < 1e-7  # damped by 1 / m_s only


def test_the_mass_matrix_gives_mujocos_joint_accelerations():
    env = _pusher()
    env.reset(seed=0)
    pusher = env.unwrapped
    model, data = pusher.model, pusher.data
    qpos = data.qpos.copy()
    qpos[:7] = Q_REF
    pusher.set_state(qpos, np.zeros(model.nv))  # at rest: no damping or Coriolis force; Pusher has no gravity
    state = MjDataReadout(PUSHER, pusher)
    mass = state.mass_matrix()
    torque = np.array([1.0, -0.5, 0.2, 0.3, -0.1, 0.05, 0.02])
    data.qfrc_applied[:7] = torque
    mujoco.mj_forward(model, data)
    assert np.allclose(data.qacc[:7], np.linalg.solve(mass, torque), rtol=1e-9, atol=1e-9)
    assert np.allclose(mass, mass.T) and np.all(np.linalg.eigvalsh(mass) > 0)


def test_info_carries_psrabs_keys_and_the_learner_keeps_its_action():
    env = psrab.wrap(_pusher(), reference_pose=Q_REF)
    env.reset(seed=0)
    action = np.full(7, 0.5)
    _, _, _, _, info = env.step(action)
    assert set(info) >= {"bias", "bias_scale", "secondary_loss", "l1"}
    assert info["bias"].shape == (7,) and np.any(info["bias"] != 0)
    assert np.all(action == 0.5)
    assert env.action_space == _pusher().action_space and env.observation_space == _pusher().observation_space


def test_pusher_needs_a_reference_pose():
    with pytest.raises(ValueError, match="psrab knows no upright pose of arm 'pusher'"):
        psrab.wrap(_pusher())
