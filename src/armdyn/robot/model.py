"""Loading robots: parameter files or objects, URDF files and example-robot-data robots.

:func:`load` turns any ROBOT argument of DESIGN.md into a :class:`Robot`: a Pinocchio
model with nq == nv, its gravity and where it came from. URDF text is treated as data:
XML entities are never expanded (a document that declares any is refused), and the tree,
numbers and physics are checked (:mod:`armdyn.robot.urdfcheck`) before Pinocchio parses
it, so urdfdom has nothing to complain about.

A ROBOT string (a file path, also as a :class:`~pathlib.Path`, ``"erd:NAME"``) or ``None``
is loaded once per process and reused: the last :data:`CACHE_SIZE` robots are kept, keyed
by the string and the ``gravity`` and ``lock`` arguments. A file is checked at every call
by ``os.stat`` (device, inode, size, mtime_ns) and reloaded when that changes; while its
mtime is less than :data:`RACY_NS` old (a second edit could keep it), its bytes are
compared as well. example-robot-data's files and the default arm are installed data and
not checked. A load that fails is not kept.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
from example_robot_data.robots_loader import ROBOTS
from lxml import etree

from armdyn.errors import (
    ArmdynError,
    ConfigurationError,
    InputFileError,
    ModelError,
)
from armdyn.files import read_user_bytes
from armdyn.limits import shown
from armdyn.robot.dh import DHArm
from armdyn.robot.dhmodel import model_from_dh
from armdyn.robot.erd import TRUNCATED, erd_urdf_path, truncate
from armdyn.robot.kept import load_once
from armdyn.robot.lock import lock_joints
from armdyn.robot.paramfile import read_params
from armdyn.robot.params import BASE_LINK, EXTENSIONS, TIP_LINK, Arm, parse_gravity
from armdyn.robot.urdfcheck import (
    check_inertia,
    check_numbers,
    check_physics,
    check_tree,
    parse_urdf,
    revolute_continuous,
)
from armdyn.robot.urdfdom import check_urdfdom

URDF_GRAVITY = (0.0, 0.0, -9.81)  # [m/s²], default for URDF files and erd: robots
_DATA_DIR = Path(__file__).parents[1] / "data"
DEFAULT_PARAMS = _DATA_DIR / "three_link.toml"
DEFAULT_SOURCE = "default arm, urdf/three_link.toml"
REPR_CHARS = 199  # [characters] longest repr(robot)
BASES = ("fixed", "floating")  # --base: welded to the world, or a free-flyer root joint
ROOT_JOINT = "root_joint"  # the name of the free-flyer root joint of a floating robot


def check_base(base: Any) -> str | None:
    """Return ``base`` (None, "fixed" or "floating"), or raise ConfigurationError."""
    if base is None or (isinstance(base, str) and base in BASES):
        return base
    raise ConfigurationError(
        f"base {shown(base)} is unknown; allowed: {', '.join(BASES)}",
        value=base,
        allowed=BASES,
    )


@dataclass(frozen=True, eq=False)
class Robot:
    """A robot ready for dynamics.

    Attributes:
        name: The robot's name.
        model: Pinocchio model, gravity set; nq == nv == n for a fixed base, a floating
            base's root joint is a free flyer (nq = nv + 1).
        source: The ROBOT argument it was loaded from.
        urdf: The URDF text of the model (continuous joints made revolute); for arms from
            parameters it is generated on first use.
        arm: The parameters, for planar arms built from parameters; otherwise ``None``.
        package_dir: Folder that mesh paths of the URDF may be resolved in, or ``None``.
        joint_names: The model's joint names in q's order (a floating base's root first).
        dh: The DH table, for arms from a dh/mdh parameters file.
        base: "fixed" (welded to the world) or "floating" (a free-flyer root joint).
    """

    name: str
    model: pin.Model
    source: str
    urdf_text: str | None
    arm: Arm | None = None
    package_dir: Path | None = None
    joint_names: tuple[str, ...] = field(default=())
    dh: DHArm | None = None  # the DH table, for arms from a dh/mdh parameters file
    base: str = "fixed"

    def __post_init__(self) -> None:
        """Refuse a base other than "fixed" and "floating", or one the model contradicts."""
        check_base(self.base)
        root = self.model.njoints > 1 and self.model.joints[1].shortname() == "JointModelFreeFlyer"
        if self.base == "floating" and not root:
            raise ModelError(
                f"{self.source}: base 'floating' needs a free-flyer root joint",
                value=self.base,
                allowed="fixed",
            )

    @cached_property
    def n(self) -> int:
        """Number of degrees of freedom (the model's nv, base included; never changes)."""
        return self.model.nv

    @property
    def nq(self) -> int:
        """Number of configuration values (nv + 1 for a floating base's quaternion)."""
        return self.model.nq

    @property
    def floating(self) -> bool:
        """Whether the base is floating (a free-flyer root joint)."""
        return self.base == "floating"

    @property
    def gravity(self) -> np.ndarray:
        """Gravity in the base frame [m/s²] (a copy)."""
        return np.array(self.model.gravity.linear)

    @cached_property
    def urdf(self) -> str:
        """The URDF text of the robot (generated by armdyn.robot.urdf for arms from parameters)."""
        if self.urdf_text is not None:
            return self.urdf_text
        from armdyn.robot.urdf import urdf_string  # yourdfpy: ~1.5 s, only to write a URDF

        return urdf_string(self.dh if self.dh is not None else self.arm)

    @cached_property
    def data(self) -> pin.Data:
        """A Pinocchio Data of this model, made once and reused."""
        return self.model.createData()

    def gravity_text(self) -> str:
        """Return the gravity as ``(gx, gy, gz) m/s²`` for outputs."""
        return "(" + ", ".join(f"{g:g}" for g in self.gravity) + ") m/s²"

    def __repr__(self) -> str:
        """Return one line under REPR_CHARS: name, n, joint names (cut with …), gravity."""
        name = self.name if len(self.name) <= 40 else self.name[:39] + "…"
        gravity = ", ".join(f"{g:g}" for g in self.gravity)
        base = ", base='floating'" if self.floating else ""
        head = f"Robot({name!r}, n={self.n}{base}, joints=["
        tail = f"], gravity=({gravity}))"
        room = REPR_CHARS - len(head) - len(tail)
        names = [repr(j if len(j) <= 40 else j[:39] + "…") for j in self.joint_names]
        joints = ", ".join(names)
        while len(joints) > room and names:
            names.pop()
            joints = ", ".join([*names, "…"])
        return head + joints + tail

    def explicit(self, q: Any, engine: str = "auto", *, workers: int | None = None):
        """Return M, B, C, G at ``q``; equals ``armdyn.explicit_form(self, q, …)``."""
        from armdyn.dynamics.engines import explicit_form  # the verb's layer is above this one

        return explicit_form(self, q, engine, workers=workers)

    def torques(self, q: Any, qd: Any, qdd: Any, *, workers: int | None = None):
        """Return τ and its split along (q, q̇, q̈); equals ``armdyn.torques(self, q, …)``."""
        from armdyn.dynamics.torques import torques  # the verb's layer is above this one

        return torques(self, q, qd, qdd, workers=workers)

    def export(
        self, format: str, directory: str | os.PathLike[str], name: str | None = None
    ) -> list[Path]:
        """Write the robot's closed form as code; equals ``armdyn.export(self, …)``."""
        from armdyn.codegen.export import export  # the verb's layer is above this one

        return export(self, format, directory, name)

    def regressor(
        self, q: Any, qd: Any, qdd: Any, friction: Any = (), armature: bool = False
    ) -> Any:
        """Return Y of τ = Y π; equals ``armdyn.regressor(self, q, …)``."""
        from armdyn.identify.regressor import regressor  # the verb's layer is above this one

        return regressor(self, q, qd, qdd, friction, armature)

    def operational_space(
        self,
        q: Any,
        qd: Any = None,
        frame: str | None = None,
        task: str | None = None,
        damping: float = 0.0,
    ) -> Any:
        """Return Λ, μ, p of a task frame; equals ``armdyn.operational_space(self, q, …)``."""
        from armdyn.opspace.space import operational_space  # the verb's layer is above this one

        return operational_space(self, q, qd, frame, task, damping)


def robot_from_urdf(
    text: str | bytes,
    *,
    source: str,
    gravity: Any = None,
    arm: Arm | None = None,
    package_dir: Path | None = None,
    physical_inertias: bool = True,
    floating: bool = False,
    keep: int | None = None,
) -> Robot:
    """Build a :class:`Robot` from URDF text.

    ``physical_inertias=False`` skips the PSD and triangle-inequality test of inertias and
    the test that every joint moves a mass (for example-robot-data's installed files, which
    load as shipped, even with M singular: bravo7_gripper's and romeo's massless fingers).
    ``floating`` adds a free-flyer root joint ("root_joint"); ``keep`` keeps only the first
    ``keep`` moving joints, dropping the others with the links after them (erd's truncated
    robots).

    Raises:
        ModelError: Malformed URDF, entity declarations, or a joint with nq != nv.
    """
    tree = parse_urdf(text, source)
    check_tree(tree, source)
    check_numbers(tree, source)
    check_urdfdom(tree, source)
    check_physics(tree, source, inertias=physical_inertias)
    revolute_continuous(tree)
    xml = etree.tostring(tree, encoding="unicode")
    model = _build(xml, source, floating)
    if keep is not None and model.nv - 6 * floating > keep:
        moving = [n for j, n in zip(model.joints[1:], model.names[1:]) if n != ROOT_JOINT]
        truncate(tree, moving[keep:])
        xml = etree.tostring(tree, encoding="unicode")
        model = _build(xml, source, floating)
    for joint, jname in zip(model.joints[1:], model.names[1:]):
        if floating and jname == ROOT_JOINT:
            continue
        if joint.nq != joint.nv:
            raise ModelError(
                f"{source}: joint '{jname}' ({joint.shortname()}) has {joint.nq} position "
                f"and {joint.nv} velocity coordinates; only joints with nq == nv (revolute, "
                "continuous, prismatic, fixed) are supported, not floating or planar bases",
                value=jname,
                allowed="revolute, continuous, prismatic, fixed",
            )
    if model.nv == 0:
        raise ModelError(
            f"{source}: the URDF has no movable joint"
            + ("" if floating else "; with its base fixed nothing moves (base 'floating' would)"),
            value=source,
        )
    if physical_inertias:  # erd's installed robots load as shipped (bravo7's massless fingers)
        check_inertia(model, source)
    g = parse_gravity(URDF_GRAVITY if gravity is None else gravity, source=source)
    model.gravity.linear = np.array(g, dtype=float)
    name = tree.getroot().get("name") or Path(source).stem
    return Robot(
        name=name,
        model=model,
        source=source,
        urdf_text=xml,
        arm=arm,
        package_dir=package_dir,
        joint_names=tuple(model.names[1:]),
        base="floating" if floating else "fixed",
    )


def _build(xml: str, source: str, floating: bool) -> pin.Model:
    """Return Pinocchio's model of URDF text, with a free-flyer root joint if ``floating``."""
    try:
        if floating:
            return pin.buildModelFromXML(xml, pin.JointModelFreeFlyer())
        return pin.buildModelFromXML(xml)
    except (ValueError, RuntimeError) as exc:
        error = " ".join(str(exc).split())[:300]
        raise ModelError(f"{source}: malformed URDF: {error}", value=source) from None


def with_free_flyer(model: pin.Model) -> pin.Model:
    """Return ``model`` mounted on a free-flyer root joint (massless, at the origin)."""
    base = pin.Model()
    base.name = model.name
    joint = base.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), ROOT_JOINT)
    frame = base.addJointFrame(joint, 0)
    out = pin.appendModel(base, model, frame, pin.SE3.Identity())
    out.name = model.name
    return out


