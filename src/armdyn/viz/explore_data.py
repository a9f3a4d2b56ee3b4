"""The explorer page's data: the robot's joints, visuals, entry names and self-test, as JSON.

Everything the page knows about the robot (:func:`page_data`): the joints' placements and
axes (the page composes the link frames), the scene's visuals, the entry names, the
symbolic entries in solution syntax and the scene's meshcat commands (each gzipped and
base64-encoded, :func:`pack`). At load the page evaluates :data:`SELF_TEST` configurations
and compares them with values computed here by :func:`armdyn.explicit_form`, showing a red
banner beyond :data:`TOLERANCE` (relative to the largest magnitude of each term). A cell's
text is 0 where its value is round-off, as in ``armdyn explicit``
(:data:`armdyn.check.report.ROUND_OFF` of the largest |entry| of M, B and C, or of G's
scale: the largest |G_i| over the page's configurations, any direction of gravity). Pages
of planar parameter files also get the tip's task-space inertia Λ (:func:`opspace_data`),
self-tested against :func:`armdyn.operational_space`.
"""

from __future__ import annotations

import base64
import gzip

import numpy as np
import pinocchio as pin

from armdyn.check.report import ROUND_OFF
from armdyn.dynamics.engines import explicit_form
from armdyn.dynamics.form import entry_name, pairs
from armdyn.dynamics.reference import gravity_scale
from armdyn.dynamics.simulate import default_pose, joint_ranges
from armdyn.opspace.frames import frame_id
from armdyn.opspace.space import SINGULAR, SingularTaskError, operational_space
from armdyn.opspace.tasks import task_labels, task_rows
from armdyn.robot.model import Robot
from armdyn.symbolic.treeform import joint_axes

TOLERANCE = 1e-9  # relative, per term, of the page's self-test
SELF_TEST = 3  # configurations the page checks at load
SEED = 20260  # of the self-test's configurations
ACCEL = 10.0  # [rad/s² or m/s²], range of the q̈ sliders
ZOOM_OUT = 1.6  # camera distance over the view's (the scene has half the window's width)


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


def page_data(
    robot: Robot,
    scene: object,
    derivation: object,
    code: object,
    live: bool = False,
    q0: object | None = None,
) -> dict:
    """Return everything the page needs, as JSON-able data (``q0``: the sliders' start)."""
    model = robot.model
    lo, hi = joint_ranges(robot)
    vmax = np.array(model.velocityLimit, dtype=float)
    vmax = np.where(np.isfinite(vmax) & (vmax > 0) & (vmax < 1e6), vmax, np.pi)
    motions = joint_motions(robot)
    q0 = default_pose(robot) if q0 is None else np.asarray(q0, dtype=float)
    cases = self_test_cases(robot)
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
