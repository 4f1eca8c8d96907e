"""Where the tip drift of the torque bias on Pusher-v5 comes from (docs/integrations.md): a third of it is the
projector's damping at Pusher's stretched reset pose, the rest is the first-order projection's own error."""

from __future__ import annotations

import gymnasium as gym
import numpy as np

import psrab

Q_REF = np.array([0.3, 0.3, 0.3, -0.5, 0.3, -0.5, 0.3])
"""The reference pose of docs/integrations.md's Pusher example (rad)."""
STEPS = 40


def _tip_after_zero_actions(**bias: float) -> np.ndarray:
    """The tip (``tips_arm``, m) after 40 zero actions from seed 0; with the bias when ``bias`` holds its options."""
    env = gym.make("Pusher-v5")
    if bias:
        env = psrab.wrap(env, reference_pose=Q_REF, **bias)
    env.reset(seed=0)
    for _ in range(STEPS):
        env.step(np.zeros(7))
    tip = env.unwrapped.data.body("tips_arm").xpos.copy()
    env.close()
    return tip


def test_a_third_of_the_drift_is_the_projectors_damping_at_the_stretched_pose() -> None:
    plain = _tip_after_zero_actions()
    default = np.linalg.norm(_tip_after_zero_actions(threshold=0.02) - plain)  # psrab's default threshold
    undamped = np.linalg.norm(_tip_after_zero_actions(threshold=0.001) - plain)
    assert 0.0072 < default < 0.0080  # measured 0.756 cm
    assert 0.0045 < undamped < 0.0051  # measured 0.480 cm: damped only at the exactly singular first step
    assert 0.3 < 1 - undamped / default < 0.4
