"""URDF of a planar arm, built of :mod:`armdyn.urdfxml`'s dataclasses and written by it.

Frames follow DESIGN.md: joint i is a revolute joint about z at the origin of link i's
frame; joint i+1 sits at (L_i, 0, 0) in it; the inertial origin is (r_i, 0, 0) with Izz
about the centre of mass. Each link has a box along it in its own colour, the base a
grey cylinder, and a massless ``tip`` frame marks the end effector.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from armdyn import urdfxml
from armdyn.colors import BASE_COLOR, link_color
from armdyn.dh import DHArm
from armdyn.params import BASE_LINK, TIP_LINK, Arm
from armdyn.util import atomic_write_text


def _origin(x: float = 0.0) -> np.ndarray:
    t = np.eye(4)
    t[0, 3] = x
    return t


def arm_to_robot(arm: Arm) -> urdfxml.Robot:
    """Return the :class:`~armdyn.urdfxml.Robot` description of ``arm``."""
    width = 0.06 * max(link.L for link in arm.links)
    names = arm.link_names()
    base = urdfxml.Link(
        name=BASE_LINK,
        visuals=[
            urdfxml.Visual(
                name="base_marker",
                origin=_origin(),
                geometry=urdfxml.Geometry(
                    cylinder=urdfxml.Cylinder(radius=1.5 * width, length=0.5 * width)
                ),
                material=urdfxml.Material(
                    name="base", color=urdfxml.Color(rgba=np.array(BASE_COLOR))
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
            urdfxml.Link(
                name=name,
                inertial=urdfxml.Inertial(origin=_origin(link.r), mass=link.m, inertia=inertia),
                visuals=[
                    urdfxml.Visual(
                        name=f"{name}_body",
                        origin=_origin(link.L / 2),
                        geometry=urdfxml.Geometry(box=urdfxml.Box(size=np.array([link.L, w, w]))),
                        material=urdfxml.Material(
                            name=f"{name}_color",
                            color=urdfxml.Color(rgba=np.array(link.color or link_color(i))),
                        ),
                    )
                ],
            )
        )
        lim = link.limits
        joints.append(
            urdfxml.Joint(
                name=f"joint{i + 1}",
                type="revolute",
                parent=parent,
                child=name,
                origin=_origin(offset),
                axis=np.array([0.0, 0.0, 1.0]),
                limit=urdfxml.Limit(
                    effort=lim.effort, velocity=lim.velocity, lower=lim.lower, upper=lim.upper
                ),
            )
        )
        parent, offset = name, link.L
    links.append(urdfxml.Link(name=TIP_LINK))
    joints.append(
        urdfxml.Joint(
            name="tip_joint", type="fixed", parent=parent, child=TIP_LINK, origin=_origin(offset)
        )
    )
    return urdfxml.Robot(name=arm.name, links=links, joints=joints)


def urdf_string(arm: Arm | DHArm) -> str:
    """Return the URDF XML of ``arm`` (planar or DH), as yourdfpy's writer writes it."""
    if isinstance(arm, DHArm):
        from armdyn.dhurdf import dh_to_robot

        return urdfxml.xml_string(dh_to_robot(arm))
    return urdfxml.xml_string(arm_to_robot(arm))


def write_urdf(arm: Arm | DHArm, path: str | os.PathLike[str]) -> Path:
    """Write the URDF of ``arm`` to ``path`` atomically and return the path."""
    return atomic_write_text(path, urdf_string(arm))
