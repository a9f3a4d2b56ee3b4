"""Scene, static HTML and mesh-path rules of armdyn.viz.view, and `armdyn view` input."""

from __future__ import annotations

import base64
import math
import re
from pathlib import Path

import numpy as np
import psutil
import pytest
import umsgpack

import armdyn
from armdyn.dynamics.simulate import simulate
from armdyn.errors import ModelError
from armdyn.robot.params import random_arm
from armdyn.robot.urdf import link_color
from armdyn.viz.framing import up_rotation
from armdyn.viz.view import Scene, make_scene, notebook_view
from tests.helpers import run_armdyn

COMMAND = re.compile(r'fetch\("data:application/octet-binary;base64,([A-Za-z0-9+/=]+)"\)')


def commands(html: str) -> list[dict]:
    """Decode the meshcat commands embedded in a static HTML export."""
    return [umsgpack.unpackb(base64.b64decode(b)) for b in COMMAND.findall(html)]


def hex_of(rgba) -> int:
    return int(rgba[0] * 255) << 16 | int(rgba[1] * 255) << 8 | int(rgba[2] * 255)


def planar_com(arm, q):
    """Centres of mass of a planar arm, by hand: x, y in the arm's plane [m]."""
    out, x, y, phi = [], 0.0, 0.0, 0.0
    for link, qi in zip(arm.links, q):
        phi += qi
        out.append((x + link.r * math.cos(phi), y + link.r * math.sin(phi)))
        x, y = x + link.L * math.cos(phi), y + link.L * math.sin(phi)
    return out


@pytest.mark.parametrize("n", [1, 3, 6])
def test_static_html_holds_each_link_in_its_colour_and_the_coms(n):
    arm = random_arm(n, seed=40 + n)
    robot = armdyn.load(arm)
    q = np.random.default_rng(n).uniform(-1, 1, n)
    html = make_scene(robot, q, com=True).static_html()
    assert "MeshCat.Viewer" in html and "<script src" not in html, f"n={n}: JS inline"
    urls = set(re.findall(r"https?://[^\s\"'<>)]*", html))
    assert urls <= {"http://www.w3.org/1999/xhtml"}, f"n={n}: external URLs {urls}"
    assert not re.search(r"(src|href)\s*=\s*[\"']?//", html), f"n={n}: protocol-relative link"
    cmds = commands(html)
    colours = {
        c["object"]["materials"][0]["color"]
        for c in cmds
        if c["type"] == "set_object" and "/visuals/" in c["path"]
    }
    for i in range(n):
        assert hex_of(link_color(i)) in colours, f"n={n}: link {i + 1} colour missing"
    rot = up_rotation(robot.gravity)
    spheres = {
        c["path"]: np.array(c["matrix"]).reshape(4, 4).T
        for c in cmds
        if c["type"] == "set_transform" and "/com/" in c["path"]
    }
    assert len(spheres) == n, f"n={n}: one COM marker per link, got {len(spheres)}"
    for i, (x, y) in enumerate(planar_com(arm, q)):
        T = spheres[f"/meshcat/armdyn/com/{i + 1}"]
        assert np.allclose(T[:3, 3], [x, y, 0.0], atol=1e-12), f"n={n}: COM of link {i + 1}"
    root = [
        np.array(c["matrix"]).reshape(4, 4).T
        for c in cmds
        if c["type"] == "set_transform" and c["path"] == "/meshcat/armdyn"
    ]
    assert np.allclose(root[-1][:3, :3], rot[:3, :3]), f"n={n}: turned gravity-down"
    tip = root[-1] @ np.append(*[np.array([*planar_com(arm, q)[-1], 0.0]), 1.0])
    assert abs(tip[1]) < 1e-12, f"n={n}: the arm's plane stays the camera's x-z plane"


@pytest.mark.parametrize("g", [(0, -9.81, 0), (0, 0, -9.81), (0, 0, 9.81), (3, -4, 12)])
def test_up_rotation_turns_gravity_down(g):
    R = up_rotation(np.array(g, float))
    assert np.allclose(R[:3, :3] @ R[:3, :3].T, np.eye(3)) and np.isclose(
        np.linalg.det(R[:3, :3]), 1.0
    ), f"g={g}: a rotation"
    down = R[:3, :3] @ np.array(g, float) / np.linalg.norm(g)
    assert np.allclose(down, [0, 0, -1], atol=1e-12), f"g={g}: gravity points to -z"


