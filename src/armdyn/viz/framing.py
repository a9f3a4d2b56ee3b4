"""Framing the scene: the camera fitted to the robot's bounding box over the motion.

The box is that of every visual (meshes included) placed at every configuration shown;
the robot is centred on the point meshcat's camera orbits, the camera placed as close as
keeps the box in view, and a grid of round cells laid perpendicular to gravity below the
lowest point (none for planar arms). The grid stays in front of the camera: Chromium's
software renderer drops grid lines that reach behind it.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pinocchio as pin

from armdyn.robot.model import Robot

FOV = 75.0  # [degrees], meshcat's vertical field of view
VIEW = np.array([0.4, -1.2, 0.5])  # direction from the robot to the camera (z up): front, above
MARGIN = 1.1  # the box's corners stay within 1/MARGIN of the half field of view
GRID_REACH = 1.2  # the grid's half-width over the bounding sphere's radius
GRID_COLOR = 0x8C8C8C  # grey, like meshcat's own grid


def up_rotation(gravity: np.ndarray) -> np.ndarray:
    """Return the 4×4 rotation turning −gravity into +z (identity without gravity)."""
    T = np.eye(4)
    norm = float(np.linalg.norm(gravity))
    if norm == 0.0:
        return T
    up, z = -np.asarray(gravity, float) / norm, np.array([0.0, 0.0, 1.0])
    c = float(up @ z)
    if c < -1 + 1e-12:
        T[:3, :3] = np.diag([1.0, -1.0, -1.0])
        return T
    v = np.cross(up, z)
    vx = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])
    T[:3, :3] = np.eye(3) + vx + vx @ vx / (1 + c)
    return T


def bounds(
    model: pin.Model, gmodel: pin.GeometryModel, configurations: object
) -> tuple[np.ndarray, np.ndarray]:
    """Return the box (lower, upper corner) [m], base frame, the visuals fill over q's.

    Each visual's own bounding box (meshes included), placed at every configuration,
    and every frame's origin.
    """
    data, gdata = model.createData(), gmodel.createData()
    boxes = []
    for obj in gmodel.geometryObjects:
        try:
            obj.geometry.computeLocalAABB()
            box = obj.geometry.aabb_local
            lo, hi = np.array(box.min_), np.array(box.max_)
        except (AttributeError, RuntimeError):  # a geometry without a box: its origin
            lo = hi = np.zeros(3)
        boxes.append(corners(lo, hi) * np.asarray(obj.meshScale))
    points = []
    for q in np.atleast_2d(np.asarray(configurations, dtype=float)):
        pin.forwardKinematics(model, data, q)
        pin.updateFramePlacements(model, data)
        pin.updateGeometryPlacements(model, data, gmodel, gdata)
        points += [f.translation[None, :] for f in data.oMf]
        points += [c @ m.rotation.T + m.translation for c, m in zip(boxes, gdata.oMg)]
    points = np.concatenate(points)
    return points.min(axis=0), points.max(axis=0)


def frame(
    viewer: Any, root_node: str, robot: Robot, gmodel: pin.GeometryModel, configurations: object
) -> None:
    """Fit the camera and the grid to ``robot`` over ``configurations`` (rows of q).

    The robot's node ``root_node`` is turned so that gravity points down and moved so
    that the centre of its bounding box is the origin, which meshcat's camera orbits.
    The camera looks from the front and above (VIEW), as close as keeps every corner of
    the box inside the vertical field of view (also used horizontally: windows are wider than tall).
    The grid lies perpendicular to gravity just below the lowest point the robot
    reaches, no wider than the space in front of the camera; an arm from parameters
    (planar, swinging below its base) or a robot without gravity gets none.
    """
    up = up_rotation(robot.gravity)
    lo, hi = bounds(robot.model, gmodel, configurations)
    world = corners(lo, hi) @ up[:3, :3].T
    wlo, whi = world.min(axis=0), world.max(axis=0)
    centre = (wlo + whi) / 2
    root = np.eye(4)
    root[:3, 3] = -centre
    viewer[root_node].set_transform(root @ up)
    view = VIEW / np.linalg.norm(VIEW)
    right = np.cross(view, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    above = np.cross(right, view)
    p = corners(wlo, whi) - centre
    k = MARGIN / np.tan(np.radians(FOV) / 2)
    lateral = np.maximum(np.abs(p @ right), np.abs(p @ above))
    radius = max(float(np.linalg.norm(whi - wlo)) / 2, 0.05)  # [m]
    distance = max(float(np.max(p @ view + k * lateral)), radius)
    eye = view * distance  # z up; the camera's node is y up: (x, z, −y) there
    viewer["/Cameras/default/rotated/<object>"].set_property(
        "position", [float(eye[0]), float(eye[2]), float(-eye[1])]
    )
    if robot.arm is not None or not np.any(robot.gravity):
        viewer["/Grid"].set_property("visible", False)
        return
    viewer["/Grid"].set_object(_grid(GRID_REACH * radius))
    grid = np.eye(4)
    grid[2, 3] = wlo[2] - centre[2] - 1e-3 * radius
    viewer["/Grid"].set_transform(grid)


def corners(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Return the 8 corners (8, 3) of the box from ``lo`` to ``hi``."""
    return np.array(np.meshgrid(*zip(lo, hi), indexing="ij")).reshape(3, -1).T


def _grid(half: float):
    """Return meshcat line segments of a square grid in the x-y plane, ±``half`` [m] wide.

    The cell is a round length (1, 2 or 5 × 10^k m) giving 4 to 10 cells each side.
    """
    import meshcat.geometry as mg  # meshcat: ~0.5 s to import, only for scenes

    exponent = np.floor(np.log10(half / 4))
    cell = min((f * 10**exponent for f in (1, 2, 5, 10)), key=lambda c: abs(half / c - 6))
    ticks = np.arange(-np.floor(half / cell), np.floor(half / cell) + 1) * cell
    edge = ticks[-1]
    segments = [[(t, -edge, 0.0), (t, edge, 0.0)] for t in ticks]
    segments += [[(-edge, t, 0.0), (edge, t, 0.0)] for t in ticks]
    points = np.array(segments, dtype=np.float32).reshape(-1, 3).T
    return mg.LineSegments(mg.PointsGeometry(points), mg.LineBasicMaterial(color=GRID_COLOR))
