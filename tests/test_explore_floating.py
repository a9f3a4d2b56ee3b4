"""``armdyn explore`` on floating-base robots: the base held at --q's pose (issue 29).

The page's numbers (its self-test values, computed in Python, and the closed form at the
sliders' start) are checked against Pinocchio called here on example-robot-data's own
floating model: the joints' blocks of crba, of rnea(q, (0, q̇_j), 0) − G and of
computeGeneralizedGravity at the held pose.
"""

from __future__ import annotations

import base64
import gzip
import json
import re
import shutil
import subprocess
from itertools import combinations

import example_robot_data
import numpy as np
import pinocchio as pin
import pytest
import umsgpack

import armdyn
from armdyn.cli.explore_cmd import HeldBase
from tests.helpers import run_armdyn

DATA = re.compile(r'<script id="armdyn-data" type="application/json">(.*?)</script>', re.S)
BASE = re.compile(r'<script id="armdyn-base" type="application/json">(.*?)</script>', re.S)
CLOSED_FORM = re.compile(r"const closedForm = \((.*?)\);\nconst D = JSON", re.S)
NOTE = re.compile(r'<div class="note" id="held-base">(.*?)</div>', re.S)
RTOL = 1e-10
QUATERNION = np.array([0.3, -0.5, 0.2, 0.8]) / np.linalg.norm([0.3, -0.5, 0.2, 0.8])  # x y z w
POSITION = np.array([0.1, -0.2, 0.35])
SOLO_JOINTS = np.array([0.1, 0.7, -1.4, -0.2, 0.6, -1.2, 0.15, -0.8, 1.5, -0.1, -0.7, 1.3])


def numbers(values) -> str:
    return ",".join(repr(float(v)) for v in values)


def reference(model: pin.Model, q: np.ndarray) -> list[np.ndarray]:
    """Return the joints' M, B, C, G of the floating ``model`` at ``q`` (base still)."""
    data = model.createData()
    nv, n = model.nv, model.nv - 6
    M = pin.crba(model, data, q).copy()
    M = np.triu(M) + np.triu(M, 1).T
    G = pin.computeGeneralizedGravity(model, data, q).copy()

    def h(qd_joints: np.ndarray) -> np.ndarray:  # velocity terms, the base's twist 0
        v = np.zeros(nv)
        v[6:] = qd_joints
        return (pin.rnea(model, data, q, v, np.zeros(nv)) - G)[6:]

    e = np.eye(n)
    C = np.column_stack([h(e[i]) for i in range(n)])
    B = np.column_stack([h(e[i] + e[j]) - C[:, i] - C[:, j] for i, j in combinations(range(n), 2)])
    return [M[6:, 6:], B, C, G[6:]]


