"""DH parameters: the link and arm types, their transforms, and parameters files with errors."""

from __future__ import annotations

import json
import math
import re

import numpy as np
import pytest
import yaml

from armdyn.errors import ParameterError
from armdyn.robot.dh import DH_GRAVITY, DHArm, DHLink, random_dh_arm
from armdyn.robot.paramfile import arm_from_dict, read_params
from armdyn.robot.params import Arm, JointLimits
from tests.helpers import run_armdyn

LINK = {
    "joint": "revolute",
    "a": 0.3,
    "alpha": math.pi / 2,
    "d": 0.1,
    "theta": 0.2,
    "m": 2.0,
    "com": [0.01, 0.02, -0.05],
    "Ixx": 0.02,
    "Iyy": 0.03,
    "Izz": 0.04,
    "Ixy": 0.001,
}
SLIDE = {
    "joint": "prismatic",
    "a": 0.1,
    "m": 1.0,
    "com": [0.0, 0.0, -0.2],
    "Ixx": 0.01,
    "Iyy": 0.01,
    "Izz": 0.001,
    "limits": {"lower": 0.1, "upper": 0.8},
}


def dh_data(*links: dict, **top) -> dict:
    return {"convention": "dh", "links": list(links), **top}


def test_fields_read_into_frozen_links():
    arm = arm_from_dict(dh_data(LINK, SLIDE, name="two"))
    assert isinstance(arm, DHArm) and arm.convention == "dh" and arm.n == 2, "a DH arm"
    first, second = arm.links
    assert (first.a, first.alpha, first.d, first.theta) == (0.3, math.pi / 2, 0.1, 0.2), "row 1"
    assert first.com == (0.01, 0.02, -0.05) and first.Ixy == 0.001, "com and products"
    assert second.prismatic and second.limits == JointLimits(lower=0.1, upper=0.8), "slide"
    assert arm.gravity == DH_GRAVITY == (0.0, 0.0, -9.81), "default gravity of DH arms: -z"
    with pytest.raises(AttributeError):
        first.a = 1.0  # frozen


def test_planar_stays_the_default():
    arm = arm_from_dict({"links": [{"L": 1.0, "r": 0.5, "m": 1.0, "Izz": 0.1}]})
    assert isinstance(arm, Arm), "no convention: planar"
    same = arm_from_dict(
        {"convention": "planar", "links": [{"L": 1.0, "r": 0.5, "m": 1.0, "Izz": 0.1}]}
    )
    assert same == arm, "convention = planar is the default"


@pytest.mark.parametrize("ext", [".toml", ".yaml", ".json"])
def test_file_formats(tmp_path, ext):
    data = dh_data(LINK, SLIDE, name="fmt", gravity=[0.0, -9.81, 0.0])
    data["convention"] = "mdh"
    path = tmp_path / f"arm{ext}"
    if ext == ".toml":
        lines = ['name = "fmt"', 'convention = "mdh"', "gravity = [0.0, -9.81, 0.0]"]
        for link in (LINK, SLIDE):
            lines.append("[[links]]")
            for k, v in link.items():
                if isinstance(v, dict):
                    v = "{ " + ", ".join(f"{a} = {b!r}" for a, b in v.items()) + " }"
                elif isinstance(v, str):
                    v = f'"{v}"'
                lines.append(f"{k} = {v}")
        path.write_text("\n".join(lines) + "\n")
    elif ext == ".yaml":
        path.write_text(yaml.safe_dump(data))
    else:
        path.write_text(json.dumps(data))
    arm = read_params(path)
    assert arm == arm_from_dict(data), f"{ext}: the same arm as the dict"
    assert arm.convention == "mdh" and arm.gravity == (0.0, -9.81, 0.0), f"{ext}: top fields"


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"Iyy": 0.07}, "triangle inequality"),
        ({"Ixy": 0.05}, "not positive semidefinite"),
        ({"Izz": -0.01}, "not positive semidefinite"),
        ({"m": 0.0}, "field 'm': 0 is not allowed"),
        ({"joint": "spherical"}, "'spherical' is not a joint type; allowed: revolute, prismatic"),
        ({"com": [0.0, 1.0]}, "field 'com': [0.0, 1.0] is not 3 numbers"),
        ({"a": "x"}, "field 'a': 'x' is not a number"),
        ({"Jm": -1.0}, "field 'Jm': -1 is negative"),
        ({"alpha": math.inf}, "field 'alpha': inf is not finite"),
    ],
)
def test_bad_link_values(change, message):
    with pytest.raises(ParameterError) as err:
        arm_from_dict(dh_data(dict(LINK, **change)), source="arm.toml")
    assert "arm.toml: link 1" in str(err.value) and message in str(err.value), (
        f"{change}: {err.value}"
    )


