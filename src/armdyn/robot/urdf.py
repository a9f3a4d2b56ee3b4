"""URDF of a planar arm, built with yourdfpy's dataclasses and written by its writer.

Frames follow DESIGN.md: joint i is a revolute joint about z at the origin of link i's
frame; joint i+1 sits at (L_i, 0, 0) in it; the inertial origin is (r_i, 0, 0) with Izz
about the centre of mass. Each link has a box along it in its own colour, the base a
grey cylinder, and a massless ``tip`` frame marks the end effector.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import yourdfpy
from lxml import etree

from armdyn.files import atomic_write_text
from armdyn.robot.colors import BASE_COLOR, link_color
from armdyn.robot.dh import DHArm
from armdyn.robot.dhurdf import dh_to_robot
from armdyn.robot.params import BASE_LINK, TIP_LINK, Arm


def _origin(x: float = 0.0) -> np.ndarray:
    t = np.eye(4)
    t[0, 3] = x
    return t


def arm_to_robot(arm: Arm) -> yourdfpy.Robot:
    """Return the yourdfpy :class:`~yourdfpy.Robot` description of ``arm``."""
    width = 0.06 * max(link.L for link in arm.links)
    names = arm.link_names()
    base = yourdfpy.Link(
        name=BASE_LINK,
        visuals=[
            yourdfpy.Visual(
                name="base_marker",
                origin=_origin(),
                geometry=yourdfpy.Geometry(
                    cylinder=yourdfpy.Cylinder(radius=1.5 * width, length=0.5 * width)
                ),
                material=yourdfpy.Material(
                    name="base", color=yourdfpy.Color(rgba=np.array(BASE_COLOR))
                ),
            )
        ],
    )
    links = [base]
    joints = []
    parent = BASE_LINK
    offset = 0.0
    for i, (link, name) in enumerate(zip(arm.links, names)):
        w = link.width or width
        inertia = np.diag([link.Ixx, link.Iyy, link.Izz])
        links.append(
            yourdfpy.Link(
                name=name,
                inertial=yourdfpy.Inertial(origin=_origin(link.r), mass=link.m, inertia=inertia),
                visuals=[
                    yourdfpy.Visual(
                        name=f"{name}_body",
                        origin=_origin(link.L / 2),
                        geometry=yourdfpy.Geometry(box=yourdfpy.Box(size=np.array([link.L, w, w]))),
                        material=yourdfpy.Material(
                            name=f"{name}_color",
                            color=yourdfpy.Color(rgba=np.array(link.color or link_color(i))),
                        ),
                    )
                ],
            )
        )
        lim = link.limits
        joints.append(
            yourdfpy.Joint(
                name=f"joint{i + 1}",
                type="revolute",
                parent=parent,
                child=name,
                origin=_origin(offset),
                axis=np.array([0.0, 0.0, 1.0]),
                limit=yourdfpy.Limit(
                    effort=lim.effort, velocity=lim.velocity, lower=lim.lower, upper=lim.upper
                ),
            )
        )
        parent, offset = name, link.L
    links.append(yourdfpy.Link(name=TIP_LINK))
    joints.append(
        yourdfpy.Joint(
            name="tip_joint", type="fixed", parent=parent, child=TIP_LINK, origin=_origin(offset)
        )
    )
    return yourdfpy.Robot(name=arm.name, links=links, joints=joints)


def urdf_string(arm: Arm | DHArm) -> str:
    """Return the URDF XML of ``arm`` (planar or DH) as written by yourdfpy."""
    if isinstance(arm, DHArm):
        robot = dh_to_robot(arm)
    else:
        robot = arm_to_robot(arm)
    urdf = yourdfpy.URDF(robot=robot, build_scene_graph=False, load_meshes=False)
    element = urdf.write_xml()
    return etree.tostring(
        element, pretty_print=True, xml_declaration=True, encoding="utf-8"
    ).decode("utf-8")


def write_urdf(arm: Arm | DHArm, path: str | os.PathLike[str]) -> Path:
    """Write the URDF of ``arm`` to ``path`` atomically and return the path."""
    return atomic_write_text(path, urdf_string(arm))
