"""The ``## Action Space`` and ``## Observation Space`` sections of the env docstrings, written from the robot and
the task: the robot's action (its joints, action scale, speed limits and gripper) and the observation's named parts
(``robot.observation_parts`` then ``task.observation_parts``), so that the text is right for any robot.

An env class's docstring holds the line ``{spaces}``; :func:`document_spaces` replaces it with these sections for
every shipped robot that can do the task, and :func:`space_sections` writes them for any ``Robot``.
"""

from __future__ import annotations

import textwrap

from psrab.envs.task import Task
from psrab.robot import ROBOTS, Robot

SPACES_MARKER = "{spaces}"
"""The line of an env docstring that :func:`document_spaces` replaces."""
INDENT = "    "
"""The indent of a class docstring's lines."""


def _paragraph(text: str) -> str:
    """``text`` wrapped at 116 characters, each line indented as a class docstring's."""
    return textwrap.fill(text, width=116, initial_indent=INDENT, subsequent_indent=INDENT)


def action_space_text(robot: Robot) -> str:
    """What an action of ``robot`` holds: ``Box(-1, 1, (action_size,))``, the joint velocities' unit and limits,
    and the gripper command if the robot has one."""
    low, high = robot.qd_max.min(), robot.qd_max.max()
    limits = f"{low:.4g} rad/s" if low == high else f"{low:.4g} to {high:.4g} rad/s"
    text = (
        f"``Box(-1, 1, ({robot.action_size},))``: the velocities of {robot.arm_joints[0]}..{robot.arm_joints[-1]} "
        f"({robot.dof}) in units of {robot.action_scale:g} rad/s, executed clipped to the joints' limits ({limits}), "
        "so an action plus a bias may exceed 1"
    )
    if robot.gripper is not None:
        text += f"; then the gripper command: close (fingers at {robot.gripper.speed:g} m/s) when > 0, else open"
    return text + "."


def observation_space_text(robot: Robot, task: type[Task] | Task) -> str:
    """What an observation of ``task`` on ``robot`` holds: ``Box(-inf, inf, (size,))`` and its named parts in order,
    each with its size in brackets."""
    parts = (*robot.observation_parts, *task.observation_parts)
    size = sum(part.size for part in parts)
    listed = ", ".join(f"{part.description} ({part.size})" for part in parts)
    return f"``Box(-inf, inf, ({size},))``: {listed}."


def _sections(actions: str, observations: str) -> str:
    """The two sections around their (already indented) paragraphs; the first line takes the marker's indent."""
    return f"## Action Space\n{actions}\n\n{INDENT}## Observation Space\n{observations}"


def space_sections(robot: Robot, task: type[Task] | Task) -> str:
    """The ``## Action Space`` and ``## Observation Space`` sections of ``task`` on ``robot`` (4-space indented)."""
    return _sections(_paragraph(action_space_text(robot)), _paragraph(observation_space_text(robot, task)))


def document_spaces(doc: str, task: type[Task]) -> str:
    """``doc`` (an env class's docstring) with its ``{spaces}`` line replaced by the space sections of ``task`` on
    every shipped robot that can do it, one paragraph per robot, and a line on other robots."""
    if doc.count(SPACES_MARKER) != 1:
        raise ValueError(f"an env docstring must hold {SPACES_MARKER!r} exactly once, got {doc.count(SPACES_MARKER)}")
    robots = [robot for robot in ROBOTS.values() if robot.gripper is not None or not task.needs_gripper]
    actions = "\n\n".join(_paragraph(f"{robot.name}: {action_space_text(robot)}") for robot in robots)
    observations = "\n\n".join(_paragraph(f"{robot.name}: {observation_space_text(robot, task)}") for robot in robots)
    other = _paragraph("Another robot (``robot=``): ``psrab.envs.space_docs.space_sections(robot, task)`` writes them.")
    return doc.replace(SPACES_MARKER, f"{_sections(actions, observations)}\n\n{other}")
