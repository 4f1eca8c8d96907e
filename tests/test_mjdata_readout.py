"""MjDataReadout across resets: the arm found again only where the env's model or data changed (robosuite's hard
reset builds new ones; Pusher's and psrab's keep theirs), and what it reads is always the current state."""

from __future__ import annotations

import gymnasium as gym
import numpy as np

import psrab  # noqa: F401  (registers the environments)
from psrab.bias.arm import MjDataReadout
from tests.integrations.test_wrap import PANDA_ARM


def _stepped(speed: float) -> gym.Env:
    """psrab's PandaReach after one step at ``speed`` (action units) on every joint."""
    env = gym.make("psrab/PandaReach-v0")
    env.reset(seed=0)
    env.step(np.full(8, speed))
    return env


def test_a_reset_that_keeps_the_model_and_data_keeps_the_arms_kinematics_and_reads_the_new_state():
    env = _stepped(0.3)
    readout = MjDataReadout(PANDA_ARM, env.unwrapped)
    kinematics = readout.kinematics
    env.reset(seed=1)
    readout.refresh(env.unwrapped)
    assert readout.kinematics is kinematics  # no new MjData, no name look-ups: ~0.4 ms a reset on Pusher
    fresh = MjDataReadout(PANDA_ARM, env.unwrapped)
    assert np.array_equal(readout.q(), fresh.q())
    assert np.array_equal(readout.q(), env.unwrapped.sim.arm_q[0])
    assert np.array_equal(readout.task_rows("pose"), fresh.task_rows("pose"))


def test_a_new_model_and_data_are_found_as_after_robosuites_hard_reset():
    env, other = _stepped(0.3), _stepped(-0.3)
    readout = MjDataReadout(PANDA_ARM, env.unwrapped)
    kinematics = readout.kinematics
    readout.refresh(other.unwrapped)
    assert readout.model is other.unwrapped.model and readout.data is other.unwrapped.data
    assert readout.kinematics is not kinematics  # built on the new model
    fresh = MjDataReadout(PANDA_ARM, other.unwrapped)
    assert np.array_equal(readout.q(), other.unwrapped.sim.arm_q[0])
    assert not np.array_equal(readout.q(), MjDataReadout(PANDA_ARM, env.unwrapped).q())
    assert np.array_equal(readout.task_rows("position"), fresh.task_rows("position"))
    assert np.array_equal(readout.qd(), fresh.qd())
