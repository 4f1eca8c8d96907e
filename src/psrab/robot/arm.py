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
- :class:`PositionServo`: the same servos modelled from their gains, the joints' damping and the arm's inertia
  (the delivered motion a matrix of the command, ``qd = S(q) a``) and their force range (Franka Kitchen);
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
            on Pusher-v5 the tip moved 0.04-0.11 cm from the unbiased run in 40 zero-action steps from seeds 0-4 at
            k = 5, 0.12-0.25 cm at k = 10, 0.45-0.58 cm at k = 20 (alpha 1; the torque is held over each control
            step while the joints' velocity changes the faster, the higher k).
    """

    velocity_gain: float = 5.0

    def __post_init__(self) -> None:
        if not (np.isfinite(self.velocity_gain) and self.velocity_gain > 0):
            raise ValueError(f"velocity_gain must be finite and > 0 (1/s), got {self.velocity_gain}")

    def joint_speed(self, action_scale: np.ndarray) -> None:
        """None: a torque sets no joint speed."""
        return None


def _exponential(matrix: np.ndarray) -> np.ndarray:
    """exp(A) of a square A by scaling and squaring: Taylor's series to order 12 of ``A / 2^s``, ``|A / 2^s|_1 <= 1/2``
    (remainder below 1e-14 of the result's norm), squared s times. Not ``scipy.linalg.expm``, whose Pade step calls
    threaded BLAS: 26 ms against this 0.05 ms for a 21 x 21 on 2 busy cores (the same result to 3e-12)."""
    norm = float(np.linalg.norm(matrix, 1))
    squarings = max(0, int(np.ceil(np.log2(norm))) + 1) if norm > 0.5 else 0
    scaled = matrix / 2.0**squarings
    result = term = np.eye(len(matrix))
    for order in range(1, 13):
        term = term @ scaled / order
        result = result + term
    for _ in range(squarings):
        result = result @ result
    return result


def _per_joint(what: str, values: Sequence[float]) -> tuple[float, ...]:
    """``values`` as a tuple of floats, each finite and > 0; refused naming ``what`` otherwise."""
    array = np.asarray(values, dtype=float)
    if array.ndim != 1 or array.size == 0 or not np.all(np.isfinite(array) & (array > 0)):
        raise ValueError(f"{what} must be one finite value > 0 per arm joint, got {values}")
    return tuple(float(x) for x in array)


@dataclass(frozen=True)
class PositionServo:
    """Position servos that are given ``ctrl = q + v dt`` once per control period dt (``v = action_scale a``, Franka
    Kitchen), modelled from their gains so that the bias reaches the joints as commanded.

    Joint i's actuator pushes with ``kp_i (ctrl_i - q_i)`` (N m, no velocity gain), clipped to +-F_i; the joint has the
    damping D_i (N m s/rad), the arm the joint-space inertia M(q) (kg m^2, armature included) and the gravity torque
    g(q) of stiffness ``G = dg/dq`` (N m/rad). A change dc (rad) of the command, held over the period, changes the
    joints' motion by x(t) (from the period's start), the response of the linear system

        M x'' + D x' + (K + G) x = K dc    (K = diag(kp), D = diag(D_i)),

    with the state (x, x', dc) and ``A = [[0, I, 0], [-M^-1 (K + G), -M^-1 D, M^-1 K], [0, 0, 0]]``:
    ``exp(A dt)`` gives the period's end from its start, ``x(dt) = Gamma x'(0) + Phi dc`` and
    ``x'(dt) = Gamma' x'(0) + Psi dc``. The next period's ctrl starts again from the joints' q, so what carries over is
    the velocity: under a steady command the joints move by ``(Phi + Gamma (I - Gamma')^-1 Psi) dc`` per period. An
    action a moves ctrl by ``u a dt`` (u = action_scale, rad/s per action unit), so the joints' mean velocity changes
    by ``S a``, ``S = (Phi + Gamma (I - Gamma')^-1 Psi) diag(u)`` (:meth:`delivered_speed`; ``psrab.bias.control``
    gives the bias ``b = S^-1 qd_0``). The loads the servos hold (MuJoCo's ``qfrc_bias``: gravity, velocity terms)
    enter S only through G: the response to dc is linear, and the load itself is what the policy's command holds (or
    not), with or without the bias.

    Without inertia and load (M, G -> 0) S is diagonal, ``f_i u_i`` with ``f_i = 1 - exp(-kp_i dt / D_i)``, the
    fraction of a commanded speed a joint delivers (:meth:`joint_speed`; Kitchen: 0.501 for joints 1-4, 0.617 for
    5-7, where 0.50-0.505 and 0.616-0.625 are measured), and a joint under a load tau_i that its command does not hold
    sags at ``f_i tau_i / (kp_i dt)`` rad/s (:meth:`load_speed`). The model holds while no actuator saturates: at the
    period's start ``ctrl - q = u a dt``, so the executed action must keep ``|a_i| <= F_i / (kp_i dt u_i)``
    (:meth:`command_range`; Kitchen: 0.625 on every joint).

    Attributes:
        stiffness: kp (N m/rad), one per arm joint.
        damping: D (N m s/rad), one per arm joint (the joint's passive damping; the servos have none).
        force_limit: F (N m), one per arm joint (inf: the actuator is not force-limited).
        period: dt (s), the control period over which ctrl is held.
    """

    stiffness: tuple[float, ...]
    damping: tuple[float, ...]
    force_limit: tuple[float, ...]
    period: float

    def __post_init__(self) -> None:
        stiffness = _per_joint("stiffness (kp, N m/rad)", self.stiffness)
        damping = _per_joint("damping (N m s/rad)", self.damping)
        limit = np.asarray(self.force_limit, dtype=float)
        if limit.shape != (len(stiffness),) or not np.all(limit > 0) or np.any(np.isnan(limit)):
            raise ValueError(
                f"force_limit must be one value > 0 (N m; inf: none) per arm joint, {len(stiffness)} of them, got "
                f"{self.force_limit}"
            )
        if len(damping) != len(stiffness):
            raise ValueError(f"damping has {len(damping)} values, stiffness {len(stiffness)}: give one per arm joint")
        if not (np.isfinite(self.period) and self.period > 0):
            raise ValueError(f"period must be finite and > 0 (s), got {self.period}")
        object.__setattr__(self, "stiffness", stiffness)
        object.__setattr__(self, "damping", damping)
        object.__setattr__(self, "force_limit", tuple(float(x) for x in limit))
        object.__setattr__(self, "period", float(self.period))

    def _check(self, action_scale: np.ndarray) -> None:
        if len(self.stiffness) != len(action_scale):
            raise ValueError(f"the servos have {len(self.stiffness)} joints, the arm {len(action_scale)}")

    def fraction(self) -> np.ndarray:
        """f (n,): the share of a commanded speed each joint delivers over a period, without inertia."""
        return 1.0 - np.exp(-np.asarray(self.stiffness) * self.period / np.asarray(self.damping))

    def joint_speed(self, action_scale: np.ndarray) -> np.ndarray:
        """The joint speed (rad/s) one action unit delivers, per joint, without inertia: ``f action_scale`` (n,)."""
        self._check(action_scale)
        return self.fraction() * action_scale

    def command_range(self, action_scale: np.ndarray) -> np.ndarray:
        """The largest executed action (action units, (n,)) that saturates no actuator: ``F / (kp dt u)``."""
        self._check(action_scale)
        return np.asarray(self.force_limit) / (np.asarray(self.stiffness) * self.period * action_scale)

    def load_speed(self, load: np.ndarray) -> np.ndarray:
        """The speed (rad/s, (..., n)) at which the load ``load`` (N m, (..., n), e.g. ``qfrc_bias``) drives the joints
        while the command does not hold it: ``-f load / (kp dt)`` (MuJoCo's sign: the actuator must give +load)."""
        return -self.fraction() * load / (np.asarray(self.stiffness) * self.period)

    def delivered_speed(self, mass: np.ndarray, action_scale: np.ndarray, load_stiffness: np.ndarray) -> np.ndarray:
        """S (n, n): the change of the joints' mean velocity over a period (rad/s) per action unit, for the arm's
        inertia ``mass`` M (n, n) kg m^2 and the load's stiffness ``load_stiffness`` G (n, n) N m/rad at the current
        state (see the class docstring for Phi, here with K + G as the stiffness and the motion a period carries into
        the next, ``S = (Phi + Gamma (I - Gamma')^-1 Psi) diag(u)``)."""
        self._check(action_scale)
        n = len(self.stiffness)
        stiffness = np.diag(self.stiffness)
        system = np.zeros((3 * n, 3 * n))
        system[:n, n : 2 * n] = np.eye(n)
        system[n : 2 * n, :n] = -np.linalg.solve(mass, stiffness + load_stiffness)
        system[n : 2 * n, n : 2 * n] = -np.linalg.solve(mass, np.diag(self.damping))
        system[n : 2 * n, 2 * n :] = np.linalg.solve(mass, stiffness)
        step = _exponential(system * self.period)
        carried = step[:n, n : 2 * n] @ np.linalg.solve(
            np.eye(n) - step[n : 2 * n, n : 2 * n], step[n : 2 * n, 2 * n :]
        )
        return (step[:n, 2 * n :] + carried) * action_scale  # dc = u a dt; per dt


ControlLevel = JointVelocity | VelocityServo | PositionServo | JointTorque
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
        control: how an action reaches the joints: ``JointVelocity()``, ``VelocityServo(...)``, ``PositionServo(...)``,
            ``JointTorque()``.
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
