"""``armdyn explore ROBOT (--html FILE | --serve)``: drag the arm, watch M, B, C, G change.

A floating base is held still at a pose (``--q``: position, quaternion x, y, z, w, then
the joints' start values; default the origin, unrotated). With the base's twist and
acceleration 0, the joints' rows of the floating form are those of the robot welded
there: M, B, C of the joints' block and the joints' rows of G equal the fixed-base robot's
under gravity R_baseᵀ g (g in world axes, R_base the base's rotation), so the page
explores that fixed robot (:func:`held_robot`), says so, and turns its scene to the base's
orientation.
"""

from __future__ import annotations

import argparse
import sys
from html import escape

import numpy as np
import pinocchio as pin

from armdyn.cli.common import add_robot, configuration_of, load_robot, lock_of
from armdyn.dynamics.simulate import default_pose, joint_ranges
from armdyn.errors import ConfigurationError, ModelError
from armdyn.files import check_target
from armdyn.robot.model import Robot, load
from armdyn.viz import framing
from armdyn.viz.explore import Explorer, script_json
from armdyn.viz.server import StopRequest
from armdyn.viz.view import ROOT

HELP = (
    "a page with the arm, one slider per joint and live M, B, C, G and torques: "
    "a self-contained HTML file or a local server"
)
EXAMPLES = """\
examples:
  armdyn explore --html explore.html                 the default arm
  armdyn explore erd:ur5 --html ur5.html
  armdyn explore erd:panda --serve --port 7000       (Ctrl-C to stop)
  armdyn explore erd:solo12 --html solo.html         its base held at the origin

The HTML file needs no server or network. Its numbers come from armdyn's closed form
(as in `armdyn derive`), so robots `derive` cannot handle are refused. A floating base
is held still at --q's pose (default: the origin, unrotated): the joints' M, B, C, G are
then those of the robot welded there, gravity turned into the base's frame.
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
        "--q",
        metavar="Q1,Q2,…",
        default=None,
        help="the sliders' start [rad or m] (default: zero, inside the joint limits); a "
        "floating base: first its pose x, y, z, quaternion x, y, z, w, where it is held "
        "(default 0,0,0,0,0,0,1)",
    )
    parser.add_argument(
        "--allow-outside-meshes",
        action="store_true",
        help="also load URDF meshes outside the robot's package folder",
    )


class HeldBase:
    """A floating base held still: its pose and the fixed robot welded there.

    Attributes:
        floating: The floating robot (gravity ``g`` in world axes).
        robot: The fixed-base robot with the same joints, gravity R_baseᵀ g.
        position: The base's position [m], world axes.
        quaternion: The base's unit quaternion x, y, z, w (as given, within 1e-6 of norm 1).
        rotation: R_base (normalised), base axes to world axes.
        q: The joints' start values (the fixed robot's q).
    """

    def __init__(
        self,
        floating: Robot,
        q: object | None,
        source: object = None,
        lock: dict | None = None,
    ) -> None:
        """Weld ``floating`` at its q (nq values; None: :func:`default_pose`).

        ``source`` is the ROBOT it was loaded from (default: ``floating`` itself), loaded
        again with ``base="fixed"``, ``lock`` and the base's gravity.
        """
        q = default_pose(floating) if q is None else np.asarray(q, dtype=float)
        self.floating = floating
        self.position, self.quaternion = q[:3].copy(), q[3:7].copy()
        x, y, z, w = self.quaternion
        self.rotation = pin.Quaternion(w, x, y, z).normalized().toRotationMatrix()
        gravity = tuple(float(v) for v in self.rotation.T @ floating.gravity)
        self.robot = load(
            floating if source is None else source, gravity=gravity, lock=lock, base="fixed"
        )
        if tuple(self.robot.joint_names) != tuple(floating.joint_names[1:]):
            raise ModelError(
                f"{floating.source}: its fixed-base joints differ from the floating base's",
                value=floating.source,
            )
        self.q = q[7:].copy()

    def text(self) -> str:
        """Return the pose, for the page and the command's line."""
        position = ", ".join(f"{v:g}" for v in self.position)
        quaternion = ", ".join(f"{v:g}" for v in self.quaternion)
        return f"position ({position}) m, quaternion x, y, z, w ({quaternion})"

    def note(self) -> str:
        """Return the page's sentence on the held base."""
        return (
            f"Floating base held still at {self.text()} in world axes (the base's twist "
            "and acceleration 0): q, M, B, C, G are the joints' only, those of the robot "
            "welded at that pose; the gravity shown is the world's "
            f"({', '.join(f'{v:g}' for v in self.floating.gravity)}) m/s² in the base's "
            "axes (R_baseᵀ g). The scene shows the base's orientation, centred in view "
            "(its position is not drawn)."
        )

    def data(self) -> dict:
        """Return the pose as JSON-able data (the page's ``armdyn-base`` element)."""
        return {
            "base": "held",
            "position": [float(v) for v in self.position],
            "quaternion": [float(v) for v in self.quaternion],
            "rotation": [[float(v) for v in row] for row in self.rotation],
            "worldGravity": [float(v) for v in self.floating.gravity],
            "text": self.note(),
        }

    def turn(self, scene: object) -> None:
        """Turn ``scene``'s robot from its gravity-down framing to the base's orientation.

        The framing (:func:`armdyn.viz.framing.frame`) turns the fixed robot by the least
        rotation taking its gravity down; the base's orientation differs from it by a
        turn about the vertical, applied here about the view's centre (so the grid stays
        below the robot; the camera's distance is the framing's).
        """
        model, g_base = self.robot.model, self.robot.gravity
        up_base = framing.up_rotation(g_base)
        up_world = framing.up_rotation(self.floating.gravity)
        lo, hi = framing.bounds(model, scene.gmodel, [self.q])
        world = framing.corners(lo, hi) @ up_base[:3, :3].T
        root = np.eye(4)
        root[:3, 3] = -(world.min(axis=0) + world.max(axis=0)) / 2
        turn = np.eye(4)
        turn[:3, :3] = up_world[:3, :3] @ self.rotation @ up_base[:3, :3].T
        scene.viewer[ROOT].set_transform(turn @ root @ up_base)


