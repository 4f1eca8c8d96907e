"""The scripted controllers solve the Panda tasks: evidence that reach and pick-and-lift are sound.

Success rates are measured on 100 seeded episodes each (env i of the batch is seeded with i, so it
replays exactly the single env reset with ``seed=i``). A few single ``gymnasium.make`` episodes check
that the controllers also drive the registered envs, with actions of shape (8,) within +-1.
"""

from __future__ import annotations

import itertools

import gymnasium as gym
import numpy as np
import pytest

import psrab  # noqa: F401  (registers the environments)
from psrab.envs import BatchedArmEnv, make_task
from psrab.envs.pick_and_lift import CUBE_HALF_SIZE
from psrab.envs.scripted import JacobianReacher, ScriptedPickAndLift, joint_action

EPISODES = 100


def run_batch(task: str, controller, episodes: int = EPISODES, seed: int = 0) -> dict[str, np.ndarray]:
    """Run ``episodes`` full episodes of ``task`` in one batch: per-episode success, first success step and
    action bound, and per-step (T, B) rewards, success and (pick-and-lift) grasp flags and cube heights."""
    env = BatchedArmEnv(task, episodes, nthread=2)
    try:
        env.reset(seed=seed)
        success = np.zeros(episodes, dtype=bool)
        first = np.full(episodes, -1)
        largest = 0.0
        steps: dict[str, list[np.ndarray]] = {"reward": [], "is_success": [], "grasped": [], "cube_z": []}
        for step in range(env.task.episode_steps):
            actions = controller(env)
            assert actions.shape == (episodes, 8)
            largest = max(largest, float(np.max(np.abs(actions))))
            _, reward, _, truncated, info = env.step(actions)
            first[info["is_success"] & ~success] = step
            success |= info["is_success"]
            assert not np.any(info["sim_unstable"])
            steps["reward"].append(reward)
            steps["is_success"].append(info["is_success"])
            if "grasped" in info:
                steps["grasped"].append(info["grasped"])
                steps["cube_z"].append(info["cube_position"][:, 2])
        assert np.all(truncated)
        return {
            "success": success,
            "final": info["is_success"],
            "first": first,
            "largest": np.array(largest),
            **{f"step_{key}": np.array(values) for key, values in steps.items()},
        }
    finally:
        env.close()


@pytest.fixture(scope="module")
def scripted_pick_and_lift() -> dict[str, np.ndarray]:
    return run_batch("pick-and-lift", ScriptedPickAndLift())


def reward_before_and_on_success(result: dict[str, np.ndarray], before: int = 10) -> tuple[np.ndarray, np.ndarray]:
    """Per successful episode: the mean reward per step over the ``before`` steps before its first success, and
    over its success steps."""
    episodes = np.flatnonzero(result["success"] & (result["first"] >= before))
    rewards, on_success = result["step_reward"], result["step_is_success"]
    ahead = np.array([rewards[result["first"][b] - before : result["first"][b], b].mean() for b in episodes])
    during = np.array([rewards[on_success[:, b], b].mean() for b in episodes])
    return ahead, during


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


def test_scripted_pick_and_lift_solves_pick_and_lift(scripted_pick_and_lift):
    result = scripted_pick_and_lift
    rate = result["success"].mean()
    print(
        f"ScriptedPickAndLift: success {rate:.2f} (final step {result['final'].mean():.2f}), "
        f"median first success at step {np.median(result['first'][result['success']]):.0f}"
    )
    assert result["largest"] <= 1.0
    assert rate >= 0.80


def test_pick_and_lift_pays_most_for_success_and_each_phase_at_least_the_one_before(scripted_pick_and_lift):
    """Over the scripted episodes: success steps pay more than the 10 steps before the first success, episode by
    episode, and the mean reward per step does not fall from phase to phase (approach, grasp, lift, success)."""
    result = scripted_pick_and_lift
    ahead, during = reward_before_and_on_success(result)
    rewards, grasped, success = result["step_reward"], result["step_grasped"], result["step_is_success"]
    lifted = result["step_cube_z"] > CUBE_HALF_SIZE + 0.01
    phases = {
        "approach": ~grasped,
        "grasp": grasped & ~lifted & ~success,
        "lift": grasped & lifted & ~success,
        "success": success,
    }
    means = {name: float(rewards[mask].mean()) for name, mask in phases.items()}
    print(
        f"pick-and-lift reward per step: {ahead.mean():.2f} over the 10 steps before success, {during.mean():.2f} on "
        f"success steps ({len(ahead)} episodes); by phase "
        + ", ".join(f"{name} {mean:.2f} ({phases[name].sum()} steps)" for name, mean in means.items())
    )
    assert len(ahead) >= 50
    assert np.all(during > ahead)
    assert all(phases[name].sum() > 100 for name in phases)
    values = list(means.values())
    assert all(later >= earlier for earlier, later in itertools.pairwise(values))


