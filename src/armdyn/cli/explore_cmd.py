"""``armdyn explore ROBOT (--html FILE | --serve)``: drag the arm, watch M, B, C, G change."""

from __future__ import annotations

import argparse
import sys

from armdyn.cli.common import add_robot, load_robot
from armdyn.errors import ConfigurationError
from armdyn.files import check_target
from armdyn.viz.explore import Explorer
from armdyn.viz.server import StopRequest

HELP = (
    "a page with the arm, one slider per joint and live M, B, C, G and torques: "
    "a self-contained HTML file or a local server"
)
EXAMPLES = """\
examples:
  armdyn explore --html explore.html                 the default arm
  armdyn explore erd:ur5 --html ur5.html
  armdyn explore erd:panda --serve --port 7000       (Ctrl-C to stop)

The HTML file needs no server or network. Its numbers come from armdyn's closed form
(as in `armdyn derive`), so robots `derive` cannot handle are refused.
"""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add ROBOT, --html/--serve, --port and --allow-outside-meshes."""
    add_robot(parser)
    out = parser.add_mutually_exclusive_group(required=True)
    out.add_argument("--html", metavar="FILE", help="write one self-contained HTML file")
    out.add_argument(
        "--serve",
        action="store_true",
        help="serve the page with meshcat's live server on 127.0.0.1 until Ctrl-C",
    )
    parser.add_argument(
        "--port",
        type=int,
        default=7000,
        help="first port to try with --serve (default 7000; busy ports are skipped)",
    )
    parser.add_argument(
        "--allow-outside-meshes",
        action="store_true",
        help="also load URDF meshes outside the robot's package folder",
    )


def run(args: argparse.Namespace) -> int:
    """Write the page or serve it; return 0."""
    if args.serve and not 1 <= args.port <= 65535:
        raise ConfigurationError(f"--port {args.port}: 1…65535 is allowed", value=args.port)
    robot = load_robot(args, fixed_base=True)  # its page evaluates the closed form
    if args.html:
        check_target(args.html)  # before the derivation, not after
    explorer = Explorer(
        robot,
        allow_outside_meshes=args.allow_outside_meshes,
        progress=lambda message: print(f"explorer: {message}", file=sys.stderr, flush=True),
    )
    what = f"{robot.name}, n = {robot.n}, gravity {robot.gravity_text()}"
    if args.html:
        path = explorer.write(args.html)
        print(f"explorer: wrote {path} ({what})")
        return 0

    def ready(url: str) -> None:
        print(f"explorer: serving {what} at {url} (Ctrl-C to stop)", flush=True)

    with StopRequest() as stop:  # the command line's SIGINT/SIGTERM handler, while serving
        explorer.serve(args.port, ready, stop)
    print("explorer: stopped", flush=True)
    return 0