class HeldExplorer(Explorer):
    """The explorer of a floating robot's joints, its base held (:class:`HeldBase`)."""

    def __init__(self, held: HeldBase, **options) -> None:
        """Build the fixed robot's explorer at the joints' start, turned to the base."""
        super().__init__(held.robot, q0=held.q, **options)
        self.held = held
        held.turn(self.scene)

    def html(self, live: bool = False) -> str:
        """Return the page, with the held base's sentence and data."""
        page = super().html(live)
        note = f'<div class="note" id="held-base">{escape(self.held.note())}</div>'
        data = (
            '<script id="armdyn-base" type="application/json">'
            f"{script_json(self.held.data())}</script>"
        )
        anchor = '<div class="note" id="subtitle"></div>'
        if anchor not in page:
            anchor = '<div id="panel">'
        page = page.replace(anchor, anchor + note, 1)
        head, tail, rest = page.rpartition("</body>")
        return f"{head}{data}\n{tail}{rest}"


def _check_start(robot: Robot, q: np.ndarray) -> None:
    """Refuse start values outside the sliders' ranges."""
    lo, hi = joint_ranges(robot)
    for name, value, a, b in zip(robot.joint_names, q, lo, hi):
        if not a <= value <= b:
            raise ConfigurationError(
                f"--q: {name} = {value:g} is outside its slider's range [{a:g}, {b:g}]",
                value=float(value),
                allowed=(float(a), float(b)),
            )


def run(args: argparse.Namespace) -> int:
    """Write the page or serve it; return 0."""
    if args.serve and not 1 <= args.port <= 65535:
        raise ConfigurationError(f"--port {args.port}: 1…65535 is allowed", value=args.port)
    robot = load_robot(args)
    q = None if args.q is None else np.array(configuration_of(args, robot))
    held = None
    if robot.floating:
        held = HeldBase(robot, q, args.robot, lock_of(args) or None)
        robot, q = held.robot, held.q
    if q is not None:
        _check_start(robot, q)
    if args.html:
        check_target(args.html)  # before the derivation, not after
    options = {
        "allow_outside_meshes": args.allow_outside_meshes,
        "progress": lambda message: print(f"explorer: {message}", file=sys.stderr, flush=True),
    }
    if held is not None:
        explorer = HeldExplorer(held, **options)
    else:
        explorer = Explorer(robot, q0=q, **options)
    what = f"{robot.name}, n = {robot.n}, gravity {robot.gravity_text()}"
    if held is not None:
        what += f", floating base held at {held.text()}"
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