def test_animation_has_one_key_per_frame_and_the_motion():
    robot = armdyn.load(None)
    traj = simulate(robot, "free-fall", duration=2.0)
    html = make_scene(robot, trajectory=traj).static_html()
    anim = [c for c in commands(html) if c["type"] == "set_animation"]
    assert len(anim) == 1, "free-fall: one animation"
    tracks = {a["path"]: a["clip"]["tracks"] for a in anim[0]["animations"]}
    link3 = next(t for p, t in tracks.items() if "link3" in p)
    keys = next(t["keys"] for t in link3 if t["name"] == ".position")
    assert len(keys) == 61, f"free-fall: 2 s at 30 fps has 61 keys, got {len(keys)}"
    sub = traj.subsample(30)
    x, y = planar_com(robot.arm, sub.q[-1])[2]
    L3 = robot.arm.links[2]
    phi = sub.q[-1].sum()
    end = np.array([x - L3.r * math.cos(phi), y - L3.r * math.sin(phi), 0.0])
    box = np.array(keys[-1]["value"]) - end  # box centre = joint 3 + L3/2 along the link
    assert np.allclose(box, [L3.L / 2 * math.cos(phi), L3.L / 2 * math.sin(phi), 0], atol=1e-6), (
        "free-fall: last frame places link 3 where q says"
    )


def write_mesh_robot(folder: Path, filename: str) -> Path:
    """A one-link URDF whose visual is the STL mesh ``filename``."""
    urdf = folder / "robot.urdf"
    urdf.write_text(f"""<robot name="meshy">
  <link name="base"/>
  <link name="arm"><inertial><mass value="1"/><origin xyz="0.5 0 0"/>
    <inertia ixx="0.01" iyy="0.1" izz="0.1" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><geometry><mesh filename="{filename}"/></geometry></visual></link>
  <joint name="j1" type="revolute"><parent link="base"/><child link="arm"/>
    <axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
</robot>""")
    return urdf


STL = """solid t
facet normal 0 0 1
 outer loop
  vertex 0 0 0
  vertex 1 0 0
  vertex 0 1 0
 endloop
endfacet
endsolid t
"""


@pytest.mark.parametrize(
    "where, inside",
    [
        ("meshes/part.stl", True),
        ("package://pkg/meshes/part.stl", True),
        ("../outside.stl", False),
        ("ABSOLUTE", False),
    ],
)
def test_meshes_load_only_inside_the_package_folder(tmp_path, where, inside):
    pkg = tmp_path / "pkg"
    (pkg / "meshes").mkdir(parents=True)
    (pkg / "meshes" / "part.stl").write_text(STL)
    (tmp_path / "outside.stl").write_text(STL)
    where = str(tmp_path / "outside.stl") if where == "ABSOLUTE" else where
    robot = armdyn.load(str(write_mesh_robot(pkg, where)))
    if inside:
        scene = Scene(robot)
        assert scene.gmodel.ngeoms == 1, f"{where}: the mesh is loaded"
        assert Path(scene.gmodel.geometryObjects[0].meshPath) == pkg / "meshes" / "part.stl", (
            f"{where}: the package's mesh"
        )
        return
    with pytest.raises(ModelError) as err:
        Scene(robot)
    assert "outside the robot's package folder" in str(err.value), f"{where}: {err.value}"
    assert "--allow-outside-meshes" in str(err.value), f"{where}: names the flag"
    scene = Scene(robot, allow_outside_meshes=True)
    assert scene.gmodel.ngeoms == 1, f"{where}: loaded when allowed"


