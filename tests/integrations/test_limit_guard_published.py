"""The bias's joint-limit guard on arm models no one here wrote: robosuite's Sawyer, Kinova Gen3 and UR5e
(``psrab.integrations.published_arms``) and robosuite's own iiwa and Panda MJCFs, each loaded through
``Robot.from_mjcf``. With the reference pose 0.05 rad inside a limit, the scripted reacher succeeds as often with the
guarded bias as without it, and the guarded bias leaves the joint off its stop. Run in a venv with robosuite
installed (.ci/run); ``benchmarks/reach_near_limits.py`` measures the same over 100 episodes."""

from __future__ import annotations

import pytest

pytest.importorskip("robosuite", reason="robosuite is tested in its own venv: pip install -e '.[robosuite]'")

from benchmarks.reach_near_limits import ROBOSUITE_TWINS, arm, reference_near_limit, scripted_reach
from psrab.bias.wrapper import LIMIT_MARGIN
from psrab.integrations.published_arms import PUBLISHED_ARMS

ARMS = sorted(PUBLISHED_ARMS) + sorted(ROBOSUITE_TWINS)
EPISODES = 20


@pytest.mark.parametrize("name", ARMS)
def test_the_scripted_reacher_succeeds_as_often_with_the_guarded_bias_towards_a_limit(name):
    robot = arm(name)
    unbiased = scripted_reach(robot, None, None, EPISODES)
    for joint in range(robot.dof):
        q_ref = reference_near_limit(robot, joint, 0.05)
        guarded = scripted_reach(robot, q_ref, LIMIT_MARGIN, EPISODES)
        print(
            f"{name} joint {joint + 1}: reach {unbiased.success:.2f} without the bias, {guarded.success:.2f} with it "
            f"(guarded); joint {joint + 1}'s closest to a limit {guarded.closest[joint]:.3f} rad"
        )
        assert guarded.success >= unbiased.success
        assert guarded.closest[joint] > 0.5 * LIMIT_MARGIN  # off its stop (the reacher may move it into the margin)
