"""How an action reaches an arm's joints, as a strategy that turns the bias into action units.

Each strategy starts from the paper's bias velocity ``qd_0 = -alpha N grad L`` (rad/s; N the nullspace projector
of the tip's J_v, ``psrab.bias.nullspace``) and says what the env's controller must be given for the joints to get
it:
- :class:`JointVelocity`: the action is a joint-velocity set-point (psrab's envs, robosuite JOINT_VELOCITY):
  ``b = qd_0 / action_scale``;
- :class:`VelocityServo`: position servos that integrate a commanded velocity (``ctrl = q + v dt``, Franka
  Kitchen), which deliver only a fraction f of the commanded speed: ``b = qd_0 / (f action_scale)`` per joint;
- :class:`JointTorque`: the action is a joint torque (Gymnasium's Pusher, robosuite JOINT_TORQUE): a dynamically
  consistent nullspace torque that drives the joints towards ``qd_0`` and leaves the tip's acceleration unchanged.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol

import numpy as np

from psrab.bias.nullspace import project_onto_nullspace

if TYPE_CHECKING:
    from psrab.bias.arm import ArmState


def bias_velocity(jacobian: np.ndarray, gradient: np.ndarray, step_size: float, **projector: float) -> np.ndarray:
    """The paper's bias velocity qd_0 = -alpha N grad L (rad/s), shape (n,), for J_v (3, n) and grad L (n,)."""
    return -step_size * project_onto_nullspace(jacobian, gradient, **projector)


class ControlLevel(Protocol):
    """The bias b in action units for one arm state (see the module docstring)."""

    def bias(
        self, state: ArmState, gradient: np.ndarray, step_size: float, action_scale: np.ndarray, **projector: float
    ) -> np.ndarray:
        """b (n,) in action units at the arm's current state, for grad L (n,), alpha (rad/s per unit gradient) and
        the joint units per action unit ``action_scale`` (n,)."""
        ...


@dataclass(frozen=True)
class JointVelocity:
    """The action sets the joints' velocities: ``b = qd_0 / action_scale`` (action_scale in rad/s per unit).

    Assumes the env's controller delivers the commanded velocity (a velocity servo stiff enough, as psrab's and
    robosuite's are), so the joints move by ``qd_0`` and the tip does not (J_v qd_0 = 0)."""

    def bias(
        self, state: ArmState, gradient: np.ndarray, step_size: float, action_scale: np.ndarray, **projector: float
    ) -> np.ndarray:
        _, jacobian = state.tip_jacobian()
        return bias_velocity(jacobian, gradient, step_size, **projector) / action_scale


@dataclass(frozen=True)
class VelocityServo:
    """The action is a velocity that position servos integrate (``ctrl = q + v dt``, as Franka Kitchen), and each
    joint i delivers only the fraction f_i of it (the servos lag): ``b_i = qd_0,i / (f_i action_scale_i)``.

    Attributes:
        delivered_fraction: f, one per arm joint in (0, 1]: the joint's measured velocity over the commanded one
            (``psrab.integrations.measure.delivered_fraction`` measures it on the real env). The joints then move
            by ``qd_0`` to the extent that f is constant; what the servos do at a zero action (a sag under gravity)
            is the env's, the same with and without the bias.
    """

    delivered_fraction: tuple[float, ...]

    def __post_init__(self) -> None:
        fraction = np.asarray(self.delivered_fraction, dtype=float)
        if fraction.ndim != 1 or not np.all((fraction > 0) & (fraction <= 1)):
            raise ValueError(f"delivered_fraction must be one value in (0, 1] per arm joint, got {fraction}")
        object.__setattr__(self, "delivered_fraction", tuple(float(f) for f in fraction))

    def bias(
        self, state: ArmState, gradient: np.ndarray, step_size: float, action_scale: np.ndarray, **projector: float
    ) -> np.ndarray:
        if len(self.delivered_fraction) != len(action_scale):
            raise ValueError(
                f"delivered_fraction has {len(self.delivered_fraction)} values, the arm {len(action_scale)} joints"
            )
        _, jacobian = state.tip_jacobian()
        velocity = bias_velocity(jacobian, gradient, step_size, **projector)
        return velocity / (np.asarray(self.delivered_fraction) * action_scale)


def dynamically_consistent_projection(
    jacobian: np.ndarray, mass: np.ndarray, torque: np.ndarray, **projector: float
) -> np.ndarray:
    """The nullspace torque tau_0 = (I - J^T Jbar^T) tau with Jbar = M^-1 J^T (J M^-1 J^T)^-1, the dynamically
    consistent generalised inverse of J (Khatib 1987, "A unified approach for motion and force control of robot
    manipulators: the operational space formulation", eq. 31-33), so that J M^-1 tau_0 = 0: the torque changes no
    tip acceleration (x_dd = J M^-1 tau + ...).

    Computed with the kinematic projector of ``psrab.bias.nullspace``: with M = C C^T (Cholesky) and J_w = J C^-T,
    ``tau_0 = C N(J_w) C^-1 tau``, since J M^-1 J^T = J_w J_w^T and J^T = C J_w^T; N's damping then acts near the
    singular poses of J_w (its threshold in m/(rad sqrt(kg) m)).

    Args:
        jacobian: J_v (3, n) in m/rad.
        mass: the arm's joint-space inertia M (n, n) in kg m^2, symmetric positive definite.
        torque: tau (n,) in N m.
    Returns:
        tau_0 (n,) in N m.
    """
    cholesky = np.linalg.cholesky(mass)
    weighted = np.linalg.solve(cholesky, jacobian.T).T  # J C^-T
    return cholesky @ project_onto_nullspace(weighted, np.linalg.solve(cholesky, torque), **projector)


@dataclass(frozen=True)
class JointTorque:
    """The action is a joint torque (action_scale in N m per unit): a nullspace torque that brings the joints'
    velocity to the bias velocity qd_0 at the rate ``velocity_gain`` and moves no tip acceleration:

        tau_p = velocity_gain M (qd_0 - qd),    tau_0 = (I - J^T Jbar^T) tau_p    (dynamically consistent),

    with Jbar as in :func:`dynamically_consistent_projection`; ``b = tau_0 / action_scale``. Beyond the paper.
    First order only: the tip's acceleration is unchanged at this state, and what the joints' passive damping and
    the changing J do with the nullspace motion this starts is not compensated.

    Attributes:
        velocity_gain: k (1/s), how fast the joints' velocity follows qd_0 (a time constant of 1/k s); on Pusher-v5
            the tip moved 0.75 cm in 40 zero-action steps at k = 5, 1.05 cm at k = 10, 1.35 cm at k = 20 (alpha 1).
    """

    velocity_gain: float = 5.0

    def __post_init__(self) -> None:
        if not (np.isfinite(self.velocity_gain) and self.velocity_gain > 0):
            raise ValueError(f"velocity_gain must be finite and > 0 (1/s), got {self.velocity_gain}")

    def bias(
        self, state: ArmState, gradient: np.ndarray, step_size: float, action_scale: np.ndarray, **projector: float
    ) -> np.ndarray:
        _, jacobian = state.tip_jacobian()
        mass = state.mass_matrix()
        velocity = bias_velocity(jacobian, gradient, step_size, **projector)
        posture = self.velocity_gain * mass @ (velocity - state.qd())
        return dynamically_consistent_projection(jacobian, mass, posture, **projector) / action_scale
