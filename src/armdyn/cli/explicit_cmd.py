"""``armdyn explicit ROBOT --q Q1,Q2,… [--engine E] [--json]``: M, B, C, G at one q."""

from __future__ import annotations

import argparse
import json

from armdyn.check.report import explicit_json, explicit_text
from armdyn.cli.common import add_robot, configuration_of, load_robot
from armdyn.cli.torques_cmd import units
from armdyn.dynamics.engines import ENGINES, auto_reason, explicit_form
from armdyn.dynamics.reference import gravity_scale

HELP = "print M, B, C, G of ROBOT at the configuration --q (radians)"
EXAMPLES = """\
examples:
  armdyn explicit --q 0.1,0.2,0.3
  armdyn explicit urdf/three_link.toml --q 0,0,0 --json
  armdyn explicit erd:ur5 --q 0,-1.57,1.57,0,0,0
"""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add ROBOT, --q, --gravity, --engine and --json."""
    add_robot(parser)
    parser.add_argument(
        "--q",
        required=True,
        metavar="Q1,Q2,…",
        help="configuration, one number per joint [rad or m]; a floating base first takes "
        "its position x,y,z [m] and unit quaternion x,y,z,w",
    )
    parser.add_argument(
        "--engine",
        choices=ENGINES,
        default="auto",
        help="engine: auto (the closed form where the robot has one and a C compiler is "
        "installed, else Pinocchio), pinocchio, closed-form (the robot's compiled closed form)",
    )
    parser.add_argument("--json", action="store_true", help="print one JSON object")


def base_line(robot) -> str:
    """Return the line stating the robot's base (and, floating, how q and v are laid out)."""
    if robot.base != "floating":
        return "base: fixed (welded to the world)"
    return (
        f"base: floating (free-flyer root joint): nq = {robot.nq}, nv = {robot.n}; q = base "
        "position x,y,z, quaternion x,y,z,w, joints; v = base twist (local frame), joints"
    )


def run(args: argparse.Namespace) -> int:
    """Print the explicit form; return 0."""
    robot = load_robot(args)
    q = configuration_of(args, robot)
    form = explicit_form(robot, q, engine=args.engine)
    why = auto_reason(robot, (robot.nq,))[1] if args.engine == "auto" else "asked for"
    if args.json:
        data = explicit_json(form, robot=robot.name, joints=robot.joint_names)
        data["engine_reason"] = why
        data.update(nq=robot.nq, nv=robot.n, base=robot.base)
        print(json.dumps(data))
    else:
        text = explicit_text(
            form,
            robot=robot.name,
            source=robot.source,
            joints=robot.joint_names,
            gravity_scale=gravity_scale(robot, form.q),
            linear=[unit == "N" for unit in units(robot)],
        )
        text = text.replace(f"engine: {form.engine}", f"engine: {form.engine} ({why})", 1)
        print(text.replace("\n", f"\n{base_line(robot)}\n", 1))
    return 0
