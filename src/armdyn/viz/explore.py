"""The explorer: one page with the arm in meshcat beside live M, B, C, G and the torques.

The numbers come from armdyn's closed-form graph
(:func:`armdyn.codegen.closed.closed_form_graph`, the one every engine evaluates)
printed as JavaScript (:mod:`armdyn.codegen.js`); the link frames from the model's joint
placements and axes, composed in the page. Everything the page knows about the robot is
JSON data in a ``<script type="application/json">`` element (escaped: ``<``, ``>``,
``&``, U+2028/9), so no text of a robot file reaches the script. The meshcat scene
(built by :class:`armdyn.viz.view.Scene`) is embedded as its meshcat commands,
each gzipped and base64-encoded and unpacked in the page with ``DecompressionStream``;
the symbolic entries (solution syntax) likewise. At load the page evaluates
:data:`SELF_TEST` configurations and compares them with values computed here by
:func:`armdyn.explicit_form`, showing a red banner beyond :data:`TOLERANCE` (relative to
the largest magnitude of each term). A cell's text is 0 where its value is round-off, as in
``armdyn explicit`` (:data:`armdyn.check.report.ROUND_OFF` of the largest |entry| of M, B
and C, or of G's scale: the largest |G_i| over the page's configurations, any direction of
gravity); its ``data-value`` keeps the full value. Pages of planar parameter files also
show the tip's task-space inertia Λ (xy) live, its cells and its ellipse (a script of
:mod:`armdyn.codegen.js` added after the page's own, self-tested against
:func:`armdyn.operational_space` at load).
"""

from __future__ import annotations

import base64
import gzip
import json
import os
import re
from collections.abc import Callable
from html import escape
from importlib import resources
from importlib.util import find_spec
from pathlib import Path

import numpy as np
import pinocchio as pin

from armdyn.check.report import ROUND_OFF
from armdyn.codegen.js import OPSPACE_JS, closed_form_js
from armdyn.dynamics.engines import explicit_form
from armdyn.dynamics.form import entry_name, pairs
from armdyn.dynamics.reference import gravity_scale
from armdyn.dynamics.simulate import default_pose, joint_ranges
from armdyn.files import atomic_write_text
from armdyn.opspace.frames import frame_id
from armdyn.opspace.space import SINGULAR, SingularTaskError, operational_space
from armdyn.opspace.tasks import task_labels, task_rows
from armdyn.robot.model import Robot, load
from armdyn.symbolic.treeform import joint_axes
from armdyn.viz.server import StopRequest, serve
from armdyn.viz.view import make_scene

TOLERANCE = 1e-9  # relative, per term, of the page's self-test
SELF_TEST = 3  # configurations the page checks at load
SEED = 20260  # of the self-test's configurations
ACCEL = 10.0  # [rad/s² or m/s²], range of the q̈ sliders
ZOOM_OUT = 1.6  # camera distance over the view's (the scene has half the window's width)
_PLACEHOLDER = re.compile(r"/\*\{\{(DATA|MESHCAT|CLOSED_FORM)\}\}\*/")


def _column_major(T: np.ndarray) -> list[float]:
    """Return a 4×4 matrix as the 16 numbers meshcat's set_transform takes."""
    return [float(x) for x in np.asarray(T, float).flatten(order="F")]


def joint_motions(robot: Robot) -> list[dict]:
    """Return, per joint, its parent, placement, kind ("R"/"P") and unit axis (its frame).

    Raises:
        ModelError: A joint that is neither revolute nor prismatic about one axis.
    """
    model = robot.model
    revolute, axes = joint_axes(robot)
    return [
        {
            "parent": int(model.parents[j]),
            "kind": "R" if revolute[j - 1] else "P",
            "axis": [float(x) for x in axes[j - 1]],
            "index": int(model.joints[j].idx_q),
            "placement": _column_major(model.jointPlacements[j].homogeneous),
        }
        for j in range(1, model.njoints)
    ]


def geometry_nodes(scene: object) -> list[dict]:
    """Return, per visual of ``scene``, its meshcat path, joint and scaled placement."""
    # imports meshcat (~0.5 s), only for scenes
    from pinocchio.visualize.meshcat_visualizer import applyScalingOnHomegeneousTransform

    out = []
    for obj in scene.gmodel.geometryObjects:
        name = scene.pv.getViewerNodeName(obj, pin.GeometryType.VISUAL)
        local = applyScalingOnHomegeneousTransform(obj.placement.homogeneous, obj.meshScale)
        out.append(
            {
                "path": ["meshcat", *name.split("/")],
                "joint": int(obj.parentJoint),
                "local": _column_major(local),
            }
        )
    return out


