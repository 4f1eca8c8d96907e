"""robosuite (1.5.x): its single-arm robots under the JOINT_VELOCITY controller, described for the bias (an env of
two robots, or a robot of two arms such as Baxter or GR1ArmsOnly, is refused).

``psrab.wrap`` takes a robosuite env (``robosuite.make(...)``, then wrapped in robosuite's ``GymWrapper``) or a
``GymWrapper``; the arm is ``env.robots[0]``'s right arm, the tip its grip site (``eef_site_id``), the model and
data ``env.sim``'s, asked again after each reset (robosuite builds new ones on a hard reset).

robosuite draws a reset's state (the robot's initialization noise, the objects' placement) from its own generator,
``env.rng``, which robosuite's ``GymWrapper.reset(seed=)`` leaves alone (it seeds NumPy's global generator, which
robosuite 1.5.2 does not draw from): :func:`reseed` seeds it, so that one seed gives one reset state.

robosuite 1.5.2's ``JointVelocityController`` cannot be built: its ``__init__`` assigns the flag
``use_torque_compensation`` to ``torque_compensation``, a read-only property (the gravity torques) of its base
class. :func:`joint_velocity_config` installs :class:`FixedJointVelocityController` in its place, which keeps the
flag apart from the torques, and returns a controller config with psrab's units: +-1 action = +-``max_speed``
rad/s per joint.
"""

from __future__ import annotations

import inspect
from typing import Any

import mujoco
import numpy as np
from robosuite.controllers import load_composite_controller_config
from robosuite.controllers.parts import generic
from robosuite.models.robots.robot_model import REGISTERED_ROBOTS
from robosuite.robots import ROBOT_CLASS_MAPPING
from robosuite.wrappers import GymWrapper

from psrab.robot.arm import ArmDescription, JointVelocity
from psrab.robot.panda import PANDA

SINGLE_ARM_ROBOTS = tuple(name for name in ROBOT_CLASS_MAPPING if len(REGISTERED_ROBOTS[name]().arms) == 1)
"""The single-arm robots of the installed robosuite, read from the package: the robots ``robosuite.make`` builds
(``robosuite.robots.ROBOT_CLASS_MAPPING``) whose model has one arm. robosuite 1.5.2 without robosuite_models: IIWA,
Jaco, Kinova3, Panda, Sawyer, UR5e, SpotWithArm, SpotWithArmFloating, PandaOmron, PandaDexRH, PandaDexLH and XArm7,
each biased by ``psrab.wrap``; the Kinova3's continuous joints 1, 3, 5 and 7 (no range in its MJCF) have no limits
(``psrab.robot.limits``)."""

UPRIGHT_POSES = {"Panda": PANDA.upright_pose}
"""Upright poses of the robosuite robots psrab knows (robosuite's Panda has the Franka's joint conventions)."""


class GravityCompensation:
    """What ``JointVelocityController.run_controller`` reads as ``self.torque_compensation``: true when the flag is
    set (``if self.torque_compensation``) and the gravity torques when added (``torques + self.torque_compensation``).
    """

    __array_ufunc__ = None  # numpy hands ``array + self`` to __radd__

    def __init__(self, torques: np.ndarray, enabled: bool):
        self.torques, self.enabled = torques, enabled

    def __bool__(self) -> bool:
        return self.enabled

    def __radd__(self, other: np.ndarray) -> np.ndarray:
        return other + self.torques


class FixedJointVelocityController(generic.JointVelocityController):
    """robosuite's JOINT_VELOCITY controller with ``torque_compensation`` settable (the flag) and readable (the
    gravity torques of the base class when the flag is set)."""

    @property
    def torque_compensation(self) -> GravityCompensation:
        return GravityCompensation(self.sim.data.qfrc_bias[self.qvel_index], self._use_torque_compensation)

    @torque_compensation.setter
    def torque_compensation(self, enabled: bool) -> None:
        self._use_torque_compensation = bool(enabled)


