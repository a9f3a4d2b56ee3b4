"""What urdfdom (Pinocchio's URDF parser) would refuse, misread or complain about, refused first.

:func:`check_urdfdom` is run on a URDF already checked by :mod:`armdyn.robot.urdfcheck`,
before Pinocchio parses it, so that urdfdom never prints to the process's stderr and never
reads a value differently from what the file says (``mass="3.0 "`` would be a massless
link): every case is one line ``armdyn: error: …`` naming the element.
"""

from __future__ import annotations

import re

from lxml import etree

from armdyn.errors import ModelError
from armdyn.limits import clip
from armdyn.robot.urdfcheck import element_owner

JOINT_TYPES = ("revolute", "continuous", "prismatic", "fixed", "floating", "planar")
SHAPES = {  # geometry: its required attributes, URDF version from which it is read
    "sphere": (("radius",), (1, 0)),
    "box": (("size",), (1, 0)),
    "cylinder": (("radius", "length"), (1, 0)),
    "capsule": (("radius", "length"), (1, 1)),
    "mesh": (("filename",), (1, 0)),
}
URDF_VERSIONS = ((1, 0), (1, 2))  # the versions urdfdom reads, first and last


def _refuse(where: str, element: etree._Element, problem: str, needed: str) -> ModelError:
    """Return the error of an element urdfdom would refuse: what is wrong, what is required."""
    owner = "" if element.tag == "robot" else f"{element_owner(element)}: "
    return ModelError(f"{where}: {owner}{problem}; {needed} is required", value=element.tag)


def urdf_version(tree: etree._ElementTree, where: str) -> tuple[int, int]:
    """Return the URDF's ``<robot version="x.y">`` (1.0 when absent), one urdfdom reads."""
    root = tree.getroot()
    text = root.get("version")
    if text is None:
        return URDF_VERSIONS[0]
    match = re.fullmatch(r"\s*([0-9]+)\.([0-9]+)", text)
    version = (int(match[1]), int(match[2])) if match else None
    if version is None or not URDF_VERSIONS[0] <= version <= URDF_VERSIONS[1]:
        raise _refuse(
            where,
            root,
            f'<robot version="{clip(text)}"> is not a version urdfdom reads',
            'version="1.0" to "1.2" (or none)',
        )
    return version


def check_urdfdom(tree: etree._ElementTree, where: str) -> None:
    """Refuse what urdfdom would refuse, or complain about on stderr, before it parses.

    The robot's name and version; every joint's type, its ``<limit>`` (effort and velocity;
    lower and upper from version 1.2), ``<dynamics>``, ``<safety_controller>`` and
    ``<mimic>``; every link's ``<inertial>`` (a mass value, the six moments), its visuals'
    and collisions' geometry and their materials; orientations given twice. Call after
    :func:`check_tree`; numbers are :func:`check_numbers`' part.

    Raises:
        ModelError: The first element urdfdom would not read.
    """
    root = tree.getroot()
    if root.get("name") is None:
        raise _refuse(where, root, "<robot> has no name", '<robot name="...">')
    version = urdf_version(tree, where)
    for material in root.iterfind("material"):
        color, texture = material.find("color"), material.find("texture")
        if material.get("name") is None:
            raise _refuse(where, root, "a <material> has no name", '<material name="...">')
        if (color is None or color.get("rgba") is None) and (
            texture is None or texture.get("filename") is None
        ):
            raise _refuse(
                where,
                root,
                f'<material name="{clip(material.get("name"))}"> has no colour or texture',
                '<color rgba="r g b a"> or <texture filename="...">',
            )
    for joint in root.iterfind("joint"):
        kind = joint.get("type")
        if kind not in JOINT_TYPES:
            problem = "has no type" if kind is None else f'type "{clip(kind)}" is unknown'
            raise _refuse(where, joint, problem, "one of " + ", ".join(JOINT_TYPES))
        limit = joint.find("limit")
        if limit is None and kind in ("revolute", "prismatic"):
            raise _refuse(
                where,
                joint,
                f"a {kind} joint has no <limit>",
                '<limit effort="..." velocity="...">',
            )
        needed = ("effort", "velocity") + (("lower", "upper") if version >= (1, 2) else ())
        for name in needed if limit is not None else ():
            if limit.get(name) is None and (
                name in ("effort", "velocity") or kind in ("revolute", "prismatic")
            ):
                raise _refuse(where, joint, f"<limit> has no {name}", f'<limit {name}="...">')
        for tag, names in (
            ("dynamics", ("damping", "friction")),
            ("safety_controller", ("k_velocity",)),
            ("mimic", ("joint",)),
        ):
            element = joint.find(tag)
            if element is not None and all(element.get(n) is None for n in names):
                wanted = " or ".join(f'{n}="..."' for n in names)
                problem = f"<{tag}> has no {' or '.join(names)}"
                raise _refuse(where, joint, problem, f"<{tag} {wanted}>")
    for link in root.iterfind("link"):
        _check_link(link, where, version)
    origins = (
        "joint/origin",
        "link/inertial/origin",
        "link/visual/origin",
        "link/collision/origin",
    )
    for origin in (o for path in origins for o in root.iterfind(path)):
        if origin.get("rpy") is not None and origin.get("quat_xyzw") is not None:
            raise _refuse(where, origin, "<origin> has both rpy and quat_xyzw", "one of them")
        if origin.get("quat_xyzw") is not None and version < (1, 1):
            raise _refuse(
                where,
                origin,
                "<origin quat_xyzw> is ignored by URDF 1.0 (the default version)",
                '<robot version="1.1"> or rpy',
            )


def _check_link(link: etree._Element, where: str, version: tuple[int, int]) -> None:
    """Refuse a link's inertial, visual or collision that urdfdom would not read."""
    inertial = link.find("inertial")
    if inertial is not None:
        mass, inertia = inertial.find("mass"), inertial.find("inertia")
        if mass is None or mass.get("value") is None:
            raise _refuse(where, link, "<inertial> has no mass value", '<mass value="...">')
        moments = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
        if inertia is None or any(inertia.get(m) is None for m in moments):
            raise _refuse(
                where, link, "<inertial> lacks moments of <inertia>", "<inertia ixx … izz>"
            )
    for kind in ("visual", "collision"):
        for element in link.iterfind(kind):
            geometry = element.find("geometry")
            shape = None
            if geometry is not None:
                shape = next((c for c in geometry if isinstance(c.tag, str)), None)
            allowed = ", ".join(f"<{name}>" for name in SHAPES)
            if shape is None or shape.tag not in SHAPES:
                got = "no shape" if shape is None else f"<{clip(shape.tag)}>"
                raise _refuse(where, link, f"<{kind}> geometry has {got}", f"one of {allowed}")
            names, since = SHAPES[shape.tag]
            if version < since:
                raise _refuse(
                    where,
                    link,
                    f"<{shape.tag}> is read from URDF {since[0]}.{since[1]} on",
                    f'<robot version="{since[0]}.{since[1]}">',
                )
            for name in names:
                if shape.get(name) is None:
                    raise _refuse(
                        where, link, f"<{shape.tag}> has no {name}", f'<{shape.tag} {name}="...">'
                    )
            material = element.find("material") if kind == "visual" else None
            if material is not None and material.get("name") is None:
                raise _refuse(
                    where, link, "a visual's <material> has no name", '<material name="...">'
                )
