"""Locking joints (``--lock NAME[=VALUE]``): a robot with some joints fixed at a value.

Pinocchio's ``buildReducedModel`` gives the model; the URDF text gets the same joints made
fixed (parsed with :func:`armdyn.robot.urdfcheck.parse_urdf`: no entities, no network; changed
element by element with lxml, nothing evaluated), so derivations, caches and the scene
agree with the model.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

import numpy as np
import pinocchio as pin
from lxml import etree

from armdyn.errors import ModelError, near_names
from armdyn.robot.urdfcheck import parse_urdf

_MOVING = ("revolute", "continuous", "prismatic")


def _numbers(element: etree._Element | None, attribute: str) -> np.ndarray:
    text = element.get(attribute) if element is not None else None
    return np.array([float(x) for x in text.split()]) if text else np.zeros(3)


def fix_joints(urdf: str, values: Mapping[str, float], where: str) -> str:
    """Return the URDF with the named joints made fixed at ``values`` [rad or m].

    Each joint's origin becomes origin · motion(value): a rotation about its axis for
    revolute and continuous joints, a translation along it for prismatic ones.

    Raises:
        ModelError: A named joint is missing or does not move.
    """
    tree = parse_urdf(urdf, where)
    joints = {j.get("name"): j for j in tree.getroot().findall("joint")}
    for name, value in values.items():
        joint = joints.get(name)
        if joint is None or joint.get("type") not in _MOVING:
            raise ModelError(
                f"{where}: joint '{name}' is not a moving joint of the URDF",
                value=name,
                allowed=sorted(joints),
            )
        origin = joint.find("origin")
        axis_el = joint.find("axis")
        axis = _numbers(axis_el, "xyz") if axis_el is not None else np.array([1.0, 0, 0])
        axis = axis / np.linalg.norm(axis)
        placement = pin.SE3(pin.rpy.rpyToMatrix(_numbers(origin, "rpy")), _numbers(origin, "xyz"))
        if joint.get("type") == "prismatic":
            motion = pin.SE3(np.eye(3), axis * value)
        else:
            motion = pin.SE3(pin.exp3(axis * value), np.zeros(3))
        placement = placement * motion
        if origin is None:
            origin = etree.SubElement(joint, "origin")
        origin.set("xyz", " ".join(repr(float(x)) for x in placement.translation))
        origin.set("rpy", " ".join(repr(float(x)) for x in pin.rpy.matrixToRpy(placement.rotation)))
        joint.set("type", "fixed")
        for child in ("axis", "limit", "dynamics", "mimic", "safety_controller", "calibration"):
            for element in joint.findall(child):
                joint.remove(element)
    return etree.tostring(tree, encoding="unicode")


def lock_joints(robot: Any, lock: Mapping[str, float | None]) -> Any:
    """Return the robot with the named joints fixed (Pinocchio's ``buildReducedModel``).

    Such as the Panda's fingers. The remaining joints keep their order in q; the URDF text
    has the locked joints made fixed at their values (so derivations, caches and the
    scene agree with the model). An arm from parameters becomes a URDF robot.

    Args:
        robot: The :class:`~armdyn.robot.model.Robot` (this module sits below
            armdyn.robot.model, which calls it from ``load``).
        lock: {joint name: value [rad or m]}; a value of None is 0 moved inside the joint's
            limits.

    Raises:
        ModelError: An unknown joint name, or every joint locked.
    """
    model = robot.model
    names = list(model.names[1:])
    q_ref = pin.neutral(model)
    values: dict[str, float] = {}
    for name, value in lock.items():
        if name not in names:
            raise ModelError(
                f"{robot.source}: --lock {name}: no such joint"
                f"{near_names(name, names)}; joints: {', '.join(names)}",
                value=name,
                allowed=names,
            )
        joint = model.joints[model.getJointId(name)]
        if joint.nq != 1:
            raise ModelError(
                f"{robot.source}: --lock {name}: the floating base's root joint cannot be "
                "locked; --base fixed welds the base to the world",
                value=name,
                allowed=[j for j in names if model.joints[model.getJointId(j)].nq == 1],
            )
        idx = joint.idx_q
        if value is None:
            value = min(max(0.0, model.lowerPositionLimit[idx]), model.upperPositionLimit[idx])
        q_ref[idx] = values[name] = float(value)
    if len(values) == len(names) - (robot.base == "floating"):
        raise ModelError(
            f"{robot.source}: --lock fixes every joint ({', '.join(names)}); "
            "at least one must stay free",
            value=list(values),
            allowed=names,
        )
    reduced = pin.buildReducedModel(model, [model.getJointId(j) for j in values], q_ref)
    reduced.gravity = model.gravity
    fixed = ", ".join(f"{name} = {value:g}" for name, value in values.items())
    return dataclasses.replace(
        robot,
        model=reduced,
        source=f"{robot.source}; locked {fixed}",
        urdf_text=fix_joints(robot.urdf, values, robot.source),
        arm=None,
        dh=None,
        joint_names=tuple(reduced.names[1:]),
    )
