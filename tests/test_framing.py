"""The scene's framing without a browser: the box the robot fills over the motion, the
camera's distance, the grid perpendicular to gravity below the lowest point (none for
planar arms). The pictures themselves are checked in test_browser.py."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
import umsgpack

import armdyn
from armdyn.dynamics.simulate import simulate
from armdyn.viz.framing import FOV, MARGIN, bounds, corners, up_rotation
from armdyn.viz.view import make_scene


def _node(scene, path: str) -> dict:
    node = scene.viewer.window.bridge.tree
    for part in path.strip("/").split("/"):
        node = node[part]
    return node


def _transform(scene, path: str) -> np.ndarray:
    data = umsgpack.unpackb(_node(scene, path).transform)
    return np.array(data["matrix"], dtype=float).reshape(4, 4).T


def _property(scene, path: str, key: str):
    for raw in _node(scene, path).properties:
        data = umsgpack.unpackb(raw)
        if data["property"] == key:
            value = data["value"]
    return value


def _points(robot, qs) -> np.ndarray:
    """Every frame origin at every configuration, base frame (independent of Scene.bounds)."""
    data = robot.model.createData()
    out = []
    for q in qs:
        pin.framesForwardKinematics(robot.model, data, np.asarray(q, float))
        out += [f.translation.copy() for f in data.oMf]
    return np.array(out)


@pytest.mark.parametrize(
    "robot, motion", [("erd:ur5", None), ("erd:panda", "sweep"), (None, "free-fall")]
)
def test_camera_sees_everything_the_robot_reaches(robot, motion):
    robot = armdyn.load(robot)
    traj = simulate(robot, motion, duration=2.0) if motion else None
    scene = make_scene(robot, trajectory=traj)
    from armdyn.dynamics.simulate import default_pose

    qs = traj.subsample(30.0).q if traj is not None else [default_pose(robot)]
    lo, hi = bounds(robot.model, scene.gmodel, qs)
    pts = _points(robot, qs)
    assert np.all(pts >= lo - 1e-9) and np.all(pts <= hi + 1e-9), (
        f"{robot.name}: frame origins outside the box"
    )
    root = _transform(scene, "/meshcat/armdyn")
    up = up_rotation(robot.gravity)
    assert np.allclose(root[:3, :3], up[:3, :3]), f"{robot.name}: gravity points down"
    world = pts @ root[:3, :3].T + root[:3, 3]
    eye_y_up = np.array(_property(scene, "/Cameras/default/rotated/<object>", "position"))
    eye = np.array([eye_y_up[0], -eye_y_up[2], eye_y_up[1]])
    forward = -eye / np.linalg.norm(eye)  # the camera looks at the origin
    right = np.cross(forward, [0, 0, 1.0])
    right /= np.linalg.norm(right)
    upv = np.cross(right, forward)
    rel = world - eye
    depth = rel @ forward
    assert np.all(depth > 0), f"{robot.name}: points behind the camera"
    half = np.tan(np.radians(FOV) / 2)
    v = np.abs(rel @ upv) / depth
    u = np.abs(rel @ right) / depth
    assert np.all(v <= half / MARGIN + 1e-9) and np.all(u <= half / MARGIN + 1e-9), (
        f"{robot.name}: a point outside the view"
    )
    assert max(v.max(), u.max()) >= 0.5 * half, f"{robot.name}: the camera is too far"


def test_grid_lies_below_the_lowest_point_and_is_off_for_planar_arms():
    ur5 = armdyn.load("erd:ur5")
    scene = make_scene(ur5, [0, -1.2, 1.2, 0, 0, 0])
    root = _transform(scene, "/meshcat/armdyn")
    lo, hi = bounds(ur5.model, scene.gmodel, [[0, -1.2, 1.2, 0, 0, 0]])
    lowest = float(np.min((corners(lo, hi) @ root[:3, :3].T + root[:3, 3])[:, 2]))
    grid = _transform(scene, "/Grid")
    assert np.allclose(grid[:3, :3], np.eye(3)), "ur5: grid in the plane ⊥ gravity"
    assert lowest - 0.01 <= grid[2, 3] < lowest, f"ur5: grid at {grid[2, 3]}, lowest {lowest}"
    arm = make_scene(armdyn.load(None))
    assert _property(arm, "/Grid", "visible") is False, "planar arm: no grid"
