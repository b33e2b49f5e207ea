"""Servo bus IDs of a robot's joints: 1, 2, … in the URDF's joint order.

``t2r robot`` writes the joints leg by leg (FL, FR, RL, RR), shoulder before knee, so the
paper's eight-servo robot gets FL_shoulder = 1, FL_knee = 2, …, RR_knee = 8. Hiwonder bus
servos ship with ID 1: write each servo's ID before mounting it (one servo on the bus at a time).
"""

from __future__ import annotations

from pathlib import Path

from t2r.errors import InputError
from t2r.fabrication.robot_source import ACTUATED, RobotParts


def actuated_joint_names(urdf: str | Path) -> list[str]:
    """The URDF's servo joints in file order (servo ID ``first + index``)."""
    from t2r.robot.urdf_loader import parse_urdf

    return [j.get("name", "") for j in parse_urdf(urdf).findall("joint") if j.get("type") in ACTUATED]


def servo_ids_by_name(joint_names: list[str], urdf: str | Path, first: int = 1) -> list[int]:
    """The servo IDs of ``joint_names`` (any order, e.g. a simulator's actuators; a ``prefix/`` is
    ignored): ``first`` + the joint's index in the URDF, the rule of :func:`servo_id_map`."""
    index = {n: i for i, n in enumerate(actuated_joint_names(urdf))}
    try:
        ids = [first + index[n.rsplit("/", 1)[-1]] for n in joint_names]
    except KeyError as exc:
        raise InputError(f"{urdf}: joint {exc.args[0]!r} of the simulation is not in the URDF") from None
    if ids and (min(ids) < 0 or max(ids) > 253):
        raise InputError(f"servo IDs {min(ids)}–{max(ids)}: must lie in 0–253")
    return ids


def servo_id_map(robot: RobotParts) -> list[dict]:
    """One row per actuated joint: ``servo_id``, ``joint``, ``parent`` (the link whose pocket
    holds the servo), ``child`` (the link on its horn), ``axis`` and the limits in radians."""
    return [
        {
            "servo_id": i,
            "joint": j.name,
            "parent": j.parent,
            "child": j.child,
            "axis": [round(float(v), 4) for v in j.axis],
            "lower_rad": j.lower,
            "upper_rad": j.upper,
        }
        for i, j in enumerate(robot.joints, start=1)
    ]
