"""URDF elements as dataclasses, and their XML as yourdfpy's writer writes it.

The elements armdyn's arms are made of: links with an inertial and visuals (a box or a
cylinder, with a coloured material) and joints with an origin, an axis and limits. Field
names, defaults and the XML written (element order, attribute order, number text) are
those of yourdfpy 0.0.60's dataclasses and writer (tests/test_urdf.py compares them),
without importing yourdfpy: it imports trimesh and scipy at import time, about a second
of every command that writes a URDF.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from lxml import etree

EPS = np.finfo(float).eps * 4.0  # below it, cos(pitch) counts as zero (gimbal lock)


@dataclass
class Box:
    """A box of edge lengths ``size`` [m]."""

    size: np.ndarray


@dataclass
class Cylinder:
    """A cylinder along z [m]."""

    radius: float
    length: float


@dataclass
class Geometry:
    """A box or a cylinder."""

    box: Box | None = None
    cylinder: Cylinder | None = None


@dataclass
class Color:
    """An RGBA colour in [0, 1]."""

    rgba: np.ndarray


@dataclass
class Material:
    """A named material with an optional colour."""

    name: str | None = None
    color: Color | None = None


@dataclass
class Visual:
    """A visual: its geometry at ``origin`` (4 × 4) in the link, and its material."""

    name: str | None = None
    origin: np.ndarray | None = None
    geometry: Geometry | None = None
    material: Material | None = None


@dataclass
class Inertial:
    """Mass [kg], inertia tensor [kg m²] (3 × 3) and the frame ``origin`` they are in."""

    origin: np.ndarray | None = None
    mass: float | None = None
    inertia: np.ndarray | None = None


@dataclass
class Link:
    """A link: its inertial (None: massless) and visuals."""

    name: str
    inertial: Inertial | None = None
    visuals: list[Visual] = field(default_factory=list)


@dataclass
class Limit:
    """Joint limits: effort [N m or N], velocity, lower and upper position."""

    effort: float | None = None
    velocity: float | None = None
    lower: float | None = None
    upper: float | None = None


@dataclass
class Joint:
    """A joint from ``parent`` to ``child`` at ``origin`` (4 × 4) about or along ``axis``."""

    name: str
    type: str | None = None
    parent: str | None = None
    child: str | None = None
    origin: np.ndarray | None = None
    axis: np.ndarray | None = None
    limit: Limit | None = None


@dataclass
class Robot:
    """A robot: its links and joints."""

    name: str
    links: list[Link] = field(default_factory=list)
    joints: list[Joint] = field(default_factory=list)


def _text(values) -> str:
    return " ".join(map(str, values))


def rpy(origin: np.ndarray) -> tuple:
    """Return the roll, pitch, yaw of ``origin``'s rotation (static x, y, z axes) [rad].

    The same operations as trimesh's ``euler_from_matrix(origin, "sxyz")``, so the same
    floating-point numbers.
    """
    m = np.asarray(origin, dtype=np.float64)[:3, :3]
    cy = np.sqrt(m[0, 0] * m[0, 0] + m[1, 0] * m[1, 0])
    if cy > EPS:
        return np.arctan2(m[2, 1], m[2, 2]), np.arctan2(-m[2, 0], cy), np.arctan2(m[1, 0], m[0, 0])
    return np.arctan2(-m[1, 2], m[1, 1]), np.arctan2(-m[2, 0], cy), 0.0


def _origin(parent: etree._Element, origin: np.ndarray | None) -> None:
    if origin is not None:
        xyz = np.asarray(origin)[:3, 3].copy()
        etree.SubElement(parent, "origin", attrib={"xyz": _text(xyz), "rpy": _text(rpy(origin))})


def _geometry(parent: etree._Element, geometry: Geometry | None) -> None:
    if geometry is None:
        return
    element = etree.SubElement(parent, "geometry")
    if geometry.box is not None:
        etree.SubElement(element, "box", attrib={"size": _text(geometry.box.size)})
    elif geometry.cylinder is not None:
        etree.SubElement(
            element,
            "cylinder",
            attrib={
                "radius": str(geometry.cylinder.radius),
                "length": str(geometry.cylinder.length),
            },
        )


def _material(parent: etree._Element, material: Material | None) -> None:
    if material is None:
        return
    attrib = {"name": material.name} if material.name is not None else {}
    element = etree.SubElement(parent, "material", attrib=attrib)
    if material.color is not None:
        etree.SubElement(element, "color", attrib={"rgba": _text(material.color.rgba)})


def _inertial(parent: etree._Element, inertial: Inertial | None) -> None:
    if inertial is None:
        return
    element = etree.SubElement(parent, "inertial")
    _origin(element, inertial.origin)
    if inertial.mass is not None:
        etree.SubElement(element, "mass", attrib={"value": str(inertial.mass)})
    if inertial.inertia is not None:
        i = inertial.inertia
        etree.SubElement(
            element,
            "inertia",
            attrib={
                "ixx": str(i[0, 0]),
                "ixy": str(i[0, 1]),
                "ixz": str(i[0, 2]),
                "iyy": str(i[1, 1]),
                "iyz": str(i[1, 2]),
                "izz": str(i[2, 2]),
            },
        )


def _link(parent: etree._Element, link: Link) -> None:
    element = etree.SubElement(parent, "link", attrib={"name": link.name})
    _inertial(element, link.inertial)
    for visual in link.visuals:
        attrib = {"name": visual.name} if visual.name is not None else {}
        child = etree.SubElement(element, "visual", attrib=attrib)
        _geometry(child, visual.geometry)
        _origin(child, visual.origin)
        _material(child, visual.material)


def _joint(parent: etree._Element, joint: Joint) -> None:
    element = etree.SubElement(parent, "joint", attrib={"name": joint.name, "type": joint.type})
    etree.SubElement(element, "parent", attrib={"link": joint.parent})
    etree.SubElement(element, "child", attrib={"link": joint.child})
    _origin(element, joint.origin)
    if joint.axis is not None:
        etree.SubElement(element, "axis", attrib={"xyz": _text(joint.axis)})
    if joint.limit is not None:
        attrib = {}
        for key in ("effort", "velocity", "lower", "upper"):
            value = getattr(joint.limit, key)
            if value is not None:
                attrib[key] = str(value)
        etree.SubElement(element, "limit", attrib=attrib)


def robot_element(robot: Robot) -> etree._Element:
    """Return the ``<robot>`` element of ``robot``: its links, then its joints."""
    element = etree.Element("robot", attrib={"name": robot.name})
    for link in robot.links:
        _link(element, link)
    for joint in robot.joints:
        _joint(element, joint)
    return element


def xml_string(robot: Robot) -> str:
    """Return the URDF of ``robot``: an XML declaration, then the robot, indented."""
    return etree.tostring(
        etree.ElementTree(robot_element(robot)),
        pretty_print=True,
        xml_declaration=True,
        encoding="utf-8",
    ).decode("utf-8")
