"""``armdyn explicit ROBOT --q Q1,Q2,… [--engine E] [--json]``: M, B, C, G at one q."""

from __future__ import annotations

import argparse
import json

from armdyn.cli.common import add_robot, load_robot, q_of

HELP = "print M, B, C, G of ROBOT at the configuration --q (radians)"
EXAMPLES = """\
examples:
  armdyn explicit --q 0.1,0.2,0.3
  armdyn explicit urdf/three_link.toml --q 0,0,0 --json
  armdyn explicit erd:ur5 --q 0,-1.57,1.57,0,0,0
"""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add ROBOT, --q, --gravity, --engine and --json."""
    from armdyn.apps.engines import ENGINES

    add_robot(parser)
    parser.add_argument(
        "--q",
        required=True,
        metavar="Q1,Q2,…",
        help="joint configuration, one number per joint [rad or m]",
    )
    parser.add_argument(
        "--engine",
        choices=ENGINES,
        default="auto",
        help="engine: auto (Pinocchio for one configuration), pinocchio, "
        "closed-form (generated from the derivation; arms from parameters)",
    )
    parser.add_argument("--json", action="store_true", help="print one JSON object")


def run(args: argparse.Namespace) -> int:
    """Print the explicit form; return 0."""
    from armdyn.apps.engines import explicit_form
    from armdyn.apps.report import explicit_json, explicit_text

    robot = load_robot(args)
    form = explicit_form(robot, q_of(args, robot.n), engine=args.engine)
    if args.json:
        print(json.dumps(explicit_json(form, robot=robot.name, joints=robot.joint_names)))
    else:
        print(explicit_text(form, robot=robot.name, source=robot.source, joints=robot.joint_names))
    return 0
