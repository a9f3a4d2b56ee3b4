"""``armdyn urdf ROBOT [-o FILE]``: the URDF of a parameters file (standard output without -o)."""

from __future__ import annotations

import argparse

from armdyn.cli.common import add_robot, gravity_of
from armdyn.errors import InputFileError
from armdyn.files import plural
from armdyn.robot.model import DEFAULT_PARAMS
from armdyn.robot.paramfile import read_params
from armdyn.robot.params import EXTENSIONS

HELP = "write the URDF of a parameters file (to standard output without -o)"
EXAMPLES = """\
examples:
  armdyn urdf urdf/three_link.toml -o three_link.urdf
  armdyn urdf my_arm.yaml                 (to standard output; -o - too)
  armdyn urdf > three_link.urdf           the default arm
"""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add ROBOT and -o."""
    add_robot(parser, lock=False)
    parser.add_argument(
        "-o",
        "--output",
        default=None,
        metavar="FILE",
        help="where to write the URDF (default, or '-': standard output)",
    )


def run(args: argparse.Namespace) -> int:
    """Write the URDF; return 0."""
    source = args.robot or str(DEFAULT_PARAMS)
    if not source.lower().endswith(EXTENSIONS):
        raise InputFileError(
            f"{source}: 'armdyn urdf' takes a parameters file (" + ", ".join(EXTENSIONS) + ")",
            value=source,
            allowed=EXTENSIONS,
        )
    arm = read_params(source)
    if args.gravity is not None:
        gravity_of(args)  # validated; a URDF carries no gravity
    from armdyn.robot.urdf import (  # yourdfpy: ~1.4 s, once the file is valid
        urdf_string,
        write_urdf,
    )

    if args.output is None or args.output == "-":
        print(urdf_string(arm), end="")
    else:
        path = write_urdf(arm, args.output)
        print(f"wrote {path} ({plural(arm.n, 'link')}, {arm.name})")
    return 0
