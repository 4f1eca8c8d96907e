"""The scripted controllers solve the Panda tasks: evidence that reach and pick-and-lift are sound.

Success rates are measured on 100 seeded episodes each (env i of the batch is seeded with i, so it
replays exactly the single env reset with ``seed=i``). A few single ``gymnasium.make`` episodes check
that the controllers also drive the registered envs, with actions of shape (8,) within +-1.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import psrab  # noqa: F401  (registers the environments)
from psrab.envs import BatchedPandaEnv
from psrab.envs.scripted import JacobianReacher, ScriptedPickAndLift, joint_action

EPISODES = 100


def run_batch(task: str, controller, episodes: int = EPISODES, seed: int = 0) -> dict[str, np.ndarray]:
    """Run ``episodes`` full episodes of ``task`` in one batch; per-episode success and action bounds."""
    env = BatchedPandaEnv(task, episodes, nthread=2)
    try:
        env.reset(seed=seed)
        success = np.zeros(episodes, dtype=bool)
        first = np.full(episodes, -1)
        largest = 0.0
        for step in range(env.task.episode_steps):
            actions = controller(env)
            assert actions.shape == (episodes, 8)
            largest = max(largest, float(np.max(np.abs(actions))))
            _, _, _, truncated, info = env.step(actions)
            first[info["is_success"] & ~success] = step
            success |= info["is_success"]
            assert not np.any(info["sim_unstable"])
        assert np.all(truncated)
        return {"success": success, "final": info["is_success"], "first": first, "largest": np.array(largest)}
    finally:
        env.close()


def test_joint_action_scales_the_whole_vector():
    qd = np.array([[0.5, -3.0, 1.5, 0.0, 0.0, 0.0, 0.3], [0.2, -0.1, 0.0, 0.0, 0.0, 0.0, 0.4]])
    actions = joint_action(qd, [1.0, -1.0])
    np.testing.assert_allclose(actions[0, :7], qd[0] / 3.0)  # direction kept, largest entry 1
    np.testing.assert_allclose(actions[1, :7], qd[1])  # already within bounds: unchanged
    np.testing.assert_array_equal(actions[:, 7], [1.0, -1.0])


def test_jacobian_reacher_solves_reach():
    result = run_batch("reach", JacobianReacher())
    rate = result["success"].mean()
    print(
        f"JacobianReacher: success {rate:.2f} (final step {result['final'].mean():.2f}), "
        f"median first success at step {np.median(result['first'][result['success']]):.0f}"
    )
    assert result["largest"] <= 1.0
    assert rate >= 0.95


def test_scripted_pick_and_lift_solves_pick_and_lift():
    result = run_batch("pick-and-lift", ScriptedPickAndLift())
    rate = result["success"].mean()
    print(
        f"ScriptedPickAndLift: success {rate:.2f} (final step {result['final'].mean():.2f}), "
        f"median first success at step {np.median(result['first'][result['success']]):.0f}"
    )
    assert result["largest"] <= 1.0
    assert rate >= 0.80


@pytest.mark.parametrize(
    ("env_id", "controller", "seeds"),
    [("psrab/PandaReach-v0", JacobianReacher(), [0, 1, 2]), ("psrab/PandaPickAndLift-v0", ScriptedPickAndLift(), [0])],
)
def test_controllers_drive_single_registered_envs(env_id, controller, seeds):
    env = gym.make(env_id)
    try:
        for seed in seeds:
            env.reset(seed=seed)
            solved, truncated = False, False
            while not truncated:
                action = controller(env)
                assert action.shape == (8,)
                assert np.all(np.abs(action) <= 1.0)
                _, _, _, truncated, info = env.step(action)
                solved |= bool(info["is_success"])
            assert solved, f"{env_id} seed {seed} not solved"
    finally:
        env.close()


def test_single_and_batched_controllers_agree():
    """A batched call equals the single-env calls of the same states (the controllers keep no state)."""
    batch = BatchedPandaEnv("pick-and-lift", 3, nthread=0)
    batch.reset(seed=5)
    controller = ScriptedPickAndLift()
    for _ in range(30):
        batch.step(controller(batch))
    batched = controller(batch)
    for i in range(3):
        single = gym.make("psrab/PandaPickAndLift-v0")
        single.reset(seed=5 + i)
        for _ in range(30):
            single.step(controller(single))
        np.testing.assert_allclose(controller(single), batched[i], atol=1e-9)
        single.close()
    batch.close()
