"""Hostile URDFs through the command line: DTDs in any encoding, broken trees, caps.

URDFs are built with yourdfpy's dataclasses from armdyn's own arm generator and then
broken on purpose; each attack runs through the command line with a timeout.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np
import pytest
import yourdfpy
from lxml import etree

from armdyn.limits import MAX_JOINTS, MAX_URDF_ELEMENTS
from armdyn.robot.params import planar_arm
from armdyn.robot.urdf import arm_to_robot
from tests.helpers import assert_refused, run_armdyn


def _xml(robot: yourdfpy.Robot) -> str:
    urdf = yourdfpy.URDF(robot=robot, build_scene_graph=False, load_meshes=False)
    return etree.tostring(urdf.write_xml(), encoding="unicode")


def _chain(n: int) -> yourdfpy.Robot:
    """A planar chain of n revolute joints (more than an Arm's 64 allowed links)."""
    robot = arm_to_robot(planar_arm(2))
    base, first, _, tip = robot.links
    joint, _, tip_joint = robot.joints
    links = [base] + [dataclasses.replace(first, name=f"l{i}") for i in range(1, n + 1)]
    joints = [
        dataclasses.replace(joint, name=f"j{i}", parent=links[i - 1].name, child=links[i].name)
        for i in range(1, n + 1)
    ]
    return yourdfpy.Robot(
        name="chain",
        links=[*links, tip],
        joints=[*joints, dataclasses.replace(tip_joint, parent=links[-1].name)],
    )


def _attack(
    tmp_path,
    text: str | bytes,
    *args: str,
    name: str = "robot.urdf",
    budget: float = 20.0,
    n: int = 1,
):
    target = tmp_path / name
    if isinstance(text, str):
        target.write_text(text)
    else:
        target.write_bytes(text)
    start = time.monotonic()
    q = ",".join(["0"] * n)
    result = run_armdyn("explicit", str(target), "--q", q, *args, timeout=60)
    assert time.monotonic() - start < budget, f"{name}: took too long"
    return result


@pytest.mark.parametrize("encoding", ["utf-8", "utf-16", "utf-16-be", "utf-32"])
def test_doctype_with_an_entity_is_refused_in_any_encoding(tmp_path, encoding):
    body = _xml(arm_to_robot(planar_arm(1))).replace('name="planar_1"', 'name="&e;"', 1)
    text = f'<?xml version="1.0" encoding="{encoding}"?>\n<!DOCTYPE robot [<!ENTITY e "x">]>\n'
    data = (text + body).encode(encoding)
    result = _attack(tmp_path, data)
    assert_refused(result, "DOCTYPE", case=f"entity in {encoding}")


def test_a_utf16_urdf_without_doctype_still_loads(tmp_path):
    body = _xml(arm_to_robot(planar_arm(1)))
    data = ('<?xml version="1.0" encoding="utf-16"?>\n' + body).encode("utf-16")
    result = _attack(tmp_path, data)
    assert result.returncode == 0, f"utf-16 URDF: {result.stderr}"


def _broken(kind: str) -> yourdfpy.Robot:
    robot = arm_to_robot(planar_arm(3))
    joints = list(robot.joints)
    links = list(robot.links)
    if kind == "loop":  # base → link1 → link2 → link3, then link3 → link1 again
        joints.append(dataclasses.replace(joints[1], name="back", parent="link3", child="link1"))
    elif kind == "cycle":  # link1 → link2 → link1, not reached from the root
        joints[0] = dataclasses.replace(joints[0], parent="link2")
    elif kind == "missing parent":
        joints[1] = dataclasses.replace(joints[1], parent="nowhere")
    elif kind == "two roots":
        links.append(yourdfpy.Link(name="floating"))
    elif kind == "duplicate link":
        links.append(dataclasses.replace(links[1]))
    return yourdfpy.Robot(name=kind.replace(" ", "_"), links=links, joints=joints)


@pytest.mark.parametrize(
    "kind, needle",
    [
        ("loop", "at most one parent joint"),
        ("cycle", "not reached from the root link"),
        ("missing parent", "'nowhere' is not defined"),
        ("two roots", "2 root links"),
        ("duplicate link", "defined twice"),
    ],
)
def test_a_broken_kinematic_tree_is_refused_before_pinocchio(tmp_path, kind, needle):
    result = _attack(tmp_path, _xml(_broken(kind)))
    assert_refused(result, needle, case=kind)


def _with_inertia(moments: tuple[float, float, float], offdiag: float = 0.0) -> str:
    robot = arm_to_robot(planar_arm(2))
    link = robot.links[1]
    inertia = np.diag(moments).astype(float)
    inertia[0, 1] = inertia[1, 0] = offdiag
    links = list(robot.links)
    links[1] = dataclasses.replace(
        link, inertial=dataclasses.replace(link.inertial, inertia=inertia)
    )
    return _xml(dataclasses.replace(robot, links=links))


@pytest.mark.parametrize(
    "moments, offdiag, needle",
    [
        ((0.1, 0.1, 0.5), 0.0, "triangle inequality"),
        ((0.1, 0.1, 0.1), 0.5, "not positive semidefinite"),
    ],
)
def test_unphysical_inertias_are_refused(tmp_path, moments, offdiag, needle):
    assert_refused(_attack(tmp_path, _with_inertia(moments, offdiag)), needle, "link1", case=needle)


def test_a_flat_plate_on_the_triangle_equality_is_accepted(tmp_path):
    result = _attack(tmp_path, _with_inertia((0.1, 0.2, 0.3)), n=2)
    assert result.returncode == 0, f"plate Ixx + Iyy = Izz: {result.stderr}"


def test_limits_lower_above_upper_are_refused(tmp_path):
    robot = arm_to_robot(planar_arm(2))
    joints = list(robot.joints)
    joints[0] = dataclasses.replace(
        joints[0], limit=dataclasses.replace(joints[0].limit, lower=1.0, upper=-1.0)
    )
    result = _attack(tmp_path, _xml(dataclasses.replace(robot, joints=joints)))
    assert_refused(result, "joint 'joint1'", "lower 1 > upper -1", case="limits")


@pytest.mark.parametrize(
    "n, count, cap",
    [
        (300, "300 movable joints", f"at most MAX_JOINTS = {MAX_JOINTS}"),
        (
            1000,
            "2003 <link> and <joint> elements",
            f"at most MAX_URDF_ELEMENTS = {MAX_URDF_ELEMENTS}",
        ),
    ],
)
def test_long_urdf_chains_are_refused_fast(tmp_path, n, count, cap):
    result = _attack(tmp_path, _xml(_chain(n)), budget=10)
    assert_refused(result, count, cap, case=f"{n}-joint chain")


def test_a_chain_at_the_joint_cap_loads(tmp_path):
    result = _attack(tmp_path, _xml(_chain(MAX_JOINTS)), "--json", budget=40, n=MAX_JOINTS)
    assert result.returncode == 0, f"{MAX_JOINTS}-joint chain: {result.stderr}"


def test_the_largest_example_robot_data_robot_still_loads():
    result = run_armdyn(
        "explicit", "erd:tiago_dual", "--q", ",".join(["0"] * 101), "--json", timeout=60
    )
    assert result.returncode == 0, f"erd:tiago_dual: {result.stderr}"