def test_reach_pays_most_for_success():
    result = run_batch("reach", JacobianReacher(gain=2.0))  # a slow approach: 10 steps before success to compare
    ahead, during = reward_before_and_on_success(result)
    print(f"reach reward per step: {ahead.mean():.2f} before success, {during.mean():.2f} on success steps")
    assert len(ahead) >= 50
    assert np.all(during > ahead)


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
    batch = BatchedArmEnv("pick-and-lift", 3, nthread=0)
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


def test_attach_grasp_welds_the_cube_to_the_hand_until_the_gripper_opens():
    """RLBench's grasp (``grasp="attach"``): the scripted controller still solves the task; a welded cube keeps
    its pose in the hand under violent random joint motion, and falls when the gripper opens; a batch of envs,
    each with its own weld pose, replays the single envs exactly."""
    batch = BatchedArmEnv(make_task("pick-and-lift", "panda", grasp="attach"), 30, nthread=2)
    batch.reset(seed=0)
    controller, success = ScriptedPickAndLift(), np.zeros(30, bool)
    for _ in range(100):
        _, _, _, _, info = batch.step(controller(batch))
        success |= info["is_success"]
    assert success.mean() >= 0.8 and batch.sim.attached.all()

    env = gym.make("psrab/PandaPickAndLift-v0", grasp="attach")
    env.reset(seed=3)
    sim, rng, offsets = env.unwrapped.sim, np.random.default_rng(0), []
    hand, cube = sim.model.body("hand").id, sim.model.body("cube").id
    for step in range(100):
        action = controller(env)
        if sim.attached[0] and step > 60:
            action = np.append(rng.uniform(-1, 1, 7), 1.0)  # shake it at full speed, gripper closed
        _, _, _, _, info = env.step(action)
        if sim.attached[0]:
            assert info["grasped"]
            data = sim.sync_data()
            offsets.append(data.xmat[hand].reshape(3, 3).T @ (data.xpos[cube] - data.xpos[hand]))
    drift = np.abs(np.array(offsets) - offsets[0]).max()
    print(f"attach grasp: held {len(offsets)} steps, cube offset in the hand varied by {drift * 1e3:.1f} mm")
    assert len(offsets) > 30 and drift < 0.01
    for _ in range(10):
        _, _, _, _, info = env.step(np.append(np.zeros(7), -1.0))
    assert not sim.attached[0] and not info["grasped"]
    assert info["cube_position"][2] < CUBE_HALF_SIZE + 0.002  # released: back on the table

    batch = BatchedArmEnv(make_task("pick-and-lift", "panda", grasp="attach"), 3, nthread=0)
    batch.reset(seed=5)
    singles = [gym.make("psrab/PandaPickAndLift-v0", grasp="attach") for _ in range(3)]
    for i, single in enumerate(singles):
        single.reset(seed=5 + i)
    for _ in range(80):
        obs, _, _, _, _ = batch.step(controller(batch))
        for i, single in enumerate(singles):
            np.testing.assert_array_equal(single.step(controller(single))[0], obs[i])
    assert batch.sim.attached.any()


def test_unknown_grasp_is_refused():
    with pytest.raises(ValueError, match=r"unknown grasp 'glue'; choose one of \['friction', 'attach'\]"):
        make_task("pick-and-lift", "panda", grasp="glue")
    from psrab.run.config import preset, replace

    with pytest.raises(ValueError, match="grasp = 'attach' applies to pick-and-lift only, not to 'reach'"):
        replace(preset("quick", "td3", "reach"), grasp="attach")
