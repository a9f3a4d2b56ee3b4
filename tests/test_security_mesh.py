"""Meshes read only what they are: images a COLLADA names stay inside the robot's package.

A URDF (built with yourdfpy) in a package folder uses example-robot-data's textured
``hatch.dae``, whose ``<init_from>`` is pointed at files outside the package; ``armdyn
view --html`` must refuse it and never embed those files.
"""

from __future__ import annotations

import base64
import dataclasses
import os
import re
import shutil
from pathlib import Path

import pytest
import yourdfpy
from lxml import etree

from armdyn.robot.model import erd_urdf_path
from armdyn.robot.params import planar_arm
from armdyn.robot.urdf import arm_to_robot
from tests.helpers import assert_refused, run_armdyn

SECRET = b"armdyn-test-secret-\x00\x01\x02-do-not-embed"


def _hatch() -> Path:
    _, root = erd_urdf_path("ur5")
    found = list(Path(root).rglob("anymal_c_simple_description/meshes/hatch.dae"))
    if not found:
        pytest.skip("example-robot-data without anymal_c's hatch.dae")
    return found[0]


def _package(tmp_path, image: str, *, image_link: str | None = None) -> Path:
    """tmp/outer/secret, tmp/outer/pkg/{robot.urdf, meshes/hatch.dae, meshes/hatch.jpg}."""
    outer = tmp_path / "outer"
    pkg = outer / "pkg"
    (pkg / "meshes").mkdir(parents=True)
    (outer / "secret").write_bytes(SECRET)
    source = _hatch()
    shutil.copy(source.with_name("hatch.jpg"), pkg / "meshes" / "hatch.jpg")
    text = source.read_text().replace(
        "<init_from>hatch.jpg</init_from>", f"<init_from>{image}</init_from>"
    )
    (pkg / "meshes" / "hatch.dae").write_text(text)
    if image_link is not None:
        os.symlink(image_link, pkg / "meshes" / image)
    robot = arm_to_robot(planar_arm(1))
    links = list(robot.links)
    visual = links[1].visuals[0]
    links[1] = dataclasses.replace(
        links[1],
        visuals=[
            dataclasses.replace(
                visual, geometry=yourdfpy.Geometry(mesh=yourdfpy.Mesh(filename="meshes/hatch.dae"))
            )
        ],
    )
    urdf = yourdfpy.URDF(
        robot=dataclasses.replace(robot, links=links), build_scene_graph=False, load_meshes=False
    )
    (pkg / "robot.urdf").write_text(etree.tostring(urdf.write_xml(), encoding="unicode"))
    return pkg


def _embedded(html: str) -> bytes:
    """Return the decoded payloads of meshcat's static HTML (base64 msgpack commands)."""
    return b"".join(
        base64.b64decode(m)
        for m in re.findall(r"data:application/octet-binary;base64,([A-Za-z0-9+/=]+)", html)
    )


def _view(pkg: Path, tmp_path):
    out = tmp_path / "out.html"
    return run_armdyn("view", str(pkg / "robot.urdf"), "--html", str(out), timeout=90), out


@pytest.mark.parametrize(
    "image, link",
    [
        ("/etc/passwd", None),
        ("../../secret", None),
        ("innocent.jpg", "../../secret"),
        ("zero.jpg", "/dev/zero"),
    ],
)
def test_a_collada_image_outside_the_package_is_never_embedded(tmp_path, image, link):
    pkg = _package(tmp_path, image, image_link=link)
    result, out = _view(pkg, tmp_path)
    assert_refused(result, "image", "outside the robot's package folder", case=image)
    assert not out.exists(), f"{image}: HTML written"
    for stream in (result.stdout, result.stderr):
        assert base64.b64encode(SECRET).decode() not in stream, f"{image}: secret printed"


def test_a_collada_image_inside_the_package_is_embedded(tmp_path):
    pkg = _package(tmp_path, "hatch.jpg")
    result, out = _view(pkg, tmp_path)
    assert result.returncode == 0, f"textured mesh inside: {result.stderr}"
    jpg = base64.b64encode((pkg / "meshes" / "hatch.jpg").read_bytes())
    assert jpg in _embedded(out.read_text()), "textured mesh inside: image not in the HTML"


def test_a_collada_with_a_doctype_is_refused(tmp_path):
    pkg = _package(tmp_path, "hatch.jpg")
    dae = pkg / "meshes" / "hatch.dae"
    text = dae.read_text()
    head, _, rest = text.partition("?>")
    dae.write_text(head + '?>\n<!DOCTYPE COLLADA [<!ENTITY x "y">]>' + rest)
    result, out = _view(pkg, tmp_path)
    assert_refused(result, "COLLADA declares a DOCTYPE", case="DAE DOCTYPE")
    assert not out.exists(), "DAE DOCTYPE: HTML written"


@pytest.mark.parametrize("kind", ["fifo", "devzero"])
def test_a_mesh_that_is_not_a_regular_file_is_refused(tmp_path, kind):
    pkg = _package(tmp_path, "hatch.jpg")
    dae = pkg / "meshes" / "hatch.dae"
    dae.unlink()
    if kind == "fifo":
        os.mkfifo(dae)
        needle = "a FIFO"
    else:
        dae.symlink_to("/dev/zero")
        needle = "outside the robot's package folder"
    result, out = _view(pkg, tmp_path)
    assert_refused(result, needle, case=kind)
    assert not out.exists(), f"{kind}: HTML written"
