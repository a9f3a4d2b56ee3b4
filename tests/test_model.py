"""Model loading: every ROBOT form, gravity, continuous joints, and refused URDFs."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import armdyn
from armdyn.errors import InputFileError, ModelError, RobotNotFoundError
from armdyn.robot.erd import erd_names
from armdyn.robot.model import DEFAULT_SOURCE, erd_urdf_path, load
from armdyn.robot.params import random_arm
from armdyn.robot.urdf import urdf_string

REPO = Path(__file__).resolve().parents[1]
BASE = (REPO / "urdf" / "three_link.urdf").read_text()


def write(tmp_path: Path, name: str, text: str) -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def test_default_robot():
    robot = load()
    assert (robot.name, robot.n, robot.model.nq) == ("three_link", 3, 3), "default arm"
    assert np.array_equal(robot.gravity, [0.0, -9.81, 0.0]), "parameter files: y down"
    assert robot.arm is not None and robot.source == DEFAULT_SOURCE, "source"


@pytest.mark.parametrize("form", ["toml", "urdf", "arm", "robot"])
def test_every_form_gives_the_same_model(tmp_path, form):
    arm = random_arm(3, seed=11)
    if form == "toml":
        lines = []
        for link in arm.links:
            lines += [
                "[[links]]",
                f"L = {link.L!r}",
                f"r = {link.r!r}",
                f"m = {link.m!r}",
                f"Izz = {link.Izz!r}",
            ]
        robot = load(write(tmp_path, "a.toml", "\n".join(lines)))
    elif form == "urdf":
        robot = load(write(tmp_path, "a.urdf", urdf_string(arm)), gravity=arm.gravity)
    elif form == "arm":
        robot = load(arm)
    else:
        robot = load(load(arm))
    q = np.array([0.3, -1.1, 2.0])
    ref = pin.buildModelFromXML(urdf_string(arm))
    ref.gravity.linear = np.array([0.0, -9.81, 0.0])
    expected = pin.rnea(ref, ref.createData(), q, np.ones(3), np.ones(3))
    got = pin.rnea(robot.model, robot.model.createData(), q, np.ones(3), np.ones(3))
    assert np.allclose(got, expected, rtol=1e-14, atol=0), f"{form}: same dynamics"


def test_urdf_default_gravity_is_minus_z(tmp_path):
    robot = load(write(tmp_path, "a.urdf", BASE))
    assert np.array_equal(robot.gravity, [0.0, 0.0, -9.81]), "URDF: (0, 0, -9.81)"
    assert robot.package_dir == tmp_path.resolve(), "meshes resolve in the URDF's folder"


@pytest.mark.parametrize("robot", [None, "erd:ur5"])
def test_gravity_override(robot):
    r = load(robot, gravity=(1.0, 2.0, 3.0))
    assert np.array_equal(r.gravity, [1.0, 2.0, 3.0]), f"{robot}: override"
    r2 = load(r, gravity=(0.0, 0.0, 0.0))
    assert np.array_equal(r2.gravity, [0.0, 0.0, 0.0]), f"{robot}: override of a Robot"


@pytest.mark.parametrize(
    ("name", "n"),
    [("ur5", 6), ("panda", 9), ("double_pendulum", 2), ("double_pendulum_continuous", 2)],
)
def test_erd_robots(name, n):
    robot = load(f"erd:{name}")
    assert robot.n == n and robot.model.nq == n, f"erd:{name}: nq == nv == {n}"
    assert np.array_equal(robot.gravity, [0.0, 0.0, -9.81]), f"erd:{name}: gravity"
    path, root = erd_urdf_path(name)
    assert path.is_file() and path.is_relative_to(root), f"erd:{name}: URDF in its package"


def test_continuous_joints_take_the_angle():
    """double_pendulum_continuous is double_pendulum with continuous joints: same dynamics."""
    cont, rev = load("erd:double_pendulum_continuous"), load("erd:double_pendulum")
    assert all(j.shortname() == "JointModelRX" for j in cont.model.joints[1:]), (
        "continuous joints become revolute (nq == 1 each)"
    )
    rng = np.random.default_rng(0)
    for s in range(10):
        q, v, a = rng.uniform(-3, 3, (3, 2))
        t_cont = pin.rnea(cont.model, cont.data, q, v, a)
        # The continuous joint's own parametrisation (cos, sin) as Pinocchio would use it.
        raw = pin.buildModelFromUrdf(str(erd_urdf_path("double_pendulum_continuous")[0]))
        q_raw = np.concatenate([[np.cos(x), np.sin(x)] for x in q])
        t_raw = pin.rnea(raw, raw.createData(), q_raw, v, a)
        assert np.allclose(t_cont, t_raw, rtol=1e-12, atol=1e-12), f"sample {s}: angle q"
        assert np.allclose(
            pin.crba(cont.model, cont.data, q), pin.crba(rev.model, rev.data, q), rtol=1e-12
        ), f"sample {s}: same M as double_pendulum"


def test_unknown_erd_robot_lists_known():
    with pytest.raises(RobotNotFoundError) as info:
        load("erd:ur55")
    message = str(info.value)
    assert message.startswith(
        "erd:ur55: no such example-robot-data robot (did you mean 'ur5'?); arms: "
    ), message
    assert "'armdyn robots' lists all" in message, message
    for name in ("ur5", "panda"):
        assert name in message and name in info.value.allowed, name
    assert "double_pendulum" in info.value.allowed, "allowed: every loadable robot"


def test_erd_floating_base_loads_as_shipped_and_fixed_on_request():
    floating, fixed = load("erd:talos"), load("erd:talos", base="fixed")
    assert (floating.base, floating.nq, floating.n) == ("floating", 39, 38), "talos as shipped"
    assert (fixed.base, fixed.nq, fixed.n) == ("fixed", 32, 32), "talos welded"
    assert "talos" in erd_names() and "so100" in erd_names(), "floating robots are offered"
    assert "cassie" not in erd_names(), "SDF only: not offered"


def test_did_you_mean_never_repeats_the_typed_name():
    with pytest.raises(ModelError) as info:
        load("erd:cassie")
    assert "did you mean 'cassie'" not in str(info.value), str(info.value)


@pytest.mark.parametrize(
    ("name", "text", "needle"),
    [
        (
            "floating",
            BASE.replace('type="revolute"', 'type="floating"', 1),
            "joint 'joint1' (JointModelFreeFlyer) has 7 position and 6 velocity coordinates",
        ),
        (
            "planar",
            BASE.replace('type="revolute"', 'type="planar"', 1),
            "joint 'joint1' (JointModelPlanar) has 4 position and 3 velocity coordinates",
        ),
        ("truncated", BASE[:300], "malformed URDF"),
        (
            "badparent",
            BASE.replace('parent link="link1"', 'parent link="nolink"'),
            "joint 'joint2': parent link 'nolink' is not defined",
        ),
        ("notrobot", "<foo/>", "root element is <foo>, <robot> is required"),
        ("nojoint", '<robot name="a"><link name="a"/></robot>', "the URDF has no movable joint"),
        (
            "entity",
            '<?xml version="1.0"?><!DOCTYPE r [<!ENTITY x "y">]>'
            '<robot name="&x;"><link name="a"/></robot>',
            "declares a DOCTYPE or XML entities",
        ),
        (
            "xxe",
            '<?xml version="1.0"?><!DOCTYPE r [<!ENTITY x SYSTEM "file:///etc/passwd">]>'
            '<robot name="&x;"><link name="a"/></robot>',
            "entities are never expanded",
        ),
        (
            "laughs",
            '<!DOCTYPE l [<!ENTITY a "aaaaaaaaaa"><!ENTITY b "&a;&a;&a;&a;&a;">]>'
            '<robot name="&b;"/>',
            "declares a DOCTYPE",
        ),
        (
            "text mass",
            BASE.replace('<mass value="3.0"/>', '<mass value="abc"/>'),
            "link 'link1': <mass value=\"abc\">: 1 finite number required",
        ),
        (
            "nan mass",
            BASE.replace('<mass value="3.0"/>', '<mass value="nan"/>'),
            "link 'link1': <mass value=\"nan\">: 1 finite number required",
        ),
        (
            "negative mass",
            BASE.replace('<mass value="3.0"/>', '<mass value="-1"/>'),
            "link 'link1': mass -1 is negative",
        ),
        (
            "inf inertia",
            BASE.replace('izz="0.25"', 'izz="inf"'),
            "link 'link1': <inertia izz=\"inf\">: 1 finite number required",
        ),
        (
            "short origin",
            BASE.replace('<origin xyz="1.0 0.0 0.0"', '<origin xyz="1.0 0.0"'),
            "joint 'joint2': <origin xyz=\"1.0 0.0\">: 3 finite numbers required",
        ),
        (
            "massless",
            re.sub(r"<inertial>.*?</inertial>", "", BASE, flags=re.S),
            "joint 'joint1' moves no mass or inertia",
        ),
    ],
)
def test_bad_urdf(tmp_path, capfd, name, text, needle):
    path = write(tmp_path, f"{name}.urdf", text)
    with pytest.raises(ModelError) as info:
        load(path)
    message = str(info.value)
    assert needle in message, f"{name}: {message}"
    assert message.startswith(str(path)), f"{name}: names the file"
    out, err = capfd.readouterr()
    assert (out, err) == ("", ""), f"{name}: urdfdom's parser noise must not reach the terminal"


@pytest.mark.parametrize(
    ("robot", "needle"),
    [
        ("absent.urdf", "absent.urdf: no such file"),
        ("absent.toml", "absent.toml: no such file"),
        (
            "arm.xml",
            "unknown kind of robot '.xml'; allowed: a parameters file (.toml, .yaml, "
            ".yml, .json), a .urdf file or erd:NAME",
        ),
    ],
)
def test_bad_robot_argument(tmp_path, robot, needle):
    with pytest.raises(InputFileError) as info:
        load(tmp_path / robot)
    assert needle in str(info.value), robot


def test_load_refuses_other_objects():
    with pytest.raises(armdyn.ArmdynError, match="is not a robot"):
        load(42)


@pytest.mark.parametrize("n", [1, 3, 6])
def test_direct_model_is_the_urdf_model(n):
    """Arms from parameters skip the URDF writer; the model must be the URDF's exactly."""
    arm = random_arm(n, seed=40 + n)
    direct = load(arm).model
    parsed = pin.buildModelFromXML(urdf_string(arm))
    case = f"n={n}"
    assert list(direct.names) == list(parsed.names), f"{case}: joint names"
    assert [j.shortname() for j in direct.joints] == [j.shortname() for j in parsed.joints], case
    assert [(f.name, f.type, f.parentJoint, f.parentFrame) for f in direct.frames] == [
        (f.name, f.type, f.parentJoint, f.parentFrame) for f in parsed.frames
    ], f"{case}: frames"
    for a, b in zip(direct.frames, parsed.frames):
        assert a.placement.isApprox(b.placement, 1e-15), f"{case}: frame {a.name} placement"
    for i in range(n + 1):
        assert direct.jointPlacements[i].isApprox(parsed.jointPlacements[i], 1e-15), (
            f"{case}: joint {i} placement"
        )
        assert direct.inertias[i].isApprox(parsed.inertias[i], 1e-15), f"{case}: inertia {i}"
    for attr in ("lowerPositionLimit", "upperPositionLimit", "effortLimit", "velocityLimit"):
        assert np.array_equal(getattr(direct, attr), getattr(parsed, attr)), f"{case}: {attr}"
    assert load(arm).urdf == urdf_string(arm), f"{case}: Robot.urdf is the generated URDF"
