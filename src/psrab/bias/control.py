"""The bias in action units for each control level (``psrab.robot.arm``: how an action reaches the joints).

Every level starts from the paper's bias velocity ``qd_0 = -alpha N grad L`` (rad/s), N the nullspace projector of
the task rows (``psrab.bias.nullspace``; the tip's J_v in the paper), and gives the env what makes the joints get it:

- velocity levels (``JointVelocity``, ``VelocityServo``), where one action unit moves joint i at u_i rad/s
  (``control.joint_speed(action_scale)``: ``action_scale``, or ``f action_scale`` for servos that deliver the
  fraction f): ``b_i = qd_0,i / u_i``. Computed on entries (Python floats for one env, arrays over a batch; see
  ``psrab.bias.nullspace``), so env i of a batch gets bit for bit what a single env gets;
- ``JointTorque``: a dynamically consistent nullspace torque that drives the joints towards qd_0 and leaves the tip's
  acceleration unchanged (:func:`torque_bias`), ``b = tau_0 / action_scale``.

Constraint rows c (e.g. a critic's grad_a Q, over the arm's action entries) are made orthogonal to b in action units,
``c . b = 0``: for velocity levels they enter the projector as the joint-velocity rows ``c_i / u_i`` (at unit length;
``c . b = sum_i c_i qd_0,i / u_i``), for torques as the torque rows ``c_i / action_scale_i``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from psrab.bias.nullspace import (
    checked_entries,
    matrix_entries,
    project_onto_nullspace,
    projection_entries,
    unit_rows,
    vector_entries,
)
from psrab.bias.readout import ArmReadout
from psrab.robot.arm import ControlLevel, JointTorque


def _unit(rows: np.ndarray) -> np.ndarray:
    """Each row (c, n) over its length (a zero row stays zero)."""
    length = np.linalg.norm(rows, axis=-1, keepdims=True)
    return rows / np.where(length > 0, length, 1.0)


def dynamically_consistent_projection(
    jacobian: np.ndarray,
    mass: np.ndarray,
    torque: np.ndarray,
    torque_rows: np.ndarray | None = None,
    **projector: float,
) -> np.ndarray:
    """The nullspace torque tau_0 = (I - J^T Jbar^T) tau with Jbar = M^-1 J^T (J M^-1 J^T)^-1, the dynamically
    consistent generalised inverse of J (Khatib 1987, "A unified approach for motion and force control of robot
    manipulators: the operational space formulation", eq. 31-33), so that J M^-1 tau_0 = 0: the torque changes no
    tip acceleration (x_dd = J M^-1 tau + ...).

    Computed with the kinematic projector of ``psrab.bias.nullspace``: with M = C C^T (Cholesky) and J_w = J C^-T,
    ``tau_0 = C N(J_w) C^-1 tau``, since J M^-1 J^T = J_w J_w^T and J^T = C J_w^T; N's damping then acts near the
    singular poses of J_w (its threshold in m/(rad sqrt(kg) m)). A torque row r (``r . tau_0 = 0`` wanted) is the
    row ``C^T r`` of the projected coordinates (``r . C y = (C^T r) . y``), stacked below J_w at unit length.

    Args:
        jacobian: the task rows J (k, n), J_v in m/rad for the paper's task.
        mass: the arm's joint-space inertia M (n, n) in kg m^2, symmetric positive definite.
        torque: tau (n,) in N m.
        torque_rows: rows r (c, n) that tau_0 must also be orthogonal to, or None.
    Returns:
        tau_0 (n,) in N m.
    """
    cholesky = np.linalg.cholesky(mass)
    weighted = np.linalg.solve(cholesky, jacobian.T).T  # J C^-T
    if torque_rows is not None:
        weighted = np.concatenate([weighted, _unit(torque_rows @ cholesky)])
    return cholesky @ project_onto_nullspace(weighted, np.linalg.solve(cholesky, torque), **projector)


def torque_bias(
    level: JointTorque,
    readout: ArmReadout,
    task_rows: np.ndarray,
    gradient: np.ndarray,
    step_size: float,
    torque_rows: np.ndarray | None,
    **projector: float,
) -> np.ndarray:
    """The torque that brings the joints' velocity to qd_0 at the rate k = ``level.velocity_gain`` and moves no tip
    acceleration:

        tau_p = k M (qd_0 - qd),    tau_0 = (I - J^T Jbar^T) tau_p    (dynamically consistent),

    with Jbar as in :func:`dynamically_consistent_projection`. First order only: the tip's acceleration is unchanged
    at this state, and what the joints' passive damping and the changing J do with the nullspace motion this starts
    is not compensated.

    Args:
        readout: the arm's readout (one env), for qd (n,) rad/s and M (n, n) kg m^2.
        task_rows: J (k, n); gradient: grad L (n,); torque_rows: as in :func:`dynamically_consistent_projection`.
    Returns:
        tau_0 (n,) in N m.
    """
    mass = readout.mass_matrix()  # type: ignore[attr-defined]
    velocity = -step_size * project_onto_nullspace(task_rows, gradient, **projector)
    posture = level.velocity_gain * mass @ (velocity - readout.qd())
    return dynamically_consistent_projection(task_rows, mass, posture, torque_rows, **projector)


def velocity_bias_entries(
    task_rows: np.ndarray,
    gradient: np.ndarray,
    constraint_rows: np.ndarray | None,
    speed: np.ndarray,
    step_size: float,
    threshold: float,
    max_damping: float,
) -> list[Any]:
    """The n entries of ``b = qd_0 / u`` for a velocity level (floats for one env, arrays (B,) for a batch), with
    ``qd_0 = -alpha N grad L``, N projecting off the task rows (*batch, k, n) and the constraint rows
    (*batch, c, n, over the arm's action entries) as joint-velocity rows ``c_i / u_i`` at unit length; ``speed`` u
    (n,) rad/s per action unit."""
    rows, gradient_entries = checked_entries(task_rows, gradient)
    if constraint_rows is not None:
        rows = rows + unit_rows(matrix_entries(constraint_rows / speed))
    projected = projection_entries(rows, gradient_entries, threshold, max_damping)
    return [-step_size * p / u for p, u in zip(projected, speed.tolist(), strict=True)]


def bias_entries(
    control: ControlLevel,
    readout: ArmReadout,
    task_rows: np.ndarray,
    gradient: np.ndarray,
    constraint_rows: np.ndarray | None,
    step_size: float,
    action_scale: np.ndarray,
    speed: np.ndarray | None,
    threshold: float,
    max_damping: float,
) -> list[Any]:
    """The n entries of the bias b in action units (floats for one env, arrays (B,) for a batch).

    Args:
        control: the arm's control level.
        readout: the arm's readout (the torque level reads qd and M from it).
        task_rows: the task Jacobian (*batch, k, n) at q.
        gradient: the gradient the bias descends (*batch, n).
        constraint_rows: rows (*batch, c, n) over the arm's action entries that b must be orthogonal to, or None.
        step_size: alpha (rad/s per unit gradient).
        action_scale: joint units per action unit (n,).
        speed: ``control.joint_speed(action_scale)``, the joint speed (n,) rad/s of one action unit (None for
            torques), computed once by the caller: it does not change from step to step.
        threshold, max_damping: of the damped pseudo-inverse.
    """
    if speed is None:
        if readout.batch_shape:
            raise ValueError("a joint-torque bias takes one env, not a batch")
        assert isinstance(control, JointTorque)
        torque_rows = None if constraint_rows is None else constraint_rows / action_scale
        tau = torque_bias(
            control, readout, task_rows, gradient, step_size, torque_rows, threshold=threshold, max_damping=max_damping
        )
        return vector_entries(tau / action_scale)
    return velocity_bias_entries(task_rows, gradient, constraint_rows, speed, step_size, threshold, max_damping)
