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

The :class:`Robot` type is defined in :mod:`armdyn.robot.robot`, the builders
(:func:`robot_from_urdf`, :func:`robot_from_arm`) in :mod:`armdyn.robot.build`; both stay
importable from here.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from example_robot_data.robots_loader import ROBOTS

from armdyn.errors import ArmdynError, InputFileError
from armdyn.files import read_user_bytes
from armdyn.limits import shown
from armdyn.robot.build import (
    URDF_GRAVITY,
    model_from_arm,
    robot_from_arm,
    robot_from_urdf,
    with_free_flyer,
)
from armdyn.robot.dh import DHArm
from armdyn.robot.erd import TRUNCATED, erd_urdf_path
from armdyn.robot.kept import load_once
from armdyn.robot.lock import lock_joints
from armdyn.robot.paramfile import read_params
from armdyn.robot.params import EXTENSIONS, Arm
from armdyn.robot.robot import BASES, REPR_CHARS, ROOT_JOINT, Robot, check_base

__all__ = [  # defined in armdyn.robot.robot and .build, importable from here as before
    "BASES",
    "DEFAULT_PARAMS",
    "DEFAULT_SOURCE",
    "REPR_CHARS",
    "ROOT_JOINT",
    "URDF_GRAVITY",
    "Robot",
    "check_base",
    "erd_urdf_path",
    "load",
    "model_from_arm",
    "robot_from_arm",
    "robot_from_urdf",
    "with_free_flyer",
]

_DATA_DIR = Path(__file__).parents[1] / "data"
DEFAULT_PARAMS = _DATA_DIR / "three_link.toml"
DEFAULT_SOURCE = "default arm, urdf/three_link.toml"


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
