"""A Gymnasium env id as a task of ``psrab train``: someone else's MuJoCo arm env, biased by ``psrab.wrap``.

``psrab train td3 Pusher-v5 --bias.objective reference --bias.reference-pose ...`` trains on ``gym.make(id)``
(an id of a package that registers on import is written ``module:Id``, as ``gym.make`` reads it, e.g.
``gymnasium_robotics:FrankaKitchen-v1``). Each env is, from the inside out:

- the env as ``gym.make`` builds it (its time limit included: the episode length is the spec's
  ``max_episode_steps``);
- a Dict observation (Franka Kitchen's ``observation``, ``achieved_goal`` and ``desired_goal``) flattened into one
  vector, its keys sorted, the goals included (:func:`flat_observations`);
- ``psrab.wrap`` with the run's bias, or, for the unbiased agent, ``ArmLosses``, which reports the same L1 and
  secondary loss and changes nothing, so both conditions of a comparison are measured alike;
- ``RescaleAction`` to the box [-1, 1] of psrab's learners (where the env's box is another), so the bias acts in
  the env's own units (Pusher: N m) and the learner stores its own unbiased action in [-1, 1].

A robosuite env is named ``robosuite:ENV/ROBOT[/JOINT_VELOCITY][/horizon=N]`` (``robosuite:Lift/Panda``), which
``psrab.integrations.robosuite_task`` turns into a spec (robosuite is imported only then); a user's own Gymnasium id
of robosuite's ``GymWrapper`` cannot be made by ``gym.make`` (the wrapper hides the spec ``gym.make`` gives its
robosuite env), and is refused naming that form.

Batched, B such envs step in a ``SyncVectorEnv`` with autoreset disabled (``psrab.learn.vector_env``). The env is
built by ``psrab.envs.factory.make_arm_env``, the one env builder, as psrab's own tasks are.
"""

from __future__ import annotations

import difflib
import importlib
from typing import Any

import gymnasium as gym
import numpy as np

from psrab.bias.objectives import SecondaryObjective
from psrab.bias.wrapper import ArmLosses
from psrab.envs.registration import TASKS
from psrab.integrations import describe, wrap

ROBOSUITE_PREFIX = "robosuite:"
"""How the id of a robosuite task starts (``psrab.integrations.robosuite_task``)."""


def is_gymnasium_task(task: str) -> bool:
    """Whether ``task`` names a Gymnasium env (anything but psrab's own task names)."""
    return task not in TASKS


def gymnasium_spec(env_id: str) -> gym.envs.registration.EnvSpec:
    """The registered spec of ``env_id`` (``module:Id`` imports ``module`` first).

    A robosuite task's id (``robosuite:Lift/Panda``) is turned into its spec by
    ``psrab.integrations.robosuite_task.robosuite_spec``.

    Raises:
        ValueError: naming the id, psrab's own tasks, and what was wrong: an unknown id, a module that does not
            import, or an env without ``max_episode_steps`` (psrab's learners need a fixed episode length).
    """
    if env_id.startswith(ROBOSUITE_PREFIX):
        try:
            from psrab.integrations.robosuite_task import robosuite_spec
        except ImportError as error:
            raise ValueError(f"task {env_id!r} needs robosuite: pip install 'psrab[robosuite]' ({error})") from None
        return robosuite_spec(env_id)
    module, _, name = env_id.rpartition(":")
    known = f"a psrab task ({', '.join(TASKS)}) nor a registered Gymnasium id such as Pusher-v5"
    if name.startswith("psrab/"):
        raise ValueError(f"task {env_id!r} is psrab's own: name it by its task name ({', '.join(TASKS)})")
    if module:
        try:
            importlib.import_module(module)
        except ImportError as error:
            raise ValueError(f"task {env_id!r}: module {module!r} does not import ({error})") from None
    try:
        spec = gym.spec(name)
    except gym.error.Error as error:
        close = difflib.get_close_matches(env_id, TASKS, n=1)
        hint = f"; did you mean psrab's {close[0]!r}?" if close else ""
        raise ValueError(f"task {env_id!r} is neither {known} ({error}){hint}") from None
    if not spec.max_episode_steps:
        raise ValueError(
            f"Gymnasium env {env_id!r} has no max_episode_steps; psrab's learners need episodes of fixed length"
        )
    return spec


