"""The structural rule of armdyn.engine.eligibility: which robots get generated code."""

from __future__ import annotations

import pytest

import armdyn
from armdyn.engine import eligibility
from armdyn.params import planar_arm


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
