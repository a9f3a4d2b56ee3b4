"""The structural rule of armdyn.dynamics.eligibility: which robots get generated code."""

from __future__ import annotations

import pytest

import armdyn
from armdyn.codegen.compiler import compiler
from armdyn.dynamics import eligibility
from armdyn.dynamics.engines import AUTO_BATCH_N, auto_engine
from armdyn.robot.params import planar_arm


@pytest.mark.parametrize(
    "name",
    [
        "erd:ur5",
        "erd:ur10",
        "erd:panda",
        "erd:kinova",
        "erd:xarm7",
        "erd:z1",
        "erd:talos_arm",
        "erd:double_pendulum",
        "erd:finger_edu",
    ],
)
def test_arms_of_revolute_and_prismatic_joints_are_eligible(name: str) -> None:
    robot = armdyn.load(name)
    assert eligibility.eligible(robot), f"{name}: {robot.n} one-axis joints"
    assert eligibility.why_not(robot) is None, f"{name}: no reason to refuse"


def test_too_many_joints_stay_on_pinocchio_and_say_why() -> None:
    robot = armdyn.load("erd:baxter")
    assert not eligibility.eligible(robot), "baxter: 19 joints"
    assert eligibility.why_not(robot) == (
        "19 joints, 15 revolute; closed forms are generated for at most 9 joints, 7 of them "
        "revolute"
    ), "baxter: the reason is stated"


def test_planar_arms_up_to_max_links() -> None:
    assert eligibility.eligible(armdyn.load(planar_arm(eligibility.MAX_LINKS))), "MAX_LINKS"
    big = armdyn.load(planar_arm(eligibility.MAX_LINKS + 1))
    assert eligibility.why_not(big) == "7 links; closed forms are generated for at most 6", (
        "7 links: the reason is stated"
    )


def _turned_joints(robot) -> list[str]:
    """Return the URDF's joints whose <origin rpy> holds an angle off the multiples of π/2."""
    import math

    from lxml import etree

    root = etree.fromstring(robot.urdf.encode(), etree.XMLParser(resolve_entities=False))
    turned = []
    for joint in root.iter("joint"):
        origin = joint.find("origin")
        angles = [
            float(x)
            for x in (origin.get("rpy", "0 0 0") if origin is not None else "0 0 0").split()
        ]
        off = [abs(a / (math.pi / 2) - round(a / (math.pi / 2))) * math.pi / 2 for a in angles]
        if joint.get("type") != "fixed" and max(off) > 1e-9:
            turned.append(joint.get("name"))
    return turned


def test_xarm7s_frames_off_the_axes_keep_auto_on_pinocchio() -> None:
    robot = armdyn.load("erd:xarm7")
    tilted = eligibility.tilted_frames(robot)
    assert tilted == _turned_joints(robot) and len(tilted) == 6, f"xarm7: rpy 1.5708, {tilted}"
    assert eligibility.eligible(robot), "xarm7: its closed form can still be built on request"
    assert eligibility.why_slow(robot) == (
        "6 joint frames are turned off the coordinate axes ('joint2', …), more than 2: its "
        "closed form would take minutes to build (armdyn.build_closed_form builds it on request)"
    ), "xarm7: the reason is stated"
    for shape in ((robot.n,), (AUTO_BATCH_N, robot.n)):
        assert auto_engine(robot, shape) == "pinocchio", f"xarm7, q of {shape}: on Pinocchio"


@pytest.mark.parametrize(
    "name", ["erd:ur5", "erd:panda", "erd:kinova", "erd:z1", "urdf/puma560.toml", None]
)
def test_robots_quick_to_build_get_the_closed_form_under_auto(name) -> None:
    if compiler() is None:
        pytest.skip("no C compiler on PATH: auto gives batches only the closed form")
    robot = armdyn.load(name)
    case = name or "default"
    assert len(eligibility.tilted_frames(robot)) <= eligibility.MAX_TILTED_FRAMES, case
    assert eligibility.why_slow(robot) is None, f"{case}: quick to build"
    for shape in ((robot.n,), (AUTO_BATCH_N - 1, robot.n), (AUTO_BATCH_N, robot.n)):
        assert auto_engine(robot, shape) == "closed-form", f"{case}, q of {shape}: auto"
