"""``armdyn regressor ROBOT --q … --qd … --qdd … [--friction LIST] [--armature] [--json]``."""

from __future__ import annotations

import argparse
import json

from armdyn.cli.common import (
    add_drive,
    add_robot,
    configuration_of,
    load_robot,
    q_of,
    velocity_names,
    velocity_of,
)

HELP = "print the regressor Y of τ = Y(q, q̇, q̈) π and the names of the parameters π"
EXAMPLES = """\
π holds the standard parameters body by body (M, MX, MY, MZ, XX, XY, YY, XZ, YZ, ZZ with
the joint's number: m, m·c and the inertia about the joint frame's origin, in its axes),
then the drive parameters enabled, joint by joint: Ia (--armature), Fv, Fc, Fo (--friction
viscous,coulomb,offset). Its rigid part is Pinocchio's computeJointTorqueRegressor.
A floating base: --q has nq values (base x, y, z, quaternion x, y, z, w, then the
joints), --qd and --qdd nv (the base's twist, then the joints); Y's first 6 rows are the
base's wrench, body 1 is the base's body, and the base has no drive parameters.

examples:
  armdyn regressor --q 0.1,0.2,0.3 --qd 0,0,0 --qdd 1,0,0
  armdyn regressor erd:ur5 --q 0,-1.57,1.57,0,0,0 --qd 0.1,0,0,0,0,0 --qdd 0,0,0,0,0,0 \\
      --friction viscous,coulomb --json
"""
WIDTH = 100  # [characters] of a line of the text table
CELL = 12  # [characters] of a column of the text table


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add ROBOT, --q, --qd, --qdd, --friction, --armature, --gravity, --lock and --json."""
    add_robot(parser)
    for option, what in (
        ("--q", "positions [rad or m]"),
        ("--qd", "velocities [rad/s or m/s]"),
        ("--qdd", "accelerations [rad/s² or m/s²]"),
    ):
        parser.add_argument(
            option,
            required=True,
            metavar="V1,V2,…",
            help=f"joint {what}, one per joint (a floating base: its pose or twist first)",
        )
    add_drive(parser, "none")
    parser.add_argument("--json", action="store_true", help="print one JSON object")


def _number(x: float) -> str:
    return "0" if x == 0 else f"{x:.6g}"


def _text(robot, result, friction: tuple[str, ...], armature: bool) -> str:
    from armdyn.check.report import wrap

    n, names = robot.n, result.parameters
    sizes = f"nq = {robot.nq}, nv = {n}" if robot.floating else f"n = {n}"
    lines = [f"robot: {robot.name} ({robot.source}), base {robot.base}, {sizes}"]
    lines += wrap("joints (q's order): " + ", ".join(robot.joint_names))
    for label, values in (("q", result.q), ("q̇", result.qd), ("q̈", result.qdd)):
        lines += wrap(f"{label} = (" + ", ".join(f"{x:g}" for x in values) + ")")
    lines.append(f"gravity = {robot.gravity_text()}")
    drives = ", ".join((("armature",) if armature else ()) + friction) or "none"
    lines += [
        f"drive parameters: {drives}",
        "",
        f"τ = Y(q, q̇, q̈) π: Y has {n} rows (τ1…τ{n}"
        + ("; τ1…τ6 the base's wrench" if robot.floating else "")
        + f") and {len(names)} columns, one per parameter of π",
    ]
    per_block = max(1, (WIDTH - 5) // CELL)
    for start in range(0, len(names), per_block):
        columns = range(start, min(start + per_block, len(names)))
        lines += ["", "     " + "".join(f"{names[c]:>{CELL}}" for c in columns)]
        for i in range(n):
            cells = "".join(f"{_number(result.Y[i, c]):>{CELL}}" for c in columns)
            lines.append(f"{'τ' + str(i + 1):<5}" + cells)
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    """Print the regressor; return 0."""
    from armdyn.identify.parameters import friction_kinds
    from armdyn.identify.regressor import regressor

    friction = friction_kinds(args.friction, what="--friction")
    robot = load_robot(args)
    if robot.floating:  # nq positions, nv rates, each part named in a refusal
        q = configuration_of(args, robot)
        qd, qdd = velocity_of(args, robot, "--qd"), velocity_of(args, robot, "--qdd")
    else:
        q = q_of(args, robot.n)
        qd, qdd = q_of(args, robot.n, option="--qd"), q_of(args, robot.n, option="--qdd")
    result = regressor(robot, q, qd, qdd, friction=friction, armature=args.armature)
    if args.json:
        data = {
            "robot": robot.name,
            "q": q,
            "qd": qd,
            "qdd": qdd,
            "parameters": list(result.parameters),
            "Y": result.Y.tolist(),
        }
        if robot.floating:  # the rows: velocity_names (the base's wrench first)
            data.update(base="floating", nq=robot.nq, nv=robot.n, rows=velocity_names(robot))
        print(json.dumps(data))
    else:
        print(_text(robot, result, friction, args.armature))
    return 0