def model_from_arm(arm: Arm) -> pin.Model:
    """Build the Pinocchio model of ``arm`` directly, frame for frame as from its URDF.

    The same model as ``pin.buildModelFromXML(urdf_string(arm))`` (names, frames,
    placements, inertias, limits; tested), without importing the URDF writer, so
    ``armdyn explicit`` starts fast.
    """
    model = pin.Model()
    model.name = arm.name
    identity = pin.SE3.Identity()
    model.addFrame(pin.Frame(BASE_LINK, 0, 0, identity, pin.FrameType.BODY))
    parent, offset = 0, 0.0
    for i, (link, name) in enumerate(zip(arm.links, arm.link_names()), start=1):
        placement = pin.SE3(np.eye(3), np.array([offset, 0.0, 0.0]))
        lim = link.limits
        joint = model.addJoint(
            parent,
            pin.JointModelRZ(),
            placement,
            f"joint{i}",
            np.array([lim.effort]),
            np.array([lim.velocity]),
            np.array([lim.lower]),
            np.array([lim.upper]),
        )
        joint_frame = model.addJointFrame(joint, len(model.frames) - 1)
        inertia = pin.Inertia(
            link.m, np.array([link.r, 0.0, 0.0]), np.diag([link.Ixx, link.Iyy, link.Izz])
        )
        model.appendBodyToJoint(joint, inertia, identity)
        model.addBodyFrame(name, joint, identity, joint_frame)
        parent, offset = joint, link.L
    tip = pin.SE3(np.eye(3), np.array([offset, 0.0, 0.0]))
    frame = model.addFrame(
        pin.Frame("tip_joint", parent, len(model.frames) - 1, tip, pin.FrameType.FIXED_JOINT)
    )
    model.addFrame(pin.Frame(TIP_LINK, parent, frame, tip, pin.FrameType.BODY))
    return model