def flat_observations(env: gym.Env, env_id: str) -> gym.Env:
    """``env`` with the flat Box observation psrab's learners take: a Dict observation (goal-conditioned envs' own
    ``observation``, ``achieved_goal`` and ``desired_goal``, nested Dicts as Franka Kitchen's) flattened into one
    vector by Gymnasium's ``FlattenObservation``, its keys in sorted order at every level (the order of Gymnasium's
    ``Dict`` space), the goals included; a 1-D Box as it is.

    Raises:
        ValueError: any other observation space (e.g. an image), naming ``env_id`` and the space.
    """
    if isinstance(env.observation_space, gym.spaces.Dict):
        env = gym.wrappers.FlattenObservation(env)
    observations = env.observation_space
    if not (isinstance(observations, gym.spaces.Box) and len(observations.shape) == 1):
        raise ValueError(
            f"Gymnasium env {env_id!r}: psrab's learners take a flat Box observation (or a Dict of them), got "
            f"{observations}; register an id whose env flattens it (gymnasium.wrappers.FlattenObservation)"
        )
    return env


def gymnasium_env(
    env_id: str,
    objective: str | SecondaryObjective | None,
    reference_pose: np.ndarray | None,
    bias_options: dict[str, Any],
    make_options: dict[str, Any],
) -> gym.Env:
    """One env of ``env_id`` as a psrab task (see the module docstring): ``gym.make(env_id, **make_options)``, its
    observations flat (:func:`flat_observations`), biased by ``psrab.wrap`` towards ``objective`` (a name or an
    objective, with ``bias_options``: ``step_size``, ``log_loss``, ``max_speed``, ``task_space``) or, ``objective``
    None, measured by ``ArmLosses`` (L1 to ``reference_pose``, rad (n,)), its actions rescaled to [-1, 1]. Built by
    ``psrab.envs.factory.make_arm_env``, which checks the id first (:func:`gymnasium_spec`)."""
    spec = gymnasium_spec(env_id)
    try:
        env = gym.make(spec, **make_options)
    except AssertionError:  # gym.make's ``assert env.spec is not None``: robosuite's GymWrapper among others
        _refuse_robosuite_gymwrapper(env_id, spec)
        raise
    try:
        env = flat_observations(env, env_id)
        if objective is None:
            env = ArmLosses(env, describe(env), "reference", reference_pose)
        else:
            env = wrap(env, objective, reference_pose=reference_pose, **bias_options)
    except (TypeError, ValueError):
        env.close()
        raise
    space = env.action_space
    if not (np.all(space.low == -1.0) and np.all(space.high == 1.0)):
        unit = np.ones(space.shape, dtype=space.dtype)
        env = gym.wrappers.RescaleAction(env, -unit, unit)
    return env


def _refuse_robosuite_gymwrapper(env_id: str, spec: gym.envs.registration.EnvSpec) -> None:
    """Raise a ValueError naming the robosuite id form when ``spec``'s env is robosuite's ``GymWrapper`` (whose
    ``env.spec`` stays None after ``gym.make`` sets its robosuite env's); return otherwise."""
    entry = spec.entry_point
    env = (entry if callable(entry) else gym.envs.registration.load_env_creator(entry))(**spec.kwargs)
    inner = env.unwrapped
    try:
        if not type(inner).__module__.startswith("robosuite."):
            return
        form = f"robosuite:{type(inner).__name__}/{inner.robots[0].name}/horizon={spec.max_episode_steps}"
    finally:
        env.close()
    raise ValueError(
        f"Gymnasium id {env_id!r} builds robosuite's GymWrapper, which gym.make cannot give a spec; name the task "
        f"{form} instead (robosuite:ENV/ROBOT[/JOINT_VELOCITY][/horizon=N], psrab.integrations.robosuite_task)"
    ) from None


def gymnasium_episode_steps(env_id: str) -> int:
    """Steps of an episode of ``env_id``: its spec's ``max_episode_steps``."""
    return int(gymnasium_spec(env_id).max_episode_steps)
