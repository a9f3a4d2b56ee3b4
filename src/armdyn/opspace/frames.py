"""The task frame of the operational space: a frame of the model, by name or by default.

The default is the tip (DESIGN.md, Operational space): for parameter files the frame
``tip`` at the end of the last link, (L_n, 0, 0) in frame n, which the generated model
holds; otherwise, among the body frames fixed to the body of the last revolute joint
(directly or through fixed joints), the first whose name contains one of
:data:`TIP_WORDS` (in that order of preference), else the last of them in the model.
"""

from __future__ import annotations

import pinocchio as pin

from armdyn.errors import ArmdynError, near_names
from armdyn.robot.model import Robot
from armdyn.robot.params import TIP_LINK

TIP_WORDS = ("tcp", "tool0", "end_effector", "ee_link", "hand")  # in order of preference

__all__ = ["TIP_WORDS", "FrameNotFoundError", "default_frame", "frame_id"]


class FrameNotFoundError(ArmdynError):
    """A task frame that names no frame or link of the robot."""


def _last_revolute(model: pin.Model) -> int:
    """Return the index of the last revolute joint (the last movable one if none is)."""
    revolute = [
        j for j in range(1, model.njoints) if model.joints[j].shortname().startswith("JointModelR")
    ]
    return revolute[-1] if revolute else model.njoints - 1


def default_frame(robot: Robot) -> str:
    """Return the name of the default task frame of ``robot`` (module docstring)."""
    model = robot.model
    if (robot.arm is not None or robot.dh is not None) and model.existFrame(TIP_LINK):
        return TIP_LINK
    joint = _last_revolute(model)
    bodies = [
        f.name for f in model.frames if f.type == pin.FrameType.BODY and f.parentJoint == joint
    ]
    for word in TIP_WORDS:
        for name in bodies:
            if word in name.lower():
                return name
    if bodies:
        return bodies[-1]
    return model.frames[len(model.frames) - 1].name


def frame_id(robot: Robot, frame: str | None) -> tuple[str, int]:
    """Return (name, Pinocchio frame index) of ``frame`` (None: the default tip).

    Raises:
        FrameNotFoundError: ``frame`` is not a frame or link name of the model; the
            message suggests near names and lists the body frames.
    """
    name = default_frame(robot) if frame is None else frame
    model = robot.model
    if not isinstance(name, str) or not model.existFrame(name):
        names = [f.name for f in model.frames]
        bodies = [f.name for f in model.frames if f.type == pin.FrameType.BODY]
        raise FrameNotFoundError(
            f"{robot.source}: no frame or link '{name}'{near_names(str(name), names)}; "
            f"links: {', '.join(bodies)}",
            value=name,
            allowed=names,
        )
    return name, model.getFrameId(name)
