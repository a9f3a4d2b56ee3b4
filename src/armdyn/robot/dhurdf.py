"""URDF of a DH arm, built with yourdfpy's dataclasses (both conventions).

Link i's URDF body is the frame that moves with joint i
(:meth:`armdyn.robot.dh.DHArm.joint_origin`): frame i itself for ``mdh``; for ``dh``
frame i−1 turned by q_i about (or moved along) z_{i−1}, frame i then sitting at the
fixed :meth:`~armdyn.robot.dh.DHArm.frame_offset` in it. So every
joint moves about (or along) its body's z axis. The inertial origin is the centre of mass
and the inertia tensor is turned into the body's axes. Visuals: a cylinder on each joint
axis and a cylinder along each offset of the link (d along z, a along x), in the link's
colour; a massless ``tip`` frame marks frame n.
"""

from __future__ import annotations

import numpy as np
import yourdfpy

from armdyn.robot.colors import BASE_COLOR, link_color
from armdyn.robot.dh import DHArm, rot_x, rot_z
from armdyn.robot.params import BASE_LINK, TIP_LINK

SEGMENT_MIN = 1e-9  # [m], shorter offsets get no visual


def _size(arm: DHArm) -> float:
    """Return the arm's typical length [m] (sum of its offsets), for default visual widths."""
    total = sum(abs(link.a) + abs(link.d) for link in arm.links)
    total += sum(abs(link.limits.upper) for link in arm.links if link.prismatic)
    return max(total, 0.1)


def _along(p0: np.ndarray, p1: np.ndarray) -> np.ndarray:
    """Return the placement of a cylinder from p0 to p1 (its z axis along p1 − p0)."""
    u = (p1 - p0) / np.linalg.norm(p1 - p0)
    helper = np.array([1.0, 0.0, 0.0]) if abs(u[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(helper, u)
    x /= np.linalg.norm(x)
    t = np.eye(4)
    t[:3, :3] = np.column_stack([x, np.cross(u, x), u])
    t[:3, 3] = (p0 + p1) / 2
    return t


def offset_path(arm: DHArm, i: int) -> list[np.ndarray]:
    """Return the corners of link i's offsets (0-based) in its body, joint i to joint i+1.

    ``dh``: d along z, then a along x turned by θ; ``mdh``: the next row's a along x, then
    its d along z turned by its α (the last ``mdh`` link has no offsets).
    """
    zero = np.zeros(3)
    if arm.convention == "dh":
        link = arm.links[i]
        p1 = np.array([0.0, 0.0, link.d])
        return [zero, p1, p1 + (rot_z(link.theta)[:3, :3] @ [link.a, 0.0, 0.0])]
    if i + 1 == arm.n:
        return [zero]
    nxt = arm.links[i + 1]
    p1 = np.array([nxt.a, 0.0, 0.0])
    return [zero, p1, p1 + (rot_x(nxt.alpha)[:3, :3] @ [0.0, 0.0, nxt.d])]


def _visuals(arm: DHArm, i: int, name: str, width: float) -> list[yourdfpy.Visual]:
    link = arm.links[i]
    material = yourdfpy.Material(
        name=f"{name}_color", color=yourdfpy.Color(rgba=np.array(link.color or link_color(i)))
    )
    visuals = [
        yourdfpy.Visual(
            name=f"{name}_axis",
            origin=np.eye(4),
            material=material,
            geometry=yourdfpy.Geometry(
                cylinder=yourdfpy.Cylinder(radius=0.8 * width, length=2.5 * width)
            ),
        )
    ]
    path = offset_path(arm, i)
    for k, (p0, p1) in enumerate(zip(path, path[1:])):
        length = float(np.linalg.norm(p1 - p0))
        if length < SEGMENT_MIN:
            continue
        visuals.append(
            yourdfpy.Visual(
                name=f"{name}_offset{k + 1}",
                origin=_along(p0, p1),
                material=material,
                geometry=yourdfpy.Geometry(
                    cylinder=yourdfpy.Cylinder(radius=0.4 * width, length=length)
                ),
            )
        )
    return visuals


def dh_to_robot(arm: DHArm) -> yourdfpy.Robot:
    """Return the yourdfpy :class:`~yourdfpy.Robot` description of a DH arm."""
    default_width = 0.03 * _size(arm)
    base = yourdfpy.Link(
        name=BASE_LINK,
        visuals=[
            yourdfpy.Visual(
                name="base_marker",
                origin=np.eye(4),
                geometry=yourdfpy.Geometry(
                    cylinder=yourdfpy.Cylinder(
                        radius=1.5 * default_width, length=0.5 * default_width
                    )
                ),
                material=yourdfpy.Material(
                    name="base", color=yourdfpy.Color(rgba=np.array(BASE_COLOR))
                ),
            )
        ],
    )
    links, joints = [base], []
    parent = BASE_LINK
    for i, (link, name) in enumerate(zip(arm.links, arm.link_names())):
        com, inertia = arm.body_inertia(i)
        origin = np.eye(4)
        origin[:3, 3] = com
        links.append(
            yourdfpy.Link(
                name=name,
                inertial=yourdfpy.Inertial(origin=origin, mass=link.m, inertia=inertia),
                visuals=_visuals(arm, i, name, link.width or default_width),
            )
        )
        lim = link.limits
        joints.append(
            yourdfpy.Joint(
                name=f"joint{i + 1}",
                type=link.joint,
                parent=parent,
                child=name,
                origin=arm.joint_origin(i),
                axis=np.array([0.0, 0.0, 1.0]),
                limit=yourdfpy.Limit(
                    effort=lim.effort, velocity=lim.velocity, lower=lim.lower, upper=lim.upper
                ),
            )
        )
        parent = name
    links.append(yourdfpy.Link(name=TIP_LINK))
    joints.append(
        yourdfpy.Joint(
            name="tip_joint",
            type="fixed",
            parent=parent,
            child=TIP_LINK,
            origin=arm.frame_offset(arm.n - 1),
        )
    )
    return yourdfpy.Robot(name=arm.name, links=links, joints=joints)
