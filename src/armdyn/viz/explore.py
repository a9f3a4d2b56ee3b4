"""The explorer: one page with the arm in meshcat beside live M, B, C, G and the torques.

The numbers come from armdyn's closed-form graph
(:func:`armdyn.codegen.closed.closed_form_graph`, the one every engine evaluates)
printed as JavaScript (:mod:`armdyn.codegen.js`); the link frames from the model's joint
placements and axes, composed in the page. Everything the page knows about the robot is
JSON data (:func:`armdyn.viz.explore_data.page_data`) in a ``<script
type="application/json">`` element (escaped: ``<``, ``>``, ``&``, U+2028/9), so no text of
a robot file reaches the script. The meshcat scene (built by
:class:`armdyn.viz.view.Scene`) is embedded as its meshcat commands, each gzipped and
base64-encoded and unpacked in the page with ``DecompressionStream``; the symbolic entries
(solution syntax) likewise. At load the page checks itself against values computed here
(:mod:`armdyn.viz.explore_data`). Pages of planar parameter files also show the tip's
task-space inertia Λ (xy) live, its cells and its ellipse (a script of
:mod:`armdyn.codegen.js` added after the page's own, self-tested against
:func:`armdyn.operational_space` at load).
"""

from __future__ import annotations

import json
import os
import re
from collections.abc import Callable
from html import escape
from importlib import resources
from importlib.util import find_spec
from pathlib import Path

import numpy as np

from armdyn.codegen.js import OPSPACE_JS, closed_form_js
from armdyn.dynamics.simulate import default_pose
from armdyn.files import atomic_write_text
from armdyn.robot.model import Robot, load
from armdyn.viz.explore_data import (
    ACCEL,
    SEED,
    SELF_TEST,
    TOLERANCE,
    ZOOM_OUT,
    entry_names,
    flat_form,
    geometry_nodes,
    joint_motions,
    opspace_data,
    pack,
    page_data,
    scene_commands,
    self_test_cases,
    symbolic_entries,
)
from armdyn.viz.server import StopRequest, serve
from armdyn.viz.view import make_scene

__all__ = [  # the page's data are defined in armdyn.viz.explore_data, importable from here
    "ACCEL",
    "SEED",
    "SELF_TEST",
    "TOLERANCE",
    "ZOOM_OUT",
    "Explorer",
    "entry_names",
    "flat_form",
    "geometry_nodes",
    "joint_motions",
    "meshcat_js",
    "notebook_explore",
    "opspace_data",
    "pack",
    "page_data",
    "scene_commands",
    "script_json",
    "self_test_cases",
    "symbolic_entries",
]

_PLACEHOLDER = re.compile(r"/\*\{\{(DATA|MESHCAT|CLOSED_FORM)\}\}\*/")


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
        q0: object | None = None,
    ) -> None:
        """Derive the closed form and build the scene; refuse robots explore cannot show.

        ``progress`` is called with a message at each step of a long derivation; ``q0``
        is the sliders' start (default :func:`armdyn.dynamics.simulate.default_pose`).
        """
        from armdyn.symbolic.derivation import derive  # imports sympy (~1 s), only for derivations

        self.robot = robot if isinstance(robot, Robot) else load(robot)
        joint_motions(self.robot)  # refuses other joints before the long work
        self.derivation = derive(self.robot, progress=progress)
        if progress is not None:
            progress("printing the closed form as JavaScript")
        self.code = closed_form_js(self.robot, progress)
        self.q0 = default_pose(self.robot) if q0 is None else np.asarray(q0, dtype=float)
        self.scene = make_scene(self.robot, self.q0, allow_outside_meshes=allow_outside_meshes)

    def html(self, live: bool = False) -> str:
        """Return the page (``live``: its scene from the meshcat server it is served by)."""
        data = page_data(self.robot, self.scene, self.derivation, self.code, live, self.q0)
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
