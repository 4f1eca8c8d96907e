"""psrab's table scene, added to a robot's MJCF spec: the table and the sensors the simulation reads (joint
torques, robot-table contact); the stage around it (sky, floor, lights, cameras) is ``psrab.robot.stage``.

The table has one source, ``table.xml``: a 1.6 x 1.6 m box whose top is the plane z = 0 the robot's base stands
on, reaching 1.2 m in front of the base (+x). ``panda.xml`` includes it (so the Panda's MJCF loads on its own,
table and sensors included); ``add_table_scene`` copies it into any other arm (``iiwa14.xml``, a user's MJCF) and
leaves what a model already has untouched.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import mujoco

TABLE_MJCF = Path(__file__).with_name("table.xml")
"""The table (its texture, material and body), the one source for every robot: ``panda.xml`` includes it."""
TABLE_GEOM = "table"
TABLE_CONTACT_SENSOR = "table_contact"
TORQUE_SENSOR_PREFIX = "tau"
"""Joint torques are read from ``jointactuatorfrc`` sensors tau1, tau2, ... (one per arm joint, in order): the
servo's force plus the gravity compensation applied through the joint (``actuatorgravcomp``), as in panda.xml."""


def torque_sensor(index: int) -> str:
    """The name of arm joint ``index``'s torque sensor (index from 0)."""
    return f"{TORQUE_SENSOR_PREFIX}{index + 1}"


def arm_contact_sensor(body: str) -> str:
    """The name of the sensor telling whether ``body`` (one of the robot's ``arm_contact_bodies``) touches the table."""
    return f"{TABLE_CONTACT_SENSOR}_{body}"


def add_table_scene(
    spec: mujoco.MjSpec, base_body: str, arm_joints: Sequence[str], arm_contact_bodies: Sequence[str]
) -> None:
    """Add the table scene and the simulation's sensors to ``spec`` where it lacks them.

    Args:
        spec: the robot's spec (edited in place).
        base_body: the body the arm is mounted on; its subtree is the robot for the table-contact sensor.
        arm_joints: names of the arm joints, in order (their torques are observed).
        arm_contact_bodies: bodies whose own table contact counts as ``arm_table_contact`` (each gets a sensor).
    """
    if spec.geom(TABLE_GEOM) is None:
        _add_table(spec, base_body)
    if spec.sensor(torque_sensor(0)) is None:
        for index, joint in enumerate(arm_joints):
            spec.add_sensor(
                name=torque_sensor(index),
                type=mujoco.mjtSensor.mjSENS_JOINTACTFRC,
                objtype=mujoco.mjtObj.mjOBJ_JOINT,
                objname=joint,
            )
    if spec.sensor(TABLE_CONTACT_SENSOR) is None:
        spec.add_sensor(
            name=TABLE_CONTACT_SENSOR,
            type=mujoco.mjtSensor.mjSENS_CONTACT,
            objtype=mujoco.mjtObj.mjOBJ_XBODY,
            objname=base_body,
            reftype=mujoco.mjtObj.mjOBJ_GEOM,
            refname=TABLE_GEOM,
            intprm=[1, 1, 1],  # data: found; reduce: mindist; num: 1
        )
    for body in arm_contact_bodies:
        if spec.sensor(arm_contact_sensor(body)) is None:
            spec.add_sensor(
                name=arm_contact_sensor(body),
                type=mujoco.mjtSensor.mjSENS_CONTACT,
                objtype=mujoco.mjtObj.mjOBJ_BODY,
                objname=body,
                reftype=mujoco.mjtObj.mjOBJ_GEOM,
                refname=TABLE_GEOM,
                intprm=[1, 0, 1],  # data: found; reduce: none; num: 1
            )


TEXTURE_FIELDS = ("name", "type", "builtin", "width", "height", "rgb1", "rgb2")
"""The texture attributes ``table.xml`` sets, copied into other arms' scenes."""
GEOM_FIELDS = ("name", "type", "pos", "size", "material", "contype", "conaffinity")
"""The geom attributes ``table.xml`` sets, copied into other arms' scenes."""


def _copied(element: object, fields: tuple[str, ...]) -> dict[str, object]:
    """``fields`` of an MjSpec element, as keyword arguments for adding a copy of it."""
    return {field: getattr(element, field) for field in fields}


def _add_table(spec: mujoco.MjSpec, base_body: str) -> None:
    """Copy the table of ``table.xml`` into ``spec`` (its texture, material, body and geom, added last) and keep the
    base from colliding with it; lights and cameras come from the stage (``psrab.robot.stage``).

    Copied rather than attached: MuJoCo logs a warning (and writes ``MUJOCO_LOG.TXT``) for every spec attached
    without a name prefix, and a prefix would rename the table on every arm but the Panda. A value that
    ``table.xml`` sets must be copied here too; ``tests/test_scene.py`` checks that every arm's table is the Panda's.
    """
    table = mujoco.MjSpec.from_file(str(TABLE_MJCF))
    spec.visual.global_.offwidth = table.visual.global_.offwidth
    spec.visual.global_.offheight = table.visual.global_.offheight
    for texture in table.textures:
        spec.add_texture(**_copied(texture, TEXTURE_FIELDS))
    for material in table.materials:
        copy = spec.add_material(name=material.name, texrepeat=material.texrepeat)
        copy.textures = list(material.textures)
    for body in table.worldbody.bodies:
        copy = spec.worldbody.add_body(name=body.name, pos=body.pos, quat=body.quat)
        for geom in body.geoms:
            copy.add_geom(**_copied(geom, GEOM_FIELDS))
    spec.add_exclude(bodyname1=base_body, bodyname2=TABLE_GEOM)