def flat_form(form: object) -> list[float]:
    """Return M (row-major), B, C, G of one explicit form as one list (the page's ``out``)."""
    return [
        float(x)
        for x in np.concatenate(
            [np.ravel(form.M), np.ravel(form.B), np.ravel(form.C), np.ravel(form.G)]
        )
    ]


def self_test_cases(robot: Robot) -> list[dict]:
    """Return :data:`SELF_TEST` configurations inside the limits with their explicit form."""
    lo, hi = joint_ranges(robot)
    rng = np.random.default_rng(SEED)
    cases = []
    for _ in range(SELF_TEST):
        q = lo + (hi - lo) * rng.random(robot.n)
        form = explicit_form(robot, q, engine="pinocchio")
        cases.append({"q": [float(x) for x in q], "values": flat_form(form)})
    return cases


def opspace_data(robot: Robot) -> dict | None:
    """Return what the page needs for the tip's live Λ, or None (not a planar arm).

    For planar parameter files: the default frame (the tip) and task (xy), the tip's
    joint and placement in that joint's frame, and the self-test's configurations with
    Λ from :func:`armdyn.operational_space` (those where J M⁻¹ Jᵀ is not singular).
    """
    if robot.arm is None:
        return None
    name, fid = frame_id(robot, None)
    task, rows = task_rows(robot, None)
    frame = robot.model.frames[fid]
    cases = []
    for case in self_test_cases(robot):
        try:
            space = operational_space(robot, np.array(case["q"]))
        except SingularTaskError:
            continue
        cases.append({"q": case["q"], "Lambda": [float(x) for x in np.ravel(space.Lambda)]})
    return {
        "frame": name,
        "task": task,
        "rows": list(rows),
        "labels": list(task_labels(task)),
        "joint": int(frame.parentJoint),
        "tip": _column_major(frame.placement.homogeneous),
        "singular": SINGULAR,
        "selfTest": cases,
    }


def entry_names(n: int) -> dict[str, list]:
    """Return the entry names of M, B, C (rows of names) and G (a list)."""
    p = len(pairs(n))
    return {
        "M": [[entry_name("M", i, j, n) for j in range(n)] for i in range(n)],
        "B": [[entry_name("B", i, c, n) for c in range(p)] for i in range(n)],
        "C": [[entry_name("C", i, j, n) for j in range(n)] for i in range(n)],
        "G": [entry_name("G", i, 0, n) for i in range(n)],
    }


def symbolic_entries(derivation: object) -> list[str]:
    """Return every entry in solution syntax, in the page's ``out`` order."""
    # imports sympy (~1 s), only for symbolic output
    from armdyn.symbolic.formats import to_solution_syntax

    exprs = list(derivation.M) + list(derivation.B) + list(derivation.C) + list(derivation.G)
    return [to_solution_syntax(e, derivation.n) for e in exprs]


def pack(data: bytes) -> str:
    """Return ``data`` gzipped and base64-encoded (the page unpacks it)."""
    return base64.b64encode(gzip.compress(data, compresslevel=6, mtime=0)).decode("ascii")


def scene_commands(scene: object) -> list[str]:
    """Return the scene's meshcat commands (objects, properties, transforms), packed."""
    from meshcat.servers.tree import walk  # meshcat: ~0.5 s to import, only for scenes

    out = []
    for node in walk(scene.viewer.window.bridge.tree):
        blobs = [node.object, *node.properties, node.transform, node.animation]
        out.extend(pack(b) for b in blobs if b is not None)
    return out


def script_json(data: object) -> str:
    """Return JSON safe inside a ``<script>`` element."""
    text = json.dumps(data, separators=(",", ":"), allow_nan=False)
    for char, code in (
        ("<", "\\u003c"),
        (">", "\\u003e"),
        ("&", "\\u0026"),
        ("\u2028", "\\u2028"),
        ("\u2029", "\\u2029"),
    ):
        text = text.replace(char, code)
    return text


