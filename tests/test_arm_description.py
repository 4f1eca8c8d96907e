"""The one arm description (``ArmDescription``): its action slices, and the servo measurement that reads them."""

from __future__ import annotations

import dataclasses

import gymnasium as gym
import numpy as np
import pytest

from psrab.integrations.measure import delivered_fraction
from psrab.robot.arm import ArmDescription
from tests.integrations.test_wrap import PANDA_ARM


def _panda(action_slice: slice) -> ArmDescription:
    """psrab's Panda env described as a third-party arm, its arm entries given by ``action_slice``."""
    return dataclasses.replace(PANDA_ARM, action_slice=action_slice)


@pytest.mark.parametrize("action_slice", [slice(0, 7), slice(None, 7), slice(0, -1), slice(-8, -1)])
def test_every_slice_of_the_arms_seven_entries_is_accepted_and_resolved(action_slice):
    assert _panda(action_slice).action_indices(8) == slice(0, 7)


@pytest.mark.parametrize("action_slice", [slice(0, 7, 2), slice(0, 6), slice(1, -2)])
def test_a_slice_of_other_entries_is_refused_against_the_action(action_slice):
    with pytest.raises(ValueError, match=r"action_slice must select 7 consecutive entries \(one per arm joint\)"):
        _panda(action_slice).action_indices(8)


def test_the_delivered_fraction_reads_an_open_slice_and_closes_every_env_it_builds():
    built: list[gym.Env] = []

    def make_env() -> gym.Env:
        built.append(gym.make("psrab/PandaReach-v0"))
        return built[-1]

    closed = []
    fraction = delivered_fraction(
        lambda: _closing(make_env(), closed), _panda(slice(None, 7)), control_period=0.05, steps=3
    )
    assert fraction.shape == (7,)
    assert np.all((fraction > 0.9) & (fraction < 1.05))  # psrab's stiff velocity servos deliver the command
    assert len(closed) == len(built) == 9  # the action size's, the zero action's and one per joint


def _closing(env: gym.Env, closed: list) -> gym.Env:
    """``env``, noting in ``closed`` when it is closed."""
    close = env.close

    def noted() -> None:
        closed.append(env)
        close()

    env.close = noted
    return env
