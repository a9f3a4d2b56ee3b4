"""A joint's kind and axis, for the code that handles one-axis joints itself.

armdyn's closed form, its regressor graph and its batched task kinematics take revolute and
prismatic joints of one axis: Pinocchio's ``RX``, ``RY``, ``RZ``, ``PX``, ``PY``, ``PZ``
(about a frame axis) and ``RevoluteUnaligned``, ``PrismaticUnaligned`` (about any unit
axis). :func:`joint_axis` says which, with the axis in the joint's frame; other joints
(continuous, spherical, free-flyer, planar) get None and stay on Pinocchio.
"""

from __future__ import annotations

from typing import Any

import numpy as np

ONE_AXIS = frozenset(
    {"RX", "RY", "RZ", "PX", "PY", "PZ", "RevoluteUnaligned", "PrismaticUnaligned"}
)
_FRAME_AXES = {"X": 0, "Y": 1, "Z": 2}

__all__ = ["ONE_AXIS", "joint_axis", "kind"]


def kind(joint: Any) -> str:
    """Return Pinocchio's name of the joint's model without ``JointModel`` (``RZ``, …)."""
    return joint.shortname().removeprefix("JointModel")


def joint_axis(joint: Any) -> tuple[bool, np.ndarray, int | None] | None:
    """Return (revolute?, unit axis in the joint frame, 0/1/2 or None) of a one-axis joint.

    The index is that of the frame axis (X, Y, Z) for the aligned joints and None for the
    unaligned ones; None in place of the tuple for every other joint.
    """
    name = kind(joint)
    if name not in ONE_AXIS:
        return None
    revolute = name[0] == "R"
    if name[1:] in _FRAME_AXES:
        index = _FRAME_AXES[name[1:]]
        return revolute, np.eye(3)[index], index
    concrete = joint.extract() if hasattr(joint, "extract") else joint  # a model's joints[k]
    axis = np.asarray(concrete.axis, dtype=float)
    return revolute, axis / np.linalg.norm(axis), None
