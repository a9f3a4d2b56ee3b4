"""The robots of example-robot-data (``erd:NAME``), with their base and joint counts.

Counted from each robot's URDF text (parsed as data, meshes untouched): the revolute,
continuous and prismatic joints. ``base`` is how example-robot-data ships the robot
("floating": a free-flyer root joint; "fixed"). Robots described only in SDF are listed
but not supported. :data:`TRUNCATED` names the robots whose model example-robot-data cuts
after building it (talos_legs keeps the legs), and :func:`truncate` cuts their URDF alike.
:func:`erd_urdf_path` finds a robot's URDF (or says why not, with a did-you-mean that never
repeats the name typed).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

from example_robot_data.robots_loader import ROBOTS, getModelPath
from lxml import etree

from armdyn.errors import ModelError, RobotNotFoundError, near_names
from armdyn.robot.urdfcheck import parse_urdf

_MOVING = ("revolute", "continuous", "prismatic")
# name: moving joints that example-robot-data keeps (the first ones in Pinocchio's order);
# it drops the rest with their bodies (talos_legs: joint ids below 14 with the root)
TRUNCATED = {"talos_legs": 12}


@dataclass(frozen=True)
class ErdRobot:
    """One robot of example-robot-data.

    Attributes:
        name: Its name (``erd:NAME``).
        joints: Number of moving joints in its URDF (0 when it has none or no readable URDF).
        supported: Whether armdyn can load it (a URDF).
        note: Why not, when it is not supported.
        base: "floating" (shipped with a free-flyer root joint) or "fixed".
    """

    name: str
    joints: int
    supported: bool
    note: str = ""
    base: str = "fixed"


def _count_joints(path: Path) -> int | None:
    try:
        tree = parse_urdf(path.read_bytes(), str(path))
    except (OSError, ValueError, RuntimeError):
        return None
    return sum(j.get("type") in _MOVING for j in tree.getroot().findall("joint"))


@lru_cache(maxsize=1)
def erd_robots() -> tuple[ErdRobot, ...]:
    """Return every robot of example-robot-data, sorted by name."""
    out = []
    for name, cls in sorted(ROBOTS.items()):
        base = "floating" if cls.free_flyer else "fixed"
        if not cls.urdf_filename:
            out.append(ErdRobot(name, 0, False, "SDF only", base))
            continue
        sub = os.path.join(cls.path, cls.urdf_subpath, cls.urdf_filename)
        try:
            joints = _count_joints(Path(getModelPath(sub)) / sub)
        except OSError:
            joints = None
        if joints is None:
            out.append(ErdRobot(name, 0, False, "no URDF found", base))
            continue
        joints = min(joints, TRUNCATED.get(name, joints))
        out.append(ErdRobot(name, joints, True, "", base))
    return tuple(out)


def truncate(tree: etree._ElementTree, drop: list[str]) -> None:
    """Remove the URDF joints named ``drop`` and the subtrees of their child links, in place.

    Used for :data:`TRUNCATED` robots: example-robot-data rebuilds their model from the first
    joints only, leaving out the bodies of the others.
    """
    root = tree.getroot()
    joints = root.findall("joint")
    children: dict[str, list[etree._Element]] = {}
    for joint in joints:
        parent = joint.find("parent")
        if parent is not None:
            children.setdefault(parent.get("link"), []).append(joint)
    links = {link.get("name"): link for link in root.findall("link")}
    named = {joint.get("name"): joint for joint in joints}
    stack = [named[name] for name in drop if name in named]
    while stack:
        joint = stack.pop()
        if joint.getparent() is None:
            continue
        root.remove(joint)
        child = joint.find("child")
        link = links.get(child.get("link")) if child is not None else None
        if link is not None and link.getparent() is not None:
            root.remove(link)
            stack.extend(children.get(link.get("name"), ()))


def erd_names() -> list[str]:
    """Return the names of example-robot-data's robots that armdyn loads (every URDF one)."""
    return sorted(name for name, cls in ROBOTS.items() if cls.urdf_filename)


ARM_JOINTS = (3, 9)  # an "arm" in the erd: error message has this many joints


def _erd_hint(name: str) -> str:
    """Return "did you mean", the arms (3–9 joints) and how to list every robot."""
    robots = erd_robots()
    hint = near_names(name, [r.name for r in robots if r.name != name])
    arms = [r.name for r in robots if r.supported and ARM_JOINTS[0] <= r.joints <= ARM_JOINTS[1]]
    return (
        f"{hint}; arms: {', '.join(arms)}; 'armdyn robots' lists all "
        f"{len(robots)} with their joint counts"
    )


def erd_urdf_path(name: str) -> tuple[Path, Path]:
    """Return the URDF path of example-robot-data's robot ``name`` and its package root.

    The package root is the folder that ``package://`` mesh paths are resolved in; the
    robot is not loaded.
    """
    cls = ROBOTS.get(name)
    if cls is None:
        raise RobotNotFoundError(
            f"erd:{name}: no such example-robot-data robot" + _erd_hint(name),
            value=name,
            allowed=erd_names(),
        )
    if not cls.urdf_filename:
        raise ModelError(
            f"erd:{name}: is described in SDF, not URDF" + _erd_hint(name),
            value=name,
            allowed=erd_names(),
        )
    sub = os.path.join(cls.path, cls.urdf_subpath, cls.urdf_filename)
    root = Path(getModelPath(sub))
    return root / sub, root
