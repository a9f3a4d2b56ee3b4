"""``armdyn export ROBOT --format c|numpy|jax|casadi -o DIR [--name NAME]``: code export."""

from __future__ import annotations

import argparse

from armdyn.cli.common import add_robot, load_robot
from armdyn.codegen.export import export

HELP = "write ROBOT's closed form M, B, C, G as C, numpy, JAX or CasADi code"
FORMATS = ("c", "numpy", "jax", "casadi")  # armdyn.codegen.export.FORMATS, kept light here
EXAMPLES = """\
examples:
  armdyn export --format c -o out               out/three_link.h, out/three_link.c
  armdyn export erd:ur5 --format numpy -o out   out/ur5.py (needs only numpy)
  armdyn export urdf/stanford.toml --format jax -o out --name stanford_arm
  armdyn export erd:panda --format casadi -o out --lock panda_finger_joint1 \\
      --lock panda_finger_joint2

jax and casadi need their libraries: pip install "armdyn[export]".
"""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add ROBOT, --gravity, --lock, --format, -o and --name."""
    add_robot(parser)
    parser.add_argument(
        "--format",
        required=True,
        choices=FORMATS,
        help="c (NAME.h, NAME.c; C99, only math.h), numpy (NAME.py), jax (NAME_jax.py) "
        "or casadi (NAME_explicit.casadi, NAME_torques.casadi)",
    )
    parser.add_argument(
        "-o",
        "--output",
        required=True,
        metavar="DIR",
        help="folder to write into (made if missing)",
    )
    parser.add_argument(
        "--name",
        default=None,
        metavar="NAME",
        help="C identifier naming the files and functions (default: the robot's name)",
    )


def run(args: argparse.Namespace) -> int:
    """Write the files and print their paths; return 0."""
    robot = load_robot(args, fixed_base=True)  # no closed form of a floating base
    paths = export(robot, args.format, args.output, name=args.name)
    print(f"{robot.name} as {args.format}, gravity {robot.gravity_text()}:")
    for path in paths:
        print(f"wrote {path}")
    return 0