def joint_velocity_config(robot: str = "Panda", max_speed: float = 0.5, kp: float = 3.0) -> dict[str, Any]:
    """A composite controller config for ``robosuite.make(..., controller_configs=...)``: the arm under
    JOINT_VELOCITY (+-1 action = +-``max_speed`` rad/s per joint, velocity gain ``kp`` as robosuite's), the gripper
    as robosuite's default; installs :class:`FixedJointVelocityController` where robosuite's cannot be built."""
    attribute = inspect.getattr_static(generic.JointVelocityController, "torque_compensation", None)
    if isinstance(attribute, property) and attribute.fset is None:  # robosuite's cannot be built (1.5.2)
        generic.JointVelocityController = FixedJointVelocityController  # the factory reads generic.<name> on each build
    config = load_composite_controller_config(controller="BASIC", robot=robot)
    arm = config["body_parts"]["right"]
    config["body_parts"]["right"] = {
        "type": "JOINT_VELOCITY",
        "input_max": 1,
        "input_min": -1,
        "output_max": max_speed,
        "output_min": -max_speed,
        "kp": kp,
        "interpolation": None,
        "gripper": arm.get("gripper", {"type": "GRIP"}),
    }
    return config


def reseed(env: Any, seed: int) -> None:
    """Seed robosuite's own generator (``env.rng``) with ``seed``, in place (the objects holding it, as a placement
    sampler, draw from the new stream): call it before ``env.reset()`` for the reset state of ``seed``.

    ``env`` is a robosuite env or a wrapper of one (robosuite's ``GymWrapper``, ``psrab.wrap``'s).

    Raises:
        TypeError: ``seed`` is not an integer (``numpy.random.default_rng`` would take an array or None silently).
    """
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer):
        raise TypeError(f"seed must be an integer, got {seed!r}")
    _robosuite_env(env).rng.bit_generator.state = np.random.default_rng(int(seed)).bit_generator.state


def gym_env(env: Any) -> GymWrapper:
    """A robosuite env as a Gymnasium env (robosuite's ``GymWrapper``: flat observation, its action spec)."""
    return GymWrapper(env)


def _robosuite_env(env: Any) -> Any:
    """The robosuite env inside a ``GymWrapper`` (or the env itself)."""
    while hasattr(env, "env") and not hasattr(env, "robots"):
        env = env.env
    return env


def _model_data(env: Any) -> tuple[mujoco.MjModel, mujoco.MjData]:
    sim = _robosuite_env(env).sim
    return sim.model._model, sim.data._data


def describe(env: Any) -> ArmDescription:
    """The right arm of ``env.robots[0]`` under JOINT_VELOCITY, as psrab's bias needs it.

    Raises:
        ValueError: the env has more than one robot or the robot more than one arm (naming the robots psrab.wrap
            takes), or the arm is under another controller (naming it and how to get JOINT_VELOCITY).
    """
    inner = _robosuite_env(env)
    supported = f"a single-arm robot, one of {', '.join(SINGLE_ARM_ROBOTS)} (robosuite.make(..., robots='Panda'))"
    if len(inner.robots) != 1:
        names = ", ".join(robot.name for robot in inner.robots)
        raise ValueError(f"the env has {len(inner.robots)} robots ({names}); psrab.wrap biases one: {supported}")
    robot = inner.robots[0]
    if len(robot.arms) != 1:
        raise ValueError(
            f"robosuite robot {robot.name!r} has {len(robot.arms)} arms ({', '.join(robot.arms)}); psrab.wrap biases "
            f"one arm: {supported}"
        )
    controller = robot.part_controllers["right"]
    if not isinstance(controller, generic.JointVelocityController):
        raise ValueError(
            f"robosuite arm {robot.name!r} runs {type(controller).__name__}; psrab.wrap supports JOINT_VELOCITY: "
            "robosuite.make(..., controller_configs=psrab.integrations.robosuite.joint_velocity_config())"
        )
    model = inner.sim.model._model
    start = robot._action_split_indexes["right"][0]
    gripper = robot._action_split_indexes.get("right_gripper")
    scale = np.abs(controller.output_max - controller.output_min) / np.abs(controller.input_max - controller.input_min)
    return ArmDescription(
        name=f"robosuite-{robot.name}",
        model_data=_model_data,
        arm_joints=tuple(robot.robot_joints),
        tip=model.site(robot.eef_site_id["right"]).name,
        control=JointVelocity(),
        action_scale=scale,
        action_slice=slice(start, start + len(robot.robot_joints)),
        gripper_slice=None if gripper is None else slice(*gripper),
        upright_pose=UPRIGHT_POSES.get(robot.name),
    )