def robot_from_arm(
    arm: Arm | DHArm, *, gravity: Any = None, source: str | None = None, floating: bool = False
) -> Robot:
    """Build a :class:`Robot` from planar or DH parameters (gravity: the arm's unless given).

    ``floating`` mounts the arm on a massless free-flyer root joint.
    """
    if isinstance(arm, DHArm):
        model, params = model_from_dh(arm), {"dh": arm}
    else:
        model, params = model_from_arm(arm), {"arm": arm}
    if floating:
        model = with_free_flyer(model)
    g = parse_gravity(arm.gravity if gravity is None else gravity, source=source or arm.source)
    model.gravity.linear = np.array(g, dtype=float)
    return Robot(
        name=arm.name,
        model=model,
        source=source or arm.source,
        urdf_text=None,
        joint_names=tuple(model.names[1:]),
        base="floating" if floating else "fixed",
        **params,
    )


def load(
    robot: Any = None,
    gravity: Any = None,
    lock: Mapping[str, float | None] | None = None,
    base: str | None = None,
) -> Robot:
    """Load a robot from any ROBOT form of DESIGN.md.

    A string (or a path, or ``None``) is loaded once and reused while its file is
    unchanged (module docstring).

    Args:
        robot: ``None`` (the default 3-link arm), a parameters file (.toml/.yaml/.yml/.json),
            a .urdf file, ``"erd:NAME"``, an :class:`~armdyn.robot.params.Arm`, a
            :class:`~armdyn.robot.dh.DHArm` or a Robot.
        gravity: Gravity 3-vector [m/s²] overriding the default of that form.
        lock: Joints to fix, {joint name: value [rad or m]} (None: 0 moved inside the
            joint's limits); see :func:`armdyn.robot.lock.lock_joints`.
        base: "fixed" (welded to the world), "floating" (a free-flyer root joint) or None:
            the form's own (parameter and URDF files: fixed; erd: robots: as
            example-robot-data ships them).

    Raises:
        ArmdynError: Any bad input, with a one-line message.
    """
    return load_once(robot, gravity, lock, check_base(base), _load_locked)


