"""The torque bias on Pusher-v5 keeps the tip where the unbiased run has it (issue 34, item 1): 40 zero-action steps
from each of five reset states against the same steps without the bias, tip at most 2 mm apart and L1 down by at
least 20%. Before the compensation of the joints' damping and of the velocity-product terms, and with the projection
damped at the stretched reset pose, the tips were 0.76-0.89 cm apart (docs/integrations.md gives the terms' shares)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from psrab.integrations.gymnasium_mujoco import PUSHER
from tests.integrations.zero_action_check import zero_action_check

Q_REF = np.array([0.3, 0.3, 0.3, -0.5, 0.3, -0.5, 0.3])
"""The reference pose of configs/pusher.toml (rad), a few tenths of a rad from Pusher's reset pose (all zeros)."""
TIP_OFFSET = 0.002
"""Bound (m) on the tip offset after 40 steps (measured 0.04-0.11 cm over seeds 0-4)."""


def _pusher() -> gym.Env:
    return gym.make("Pusher-v5")


@pytest.mark.parametrize("seed", range(5))
def test_zero_actions_keep_the_tip_within_2_mm_of_the_unbiased_run_and_lower_l1(seed: int) -> None:
    check = zero_action_check(_pusher, PUSHER, Q_REF, seed=seed)
    assert check.tip_offset <= TIP_OFFSET
    assert check.l1_drop >= 0.2  # measured 57-58%
    assert check.unprojected_tip_offset >= 0.05  # the check can fail: 18 cm without the projection
