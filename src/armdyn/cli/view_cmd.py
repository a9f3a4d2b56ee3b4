"""``armdyn view ROBOT (--html FILE | --serve) [--animate MOTION]``: the robot in meshcat."""

from __future__ import annotations

import argparse
import os
import sys

from armdyn.cli.common import add_robot, configuration_of, load_robot
from armdyn.dynamics.simulate import DEFAULT_DT, DEFAULT_DURATION, simulate
from armdyn.errors import ConfigurationError, near_names
from armdyn.files import check_target
from armdyn.viz.server import DEFAULT_PORT, StopRequest, check_port, serve
from armdyn.viz.view import make_scene, write_html

HELP = "show ROBOT in the browser with meshcat: a self-contained HTML file or a local server"
EXAMPLES = """\
examples:
  armdyn view --html arm.html                          the default arm at rest
  armdyn view --html fall.html --animate free-fall     released at rest under gravity
  armdyn view erd:ur5 --html ur5.html --animate sweep --frames
  armdyn view --serve --port 7000 --animate hold --com  (Ctrl-C to stop)

motions: free-fall (no torque, from --q), sweep (each joint through its range),
hold (τ = G(q): the arm stays at --q). The HTML file needs no server or network.
A floating base (erd:solo12, --base floating) flies freely in free-fall and is held by
its wrench in hold (RK4 on pinocchio.aba, positions moved with pinocchio.integrate);
--q then starts with the base's position and quaternion x, y, z, w.
"""
MOTIONS = ("free-fall", "sweep", "hold")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add ROBOT, --html/--serve, --port, --animate, --q, --duration, --dt and markers."""
    add_robot(parser)
    out = parser.add_mutually_exclusive_group(required=True)
    out.add_argument("--html", metavar="FILE", help="write one self-contained HTML file")
    out.add_argument(
        "--serve", action="store_true", help="serve the scene live on 127.0.0.1 until Ctrl-C"
    )
    parser.add_argument(
        "--port",
        type=int,
        default=DEFAULT_PORT,
        help=f"first port to try with --serve (default {DEFAULT_PORT}; busy ports are skipped)",
    )
    parser.add_argument(
        "--animate", metavar="MOTION", default=None, help="animate a motion: " + ", ".join(MOTIONS)
    )
    parser.add_argument(
        "--q",
        metavar="Q1,Q2,…",
        default=None,
        help="pose, or start of the motion [rad or m] (default: zero, inside the joint limits; "
        "a floating base: x, y, z, quaternion x, y, z, w first)",
    )
    parser.add_argument(
        "--duration",
        type=float,
        default=DEFAULT_DURATION,
        help=f"motion length [s] (default {DEFAULT_DURATION:g})",
    )
    parser.add_argument(
        "--dt",
        type=float,
        default=DEFAULT_DT,
        help="integration step [s] "
        f"(default 1/{1 / DEFAULT_DT:g}; frames are subsampled to 30 per "
        "second)",
    )
    parser.add_argument("--frames", action="store_true", help="draw the joint frames")
    parser.add_argument(
        "--com", action="store_true", help="mark each body's centre of mass with a sphere"
    )
    parser.add_argument(
        "--allow-outside-meshes",
        action="store_true",
        help="also load URDF meshes outside the robot's package folder",
    )


def run(args: argparse.Namespace) -> int:
    """Write the HTML file or serve the scene; return 0.

    With ``--serve``, SIGINT and SIGTERM are taken from the very start, so the first one
    always stops the command (during start-up or while serving).
    """
    if not args.serve:
        return _run(args, None)

    check_port(args.port)
    with StopRequest() as stop:
        return _run(args, stop)


def _run(args: argparse.Namespace, stop) -> int:
    if args.animate is not None and args.animate not in MOTIONS:
        raise ConfigurationError(
            f"--animate '{args.animate}' is unknown"
            f"{near_names(args.animate, MOTIONS)}; allowed: " + ", ".join(MOTIONS),
            value=args.animate,
            allowed=MOTIONS,
        )
    robot = load_robot(args)
    q = None if args.q is None else configuration_of(args, robot)
    if args.html is not None:
        check_target(args.html)  # before the simulation, not after; '' is refused
    trajectory = None
    if args.animate:
        trajectory = simulate(robot, args.animate, q, duration=args.duration, dt=args.dt)
    scene = make_scene(
        robot,
        q,
        trajectory,
        frames=args.frames,
        com=args.com,
        allow_outside_meshes=args.allow_outside_meshes,
    )
    what = (
        f"{robot.name}, "
        + (f"{args.animate} {args.duration:g} s" if args.animate else "at rest")
        + f", base {robot.base}, gravity {robot.gravity_text()}"
    )
    if args.html is not None:
        path = write_html(args.html, scene)
        print(f"visualisation: wrote {path} ({what})")
        return 0

    def ready(url: str) -> None:
        print(f"meshcat: serving {what} at {url} (Ctrl-C to stop)", flush=True)

    serve(scene, args.port, ready, stop)
    print("meshcat: stopped", flush=True)
    if stop is not None and stop.requested:
        sys.stderr.flush()
        os._exit(0)  # stopped by a signal: exit now, without the interpreter's finalization
    return 0
