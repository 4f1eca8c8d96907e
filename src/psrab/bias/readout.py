"""The readout protocol: what the one bias wrapper reads of an arm, and psrab's simulator as one.

A readout answers, at the arm's current state (after the env's last reset or step):

- ``q()``: the arm's joint positions, (*batch, n) rad;
- ``task_rows(task_space)``: the task Jacobian whose nullspace the bias lies in (``psrab.bias.task_space``),
  (*batch, k, n): J_v in m/rad, then the rows of J_w (rad/rad) the task space needs;
- ``loss(objective)``: the objective's loss (*batch) and gradient (*batch, n) at q;
- ``refresh(env)``: find the arm again after a reset (robosuite builds a new model and data on reset).

and holds ``arm`` (its ``psrab.robot.arm.ArmDescription``), ``robot`` (what the objectives bind to: psrab's
``Robot``, or the description with its limits read from the model), ``model`` (the ``MjModel``, for objectives
that read the scene), ``batch_shape`` (``()`` for one env, ``(B,)`` for a batch) and ``env_l1`` (the L1 the env
itself reports in ``info["l1"]``, or None). A readout whose arm is torque-controlled also gives ``qd()`` (*batch, n)
rad/s and ``mass_matrix()`` (*batch, n, n) kg m^2.

Two readouts exist: :class:`SimulationReadout` (psrab's envs, batched, its numbers those the simulator computed
anyway) and ``psrab.bias.arm.MjDataReadout`` (someone else's env, recomputed on a private ``MjData``).
"""

from __future__ import annotations

from typing import Any, Protocol

import mujoco
import numpy as np

from psrab.bias.objectives import SecondaryObjective
from psrab.bias.task_space import task_jacobian
from psrab.robot.arm import ArmDescription


class ArmReadout(Protocol):
    """An arm's state as the bias reads it (see the module docstring)."""

    arm: ArmDescription
    robot: Any
    model: mujoco.MjModel
    batch_shape: tuple[int, ...]
    env_l1: SecondaryObjective | None

    def refresh(self, env: Any) -> None:
        """Find the arm again in ``env`` (unwrapped) after a reset."""
        ...

    def q(self) -> np.ndarray:
        """Joint positions (*batch, n) in rad."""
        ...

    def task_rows(self, task_space: str) -> np.ndarray:
        """The task Jacobian (*batch, k, n) of ``task_space`` at q."""
        ...

    def loss(self, objective: SecondaryObjective) -> tuple[np.ndarray, np.ndarray]:
        """``objective``'s loss (*batch) and gradient (*batch, n) at q."""
        ...


def is_psrab_env(env: Any) -> bool:
    """Whether ``env`` (a Gymnasium env or vector env) is one of psrab's, with an ``ArmSimulation`` as ``sim``."""
    sim = getattr(getattr(env, "unwrapped", env), "sim", None)
    return all(hasattr(sim, name) for name in ("arm_q", "jacobian", "l1", "model", "num_envs", "robot"))


class SimulationReadout:
    """psrab's ``ArmSimulation`` as a readout: every number is one the simulator computed on its last reset or step
    (``sim.arm_q``, ``sim.jacobian``, ``sim.angular_jacobian``, and for the env's own L1 ``sim.l1_value``), so the
    bias adds no MuJoCo call and env i of a batch reads bit for bit what a single env reads.

    Args:
        sim: the env's ``ArmSimulation`` (``env.unwrapped.sim``).
        batched: read the whole batch (B,), else env 0 of a single env's batch of one.
    """

    def __init__(self, sim: Any, batched: bool):
        self.sim = sim
        self.arm = ArmDescription.of_robot(sim.robot)
        self.robot = sim.robot
        self.model = sim.model
        self.env_l1: SecondaryObjective | None = sim.l1
        self.batch_shape: tuple[int, ...] = (sim.num_envs,) if batched else ()
        self._index: int | slice = slice(None) if batched else 0

    def refresh(self, env: Any) -> None:
        """Nothing to do: the simulator refreshes what it read on every reset and step."""

    def q(self) -> np.ndarray:
        return self.sim.arm_q[self._index]

    def task_rows(self, task_space: str) -> np.ndarray:
        sim = self.sim
        angular = None if task_space == "position" else sim.angular_jacobian
        return task_jacobian(sim.jacobian, angular, task_space)[self._index]

    def loss(self, objective: SecondaryObjective) -> tuple[np.ndarray, np.ndarray]:
        """The env's own ``sim.l1_value`` when ``objective`` is the env's L1 (computed once per step), else the
        objective at ``sim.arm_q``."""
        sim = self.sim
        loss, gradient = sim.l1_value if objective is sim.l1 else objective(sim.arm_q)
        return loss[self._index], gradient[self._index]
