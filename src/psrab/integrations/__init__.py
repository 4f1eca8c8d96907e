"""``psrab.wrap``: the redundant action bias on psrab's own envs and on other people's MuJoCo arm envs.

Every env goes through the one wrapper, ``RedundantActionBias``: psrab's envs read from their simulator (bit for bit
as before), any other env with an arm description (``psrab.robot.arm.ArmDescription``) read from its MjData: given
as ``arm=``, or found by one of the thin adapters below for the envs psrab knows (Gymnasium's Pusher-v5, robosuite,
Gymnasium-Robotics' Franka Kitchen). An adapter's package is imported only when an env of that package is wrapped,
so none of them is a dependency of psrab.
"""

from __future__ import annotations

import importlib
from typing import Any

import gymnasium as gym
import mujoco
import numpy as np

from psrab.bias.objectives import SecondaryObjective
from psrab.bias.wrapper import RedundantActionBias
from psrab.robot.arm import ArmDescription

ADAPTERS = {
    "gymnasium.envs.mujoco": "psrab.integrations.gymnasium_mujoco",
    "robosuite": "psrab.integrations.robosuite",
    "gymnasium_robotics.envs.franka_kitchen": "psrab.integrations.kitchen",
}
"""The module an env's class comes from -> psrab's adapter for it (each has ``describe(env) -> ArmDescription``)."""


def _is_psrab_env(env: Any) -> bool:
    sim = getattr(env.unwrapped, "sim", None)
    return type(env.unwrapped).__module__.startswith("psrab.") and hasattr(sim, "arm_q")


def _has_mujoco(env: Any) -> bool:
    unwrapped = env.unwrapped
    if isinstance(getattr(unwrapped, "model", None), mujoco.MjModel):
        return True
    sim = getattr(unwrapped, "sim", None)  # robosuite: env.sim.model._model
    return sim is not None and hasattr(getattr(sim, "model", None), "_model")


def describe(env: gym.Env) -> ArmDescription:
    """The arm of an env psrab knows (Pusher-v5, robosuite, Franka Kitchen).

    Raises:
        TypeError: ``env`` is not a MuJoCo env.
        ValueError: a MuJoCo env psrab does not know: describe its arm with ``arm=ArmDescription(...)``.
    """
    unwrapped = env.unwrapped
    module = type(unwrapped).__module__
    for prefix, adapter in ADAPTERS.items():
        if module.startswith(prefix):
            arm = importlib.import_module(adapter).describe(unwrapped)
            if arm is not None:
                return arm
    if not _has_mujoco(env):
        raise TypeError(
            f"psrab.wrap needs a MuJoCo env: {type(unwrapped).__qualname__} ({module}) has no MjModel "
            "(env.unwrapped.model)"
        )
    raise ValueError(
        f"psrab does not know the arm of {type(unwrapped).__qualname__} ({module}): describe it with "
        "arm=psrab.robot.arm.ArmDescription(model_data=..., arm_joints=..., tip=..., control=..., action_scale=..., "
        "action_slice=...), see docs/integrations.md"
    )


def wrap(
    env: gym.Env,
    objective: str | SecondaryObjective = "reference",
    step_size: float = 1.0,
    reference_pose: np.ndarray | None = None,
    arm: ArmDescription | None = None,
    **options: Any,
) -> RedundantActionBias:
    """``env`` in ``RedundantActionBias``: a Gymnasium env with the same spaces that executes the biased action
    ``clip(a) + s b`` while the learner keeps its own ``a``; ``info`` adds ``bias``, ``bias_scale``,
    ``secondary_loss`` and ``l1``.

    Args:
        env: a psrab env, an env psrab knows (Gymnasium's Pusher-v5, robosuite's ``GymWrapper`` or a robosuite env,
            Franka Kitchen), or any MuJoCo env with ``arm=``.
        objective: ``"reference"`` (L1 to ``reference_pose``), ``"joint-limits"``, ``"obstacle"`` (obstacles in the
            scene, the arm's ``link_geoms``), or an objective (one built without a robot is bound to the env's arm).
        step_size: alpha (rad/s per unit gradient).
        reference_pose: q_ref (rad, one per arm joint) of ``"reference"`` and of ``info["l1"]``, on every env;
            default the env's own reference pose on psrab's envs (its ``reference_pose``, default the robot's
            upright pose), else the arm's upright pose where psrab knows it (the robosuite and Kitchen Pandas),
            required for ``"reference"`` on any other arm.
        arm: the arm's description, for an env psrab does not know (or to override what it knows).
        options: passed on to ``RedundantActionBias``: ``log_loss``, ``max_speed``, ``task_space``, ``limit_margin``
            (the joint-limit guard, on by default: None turns it off), ``delivery_check`` (joints that do not deliver
            left out of the bias, on by default), ``threshold``, ``max_damping``.
    Raises:
        TypeError: a non-MuJoCo env; ValueError: an unknown env without ``arm``, an arm of fewer than 4 joints, an
            unknown tip or joint name, a missing reference pose, or an option the arm cannot take (``max_speed`` on
            a torque-controlled arm), each naming what to give.
    """
    if not isinstance(env, gym.Env) and type(env).__module__.startswith("robosuite"):
        env = importlib.import_module("psrab.integrations.robosuite").gym_env(env)
    if arm is None and not _is_psrab_env(env):
        arm = describe(env)
    return RedundantActionBias(env, objective, step_size, arm=arm, reference_pose=reference_pose, **options)


__all__ = ["describe", "wrap"]
