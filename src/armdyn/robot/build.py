"""Building a Robot: from URDF text (checked as data), from planar or DH parameters.

:func:`robot_from_urdf` checks URDF text (:mod:`armdyn.robot.urdfcheck`: no entities, one
tree, finite numbers, physical inertias) before Pinocchio parses it; :func:`robot_from_arm`
builds the model of planar parameters directly (:func:`model_from_arm`, no URDF writer
imported) or of a DH table (:func:`armdyn.robot.dhmodel.model_from_dh`); either may mount
the robot on a free-flyer root joint (:func:`with_free_flyer`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
from lxml import etree

from armdyn.errors import ModelError
from armdyn.robot.dh import DHArm
from armdyn.robot.dhmodel import model_from_dh
from armdyn.robot.erd import truncate
from armdyn.robot.params import BASE_LINK, TIP_LINK, Arm, parse_gravity
from armdyn.robot.robot import ROOT_JOINT, Robot
from armdyn.robot.urdfcheck import (
    check_inertia,
    check_numbers,
    check_physics,
    check_tree,
    parse_urdf,
    revolute_continuous,
)
from armdyn.robot.urdfdom import check_urdfdom

URDF_GRAVITY = (0.0, 0.0, -9.81)  # [m/s²], default for URDF files and erd: robots


def robot_from_urdf(
    text: str | bytes,
    *,
    source: str,
    gravity: Any = None,
    arm: Arm | None = None,
    package_dir: Path | None = None,
    physical_inertias: bool = True,
    floating: bool = False,
    keep: int | None = None,
) -> Robot:
    """Build a :class:`Robot` from URDF text.

    ``physical_inertias=False`` skips the PSD and triangle-inequality test of inertias and
    the test that every joint moves a mass (for example-robot-data's installed files, which
    load as shipped, even with M singular: bravo7_gripper's and romeo's massless fingers).
    ``floating`` adds a free-flyer root joint ("root_joint"); ``keep`` keeps only the first
    ``keep`` moving joints, dropping the others with the links after them (erd's truncated
    robots).

    Raises:
        ModelError: Malformed URDF, entity declarations, or a joint with nq != nv.
    """
    tree = parse_urdf(text, source)
    check_tree(tree, source)
    check_numbers(tree, source)
    check_urdfdom(tree, source)
    check_physics(tree, source, inertias=physical_inertias)
    revolute_continuous(tree)
    xml = etree.tostring(tree, encoding="unicode")
    model = _build(xml, source, floating)
    if keep is not None and model.nv - 6 * floating > keep:
        moving = [n for j, n in zip(model.joints[1:], model.names[1:]) if n != ROOT_JOINT]
        truncate(tree, moving[keep:])
        xml = etree.tostring(tree, encoding="unicode")
        model = _build(xml, source, floating)
    for joint, jname in zip(model.joints[1:], model.names[1:]):
        if floating and jname == ROOT_JOINT:
            continue
        if joint.nq != joint.nv:
            raise ModelError(
                f"{source}: joint '{jname}' ({joint.shortname()}) has {joint.nq} position "
                f"and {joint.nv} velocity coordinates; only joints with nq == nv (revolute, "
                "continuous, prismatic, fixed) are supported, not floating or planar bases",
                value=jname,
                allowed="revolute, continuous, prismatic, fixed",
            )
    if model.nv == 0:
        raise ModelError(
            f"{source}: the URDF has no movable joint"
            + ("" if floating else "; with its base fixed nothing moves (base 'floating' would)"),
            value=source,
        )
    if physical_inertias:  # erd's installed robots load as shipped (bravo7's massless fingers)
        check_inertia(model, source)
    g = parse_gravity(URDF_GRAVITY if gravity is None else gravity, source=source)
    model.gravity.linear = np.array(g, dtype=float)
    name = tree.getroot().get("name") or Path(source).stem
    return Robot(
        name=name,
        model=model,
        source=source,
        urdf_text=xml,
        arm=arm,
        package_dir=package_dir,
        joint_names=tuple(model.names[1:]),
        base="floating" if floating else "fixed",
    )


def _build(xml: str, source: str, floating: bool) -> pin.Model:
    """Return Pinocchio's model of URDF text, with a free-flyer root joint if ``floating``."""
    try:
        if floating:
            return pin.buildModelFromXML(xml, pin.JointModelFreeFlyer())
        return pin.buildModelFromXML(xml)
    except (ValueError, RuntimeError) as exc:
        error = " ".join(str(exc).split())[:300]
        raise ModelError(f"{source}: malformed URDF: {error}", value=source) from None


