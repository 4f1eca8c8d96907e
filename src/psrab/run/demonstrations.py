"""Scripted demonstrations in TD3's warm-up buffer (ours; off in the ``paper`` preset).

A run with ``td3.demo_episodes = N`` starts by running the task's scripted controller
(:mod:`psrab.envs.scripted`) through the run's own batched env, bias and reward shaping included, and
adds the transitions of its first N *successful* episodes to the replay buffer. As for the agent's own
experience, the stored action is the controller's UNBIASED action: the bias stays part of the env. The
episode seeds depend on the run seed alone, so runs with and without the bias get demonstrations of the
same task layouts. Failed scripted episodes are dropped. With ``td3.demo_noise`` the controller's joint actions are
perturbed (DART, Laskey et al. 2017), so that the demonstrations also show how it recovers.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from gymnasium.vector import VectorEnv

from psrab.envs.scripted import JacobianReacher, ScriptedPickAndLift
from psrab.learn.replay import ReplayBuffer
from psrab.learn.td3 import TD3Config, n_step_writer
from psrab.learn.vector_env import reset_ended

CONTROLLERS = {
    "reach": JacobianReacher,
    "pick-and-lift": lambda tilt_gain=None: ScriptedPickAndLift(orientation_gain=15.0, tilt_gain=tilt_gain),
}
"""The tasks that have a scripted controller, and how to make it (pick-and-lift's takes ``td3.demo_tilt_gain``).
The pick-and-lift controller turns the hand 3x faster than its default so that it holds the grasp orientation
against the bias (measured on 32 episodes with the upright-reference bias at alpha = 1: success 0.69 against 0.31
with the default gain; 0.97 either way without the bias)."""
MAX_ATTEMPTS_PER_DEMO = 8
"""Scripted episodes tried per demonstration wanted before the collection gives up."""
ROBOSUITE_LIFT = "robosuite:Lift/"
"""How the ids of robosuite's Lift start (``robosuite:Lift/ROBOT...``): its scripted controller is
``psrab.integrations.robosuite_lift_demonstrator``'s, through the run's ``SyncVectorEnv``."""


def check_demonstration_task(task: str) -> None:
    """Refuse demonstrations for a task without a scripted controller (``ValueError`` naming the task)."""
    if task not in CONTROLLERS and not task.startswith(ROBOSUITE_LIFT):
        raise ValueError(
            f"td3.demo_episodes needs a scripted controller, and task {task!r} has none; "
            f"tasks with one: {', '.join(sorted(CONTROLLERS))}, {ROBOSUITE_LIFT}ROBOT"
        )


def make_controller(task: str, tilt_gain: float | None = None) -> Callable[[Any], np.ndarray]:
    """The scripted controller of ``task`` (a function of the run's batched env, ``env.unwrapped``, to actions
    (B, action_size)); pick-and-lift's with ``tilt_gain`` (``td3.demo_tilt_gain``) if given."""
    check_demonstration_task(task)
    if task.startswith(ROBOSUITE_LIFT):
        from psrab.integrations.robosuite_lift_demonstrator import ScriptedLift, batched

        return batched(ScriptedLift())
    return CONTROLLERS[task]() if tilt_gain is None else CONTROLLERS[task](tilt_gain=tilt_gain)


def joint_entries(env: VectorEnv) -> int:
    """How many of the batched env's action entries are joints, the first ones (the rest is the gripper's): psrab's
    arm's ``dof``, or a robosuite task's arm (its actions end with one gripper entry)."""
    sim = getattr(env.unwrapped, "sim", None)
    return sim.robot.dof if sim is not None else env.single_action_space.shape[0] - 1


def perturb_joint_actions(actions: np.ndarray, noise: float, rng: np.random.Generator, joints: int) -> np.ndarray:
    """Actions (B, action_size) with N(0, noise^2) added to their first ``joints`` (joint-velocity) entries and
    clipped to [-1, 1] (DART); the gripper entry is kept. ``noise`` 0 returns ``actions`` itself, drawing nothing."""
    if not noise:
        return actions
    actions = actions.copy()
    actions[:, :joints] = np.clip(actions[:, :joints] + rng.normal(0.0, noise, (len(actions), joints)), -1, 1)
    return actions


def add_demonstrations(
    env: VectorEnv,
    buffer: ReplayBuffer,
    task: str,
    config: TD3Config,
    first_seed: int,
) -> int:
    """Add the transitions of ``config.demo_episodes`` successful scripted episodes of ``task`` to ``buffer``.

    Args:
        env: the run's batched env (a ``VectorEnv`` over a ``BatchedArmEnv``, or a robosuite task's
            ``SyncVectorEnv``; autoreset disabled).
        buffer: the replay buffer; gets ``demo_episodes * episode_steps`` transitions, episode after episode (one
            per env step, also with ``n_step`` > 1: an episode's last ones then span fewer steps).
        task: the task name (a key of ``CONTROLLERS``).
        config: the run's TD3 hyper-parameters: ``demo_episodes``, the successful episodes wanted; ``demo_noise``,
            the std of Gaussian noise on the controller's joint actions (action units; the gripper entry is not
            noised; the buffer stores the executed, noisy actions); ``demo_tilt_gain``, pick-and-lift only: steer
            the hand's tilt at this gain (1/s) in the nullspace of position and yaw (``ScriptedPickAndLift``'s
            ``tilt_gain``; None: the whole orientation is steered); ``n_step`` and ``gamma``: the transitions are
            written as the agent's own (:func:`~psrab.learn.td3.n_step_writer`).
        first_seed: reset seed of the first scripted episode; later ones take the next seeds. It also seeds the
            noise.
    Returns:
        the number of scripted episodes run (successful or not).
    Raises:
        ValueError: for a task without a controller, or if fewer than ``demo_episodes`` of
            ``MAX_ATTEMPTS_PER_DEMO * demo_episodes`` scripted episodes succeed.
    """
    episodes, noise = config.demo_episodes, config.demo_noise
    controller = make_controller(task, config.demo_tilt_gain)
    writer = n_step_writer(buffer, 1, config)
    rng = np.random.default_rng(first_seed)
    joints = joint_entries(env)
    num_envs, added, attempts = int(env.num_envs), 0, 0
    while added < episodes:
        if attempts >= MAX_ATTEMPTS_PER_DEMO * episodes:
            raise ValueError(f"the scripted {task} controller succeeded in {added} of {attempts} episodes only")
        seeds = first_seed + attempts + np.arange(num_envs)
        obs = reset_ended(env, np.ones(num_envs, bool), seeds)
        steps: list[tuple[np.ndarray, ...]] = []
        success, unstable, truncated = (np.zeros(num_envs, bool) for _ in range(3))
        while not truncated.all():
            action = perturb_joint_actions(controller(env.unwrapped), noise, rng, joints)
            next_obs, reward, terminated, truncated, info = env.step(action)
            next_obs = np.asarray(next_obs, np.float32)
            steps.append((obs, action, np.asarray(reward), next_obs, np.asarray(terminated, bool)))
            success |= np.asarray(info["is_success"], bool)
            unstable |= np.asarray(info.get("sim_unstable", False), bool)  # psrab's envs report it
            obs = next_obs
        attempts += num_envs
        for i in np.flatnonzero(success & ~unstable)[: episodes - added]:
            for t, step in enumerate(steps):
                writer.add(*(field[i : i + 1] for field in step), ended=np.array([t == len(steps) - 1]))
            added += 1
    return attempts
