"""The bias through position servos (``psrab.robot.arm.PositionServo``, Franka Kitchen): the action that makes the
servos move the joints by the bias velocity, and what the wrapper's delivery check expects of them.

Angles in rad, speeds in rad/s, torques in N m; one env (a ``psrab.bias.arm.MjDataReadout``), not a batch.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from psrab.bias.nullspace import project_onto_nullspace, vector_entries
from psrab.bias.readout import TASK_ROWS, ArmReadout, task_jacobian
from psrab.robot.arm import ControlLevel, PositionServo

_TASK_SPACES = {rows: name for name, rows in TASK_ROWS.items()}
"""The task space of k task rows."""


def _unit(rows: np.ndarray) -> np.ndarray:
    """Each row (c, n) over its length (a zero row stays zero)."""
    length = np.linalg.norm(rows, axis=-1, keepdims=True)
    return rows / np.where(length > 0, length, 1.0)


def servo_bias(
    level: PositionServo,
    readout: ArmReadout,
    task_rows: np.ndarray,
    gradient: np.ndarray,
    constraint_rows: np.ndarray | None,
    step_size: float,
    action_scale: np.ndarray,
    **projector: float,
) -> np.ndarray:
    """The action b (n,) that moves the joints by qd_0 over the period through ``level``'s servos:

        S = PositionServo.delivered_speed(M, u, G),    b = S^-1 qd_0,

    so that the joints' mean velocity changes by ``S b = qd_0`` (M and G = dg/dq read at the current state), to the
    extent that the servos are linear (no actuator saturates: the wrapper keeps the executed action within
    ``level.command_range``). A constraint row c (action units, ``c . b = 0`` wanted) is the joint-velocity row
    ``c S^-1`` (``c . b = (c S^-1) . qd_0``), stacked below the task rows at unit length.

    qd_0 is a midpoint step: ``qd_0 = -alpha N(J_mid) grad L`` with the task rows J_mid taken at
    ``q + qd_1 dt / 2``, halfway along the first guess ``qd_1 = -alpha N(J(q)) grad L``, so that the tip's drift over
    the period is of third order in ``|qd_0 dt|``, not second (J turns as the joints move: on Kitchen's reset, with
    joints moving ~0.04 rad a period, the second-order drift was 0.2-0.3 mm a period).

    A joint the wrapper's delivery check leaves out (its column of the task rows and its entry of grad L zeroed) stays
    out of J_mid and gets ``b_i = 0``: the others solve ``S_mm b_m = qd_0,m`` over the moving joints m alone (S couples
    the joints, so ``S^-1 qd_0`` over all of them would still command it).

    Args:
        readout: the arm's readout (one env, a ``MjDataReadout``), for M, G and the task rows at the midpoint.
        task_rows: J (k, n) at q, rows of the task space ``TASK_ROWS`` names by k; gradient: grad L (n,);
        constraint_rows: (c, n) over the arm's action entries, or None.
        action_scale: u (n,), rad/s of commanded speed per action unit.
    Returns:
        b (n,) in action units.
    """
    kinematics, qpos = readout.kinematics, readout.data.qpos  # type: ignore[attr-defined]
    speed = level.delivered_speed(readout.mass_matrix(), action_scale, kinematics.gravity_stiffness(qpos))
    extra = None if constraint_rows is None else _unit(np.linalg.solve(speed.T, constraint_rows.T).T)

    def velocity(rows: np.ndarray) -> np.ndarray:
        stacked = rows if extra is None else np.concatenate([rows, extra])
        return -step_size * project_onto_nullspace(stacked, gradient, **projector)

    midpoint = qpos.copy()
    midpoint[kinematics.qpos_index] += 0.5 * level.period * velocity(task_rows)
    _, linear, angular = kinematics.state_jacobians(midpoint)
    rows = task_jacobian(linear, angular, _TASK_SPACES[task_rows.shape[-2]])
    columns = np.any(task_rows != 0, axis=-2)
    wanted = velocity(np.where(columns, rows, 0.0))  # a zero column stays zero
    kept = columns | (gradient != 0)  # a joint left out has both zeroed
    bias = np.zeros_like(wanted)
    bias[kept] = np.linalg.solve(speed[np.ix_(kept, kept)], wanted[kept])
    return bias


def commanded_velocity(
    control: ControlLevel, readout: ArmReadout, executed: np.ndarray, speed: np.ndarray
) -> np.ndarray:
    """The joint velocity (*batch, n) rad/s that the executed arm entries ``executed`` (*batch, n; action units) should
    give at a velocity level (the wrapper's delivery check compares it with what the joints do): ``u executed``
    (``speed`` u, (n,)); at ``PositionServo`` also the sag of the load its command does not hold,
    ``u executed - f qfrc_bias / (kp dt)`` (``PositionServo.load_speed``; qfrc_bias the gravity and velocity forces
    of MuJoCo at the arm's joints, read at the step's start), so that a command that holds the arm against gravity
    counts as holding it still."""
    commanded = executed * speed
    if isinstance(control, PositionServo):
        data, dofs = readout.data, readout.kinematics.dof_index  # type: ignore[attr-defined]
        commanded = commanded + control.load_speed(data.qfrc_bias[dofs])
    return commanded


def servo_entries(
    level: PositionServo,
    readout: ArmReadout,
    task_rows: np.ndarray,
    gradient: np.ndarray,
    constraint_rows: np.ndarray | None,
    step_size: float,
    action_scale: np.ndarray,
    threshold: float,
    max_damping: float,
) -> list[Any]:
    """:func:`servo_bias` as the n entries ``psrab.bias.control.bias_entries`` returns; refused for a batch."""
    if readout.batch_shape:
        raise ValueError("a position-servo bias takes one env, not a batch")
    bias = servo_bias(
        level,
        readout,
        task_rows,
        gradient,
        constraint_rows,
        step_size,
        action_scale,
        threshold=threshold,
        max_damping=max_damping,
    )
    return vector_entries(bias)