def page_data(
    robot: Robot, scene: object, derivation: object, code: object, live: bool = False
) -> dict:
    """Return everything the page needs, as JSON-able data."""
    model = robot.model
    lo, hi = joint_ranges(robot)
    vmax = np.array(model.velocityLimit, dtype=float)
    vmax = np.where(np.isfinite(vmax) & (vmax > 0) & (vmax < 1e6), vmax, np.pi)
    motions = joint_motions(robot)
    q0, cases = default_pose(robot), self_test_cases(robot)
    g_scale = max(gravity_scale(robot, q) for q in [q0, *(case["q"] for case in cases)])
    return {
        "robot": robot.name,
        "source": robot.source,
        "n": robot.n,
        "gravity": [float(x) for x in robot.gravity],
        "joints": [model.names[j] for j in range(1, model.njoints)],
        "kinds": [m["kind"] for m in motions],
        "lower": [float(x) for x in lo],
        "upper": [float(x) for x in hi],
        "q0": [float(x) for x in q0],
        "rate": [float(x) for x in vmax],
        "accel": ACCEL,
        "rows": code.rows,
        "size": code.size,
        "names": entry_names(robot.n),
        "motions": motions,
        "nodes": geometry_nodes(scene),
        "tolerance": TOLERANCE,
        "selfTest": cases,
        "roundOff": ROUND_OFF,
        "gravityScale": g_scale,
        "symbolic": pack("\n".join(symbolic_entries(derivation)).encode("utf-8")),
        "zoomOut": ZOOM_OUT,
        "live": live,
        "commands": [] if live else scene_commands(scene),
        "opspace": opspace_data(robot),
    }


def meshcat_js() -> str:
    """Return meshcat's viewer script (the one its static HTML inlines)."""
    origin = find_spec("meshcat").origin
    return (Path(origin).parent / "viewer" / "dist" / "main.min.js").read_text(encoding="utf-8")


class Explorer:
    """The explorer of one robot: its scene, closed form and page.

    Attributes:
        robot: The robot explored.
        scene: Its meshcat scene at the default pose.
        derivation: Its symbolic closed form (:func:`armdyn.symbolic.derivation.derive`),
            shown as text on the page.
        code: Its closed-form graph printed as JavaScript (:mod:`armdyn.codegen.js`).
    """

    def __init__(
        self,
        robot: object,
        *,
        allow_outside_meshes: bool = False,
        progress: Callable[[str], None] | None = None,
    ) -> None:
        """Derive the closed form and build the scene; refuse robots explore cannot show.

        ``progress`` is called with a message at each step of a long derivation.
        """
        from armdyn.symbolic.derivation import derive  # imports sympy (~1 s), only for derivations

        self.robot = robot if isinstance(robot, Robot) else load(robot)
        joint_motions(self.robot)  # refuses other joints before the long work
        self.derivation = derive(self.robot, progress=progress)
        if progress is not None:
            progress("printing the closed form as JavaScript")
        self.code = closed_form_js(self.robot, progress)
        self.scene = make_scene(
            self.robot, default_pose(self.robot), allow_outside_meshes=allow_outside_meshes
        )

    def html(self, live: bool = False) -> str:
        """Return the page (``live``: its scene from the meshcat server it is served by)."""
        data = page_data(self.robot, self.scene, self.derivation, self.code, live)
        parts = {
            "DATA": script_json(data),
            "MESHCAT": meshcat_js(),
            "CLOSED_FORM": self.code.source,
        }
        template = resources.files("armdyn").joinpath("data/explore.html")
        page = _PLACEHOLDER.sub(lambda m: parts[m.group(1)], template.read_text(encoding="utf-8"))
        if data["opspace"] is None:
            return page
        head, tail, rest = page.rpartition("</body>")
        return f"{head}<script>\n{OPSPACE_JS}</script>\n{tail}{rest}"

    def write(self, path: str | os.PathLike[str]) -> Path:
        """Write the self-contained page to ``path`` atomically; return the path."""
        return atomic_write_text(path, self.html())

    def serve(
        self, port: int, ready: Callable[[str], None] = print, stop: StopRequest | None = None
    ) -> None:
        """Serve the page at ``/explore`` beside meshcat's live server (see :func:`serve`)."""
        import tornado.web  # tornado (meshcat's server): ~0.2 s, only to serve

        page = self.html(live=True)

        class Page(tornado.web.RequestHandler):
            def get(self) -> None:
                self.set_header("Content-Type", "text/html; charset=utf-8")
                self.write(page)

        serve(
            self.scene,
            port,
            lambda url: ready(url.replace("/static/", "/explore")),
            stop,
            routes=((r"/explore", Page),),
        )


def notebook_explore(robot: object, height: int = 600):
    """Return an IPython-displayable iframe (srcdoc: the explorer page) of ``robot``."""
    from IPython.display import HTML  # IPython: optional, only in notebooks

    page = escape(Explorer(robot).html(), quote=True)
    return HTML(
        f'<div style="height: {int(height)}px; width: 100%">'
        f'<iframe srcdoc="{page}" style="width: 100%; height: 100%; border: none">'
        "</iframe></div>"
    )
