"""Loading robots: parameter files or objects, URDF files and example-robot-data robots.

:func:`load` turns any ROBOT argument of DESIGN.md into a :class:`Robot`: a Pinocchio
model with nq == nv, its gravity and where it came from. URDF text is treated as data:
XML entities are never expanded (a document that declares any is refused), and
urdfdom's parser messages are captured, never printed.
"""

from __future__ import annotations

import math
import os
import re
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
from lxml import etree

from armdyn.errors import ArmdynError, InputFileError, ModelError, RobotNotFoundError
from armdyn.params import EXTENSIONS, Arm, parse_gravity, read_params
from armdyn.util import captured_stderr_fd

URDF_GRAVITY = (0.0, 0.0, -9.81)  # [m/s²], default for URDF files and erd: robots
_DATA_DIR = Path(__file__).parent / "data"
DEFAULT_PARAMS = _DATA_DIR / "three_link.toml"


@dataclass(frozen=True, eq=False)
class Robot:
    """A robot ready for dynamics.

    Attributes:
        name: The robot's name.
        model: Pinocchio model; nq == nv == n, gravity set.
        source: The ROBOT argument it was loaded from.
        urdf: The URDF text the model was built from (continuous joints made revolute).
        arm: The parameters, for arms built from parameters; otherwise ``None``.
        package_dir: Folder that mesh paths of the URDF may be resolved in, or ``None``.
    """

    name: str
    model: pin.Model
    source: str
    urdf: str
    arm: Arm | None = None
    package_dir: Path | None = None
    joint_names: tuple[str, ...] = field(default=())

    @property
    def n(self) -> int:
        """Number of degrees of freedom."""
        return self.model.nv

    @property
    def gravity(self) -> np.ndarray:
        """Gravity in the base frame [m/s²] (a copy)."""
        return np.array(self.model.gravity.linear)

    @cached_property
    def data(self) -> pin.Data:
        """A Pinocchio Data of this model, made once and reused."""
        return self.model.createData()

    def gravity_text(self) -> str:
        """Return the gravity as ``(gx, gy, gz) m/s²`` for outputs."""
        return "(" + ", ".join(f"{g:g}" for g in self.gravity) + ") m/s²"


def _parse_xml(text: str | bytes, where: str) -> etree._ElementTree:
    """Parse URDF XML without expanding entities, DTDs or network access."""
    parser = etree.XMLParser(resolve_entities=False, load_dtd=False, no_network=True,
                             dtd_validation=False, huge_tree=False)
    data = text.encode("utf-8") if isinstance(text, str) else text
    if re.search(rb"<!\s*(DOCTYPE|ENTITY)", data):
        raise ModelError(f"{where}: URDF declares a DOCTYPE or XML entities; entities are "
                         "never expanded, remove the declaration", value=where)
    try:
        tree = etree.ElementTree(etree.fromstring(data, parser))
    except etree.XMLSyntaxError as exc:
        raise ModelError(f"{where}: malformed URDF: {exc}", value=where) from None
    if tree.getroot().tag != "robot":
        raise ModelError(f"{where}: malformed URDF: root element is <{tree.getroot().tag}>, "
                         "<robot> is required", value=where)
    return tree


def _revolute_continuous(tree: etree._ElementTree) -> list[str]:
    """Make continuous joints revolute (q is then the angle, nq == nv) and list them."""
    changed = []
    for joint in tree.getroot().iter("joint"):
        if joint.get("type") == "continuous":
            joint.set("type", "revolute")
            limit = joint.find("limit")
            if limit is None:
                limit = etree.SubElement(joint, "limit", effort="0", velocity="0")
            limit.set("lower", repr(-math.pi))
            limit.set("upper", repr(math.pi))
            changed.append(joint.get("name", "?"))
    return changed


def robot_from_urdf(text: str | bytes, *, source: str, gravity: Any = None,
                    arm: Arm | None = None, package_dir: Path | None = None) -> Robot:
    """Build a :class:`Robot` from URDF text.

    Raises:
        ModelError: Malformed URDF, entity declarations, or a joint with nq != nv.
    """
    tree = _parse_xml(text, source)
    _revolute_continuous(tree)
    xml = etree.tostring(tree, encoding="unicode")
    with captured_stderr_fd() as noise:
        try:
            model = pin.buildModelFromXML(xml)
        except (ValueError, RuntimeError) as exc:
            model = None
            error = " ".join(str(exc).split())
    if model is None:
        lines = [line.strip() for line in "".join(noise).splitlines() if line.strip()]
        detail = f" ({lines[0][:200]})" if lines else ""
        raise ModelError(f"{source}: malformed URDF: {error}{detail}", value=source)
    for joint, jname in zip(model.joints[1:], model.names[1:]):
        if joint.nq != joint.nv:
            raise ModelError(
                f"{source}: joint '{jname}' ({joint.shortname()}) has {joint.nq} position "
                f"and {joint.nv} velocity coordinates; only joints with nq == nv (revolute, "
                "continuous, prismatic, fixed) are supported, not floating or planar bases",
                value=jname, allowed="revolute, continuous, prismatic, fixed")
    if model.nv == 0:
        raise ModelError(f"{source}: the URDF has no movable joint", value=source)
    g = parse_gravity(URDF_GRAVITY if gravity is None else gravity, source=source)
    model.gravity.linear = np.array(g, dtype=float)
    name = tree.getroot().get("name") or Path(source).stem
    return Robot(name=name, model=model, source=source, urdf=xml, arm=arm,
                 package_dir=package_dir, joint_names=tuple(model.names[1:]))


