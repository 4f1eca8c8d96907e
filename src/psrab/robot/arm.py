"""An arm described once, as the bias reads it: joints, tip, action units, control level, limits, upright pose.

:class:`ArmDescription` is the one description of a redundant arm that the bias wrapper
(``psrab.bias.wrapper.RedundantActionBias``) reads. psrab's own ``Robot`` provides one
(:meth:`ArmDescription.of_robot`); for an arm in someone else's MuJoCo env, an adapter of ``psrab.integrations``
(or the user) builds one, with ``model_data`` saying where the env keeps its ``MjModel`` and ``MjData``.

The control level says how an action reaches the joints, as data (the bias's arithmetic for each level lives in
``psrab.bias.control``):

- :class:`JointVelocity`: the action is a joint-velocity set-point, ``qd = action_scale a`` (psrab's envs, robosuite
  JOINT_VELOCITY);
- :class:`VelocityServo`: position servos integrate the commanded velocity (``ctrl = q + v dt``, Franka Kitchen) and
  deliver only the fraction f of it, ``qd = f action_scale a``;
- :class:`JointTorque`: the action is a joint torque, ``tau = action_scale a`` (Gymnasium's Pusher).

Angles in rad, speeds in rad/s, torques in N m.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from psrab.robot.description import MIN_ARM_JOINTS, Robot
from psrab.robot.limits import check_joint_positions


@dataclass(frozen=True)
class JointVelocity:
    """The action sets the joints' velocities: ``qd = action_scale a`` (action_scale in rad/s per action unit).

    Assumes the env's controller delivers the commanded velocity (a velocity servo stiff enough, as psrab's and
    robosuite's are)."""

    def joint_speed(self, action_scale: np.ndarray) -> np.ndarray:
        """The joint speed (rad/s) that one action unit delivers, per joint: ``action_scale`` (n,)."""
        return action_scale


@dataclass(frozen=True)
class VelocityServo:
    """The action is a velocity that position servos integrate (``ctrl = q + v dt``, as Franka Kitchen), and joint i
    delivers only the fraction f_i of it (the servos lag): ``qd_i = f_i action_scale_i a_i``.

    Attributes:
        delivered_fraction: f, one per arm joint in (0, 1]: the joint's measured velocity over the commanded one
            (``psrab.integrations.measure.delivered_fraction`` measures it on the real env). The joints then move
            by the bias velocity to the extent that f is constant; what the servos do at a zero action (a sag under
            gravity) is the env's, the same with and without the bias.
    """

    delivered_fraction: tuple[float, ...]

    def __post_init__(self) -> None:
        fraction = np.asarray(self.delivered_fraction, dtype=float)
        if fraction.ndim != 1 or not np.all((fraction > 0) & (fraction <= 1)):
            raise ValueError(f"delivered_fraction must be one value in (0, 1] per arm joint, got {fraction}")
        object.__setattr__(self, "delivered_fraction", tuple(float(f) for f in fraction))

    def joint_speed(self, action_scale: np.ndarray) -> np.ndarray:
        """The joint speed (rad/s) that one action unit delivers, per joint: ``f action_scale`` (n,)."""
        if len(self.delivered_fraction) != len(action_scale):
            raise ValueError(
                f"delivered_fraction has {len(self.delivered_fraction)} values, the arm {len(action_scale)} joints"
            )
        return np.asarray(self.delivered_fraction) * action_scale


@dataclass(frozen=True)
class JointTorque:
    """The action is a joint torque: ``tau = action_scale a`` (action_scale in N m per action unit). The bias is a
    dynamically consistent nullspace torque that brings the joints' velocity to the bias velocity at the rate
    ``velocity_gain`` (``psrab.bias.control``). Beyond the paper.

    Attributes:
        velocity_gain: k (1/s), how fast the joints' velocity follows the bias velocity (a time constant of 1/k s);
            on Pusher-v5 the tip moved 0.75 cm in 40 zero-action steps at k = 5, 1.05 cm at k = 10, 1.35 cm at
            k = 20 (alpha 1).
    """

    velocity_gain: float = 5.0

    def __post_init__(self) -> None:
        if not (np.isfinite(self.velocity_gain) and self.velocity_gain > 0):
            raise ValueError(f"velocity_gain must be finite and > 0 (1/s), got {self.velocity_gain}")

    def joint_speed(self, action_scale: np.ndarray) -> None:
        """None: a torque sets no joint speed."""
        return None


ControlLevel = JointVelocity | VelocityServo | JointTorque
"""How an action reaches an arm's joints."""

ModelData = Callable[[Any], tuple[Any, Any]]
"""Given the env (its ``unwrapped``), its current ``(mujoco.MjModel, mujoco.MjData)``."""


def gymnasium_model_data(env: Any) -> tuple[Any, Any]:
    """``(env.model, env.data)``: where Gymnasium's MuJoCo envs (and psrab's) keep them."""
    return env.model, env.data


