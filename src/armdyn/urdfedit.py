"""Edits of URDF text as data: joints made fixed at a value (for ``--lock``).

The text is parsed with :func:`armdyn.urdfcheck.parse_urdf` (no entities, no network) and
changed element by element with lxml; nothing of it is evaluated.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
import pinocchio as pin
from lxml import etree

from armdyn.errors import ModelError
from armdyn.urdfcheck import parse_urdf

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
            raise ModelError(f"{where}: joint '{name}' is not a moving joint of the URDF",
                             value=name, allowed=sorted(joints))
        origin = joint.find("origin")
        axis_el = joint.find("axis")
        axis = _numbers(axis_el, "xyz") if axis_el is not None else np.array([1.0, 0, 0])
        axis = axis / np.linalg.norm(axis)
        placement = pin.SE3(pin.rpy.rpyToMatrix(_numbers(origin, "rpy")),
                            _numbers(origin, "xyz"))
        if joint.get("type") == "prismatic":
            motion = pin.SE3(np.eye(3), axis * value)
        else:
            motion = pin.SE3(pin.exp3(axis * value), np.zeros(3))
        placement = placement * motion
        if origin is None:
            origin = etree.SubElement(joint, "origin")
        origin.set("xyz", " ".join(repr(float(x)) for x in placement.translation))
        origin.set("rpy", " ".join(repr(float(x)) for x in
                                   pin.rpy.matrixToRpy(placement.rotation)))
        joint.set("type", "fixed")
        for child in ("axis", "limit", "dynamics", "mimic", "safety_controller",
                      "calibration"):
            for element in joint.findall(child):
                joint.remove(element)
    return etree.tostring(tree, encoding="unicode")