def robot_from_arm(arm: Arm, *, gravity: Any = None, source: str | None = None) -> Robot:
    """Build a :class:`Robot` from arm parameters (gravity: the arm's unless given)."""
    from armdyn.urdf import urdf_string

    g = arm.gravity if gravity is None else gravity
    return robot_from_urdf(urdf_string(arm), source=source or arm.source, gravity=g, arm=arm)


def erd_names() -> list[str]:
    """Return the names of example-robot-data's robots with a fixed base."""
    from example_robot_data.robots_loader import ROBOTS

    return sorted(name for name, cls in ROBOTS.items()
                  if not cls.free_flyer and cls.urdf_filename)


def erd_urdf_path(name: str) -> tuple[Path, Path]:
    """Return the URDF path of example-robot-data's robot ``name`` and its package root.

    The package root is the folder that ``package://`` mesh paths are resolved in; the
    robot is not loaded.
    """
    from example_robot_data.robots_loader import ROBOTS, getModelPath

    cls = ROBOTS.get(name)
    if cls is None:
        raise RobotNotFoundError(f"erd:{name}: no such example-robot-data robot; known: "
                                 + ", ".join(erd_names()), value=name, allowed=erd_names())
    if cls.free_flyer:
        raise ModelError(f"erd:{name}: has a floating base (free-flyer root joint); only "
                         "fixed-base arms are supported, e.g. " + ", ".join(erd_names()[:8]),
                         value=name, allowed=erd_names())
    if not cls.urdf_filename:
        raise ModelError(f"erd:{name}: is described in SDF, not URDF; known URDF robots: "
                         + ", ".join(erd_names()), value=name, allowed=erd_names())
    sub = os.path.join(cls.path, cls.urdf_subpath, cls.urdf_filename)
    root = Path(getModelPath(sub))
    return root / sub, root


def load(robot: Any = None, gravity: Any = None) -> Robot:
    """Load a robot from any ROBOT form of DESIGN.md.

    Args:
        robot: ``None`` (the default 3-link arm), a parameters file (.toml/.yaml/.yml/.json),
            a .urdf file, ``"erd:NAME"``, an :class:`~armdyn.params.Arm` or a Robot.
        gravity: Gravity 3-vector [m/s²] overriding the default of that form.

    Raises:
        ArmdynError: Any bad input, with a one-line message.
    """
    if isinstance(robot, Robot):
        if gravity is None:
            return robot
        robot = robot.arm if robot.arm is not None else robot.source
    if isinstance(robot, Arm):
        return robot_from_arm(robot, gravity=gravity)
    if robot is None:
        robot = DEFAULT_PARAMS
    if not isinstance(robot, (str, os.PathLike)):
        raise ArmdynError(f"{robot!r} is not a robot; a parameters file, a .urdf file, "
                          "erd:NAME or an Arm is allowed", value=robot)
    text = os.fspath(robot)
    if text.startswith("erd:"):
        path, root = erd_urdf_path(text[4:])
        return robot_from_urdf(path.read_bytes(), source=text, gravity=gravity,
                               package_dir=root)
    path = Path(text)
    ext = path.suffix.lower()
    if ext in EXTENSIONS:
        arm = read_params(path)
        return robot_from_arm(arm, gravity=gravity, source=text)
    if ext == ".urdf":
        try:
            data = path.read_bytes()
        except FileNotFoundError:
            raise InputFileError(f"{path}: no such file", value=text) from None
        except OSError as exc:
            raise InputFileError(f"{path}: cannot be read ({exc.strerror})",
                                 value=text) from None
        return robot_from_urdf(data, source=text, gravity=gravity,
                               package_dir=path.resolve().parent)
    raise InputFileError(f"{text}: unknown kind of robot '{path.suffix or text}'; allowed: a "
                         "parameters file (" + ", ".join(EXTENSIONS) + "), a .urdf file "
                         "or erd:NAME", value=text, allowed=[*EXTENSIONS, ".urdf", "erd:NAME"])
