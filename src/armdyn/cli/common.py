"""Arguments and parsing shared by the subcommands (ROBOT, --gravity, --lock, --base, --q)."""

from __future__ import annotations

import argparse
import math
import re
from collections.abc import Sequence

import numpy as np

from armdyn.dynamics.eligibility import require_fixed_base
from armdyn.dynamics.form import check_quaternion
from armdyn.errors import ConfigurationError
from armdyn.files import plural
from armdyn.robot.model import BASES, load

_NUMBER = re.compile(r"^[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$|^[-+]?(inf|nan)$", re.I | re.A)


def add_robot(parser: argparse.ArgumentParser, *, lock: bool = True, base: bool = True) -> None:
    """Add the optional positional ROBOT, ``--gravity``, ``--base`` and ``--lock`` (unless not)."""
    parser.add_argument(
        "robot",
        nargs="?",
        default=None,
        metavar="ROBOT",
        help="parameters file, .urdf file or erd:NAME (default: the 3-link arm)",
    )
    add_gravity(parser)
    if base:
        add_base(parser)
    if lock:
        add_lock(parser)


def add_lock(parser: argparse.ArgumentParser) -> None:
    """Add ``--lock NAME[=VALUE]`` (repeatable)."""
    parser.add_argument(
        "--lock",
        action="append",
        default=None,
        metavar="NAME[=VALUE]",
        help="fix joint NAME at VALUE [rad or m] (default 0, moved inside "
        "its limits), e.g. --lock panda_finger_joint1; repeatable",
    )


def add_base(parser: argparse.ArgumentParser) -> None:
    """Add ``--base fixed|floating`` (checked by :func:`load_robot`: exit 2 otherwise)."""
    parser.add_argument(
        "--base",
        default=None,
        metavar="|".join(BASES),
        help="fixed: the base welded to the world; floating: a free-flyer root joint "
        "(default: fixed for parameter and URDF files, erd: robots as example-robot-data "
        "ships them)",
    )


def add_gravity(parser: argparse.ArgumentParser) -> None:
    """Add ``--gravity GX,GY,GZ``."""
    parser.add_argument(
        "--gravity",
        metavar="GX,GY,GZ",
        default=None,
        help="gravity in the base frame [m/s²] (default (0,-9.81,0) for "
        "parameter files, (0,0,-9.81) for URDF and erd:)",
    )


def parse_numbers(text: str, *, what: str, count: int | None = None) -> list[float]:
    """Parse ``"1,2.5,-3"`` into floats; raise ConfigurationError naming ``what``."""
    parts = [p.strip() for p in text.split(",")] if text.strip() else []
    values = []
    for part in parts:
        try:
            if not _NUMBER.match(part):
                raise ValueError(part)
            value = float(part)
        except ValueError:
            raise ConfigurationError(
                f"{what} '{text}': '{part}' is not a number; comma-separated numbers are allowed",
                value=part,
            ) from None
        if not math.isfinite(value):
            raise ConfigurationError(
                f"{what} '{text}': '{part}' is not finite; finite numbers are allowed", value=part
            )
        values.append(value)
    if count is not None and len(values) != count:
        raise ConfigurationError(
            f"{what} '{text}' has {plural(len(values), 'value')}; "
            f"{count} {'is' if count == 1 else 'are'} required",
            value=text,
            allowed=count,
        )
    return values


def gravity_of(args: argparse.Namespace) -> tuple[float, float, float] | None:
    """Return ``--gravity`` as a 3-tuple, or ``None`` when not given."""
    if getattr(args, "gravity", None) is None:
        return None
    return tuple(parse_numbers(args.gravity, what="--gravity", count=3))


def lock_of(args: argparse.Namespace) -> dict[str, float | None]:
    """Return ``--lock NAME[=VALUE]`` options as {name: value or None}."""
    out: dict[str, float | None] = {}
    for item in getattr(args, "lock", None) or ():
        name, sep, value = item.partition("=")
        name = name.strip()
        if not name:
            raise ConfigurationError(
                f"--lock '{item}': no joint name; NAME or NAME=VALUE is allowed",
                value=item,
                allowed="NAME[=VALUE]",
            )
        if name in out:
            raise ConfigurationError(f"--lock {name}: given twice; each joint once", value=name)
        out[name] = parse_numbers(value, what=f"--lock {name}=", count=1)[0] if sep else None
    return out


