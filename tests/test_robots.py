"""`armdyn robots` and armdyn.robot.erd: example-robot-data's names with their joint counts."""

from __future__ import annotations

import json

from armdyn.robot.erd import erd_robots
from tests.helpers import run_armdyn


def test_robots_command_lists_names_and_joint_counts():
    out = run_armdyn("robots")
    assert out.returncode == 0, out.stderr
    rows = {line.split()[0]: line for line in out.stdout.splitlines()[1:-1]}
    assert rows["erd:ur5"].split()[1:3] == ["fixed", "6"], f"ur5:\n{out.stdout}"
    assert rows["erd:panda"].split()[1:3] == ["fixed", "9"], f"panda:\n{out.stdout}"
    assert rows["erd:talos"].split()[1:] == ["floating", "32"], rows["erd:talos"]
    assert len(rows) == 72, f"all 72 robots listed, not {len(rows)}"
    assert "not supported: floating base" not in out.stdout, "no robot refused for its base"
    assert rows["erd:cassie"].endswith("not supported: SDF only"), rows["erd:cassie"]
    assert out.stdout.splitlines()[-1].startswith("71 of 72 robots can be loaded"), "summary"
    assert all(len(line) <= 100 for line in out.stdout.splitlines()), "≤ 100 columns"
    data = json.loads(run_armdyn("robots", "--json").stdout)
    by_name = {r["name"]: r for r in data}
    assert by_name["double_pendulum"] == {
        "name": "double_pendulum",
        "base": "fixed",
        "joints": 2,
        "supported": True,
        "note": "",
    }, "json row"
    assert len(data) == len(rows), "text and JSON list the same robots"
    assert by_name["solo12"]["base"] == "floating" and by_name["solo12"]["supported"], "solo12"


def test_robot_joint_counts_match_pinocchio():
    import armdyn

    names = ("ur5", "panda", "double_pendulum", "kinova", "z1")
    listed = {r.name: r.joints for r in erd_robots() if r.name in names}
    assert sorted(listed) == sorted(names), f"erd_robots() lists {sorted(listed)} of {names}"
    for name, joints in listed.items():
        assert armdyn.load(f"erd:{name}").n == joints, f"{name}: joint count"
