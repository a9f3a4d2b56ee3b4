"""The Pinocchio model of a DH arm, built directly, frame for frame as from its URDF.

The same model as ``pin.buildModelFromXML(urdf_string(arm))`` (names, frames, placements,
inertias, limits; tested) plus each joint's armature Jm·gear² (``model.armature``, which a
URDF cannot carry), without importing the URDF writer, so ``armdyn explicit`` starts fast.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from armdyn.robot.dh import DHArm
from armdyn.robot.params import BASE_LINK, TIP_LINK


def _se3(t: np.ndarray) -> pin.SE3:
    return pin.SE3(np.array(t[:3, :3]), np.array(t[:3, 3]))


def model_from_dh(arm: DHArm) -> pin.Model:
    """Build the Pinocchio model of a DH arm (armature included)."""
    model = pin.Model()
    model.name = arm.name
    identity = pin.SE3.Identity()
    model.addFrame(pin.Frame(BASE_LINK, 0, 0, identity, pin.FrameType.BODY))
    parent = 0
    armature = []
    for i, (link, name) in enumerate(zip(arm.links, arm.link_names())):
        lim = link.limits
        kind = pin.JointModelPZ() if link.prismatic else pin.JointModelRZ()
        joint = model.addJoint(
            parent,
            kind,
            _se3(arm.joint_origin(i)),
            f"joint{i + 1}",
            np.array([lim.effort]),
            np.array([lim.velocity]),
            np.array([lim.lower]),
            np.array([lim.upper]),
        )
        joint_frame = model.addJointFrame(joint, len(model.frames) - 1)
        com, inertia = arm.body_inertia(i)
        model.appendBodyToJoint(joint, pin.Inertia(link.m, com, inertia), identity)
        model.addBodyFrame(name, joint, identity, joint_frame)
        armature.append(link.armature)
        parent = joint
    tip = _se3(arm.frame_offset(arm.n - 1))
    frame = model.addFrame(
        pin.Frame("tip_joint", parent, len(model.frames) - 1, tip, pin.FrameType.FIXED_JOINT)
    )
    model.addFrame(pin.Frame(TIP_LINK, parent, frame, tip, pin.FrameType.BODY))
    model.armature = np.array(armature)
    return model