@pytest.mark.parametrize("name", ["erd:ur5", "erd:panda", "erd:double_pendulum"])
def test_erd_meshes_resolve_inside_their_package(name):
    robot = armdyn.load(name)
    scene = Scene(robot, frames=True)
    assert scene.gmodel.ngeoms > 0, f"{name}: visuals"
    meshes = [obj.meshPath for obj in scene.gmodel.geometryObjects if obj.meshPath]
    assert meshes, f"{name}: no visual is a mesh file"
    for mesh in meshes:
        assert Path(mesh).is_relative_to(robot.package_dir.resolve()), (
            f"{name}: {mesh} outside {robot.package_dir}"
        )
    placed = scene.placements(np.zeros(robot.n))
    assert sum("/frames/" in p for p in placed) == robot.n, f"{name}: one frame per joint"


def test_static_export_starts_no_process_and_opens_no_socket():
    me = psutil.Process()
    before = {p.pid for p in me.children(recursive=True)}
    scene = make_scene(armdyn.load("erd:double_pendulum"), com=True)
    scene.static_html()
    after = {p.pid for p in me.children(recursive=True)}
    assert after == before, f"static export started {after - before}"
    listening = [c for c in me.net_connections("inet") if c.status == psutil.CONN_LISTEN]
    assert listening == [], f"static export listens on {listening}"


def test_notebook_view_is_an_iframe_with_the_scene():
    view = notebook_view(None, motion="hold", height=300)
    html = view._repr_html_() if hasattr(view, "_repr_html_") else view.data
    assert "<iframe srcdoc=" in html and "height: 300px" in html, "notebook: iframe"
    assert "MeshCat.Viewer" in html, "notebook: the viewer is inline"


def armdyn_cli(*args, cwd=None):
    return run_armdyn(*args, cwd=cwd, timeout=120)


def test_view_writes_the_html(tmp_path):
    out = tmp_path / "fall.html"
    res = armdyn_cli(
        "view", "--html", str(out), "--animate", "free-fall", "--duration", "1", "--com", "--frames"
    )
    assert res.returncode == 0, f"view --html: {res.stderr}"
    assert res.stdout.startswith(f"visualisation: wrote {out}"), res.stdout
    assert "gravity (0, -9.81, 0) m/s²" in res.stdout, "view states the gravity"
    anim = [c for c in commands(out.read_text()) if c["type"] == "set_animation"]
    assert len(anim) == 1, "view --animate: the animation is in the file"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fall.html"], "no temporary left"


@pytest.mark.parametrize(
    "args, message",
    [
        (
            ["--animate", "fre-fall"],
            "--animate 'fre-fall' is unknown (did you mean 'free-fall'?); "
            "allowed: free-fall, sweep, hold",
        ),
        (["--q", "0.1,0.2"], "--q '0.1,0.2' has 2 values; 3 are required"),
        (["--q", "0,0,x"], "'x' is not a number"),
        (["--animate", "sweep", "--dt", "-1"], "--dt -1: a positive step"),
        (
            ["--html", "/nonexistent/dir/x.html"],
            "/nonexistent/dir/x.html: folder '/nonexistent/dir' does not exist",
        ),
        (["--serve", "--port", "70000"], "--port 70000: 1…65535 is allowed"),
        (["erd:nonexistent_robot"], "erd:nonexistent_robot: no such example-robot-data robot"),
    ],
)
def test_bad_input_exits_2_with_one_line(tmp_path, args, message):
    if "--html" not in args and "--serve" not in args:
        args = [*args, "--html", str(tmp_path / "x.html")]
    res = armdyn_cli("view", *args, cwd=tmp_path)
    assert res.returncode == 2, f"{args}: exit {res.returncode}, {res.stderr}"
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("armdyn: error: "), f"{args}: {lines}"
    assert message in lines[0], f"{args}: {lines[0]}"
    assert list(tmp_path.iterdir()) == [], f"{args}: left {list(tmp_path.iterdir())}"


def test_main_job_writes_the_free_fall_visualisation(tmp_path):
    res = armdyn_cli("--out-dir", str(tmp_path / "out"), cwd=tmp_path)
    assert res.returncode == 0, f"main job: exit {res.returncode}: {res.stderr}"
    line = next(x for x in res.stdout.splitlines() if x.startswith("visualisation: wrote"))
    path = Path(line.split()[2])
    assert path == tmp_path / "out" / "three_link_free_fall.html", f"main job: {line}"
    anim = [c for c in commands(path.read_text()) if c["type"] == "set_animation"]
    assert len(anim) == 1, "main job: the free fall is animated"
