"""How much of what the nullspace allows the bias got: the secondary loss's minimum at a fixed tip position.

The bias takes one step of ``-alpha N grad L`` per control step, while the policy moves the tip, so at the end of
an episode L is above the least L that the same tip position allows. :func:`nullspace_minimum` finds that least L
by projected descent from the final joint positions, the tip held:

    q <- clip(q - min(1, max_step / |d|_inf) d + J+(q) (p_0 - p(q)), q_min, q_max),  d = step_size N(q) grad L(q)

with the simulator's kinematics (``J = J_v``, ``N = I - J+ J``, J+ the damped pseudo-inverse of
:mod:`psrab.bias.nullspace`): a step down the gradient inside the nullspace, at most ``max_step`` rad per joint
(the nullspace turns with q: a long step leaves it), plus a Gauss-Newton step that takes the tip back to its start
``p_0`` (a nullspace step moves the tip to second order). It stops when no joint moves by more than ``tolerance``
rad in one iteration (or after ``max_iterations``); there the projected gradient ``N grad L`` is ~0 and the tip is
at ``p_0``. A joint at a limit that the step would push beyond it is held for that iteration (its column of J and
its entry of grad L zeroed, so the other joints hold the tip): the minimum is then the one within the limits, and
the projected gradient is that of the free joints.

The L1 optimality gap of an episode set is ``mean L1(q_final) / mean L1(q_min)``: 1 where the bias reached the
nullspace minimum, 2 where L1 is twice what the tip position allows.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from psrab.bias.nullspace import damped_pinv, nullspace_projector
from psrab.bias.objectives import SecondaryObjective
from psrab.robot.description import Robot
from psrab.robot.kinematics import ArmKinematics

STEP_SIZE = 0.5
"""Gradient step (rad per unit of gradient): half the exact step of an L1 with W = I (Hessian I)."""
MAX_STEP = 0.05
"""Largest joint change (rad) of one descent step."""
TOLERANCE = 1e-9
"""Convergence: the largest joint change (rad) of an iteration."""
MAX_ITERATIONS = 5000
"""Iterations after which a configuration is reported as not converged."""


class NullspaceMinimum(NamedTuple):
    """The result of :func:`nullspace_minimum` for B configurations."""

    q: np.ndarray
    """(B, n) rad: the joint positions of the minimum."""
    loss: np.ndarray
    """(B,): the loss there."""
    start_loss: np.ndarray
    """(B,): the loss at the start."""
    tip_drift: np.ndarray
    """(B,) m: distance of the minimum's tip from the start's."""
    projected_gradient: np.ndarray
    """(B,): |N grad L|_2 at the minimum (units of the gradient: rad for L1)."""
    iterations: np.ndarray
    """(B,) int: iterations until the change fell below the tolerance."""
    converged: np.ndarray
    """(B,) bool: the change fell below the tolerance within ``max_iterations``."""


def nullspace_minimum(
    robot: Robot,
    objective: SecondaryObjective,
    q: np.ndarray,
    step_size: float = STEP_SIZE,
    max_step: float = MAX_STEP,
    tolerance: float = TOLERANCE,
    max_iterations: int = MAX_ITERATIONS,
) -> NullspaceMinimum:
    """The least ``objective`` loss at the tip positions of ``q``, by projected descent (see the module docstring).

    Args:
        robot: the arm (its kinematics and joint limits).
        objective: a secondary objective bound to ``robot`` (``ReferencePose(q_ref, robot=robot)`` for L1).
        q: start joint positions (rad), shape (B, n) or (n,), within the limits.
    Returns:
        :class:`NullspaceMinimum`, batched over B (a single q gives a batch of one).
    Raises:
        ValueError: for a q of the wrong shape or outside the limits, or non-positive step sizes or tolerance.
    """
    for name, value in (("step_size", step_size), ("max_step", max_step), ("tolerance", tolerance)):
        if not (np.isfinite(value) and value > 0):
            raise ValueError(f"{name} must be finite and > 0, got {value}")
    q = robot.check_joint_positions(np.atleast_2d(np.asarray(q, dtype=float)), "start joint positions").copy()
    if q.ndim != 2:
        raise ValueError(f"joint positions must have shape (B, {robot.dof}) or ({robot.dof},), got shape {q.shape}")
    kinematics = ArmKinematics(robot.load_model(), robot)
    start_tip = kinematics.tip_position(q)
    start_loss = np.asarray(objective(q)[0], dtype=float)
    iterations = np.zeros(len(q), dtype=int)
    active = np.ones(len(q), dtype=bool)
    for _ in range(max_iterations):
        current = q[active]
        tip, jacobian = kinematics.tip_jacobian(current)
        gradient = objective(current)[1]
        step = _step(
            jacobian, gradient, start_tip[active] - tip, np.ones_like(current, dtype=bool), step_size, max_step
        )
        free = ~(((current <= robot.q_min) & (step < 0)) | ((current >= robot.q_max) & (step > 0)))
        if not free.all():  # a joint at a limit that the step pushes outwards holds still: the others keep the tip
            step = _step(jacobian, gradient, start_tip[active] - tip, free, step_size, max_step)
        updated = np.clip(current + step, robot.q_min, robot.q_max)
        change = np.abs(updated - current).max(axis=-1)
        q[active] = updated
        iterations[active] += 1
        active[active] = change > tolerance
        if not active.any():
            break
    tip, jacobian = kinematics.tip_jacobian(q)
    loss, gradient = objective(q)
    step = _step(jacobian, gradient, start_tip - tip, np.ones_like(q, dtype=bool), step_size, max_step)
    free = ~(((q <= robot.q_min) & (step < 0)) | ((q >= robot.q_max) & (step > 0)))
    projected = (nullspace_projector(jacobian * free[:, None, :]) @ (gradient * free)[..., None])[..., 0]
    return NullspaceMinimum(
        q=q,
        loss=np.asarray(loss, dtype=float),
        start_loss=start_loss,
        tip_drift=np.linalg.norm(tip - start_tip, axis=-1),
        projected_gradient=np.linalg.norm(projected, axis=-1),
        iterations=iterations,
        converged=~active,
    )


def _step(
    jacobian: np.ndarray,
    gradient: np.ndarray,
    tip_error: np.ndarray,
    free: np.ndarray,
    step_size: float,
    max_step: float,
) -> np.ndarray:
    """One iteration's joint change (B, n) in rad: the bounded nullspace descent plus the tip's Gauss-Newton
    correction (tip error (B, 3) in m), moving only the ``free`` joints ((B, n) bool; a held joint's column of J
    and entry of the gradient are zeroed, so the other joints keep the tip)."""
    jacobian = jacobian * free[:, None, :]
    descent = step_size * (nullspace_projector(jacobian) @ (gradient * free)[..., None])[..., 0]
    largest = np.abs(descent).max(axis=-1, keepdims=True)
    descent *= np.minimum(1.0, max_step / np.maximum(largest, np.finfo(float).tiny))
    return (damped_pinv(jacobian) @ tip_error[..., None])[..., 0] - descent