def assert_terms(values, ref: list[np.ndarray], case: str) -> None:
    values, n = np.asarray(values, dtype=float), ref[3].size
    sizes = [n * n, n * n * (n - 1) // 2, n * n, n]
    parts = np.split(values, np.cumsum(sizes)[:-1])
    for name, got, want in zip("MBCG", parts, ref):
        want = np.ravel(want)
        scale = max(float(np.max(np.abs(want))), 1e-300)
        err = float(np.max(np.abs(got - want))) / scale
        assert err <= RTOL, f"{case}: {name} differs from Pinocchio by {err:.2e} relative"


def quaternion_rotation(quat: np.ndarray) -> np.ndarray:
    x, y, z, w = quat
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def root_transform(data: dict) -> np.ndarray:
    """Return the scene's robot node transform from the page's packed meshcat commands."""
    for packed in data["commands"]:
        command = umsgpack.unpackb(gzip.decompress(base64.b64decode(packed)))
        if command.get("type") == "set_transform" and command["path"] == "/meshcat/armdyn":
            return np.array(command["matrix"], dtype=float).reshape(4, 4, order="F")
    raise AssertionError("no transform of the robot's node in the page")


@pytest.fixture(scope="module")
def solo_page(tmp_path_factory) -> tuple[str, str]:
    out = tmp_path_factory.mktemp("explore_floating") / "solo.html"
    q = np.concatenate([POSITION, QUATERNION, SOLO_JOINTS])
    result = run_armdyn("explore", "erd:solo12", "--html", str(out), "--q", numbers(q))
    assert result.returncode == 0, f"explore erd:solo12: {result.stderr[-2000:]}"
    return result.stdout, out.read_text(encoding="utf-8")


def test_solo12_page_gives_the_joints_dynamics_at_the_held_pose(solo_page):
    _, html = solo_page
    data = json.loads(DATA.search(html).group(1))
    model = example_robot_data.load("solo12").model  # erd's own floating model
    assert data["n"] == model.nv - 6 == 12, f"n {data['n']}"
    assert data["joints"] == list(model.names[2:]), "the joints, in q's order"
    np.testing.assert_allclose(data["q0"], SOLO_JOINTS, rtol=0, atol=1e-15, err_msg="start")
    g_world = np.array(model.gravity.linear)
    g_base = quaternion_rotation(QUATERNION).T @ g_world
    np.testing.assert_allclose(data["gravity"], g_base, rtol=0, atol=1e-12, err_msg="gravity")
    assert len(data["selfTest"]) >= 1, "no self-test configurations"
    for k, case in enumerate(data["selfTest"]):
        q = np.concatenate([POSITION, QUATERNION, case["q"]])
        assert_terms(case["values"], reference(model, q), f"self-test configuration {k + 1}")


def test_page_closed_form_at_the_start_matches_pinocchio(solo_page):
    """The page's own JavaScript (run in node) at the sliders' start, the base held."""
    node = shutil.which("node")
    if node is None:
        pytest.skip("node is not installed")
    _, html = solo_page
    data = json.loads(DATA.search(html).group(1))
    source = CLOSED_FORM.search(html).group(1)
    script = (
        f"const f = ({source});\n"
        f"const work = new Float64Array({data['rows']}), out = new Float64Array({data['size']});\n"
        f"f(Float64Array.from({json.dumps(data['q0'])}), work, out);\n"
        "console.log(JSON.stringify(Array.from(out)));\n"
    )
    result = subprocess.run([node, "-"], input=script, capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr[-2000:]
    model = example_robot_data.load("solo12").model
    q = np.concatenate([POSITION, QUATERNION, SOLO_JOINTS])
    assert_terms(json.loads(result.stdout), reference(model, q), "the page's closed form at --q")


def test_held_base_robot_matches_pinocchio():
    q = np.concatenate([POSITION, QUATERNION, SOLO_JOINTS])
    held = HeldBase(armdyn.load("erd:solo12"), q, "erd:solo12")
    assert held.robot.base == "fixed" and held.robot.n == 12, repr(held.robot)
    form = armdyn.explicit_form(held.robot, held.q, engine="pinocchio")
    got = np.concatenate([np.ravel(form.M), np.ravel(form.B), np.ravel(form.C), form.G])
    model = example_robot_data.load("solo12").model
    assert_terms(got, reference(model, q), "HeldBase's fixed robot at --q")


def test_solo12_page_names_the_held_base_and_turns_the_scene(solo_page):
    stdout, html = solo_page
    assert "floating base held at position (0.1, -0.2, 0.35) m" in stdout, stdout
    note = NOTE.search(html)
    assert note and "held still" in note.group(1) and "(0.1, -0.2, 0.35)" in note.group(1), (
        "the page does not state the held base"
    )
    base = json.loads(BASE.search(html).group(1))
    assert base["base"] == "held", base
    np.testing.assert_allclose(base["position"], POSITION, rtol=0, atol=1e-15)
    np.testing.assert_allclose(base["quaternion"], QUATERNION, rtol=0, atol=1e-15)
    root = root_transform(json.loads(DATA.search(html).group(1)))
    np.testing.assert_allclose(  # gravity −z: the node turned by exactly the base's rotation
        root[:3, :3], quaternion_rotation(QUATERNION), rtol=0, atol=1e-12, err_msg="scene"
    )


def test_cli_writes_go2_with_its_base_at_the_origin(tmp_path):
    out = tmp_path / "go2.html"
    result = run_armdyn("explore", "erd:go2", "--html", str(out))
    assert result.returncode == 0, f"explore erd:go2: {result.stderr[-2000:]}"
    assert "floating base held at position (0, 0, 0) m" in result.stdout, result.stdout
    html = out.read_text(encoding="utf-8")
    assert "quaternion x, y, z, w (0, 0, 0, 1)" in NOTE.search(html).group(1), "go2 note"
    data = json.loads(DATA.search(html).group(1))
    assert data["n"] == 12 and data["gravity"] == [0.0, 0.0, -9.81], (data["n"], data["gravity"])


def assert_refused(result, case: str, *words: str) -> None:
    assert result.returncode == 2, f"{case}: exit {result.returncode}, stderr {result.stderr!r}"
    lines = result.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("armdyn: error: "), f"{case}: {result.stderr!r}"
    for word in words:
        assert word in lines[0], f"{case}: {word!r} not in {lines[0]!r}"


def test_cli_refuses_a_bad_quaternion_and_a_bad_length(tmp_path):
    out = tmp_path / "bad.html"
    q = numbers([0, 0, 0, 0, 0, 0, 2, *[0] * 12])
    result = run_armdyn("explore", "erd:solo12", "--html", str(out), "--q", q)
    assert_refused(result, "quaternion of norm 2", "quaternion", "(0, 0, 0, 2)")
    result = run_armdyn("explore", "erd:solo12", "--html", str(out), "--q", "0,0,0")
    assert_refused(result, "3 values", "19 are required", "floating base")
    assert not out.exists(), "a refused --q wrote a page"


def test_cli_fixed_base_start_values_and_range(tmp_path):
    out = tmp_path / "arm.html"
    result = run_armdyn("explore", "--html", str(out), "--q", "0.1,-0.2,0.3")
    assert result.returncode == 0, result.stderr[-2000:]
    data = json.loads(DATA.search(out.read_text(encoding="utf-8")).group(1))
    assert data["q0"] == [0.1, -0.2, 0.3], data["q0"]
    assert "held" not in result.stdout, "a fixed base is not held"
    result = run_armdyn("explore", "--html", str(tmp_path / "far.html"), "--q", "0,0,100")
    assert_refused(result, "start outside the range", "outside its slider's range")
