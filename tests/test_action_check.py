"""One check of the actions stepped: psrab's envs, single and batched, and the bias wrapper on psrab's and on a
described (foreign) arm refuse a wrong shape or a non-finite entry with the same message, naming the shape expected
and what an action holds, and leave the state untouched."""

from __future__ import annotations

import re

import gymnasium as gym
import numpy as np
import pytest

from psrab.bias import BatchedRedundantActionBias, RedundantActionBias
from psrab.envs import BatchedArmEnv
from tests.integrations.test_wrap import PANDA_ARM

PANDA_HOLDS = "7 joint velocities + gripper"


def _refuses(env, action, message: str) -> None:
    """``env.step(action)`` raises ValueError with exactly ``message``, and the physics state is unchanged."""
    sim = env.unwrapped.sim
    state = sim.state.copy()
    with pytest.raises(ValueError, match=f"^{re.escape(message)}$"):
        env.step(action)
    np.testing.assert_array_equal(sim.state, state)


@pytest.mark.parametrize("biased", [False, True])
def test_a_single_env_refuses_a_wrong_shape_and_a_nan_naming_what_an_action_holds(biased):
    env = gym.make("psrab/PandaReach-v0")
    if biased:
        env = RedundantActionBias(env)
    env.reset(seed=1)
    _refuses(env, np.zeros(7), f"action must have shape (8,) ({PANDA_HOLDS}), got shape (7,)")
    action = np.zeros(8)
    action[3] = np.nan
    _refuses(env, action, "action holds nan at index (3,): every entry must be finite")


@pytest.mark.parametrize("biased", [False, True])
def test_a_batched_env_refuses_a_wrong_shape_and_an_inf_naming_what_an_action_holds(biased):
    env = BatchedArmEnv("reach", 2)
    if biased:
        env = BatchedRedundantActionBias(env)
    env.reset(seed=1)
    _refuses(env, np.zeros((2, 7)), f"action must have shape (2, 8) ({PANDA_HOLDS}), got shape (2, 7)")
    actions = np.zeros((2, 8))
    actions[1, 7] = -np.inf
    _refuses(env, actions, "action holds -inf at index (1, 7): every entry must be finite")


def test_the_wrapper_on_a_described_arm_names_the_arms_entries():
    """psrab's Panda env read as a third-party arm: the wrapper knows the arm's entries, not psrab's robot."""
    env = RedundantActionBias(gym.make("psrab/PandaReach-v0"), arm=PANDA_ARM)
    env.reset(seed=1)
    holds = "8 entries, arm 'psrab-panda''s 7 joints at 0:7"
    _refuses(env, np.zeros(9), f"action must have shape (8,) ({holds}), got shape (9,)")
    action = np.zeros(8)
    action[0] = np.inf
    _refuses(env, action, "action holds inf at index (0,): every entry must be finite")