def test_prismatic_needs_limits():
    slide = {k: v for k, v in SLIDE.items() if k != "limits"}
    with pytest.raises(
        ParameterError, match="field 'limits': missing; a prismatic joint needs limits"
    ):
        arm_from_dict(dh_data(LINK, slide))


@pytest.mark.parametrize(
    ("convention", "key", "message"),
    [
        ("dh", "L", "field 'L': belongs to the planar convention"),
        ("mdh", "Izzz", "unknown field 'Izzz' (did you mean 'Izz'?)"),
        ("planar", "alpha", "field 'alpha': belongs to the DH conventions"),
    ],
)
def test_fields_of_the_other_convention(convention, key, message):
    if convention == "planar":
        data = {"links": [{"L": 1.0, "r": 0.5, "m": 1.0, "Izz": 0.1, key: 1.0}]}
    else:
        data = {"convention": convention, "links": [dict(LINK, **{key: 1.0})]}
    with pytest.raises(ParameterError, match=re.escape(message)):
        arm_from_dict(data)


def test_unknown_convention_and_missing_fields():
    with pytest.raises(
        ParameterError, match="'craig' is not a convention; allowed: planar, dh, mdh"
    ):
        arm_from_dict({"convention": "craig", "links": [LINK]})
    with pytest.raises(ParameterError, match="field 'joint': missing"):
        arm_from_dict(dh_data({k: v for k, v in LINK.items() if k != "joint"}))


def test_transforms_follow_the_conventions():
    """T(i−1 → i) of DESIGN.md, checked on points whose images are known by hand."""
    link = DHLink(a=0.5, alpha=math.pi / 2, d=0.2, theta=0.0)
    dh = DHArm(links=(link,), convention="dh").forward([math.pi / 2])[0]
    # Rz(pi/2) Tz(0.2) Tx(0.5) Rx(pi/2): the origin goes to (0, 0.5, 0.2), z1 to +x0.
    assert np.allclose(dh[:3, 3], [0.0, 0.5, 0.2], atol=1e-15), "dh: frame 1's origin"
    assert np.allclose(dh[:3, 2], [1.0, 0.0, 0.0], atol=1e-15), "dh: z1"
    mdh = DHArm(links=(link,), convention="mdh").forward([math.pi / 2])[0]
    # Rx(pi/2) Tx(0.5) Rz(pi/2) Tz(0.2): origin (0.5, -0.2, 0), z1 = -y0.
    assert np.allclose(mdh[:3, 3], [0.5, -0.2, 0.0], atol=1e-15), "mdh: frame 1's origin"
    assert np.allclose(mdh[:3, 2], [0.0, -1.0, 0.0], atol=1e-15), "mdh: z1"


def test_random_arms_are_reproducible_and_mixed():
    arm = random_dh_arm(9, seed=4, convention="mdh")
    assert arm == random_dh_arm(9, seed=4, convention="mdh"), "same seed, same arm"
    kinds = {link.joint for seed in range(4) for link in random_dh_arm(9, seed).links}
    assert kinds == {"revolute", "prismatic"}, "random arms mix joint types"


def test_cli_errors_are_one_line(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text('convention = "dh"\n[[links]]\njoint = "prismatic"\nm = 1.0\n')
    result = run_armdyn("explicit", str(path), "--q", "0.1")
    assert result.returncode == 2, f"prismatic without limits: exit 2, got {result.returncode}"
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("armdyn: error: "), f"one line: {lines}"
    assert "link 1: field 'limits': missing" in lines[0], lines[0]
    path.write_text('convention = "dh"\n[[links]]\njoint = "revolute"\nm = 1.0\nIxx = 1.0\n')
    result = run_armdyn("urdf", str(path), "-o", str(tmp_path / "out.urdf"))
    assert result.returncode == 2 and "triangle inequality" in result.stderr, result.stderr
    assert len(result.stderr.strip().splitlines()) == 1, "non-physical inertia: one line"
    assert not (tmp_path / "out.urdf").exists(), "no output file left behind"
