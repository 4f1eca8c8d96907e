"""Task names, robots, Gymnasium ids and their registration (``import psrab`` registers the ids).

Every task has one robot-neutral id, ``psrab/<Task>-v0`` (``psrab/Reach-v0``, ``psrab/PickAndLift-v0``,
``psrab/ReachObstacle-v0``), that takes ``robot=`` (a name in ``psrab.robot.ROBOTS`` or a ``psrab.robot.Robot``;
default the Panda): ``gymnasium.make("psrab/Reach-v0", robot="iiwa14")`` or ``robot=my_arm``. Each shipped robot
also has an alias per task it can do, ``psrab/<Robot><Task>-v0`` (``psrab/PandaReach-v0``, ``psrab/IiwaReach-v0``;
pick-and-lift needs a gripper, so the iiwa has none), which is the neutral id with that robot as its default.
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
    """How one task is registered with Gymnasium: its ids are ``psrab/<TaskId>-v0`` and the aliases
    ``psrab/<Robot.id_name><TaskId>-v0``, with the task's name in CamelCase (``pick-and-lift``: ``PickAndLift``)."""

    task: type[Task]
    """The task; its ``name`` (e.g. ``"pick-and-lift"``) is the task's name everywhere in psrab."""
    entry_point: str
    """The single env (``gymnasium.make``)."""
    vector_entry_point: str
    """The batched env (``gymnasium.make_vec``)."""


_TASK_ENTRIES = (
    _TaskEntry(ReachTask, "psrab.envs.reach:ReachEnv", "psrab.envs.make_vec:reach"),
    _TaskEntry(PickAndLiftTask, "psrab.envs.pick_and_lift:PickAndLiftEnv", "psrab.envs.make_vec:pick_and_lift"),
    _TaskEntry(ReachObstacleTask, "psrab.envs.reach_obstacle:ReachObstacleEnv", "psrab.envs.make_vec:reach_obstacle"),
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


def env_id(task: str, robot: str | None = None) -> str:
    """The Gymnasium id of ``task``: the robot-neutral ``psrab/<Task>-v0`` when ``robot`` is None, else the alias
    ``psrab/<Robot><Task>-v0`` of ``robot`` (a name in ``psrab.robot.ROBOTS``)."""
    if task not in TASKS:
        raise ValueError(f"unknown task {task!r}; choose one of {sorted(TASKS)}")
    if robot is not None and task not in robot_tasks(robot):
        raise ValueError(f"{robot} cannot do {task!r} (it has no gripper); its tasks are {robot_tasks(robot)}")
    task_id = "".join(word.capitalize() for word in task.split("-"))
    return f"psrab/{'' if robot is None else get_robot(robot).id_name}{task_id}-v0"


ENV_IDS: dict[str, str] = {task: env_id(task) for task in TASKS}
"""The robot-neutral ids by task (each takes ``robot=``, default the Panda)."""
ROBOT_ENV_IDS: dict[tuple[str, str], str] = {
    (robot, task): env_id(task, robot) for robot in ROBOTS for task in robot_tasks(robot)
}
"""The robots' aliases by (robot, task)."""


def make_task(name: str, robot: str | Robot, **options: Any) -> Task:
    """The task called ``name`` (one of ``TASKS``) on ``robot`` (a name in ``psrab.robot.ROBOTS`` or a ``Robot``),
    with its ``options`` (``grasp`` for pick-and-lift)."""
    if name not in TASKS:
        raise ValueError(f"unknown task {name!r}; choose one of {sorted(TASKS)}")
    return TASKS[name](get_robot(robot), **options)


def register_envs() -> None:
    """Register every task's robot-neutral id and every (robot, task) alias with Gymnasium (idempotent);
    ``gym.make_vec`` gives the batched env."""
    registrations = [(id_, task, {}) for task, id_ in ENV_IDS.items()]
    registrations += [(id_, task, {"robot": robot}) for (robot, task), id_ in ROBOT_ENV_IDS.items()]
    for id_, task, kwargs in registrations:
        if id_ not in gym.registry:
            gym.register(
                id_,
                entry_point=_ENTRIES[task].entry_point,
                vector_entry_point=_ENTRIES[task].vector_entry_point,
                max_episode_steps=None,
                kwargs=kwargs,
            )
