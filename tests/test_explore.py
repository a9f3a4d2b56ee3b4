"""``armdyn explore``: the page's data (hostile names stay data), its ranges, and bad input."""

from __future__ import annotations

import json
import math
import re

import numpy as np
import pytest
import yourdfpy

import armdyn
from armdyn.viz.explore import Explorer, script_json
from tests.helpers import REPO, run_armdyn

DATA = re.compile(r'<script id="armdyn-data" type="application/json">(.*?)</script>', re.S)
HOSTILE = "</script><script>alert(1)</script>\u2028\u2029&<!--"


def data_of(html: str) -> dict:
    return json.loads(DATA.search(html).group(1))


def assert_refused(result, case: str, *words: str) -> None:
    assert result.returncode == 2, f"{case}: exit {result.returncode}, stderr {result.stderr!r}"
    lines = result.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("armdyn: error: "), (
        f"{case}: one line 'armdyn: error: …', got {result.stderr!r}"
    )
    for word in words:
        assert word in lines[0], f"{case}: {word!r} not in {lines[0]!r}"


def test_script_json_escapes_what_could_end_the_script():
    text = script_json({"name": HOSTILE, "x": [1.5, -2e-300]})
    for raw in ("<", ">", "&", "\u2028", "\u2029"):
        assert raw not in text, f"script_json left {raw!r} in {text!r}"
    assert json.loads(text) == {"name": HOSTILE, "x": [1.5, -2e-300]}, "round trip"


def test_script_json_refuses_non_finite_numbers():
    with pytest.raises(ValueError):
        script_json({"x": math.nan})


def test_hostile_urdf_names_reach_the_page_only_as_json_data(tmp_path):
    urdf = yourdfpy.URDF.load(
        str(REPO / "urdf" / "three_link.urdf"),
        build_scene_graph=False,
        load_meshes=False,
        build_collision_scene_graph=False,
    )
    urdf.robot.name = HOSTILE
    urdf.robot.joints[0].name = "<b>" + HOSTILE
    path = tmp_path / "hostile.urdf"
    path.write_bytes(urdf.write_xml_string())
    robot = armdyn.load(str(path))
    html = Explorer(robot).html()
    for raw in ("alert(1)</script>", "<b><", "<!--"):
        assert raw not in html, f"hostile URDF: {raw!r} reached the page as text"
    data = data_of(html)
    assert data["robot"] == robot.name and "alert(1)" in data["robot"], "robot name as data"
    assert data["joints"][0] == robot.model.names[1], "joint name as data"


def test_slider_ranges_are_the_limits_or_pi():
    ur5 = armdyn.load("erd:ur5")
    data = data_of(Explorer(ur5).html())
    assert data["lower"] == list(ur5.model.lowerPositionLimit), "erd:ur5 lower limits"
    assert data["upper"] == list(ur5.model.upperPositionLimit), "erd:ur5 upper limits"
    pendulum = armdyn.load("erd:double_pendulum")  # its URDF limits are empty
    data = data_of(Explorer(pendulum).html())
    assert data["lower"] == [-math.pi] * 2 and data["upper"] == [math.pi] * 2, (
        f"erd:double_pendulum: ranges {data['lower']} … {data['upper']}"
    )
    for case in data["selfTest"]:
        assert np.all((np.array(case["q"]) >= -math.pi) & (np.array(case["q"]) <= math.pi)), (
            f"erd:double_pendulum: self-test q {case['q']} outside the ranges"
        )


def test_page_states_the_gravity_and_embeds_the_scene():
    robot = armdyn.load(None, gravity=(0.0, -3.0, 0.0))
    data = data_of(Explorer(robot).html())
    assert data["gravity"] == [0.0, -3.0, 0.0], f"gravity {data['gravity']}"
    assert len(data["commands"]) >= robot.n + 1, "scene commands missing"
    assert data["live"] is False, "a file page is not live"


def test_cli_writes_the_page(tmp_path):
    out = tmp_path / "arm.html"
    result = run_armdyn("explore", "--html", str(out))
    assert result.returncode == 0, f"explore --html: {result.stderr}"
    assert str(out) in result.stdout and "gravity (0, -9.81, 0)" in result.stdout, result.stdout
    assert data_of(out.read_text(encoding="utf-8"))["n"] == 3, "default arm page"


def test_cli_refuses_a_folder_that_does_not_exist(tmp_path):
    out = tmp_path / "missing" / "arm.html"
    result = run_armdyn("explore", "--html", str(out))
    assert_refused(result, "missing folder", "does not exist")
    assert not out.parent.exists(), "missing folder: something was written"


def test_cli_needs_html_or_serve():
    assert_refused(run_armdyn("explore"), "no output", "--html", "--serve")
    assert_refused(
        run_armdyn("explore", "--html", "a.html", "--serve"), "both outputs", "not allowed with"
    )


def test_cli_refuses_a_bad_port():
    assert_refused(
        run_armdyn("explore", "--serve", "--port", "70000"), "port 70000", "--port 70000", "1…65535"
    )


def test_cli_refuses_a_robot_it_cannot_derive(tmp_path):
    urdf = yourdfpy.URDF.load(
        str(REPO / "urdf" / "three_link.urdf"),
        build_scene_graph=False,
        load_meshes=False,
        build_collision_scene_graph=False,
    )
    urdf.robot.joints[1].type = "planar"
    path = tmp_path / "planar.urdf"
    path.write_bytes(urdf.write_xml_string())
    out = tmp_path / "planar.html"
    result = run_armdyn("explore", str(path), "--html", str(out))
    assert_refused(result, "planar joint", "planar.urdf", urdf.robot.joints[1].name)
    assert not out.exists(), "planar joint: a page was written"