def _load_locked(
    robot: Any, gravity: Any, lock: Mapping[str, float | None] | None, base: str | None
) -> Robot:
    loaded = _load(robot, gravity, base)
    return lock_joints(loaded, lock) if lock else loaded


def _load(robot: Any, gravity: Any, base: str | None = None) -> Robot:
    if isinstance(robot, Robot):
        if gravity is None and base in (None, robot.base):
            return robot
        params = robot.dh if robot.dh is not None else robot.arm
        base = robot.base if base is None else base
        robot = params if params is not None else robot.source
    floating = base == "floating"
    if isinstance(robot, (Arm, DHArm)):
        return robot_from_arm(robot, gravity=gravity, floating=floating)
    if robot is None:
        return robot_from_arm(
            read_params(DEFAULT_PARAMS), gravity=gravity, source=DEFAULT_SOURCE, floating=floating
        )
    if not isinstance(robot, (str, os.PathLike)):
        raise ArmdynError(
            f"{shown(robot)} is not a robot; a parameters file, a .urdf file, "
            "erd:NAME, an Arm or a DHArm is allowed",
            value=robot,
        )
    text = os.fspath(robot)
    if text.startswith("erd:"):
        path, root = erd_urdf_path(text[4:])
        if base is None:
            floating = bool(ROBOTS[text[4:]].free_flyer)
        return robot_from_urdf(
            read_user_bytes(path),
            source=text,
            gravity=gravity,
            package_dir=root,
            physical_inertias=False,
            floating=floating,
            keep=TRUNCATED.get(text[4:]),
        )
    path = Path(text)
    ext = path.suffix.lower()
    if ext in EXTENSIONS:
        return robot_from_arm(read_params(path), gravity=gravity, source=text, floating=floating)
    if ext == ".urdf":
        return robot_from_urdf(
            read_user_bytes(path),
            source=text,
            gravity=gravity,
            package_dir=path.resolve().parent,
            floating=floating,
        )
    raise InputFileError(
        f"{text}: unknown kind of robot '{path.suffix or text}'; allowed: a "
        "parameters file (" + ", ".join(EXTENSIONS) + "), a .urdf file "
        "or erd:NAME",
        value=text,
        allowed=[*EXTENSIONS, ".urdf", "erd:NAME"],
    )