def with_free_flyer(model: pin.Model) -> pin.Model:
    """Return ``model`` mounted on a free-flyer root joint (massless, at the origin)."""
    base = pin.Model()
    base.name = model.name
    joint = base.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), ROOT_JOINT)
    frame = base.addJointFrame(joint, 0)
    out = pin.appendModel(base, model, frame, pin.SE3.Identity())
    out.name = model.name
    return out


def model_from_arm(arm: Arm) -> pin.Model:
    """Build the Pinocchio model of ``arm`` directly, frame for frame as from its URDF.

    The same model as ``pin.buildModelFromXML(urdf_string(arm))`` (names, frames,
    placements, inertias, limits; tested), without importing the URDF writer, so
    ``armdyn explicit`` starts fast.
    """
    model = pin.Model()
    model.name = arm.name
    identity = pin.SE3.Identity()
    model.addFrame(pin.Frame(BASE_LINK, 0, 0, identity, pin.FrameType.BODY))
    parent, offset = 0, 0.0
    for i, (link, name) in enumerate(zip(arm.links, arm.link_names()), start=1):
        placement = pin.SE3(np.eye(3), np.array([offset, 0.0, 0.0]))
        lim = link.limits
        joint = model.addJoint(
            parent,
            pin.JointModelRZ(),
            placement,
            f"joint{i}",
            np.array([lim.effort]),
            np.array([lim.velocity]),
            np.array([lim.lower]),
            np.array([lim.upper]),
        )
        joint_frame = model.addJointFrame(joint, len(model.frames) - 1)
        inertia = pin.Inertia(
            link.m, np.array([link.r, 0.0, 0.0]), np.diag([link.Ixx, link.Iyy, link.Izz])
        )
        model.appendBodyToJoint(joint, inertia, identity)
        model.addBodyFrame(name, joint, identity, joint_frame)
        parent, offset = joint, link.L
    tip = pin.SE3(np.eye(3), np.array([offset, 0.0, 0.0]))
    frame = model.addFrame(
        pin.Frame("tip_joint", parent, len(model.frames) - 1, tip, pin.FrameType.FIXED_JOINT)
    )
    model.addFrame(pin.Frame(TIP_LINK, parent, frame, tip, pin.FrameType.BODY))
    return model


def robot_from_arm(
    arm: Arm | DHArm, *, gravity: Any = None, source: str | None = None, floating: bool = False
) -> Robot:
    """Build a :class:`Robot` from planar or DH parameters (gravity: the arm's unless given).

    ``floating`` mounts the arm on a massless free-flyer root joint.
    """
    if isinstance(arm, DHArm):
        model, params = model_from_dh(arm), {"dh": arm}
    else:
        model, params = model_from_arm(arm), {"arm": arm}
    if floating:
        model = with_free_flyer(model)
    g = parse_gravity(arm.gravity if gravity is None else gravity, source=source or arm.source)
    model.gravity.linear = np.array(g, dtype=float)
    return Robot(
        name=arm.name,
        model=model,
        source=source or arm.source,
        urdf_text=None,
        joint_names=tuple(model.names[1:]),
        base="floating" if floating else "fixed",
        **params,
    )
