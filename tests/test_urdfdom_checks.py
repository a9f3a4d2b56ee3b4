"""What urdfdom would refuse or complain about on stderr is refused first, in one line.

Each URDF is armdyn's 3-link arm broken in one place; loading it raises a ModelError that
names the file and the element, and nothing reaches file descriptor 2 (urdfdom never sees
the document).
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

import armdyn
from armdyn.errors import ModelError

BASE = (Path(__file__).resolve().parents[1] / "urdf" / "three_link.urdf").read_text()
BOX = '<visual><geometry><box size="1 1 1"/></geometry></visual>'


def _visual(inner: str) -> str:
    return BASE.replace("</link>", f"<visual>{inner}</visual></link>", 1)


def _joint(inner: str) -> str:
    return BASE.replace("</joint>", f"{inner}</joint>", 1)


def _version(text: str, version: str) -> str:
    return text.replace("<robot ", f'<robot version="{version}" ', 1)


CASES = {
    "no robot name": (re.sub(r'<robot name="[^"]*"', "<robot", BASE), "<robot> has no name"),
    "version 2.0": (_version(BASE, "2.0"), '<robot version="2.0"> is not a version'),
    "version 1": (_version(BASE, "1"), '<robot version="1"> is not a version'),
    "no joint type": (BASE.replace('type="revolute"', "", 1), "joint 'joint1': has no type"),
    "screw joint": (BASE.replace('type="revolute"', 'type="screw"', 1), 'type "screw" is unknown'),
    "no limit": (
        re.sub(r"<limit [^>]*/>", "", BASE, count=1),
        "joint 'joint1': a revolute joint has no <limit>",
    ),
    "limit without effort": (
        re.sub(r'effort="[^"]*"', "", BASE, count=1),
        "<limit> has no effort",
    ),
    "limit without upper in 1.2": (
        _version(re.sub(r'upper="[^"]*"', "", BASE, count=1), "1.2"),
        "<limit> has no upper",
    ),
    "empty dynamics": (_joint("<dynamics/>"), "<dynamics> has no damping or friction"),
    "text damping": (_joint('<dynamics damping="x"/>'), '<dynamics damping="x">: 1 finite'),
    "empty safety": (_joint("<safety_controller/>"), "has no k_velocity"),
    "mimic without joint": (_joint("<mimic/>"), "<mimic> has no joint"),
    "mimic multiplier": (_joint('<mimic joint="joint2" multiplier="x"/>'), 'multiplier="x"'),
    "mass without value": (
        re.sub(r'<mass value="[^"]*"/>', "<mass/>", BASE, count=1),
        "link 'link1': <inertial> has no mass value",
    ),
    "mass with a trailing blank": (
        BASE.replace('<mass value="3.0"/>', '<mass value="3.0 "/>', 1),
        '<mass value="3.0 ">: 1 finite number required',
    ),
    "mass with an underscore": (
        BASE.replace('<mass value="3.0"/>', '<mass value="3_0"/>', 1),
        '<mass value="3_0">: 1 finite number required',
    ),
    "inertia without moments": (
        re.sub(r"<inertia [^>]*/>", "<inertia/>", BASE, count=1),
        "<inertial> lacks moments of <inertia>",
    ),
    "visual without geometry": (_visual(""), "<visual> geometry has no shape"),
    "unknown shape": (_visual("<geometry><cone/></geometry>"), "geometry has <cone>"),
    "box without size": (_visual("<geometry><box/></geometry>"), "<box> has no size"),
    "box size text": (_visual('<geometry><box size="a"/></geometry>'), '<box size="a">'),
    "cylinder without radius": (
        _visual('<geometry><cylinder length="1"/></geometry>'),
        "<cylinder> has no radius",
    ),
    "mesh without filename": (_visual("<geometry><mesh/></geometry>"), "<mesh> has no filename"),
    "capsule in 1.0": (
        _visual('<geometry><capsule radius="1" length="1"/></geometry>'),
        "<capsule> is read from URDF 1.1 on",
    ),
    "material colour text": (
        BASE.replace(
            "</link>",
            BOX.replace("</visual>", '<material name="m"><color rgba="x"/></material></visual>')
            + "</link>",
            1,
        ),
        '<color rgba="x">: 4 finite numbers required',
    ),
    "material without name": (
        BASE.replace("</robot>", '<material><color rgba="1 1 1 1"/></material></robot>', 1),
        "a <material> has no name",
    ),
    "material without colour": (
        BASE.replace("</robot>", '<material name="m"/></robot>', 1),
        "has no colour or texture",
    ),
    "quaternion in 1.0": (
        BASE.replace('rpy="0.0 -0.0 0.0"', 'quat_xyzw="0 0 0 1"', 1),
        "<origin quat_xyzw> is ignored by URDF 1.0",
    ),
    "rpy and quaternion": (
        _version(BASE.replace('rpy="0.0 -0.0 0.0"', 'rpy="0 0 0" quat_xyzw="0 0 0 1"', 1), "1.1"),
        "<origin> has both rpy and quat_xyzw",
    ),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_what_urdfdom_refuses_is_refused_first(tmp_path, capfd, case):
    text, needle = CASES[case]
    assert text != BASE, f"{case}: the URDF is broken"
    path = tmp_path / "robot.urdf"
    path.write_text(text)
    with pytest.raises(ModelError) as info:
        armdyn.load(str(path))
    message = str(info.value)
    assert message.startswith(f"{path}: ") and needle in message, f"{case}: {message}"
    assert "\n" not in message, f"{case}: one line"
    assert capfd.readouterr() == ("", ""), f"{case}: urdfdom printed nothing"


@pytest.mark.parametrize(
    "case, text",
    [
        ("version 1.2", _version(BASE, "1.2")),
        (
            "quaternion in 1.1",
            _version(BASE.replace('rpy="0.0 -0.0 0.0"', 'quat_xyzw="0 0 0 1"', 1), "1.1"),
        ),
        ("a leading blank", BASE.replace('<mass value="3.0"/>', '<mass value=" 3.0"/>', 1)),
        (
            "a material by name",
            BASE.replace(
                "</link>", BOX.replace("</visual>", '<material name="m"/></visual>') + "</link>", 1
            ),
        ),
        ("a dynamics friction", _joint('<dynamics friction="0.1"/>')),
    ],
)
def test_what_urdfdom_reads_quietly_still_loads(tmp_path, capfd, case, text):
    path = tmp_path / "robot.urdf"
    path.write_text(text)
    assert armdyn.load(str(path)).n == 3, case
    assert capfd.readouterr() == ("", ""), f"{case}: urdfdom printed nothing"