def load_robot(args: argparse.Namespace, *, fixed_base: bool = False):
    """Load ROBOT with ``--gravity``, ``--lock`` and ``--base`` applied.

    ``fixed_base``: refuse a floating robot (the closed form and the symbolic commands),
    suggesting ``--base fixed`` (:func:`armdyn.dynamics.eligibility.require_fixed_base`).
    """
    base = getattr(args, "base", None)
    if base is not None and base not in BASES:
        raise ConfigurationError(
            f"--base '{base}' is unknown; allowed: {', '.join(BASES)}", value=base, allowed=BASES
        )
    robot = load(args.robot, gravity=gravity_of(args), lock=lock_of(args), base=base)
    if fixed_base:
        require_fixed_base(robot)
    return robot


def configuration_of(args: argparse.Namespace, robot, *, option: str = "--q") -> list[float]:
    """Return ``--q`` (or ``option``) as the robot's nq values, naming the base's part.

    A fixed base takes one value per joint (:func:`q_of`); a floating base's q is the
    base's position x, y, z and quaternion x, y, z, w, then one value per joint.
    """
    if robot.base != "floating":
        return q_of(args, robot.n, option=option, joints=robot.joint_names)
    text = getattr(args, option.lstrip("-").replace("-", "_"))
    values = parse_numbers(text, what=option)
    nq = robot.model.nq
    if len(values) != nq:
        joints = nq - 7
        raise ConfigurationError(
            f"{option} '{text}' has {plural(len(values), 'value')}; {nq} are required: "
            f"{robot.name} has a floating base, so 7 for the base (position x, y, z, then "
            f"quaternion x, y, z, w, e.g. 0,0,0,0,0,0,1) then {plural(joints, 'joint')} in "
            "q's order"
            + (": " + ", ".join(robot.joint_names[1:]) if joints <= 12 else "")
            + "; --base fixed takes the joints only",
            value=text,
            allowed=nq,
        )
    check_quaternion(np.array(values))
    return values


BASE_TWIST = ("base vx", "base vy", "base vz", "base wx", "base wy", "base wz")


def velocity_names(robot) -> list[str]:
    """Return the name of each of the nv velocities: a floating base's twist, then joints."""
    if robot.base == "floating":
        return list(BASE_TWIST) + list(robot.joint_names[1:])
    return list(robot.joint_names)


def velocity_of(args: argparse.Namespace, robot, option: str) -> list[float]:
    """Return ``option`` (--qd, --qdd) as the robot's nv values, naming each of them.

    A floating base's velocities start with its twist (linear, then angular, in the base
    frame: Pinocchio's local convention), so nv = nq − 1 values.
    """
    names = velocity_names(robot)
    if robot.base != "floating":
        return q_of(args, robot.n, option=option, joints=names)
    text = getattr(args, option.lstrip("-").replace("-", "_"))
    values = parse_numbers(text, what=option)
    if len(values) != robot.n:
        raise ConfigurationError(
            f"{option} '{text}' has {plural(len(values), 'value')}; {robot.n} are required: "
            f"{robot.name} has a floating base, so 6 for its twist (linear x, y, z, then "
            f"angular x, y, z in the base frame) then {plural(robot.n - 6, 'joint')}; "
            "--base fixed takes the joints only",
            value=text,
            allowed=robot.n,
        )
    return values


def q_of(
    args: argparse.Namespace, n: int, *, option: str = "--q", joints: Sequence[str] = ()
) -> list[float]:
    """Return ``--q`` as n floats.

    A count other than n is refused naming the joints (``joints``, in q's order) and, when
    fewer values are given, the ``--lock`` options that would leave out the joints after them.
    """
    text = getattr(args, option.lstrip("-").replace("-", "_"))
    values = parse_numbers(text, what=option)
    if len(values) == n:
        return values
    required = f"{n} {'is' if n == 1 else 'are'} required"
    message = f"{option} '{text}' has {plural(len(values), 'value')}; {required}"
    if len(joints) == n:
        message += ", one per joint in q's order: " + ", ".join(joints)
        if 0 < len(values) < n:
            rest = joints[len(values) :]
            message += f"; or lock the {plural(len(rest), 'joint')} left over: " + " ".join(
                f"--lock {name}" for name in rest
            )
    raise ConfigurationError(message, value=text, allowed=n)


def add_drive(parser: argparse.ArgumentParser, friction: str) -> None:
    """Add ``--friction LIST`` (default ``friction``) and ``--armature``: the drive parameters."""
    every = "viscous,coulomb,offset"
    parser.add_argument(
        "--friction",
        default=friction,
        metavar="LIST",
        help="friction parameters per joint: a comma list of viscous, coulomb, offset, or "
        f"none (default {'all three' if friction == every else friction})",
    )
    parser.add_argument(
        "--armature", action="store_true", help="add each joint's armature Ia (on M's diagonal)"
    )
