"""The robots of example-robot-data (``erd:NAME``), with their joint counts.

Counted from each robot's URDF text (parsed as data, meshes untouched): the revolute,
continuous and prismatic joints. Robots with a floating base, or described only in SDF,
are listed but not supported.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

from example_robot_data.robots_loader import ROBOTS, getModelPath

from armdyn.robot.urdfcheck import parse_urdf

_MOVING = ("revolute", "continuous", "prismatic")


@dataclass(frozen=True)
class ErdRobot:
    """One robot of example-robot-data.

    Attributes:
        name: Its name (``erd:NAME``).
        joints: Number of moving joints in its URDF (0 when it has no readable URDF).
        supported: Whether armdyn can load it (fixed base, URDF).
        note: Why not, when it is not supported.
    """

    name: str
    joints: int
    supported: bool
    note: str = ""


def _count_joints(path: Path) -> int:
    try:
        tree = parse_urdf(path.read_bytes(), str(path))
    except (OSError, ValueError, RuntimeError):
        return 0
    return sum(j.get("type") in _MOVING for j in tree.getroot().findall("joint"))


@lru_cache(maxsize=1)
def erd_robots() -> tuple[ErdRobot, ...]:
    """Return every robot of example-robot-data, sorted by name."""
    out = []
    for name, cls in sorted(ROBOTS.items()):
        if not cls.urdf_filename:
            out.append(ErdRobot(name, 0, False, "SDF only"))
            continue
        sub = os.path.join(cls.path, cls.urdf_subpath, cls.urdf_filename)
        try:
            joints = _count_joints(Path(getModelPath(sub)) / sub)
        except OSError:
            joints = 0
        if cls.free_flyer:
            out.append(ErdRobot(name, joints, False, "floating base"))
        else:
            out.append(ErdRobot(name, joints, joints > 0, "" if joints else "no URDF found"))
    return tuple(out)