def _check_slice(arm: str, what: str, entries: slice | None, selects: str) -> None:
    """Refuse ``entries`` unless None or a slice of step 1 with integer (or None) ends."""
    if entries is None:
        return
    ends = () if not isinstance(entries, slice) else (entries.start, entries.stop)
    if (
        not isinstance(entries, slice)
        or entries.step not in (None, 1)
        or not all(end is None or isinstance(end, int | np.integer) for end in ends)
    ):
        raise ValueError(f"arm {arm!r}: {what} must select {selects}, a slice of step 1, got {entries!r}")


def _floats(arm: str, what: str, values: Any) -> np.ndarray:
    """``values`` as a new float array, or a ValueError naming them."""
    try:
        return np.array(values, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{what} of arm {arm!r} must be numbers, got {values!r}") from None


def _values(arm: str, what: str, values: Any, n: int, unbounded: float | None = None) -> np.ndarray:
    """``values`` as a read-only float array (n,), each finite or ``unbounded`` (a limit a joint does not have)."""
    array = _floats(arm, what, values)
    allowed = "finite" if unbounded is None else f"finite or {unbounded} (a continuous joint's)"
    if array.shape != (n,) or not np.all(np.isfinite(array) | (array == unbounded)):
        raise ValueError(f"{what} of arm {arm!r} must be {n} values, each {allowed}, got {values}")
    array.setflags(write=False)
    return array


@dataclass(frozen=True, eq=False, kw_only=True)
class ArmDescription:
    """A redundant arm as the bias reads it; every field is checked on construction.

    Attributes:
        name: the arm's name (in messages).
        arm_joints: the arm's joint names, base to tip (hinge or slide, at least 4, distinct).
        tip: the tip's site name, or a body name (its frame origin) where the model has no such site.
        control: how an action reaches the joints: ``JointVelocity()``, ``VelocityServo(...)``, ``JointTorque()``.
        action_scale: joint units per action unit, a scalar or one per arm joint: rad/s for velocity control,
            N m for torques (psrab's Panda: 1 rad/s; robosuite JOINT_VELOCITY: 0.5 rad/s; Kitchen: 2 rad/s;
            Pusher: gear 1 N m); stored as (n,).
        action_slice: the arm's entries of the action, in the order of ``arm_joints``: any slice of step 1 that
            selects n consecutive entries (``slice(0, 7)``, ``slice(None, 7)``, ``slice(0, -2)`` of a 9-entry
            action); checked against the action's size by :meth:`action_indices`.
        gripper_slice: the gripper's entries of the action (never biased), or None.
        q_min, q_max: joint limits (rad), (n,) each: finite, or -inf and +inf for a continuous joint (a hinge that
            turns without end: L1 measures its wrapped angle, joint-limit avoidance leaves it out); None: the joints'
            ranges in the model, -inf and +inf for a hinge without one (``psrab.bias.arm.MjDataReadout`` reads
            them).
        upright_pose: the arm's upright pose (rad, (n,)), the default q_ref of L1; None: psrab knows none.
        qd_max: the joint speeds (rad/s, (n,)) to which the env clips a commanded joint velocity (psrab's envs); the
            bias is then shortened to keep ``clip(a) + s b`` within ``qd_max / action_scale``. None: the env clips
            the action to its action box, and the box binds.
        link_geoms: the arm's collision geoms that ``ObstacleClearance`` keeps away from obstacles (default none:
            name them to use it).
        model_data: the env (unwrapped) -> its current ``(MjModel, MjData)``, asked again after every reset
            (robosuite builds new ones); default ``(env.model, env.data)``. psrab's own envs are read from their
            simulator instead.
    """

    name: str
    arm_joints: tuple[str, ...]
    tip: str
    control: ControlLevel
    action_scale: float | Sequence[float] | np.ndarray
    action_slice: slice
    gripper_slice: slice | None = None
    q_min: Sequence[float] | np.ndarray | None = None
    q_max: Sequence[float] | np.ndarray | None = None
    upright_pose: Sequence[float] | np.ndarray | None = None
    qd_max: Sequence[float] | np.ndarray | None = None
    link_geoms: tuple[str, ...] = ()
    model_data: ModelData = field(default=gymnasium_model_data)

    def __post_init__(self) -> None:
        name = self.name
        object.__setattr__(self, "arm_joints", tuple(self.arm_joints))
        object.__setattr__(self, "link_geoms", tuple(self.link_geoms))
        n = len(self.arm_joints)
        if n < MIN_ARM_JOINTS:
            raise ValueError(
                f"arm {name!r}: need at least {MIN_ARM_JOINTS} arm joints (3 for the tip position plus "
                f"redundancy for the bias), got {n}: {list(self.arm_joints)}"
            )
        if len(set(self.arm_joints)) != n:
            raise ValueError(f"arm {name!r}: arm joints must be distinct, got {list(self.arm_joints)}")
        _check_slice(name, "action_slice", self.action_slice, f"{n} consecutive entries (one per arm joint)")
        _check_slice(name, "gripper_slice", self.gripper_slice, "the gripper's consecutive entries")
        start, stop = self.action_slice.start or 0, self.action_slice.stop
        if start >= 0 and stop is not None and stop >= 0 and stop - start != n:
            raise ValueError(
                f"arm {name!r}: action_slice must select {n} consecutive entries (one per arm joint), "
                f"got {self.action_slice}"
            )
        scale = _floats(name, "action_scale", self.action_scale)
        if scale.shape not in ((), (n,)):
            raise ValueError(
                f"arm {name!r}: action_scale must be a scalar or {n} values (one per arm joint), got shape "
                f"{scale.shape}: {self.action_scale}"
            )
        scale = np.broadcast_to(scale, (n,)).copy()
        if not (np.all(np.isfinite(scale)) and np.all(scale > 0)):
            raise ValueError(f"arm {name!r}: action_scale must be finite and > 0 per joint, got {scale}")
        scale.setflags(write=False)
        object.__setattr__(self, "action_scale", scale)
        self.control.joint_speed(scale)  # a level's own check against the joints (VelocityServo's fractions)
        if (self.q_min is None) != (self.q_max is None):
            raise ValueError(f"arm {name!r}: give both q_min and q_max, or neither (the model's ranges)")
        if self.q_min is not None:
            q_min = _values(name, "q_min", self.q_min, n, -np.inf)
            q_max = _values(name, "q_max", self.q_max, n, np.inf)
            half_open = np.isfinite(q_min) != np.isfinite(q_max)
            if np.any(half_open | (q_min >= q_max)):
                joint = int(np.argmax(half_open | (q_min >= q_max)))
                raise ValueError(
                    f"arm {name!r}, joint {self.arm_joints[joint]!r}: limits [{q_min[joint]}, {q_max[joint]}] rad "
                    "are inverted, empty or half open (need finite q_min < q_max, or -inf and +inf for a continuous "
                    "joint)"
                )
            object.__setattr__(self, "q_min", q_min)
            object.__setattr__(self, "q_max", q_max)
        if self.qd_max is not None:
            qd_max = _values(name, "qd_max", self.qd_max, n)
            if np.any(qd_max <= 0):
                raise ValueError(f"qd_max of arm {name!r} must be > 0 rad/s per joint, got {qd_max}")
            object.__setattr__(self, "qd_max", qd_max)
        if self.upright_pose is not None:
            pose = _values(name, "upright_pose", self.upright_pose, n)
            if self.q_min is not None:
                self.check_joint_positions(pose, "upright_pose")
            object.__setattr__(self, "upright_pose", pose)

    @classmethod
    def of_robot(cls, robot: Robot) -> ArmDescription:
        """psrab's ``robot`` as the bias reads it: joint velocities in units of ``robot.action_scale`` in the first n
        action entries, then its gripper's, clipped by the env to ``robot.qd_max``; the robot's limits, upright
        pose and link geoms."""
        return cls(
            name=robot.name,
            arm_joints=robot.arm_joints,
            tip=robot.tip_site,
            control=JointVelocity(),
            action_scale=robot.action_scale,
            action_slice=slice(0, robot.dof),
            gripper_slice=None if robot.gripper is None else slice(robot.dof, robot.action_size),
            q_min=robot.q_min,
            q_max=robot.q_max,
            upright_pose=robot.upright_pose,
            qd_max=robot.qd_max,
            link_geoms=robot.link_geoms,
        )

    @property
    def dof(self) -> int:
        """Number of arm joints n."""
        return len(self.arm_joints)

    def action_indices(self, action_size: int) -> slice:
        """The arm's entries of an action of ``action_size`` entries, as ``slice(start, start + n)``.

        Raises:
            ValueError: ``action_slice`` does not select n consecutive entries of such an action, or
                ``gripper_slice`` selects none of its entries or some of the arm's.
        """
        start, stop, _ = self.action_slice.indices(action_size)
        if stop - start != self.dof:
            raise ValueError(
                f"arm {self.name!r}: action_slice must select {self.dof} consecutive entries (one per arm joint) of "
                f"the env's {action_size}-entry action, got {self.action_slice}"
            )
        if self.gripper_slice is not None:
            first, last, _ = self.gripper_slice.indices(action_size)
            if last <= first or (first < stop and start < last):
                raise ValueError(
                    f"arm {self.name!r}: gripper_slice must select entries of the env's {action_size}-entry action "
                    f"outside the arm's {start}:{stop}, got {self.gripper_slice} (None: no gripper)"
                )
        return slice(start, stop)

    def check_joint_positions(self, q: Sequence[float] | np.ndarray, what: str = "joint positions") -> np.ndarray:
        """``q`` (..., n) checked finite and within the limits (``psrab.robot.limits.check_joint_positions``).

        Raises:
            ValueError: the limits are not known yet (q_min None: ``MjDataReadout`` fills them from the model).
        """
        if self.q_min is None:
            raise ValueError(f"arm {self.name!r}: its joint limits are read from the model (q_min, q_max unset)")
        return check_joint_positions(q, self.arm_joints, self.q_min, self.q_max, what)
