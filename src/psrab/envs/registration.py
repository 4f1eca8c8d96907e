"""Task names, robots, Gymnasium ids and their registration (``import psrab`` registers the ids).

Every task is registered for every robot that can do it: ``psrab/<Robot><Task>-v0``, e.g.
``psrab/PandaReach-v0`` or ``psrab/IiwaReach-v0`` (pick-and-lift needs a gripper, so the iiwa has none).
Any id also takes ``robot=`` (a name or a ``psrab.robot.Robot``): ``gymnasium.make("psrab/PandaReach-v0",
robot=my_arm)`` runs reach on a user's arm.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import gymnasium as gym

from psrab.envs.pick_and_lift import PickAndLiftTask
from psrab.envs.reach import ReachTask
from psrab.envs.reach_obstacle import ReachObstacleTask
from psrab.envs.task import Task
from psrab.robot import ROBOTS, Robot, get_robot


class _TaskEntry(NamedTuple):
    """How one task is registered with Gymnasium: its ids are ``psrab/<Robot.id_name><TaskId>-v0``, the task's
    name in CamelCase (``pick-and-lift``: ``PickAndLift``)."""

    task: type[Task]
    """The task; its ``name`` (e.g. ``"pick-and-lift"``) is the task's name everywhere in psrab."""
    entry_point: str
    """The single env (``gymnasium.make``)."""
    vector_entry_point: str
    """The batched env (``gymnasium.make_vec``)."""


_TASK_ENTRIES = (
    _TaskEntry(ReachTask, "psrab.envs.reach:ReachEnv", "psrab.envs.vector:reach"),
    _TaskEntry(PickAndLiftTask, "psrab.envs.pick_and_lift:PickAndLiftEnv", "psrab.envs.vector:pick_and_lift"),
    _TaskEntry(ReachObstacleTask, "psrab.envs.reach_obstacle:ReachObstacleEnv", "psrab.envs.vector:reach_obstacle"),
)
_ENTRIES = {entry.task.name: entry for entry in _TASK_ENTRIES}
TASKS: dict[str, type[Task]] = {name: entry.task for name, entry in _ENTRIES.items()}
"""Every task by name, in the order of the CLI's choices (``psrab.run.config.TaskName`` is derived from it)."""
GRIPPER_TASKS = frozenset(name for name, task in TASKS.items() if task.needs_gripper)
"""Tasks that need a gripper."""


def robot_tasks(robot: str | Robot) -> list[str]:
    """The tasks ``robot`` can do (every task, less those needing a gripper when it has none)."""
    robot = get_robot(robot)
    return [task for task in TASKS if robot.gripper is not None or task not in GRIPPER_TASKS]


def env_id(task: str, robot: str = "panda") -> str:
    """The Gymnasium id of ``task`` on ``robot`` (a name in ``psrab.robot.ROBOTS``)."""
    if task not in TASKS:
        raise ValueError(f"unknown task {task!r}; choose one of {sorted(TASKS)}")
    if task not in robot_tasks(robot):
        raise ValueError(f"{robot} cannot do {task!r} (it has no gripper); its tasks are {robot_tasks(robot)}")
    task_id = "".join(word.capitalize() for word in task.split("-"))
    return f"psrab/{get_robot(robot).id_name}{task_id}-v0"


ENV_IDS: dict[str, str] = {task: env_id(task) for task in TASKS}
"""The Panda's ids by task."""
ROBOT_ENV_IDS: dict[tuple[str, str], str] = {
    (robot, task): env_id(task, robot) for robot in ROBOTS for task in robot_tasks(robot)
}
"""Every registered id, by (robot, task)."""


def make_task(name: str, robot: str | Robot = "panda", **options: Any) -> Task:
    """The task called ``name`` (one of ``TASKS``) on ``robot`` (a name in ``psrab.robot.ROBOTS`` or a ``Robot``),
    with its ``options`` (``grasp`` for pick-and-lift)."""
    if name not in TASKS:
        raise ValueError(f"unknown task {name!r}; choose one of {sorted(TASKS)}")
    return TASKS[name](get_robot(robot), **options)


def register_envs() -> None:
    """Register every (robot, task) environment with Gymnasium (idempotent); ``gym.make_vec`` gives the batched
    env."""
    for (robot, task), id_ in ROBOT_ENV_IDS.items():
        if id_ not in gym.registry:
            gym.register(
                id_,
                entry_point=_ENTRIES[task].entry_point,
                vector_entry_point=_ENTRIES[task].vector_entry_point,
                max_episode_steps=None,
                kwargs={"robot": robot},
            )
