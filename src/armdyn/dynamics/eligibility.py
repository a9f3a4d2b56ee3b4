"""Which robots get generated closed-form code: a rule on their structure alone.

Decided before anything is derived, from the joint count and types: an arm from planar
parameters with 1 … :data:`MAX_LINKS` links, or a URDF, erd: or DH robot whose joints are
all revolute or prismatic (one axis each), at most :data:`MAX_TREE_REVOLUTE` revolute and
:data:`MAX_TREE_JOINTS` in all (erd:ur5, ur10, panda with its fingers, kinova, xarm7, z1,
talos_arm; not baxter's 19 joints). Larger robots would take minutes to derive and their
code would not beat Pinocchio. Others stay on Pinocchio, and :func:`why_not` says why.

"auto" asks one thing more of a robot (:func:`why_slow`): at most
:data:`MAX_TILTED_FRAMES` joint frames turned off the coordinate axes. Each such frame
multiplies the terms of the closed form: erd:xarm7's six frames (rpy 1.5708, not π/2)
give 129,000 terms and a graph of 151,000 operations (the Panda: 9,200), which takes
minutes to compile. :func:`armdyn.build_closed_form` still builds it on request.

The closed form and the symbolic commands are for fixed bases: :func:`require_fixed_base`
refuses a floating robot where those paths start.
"""

from __future__ import annotations

from typing import Any

from armdyn.errors import ModelError
from armdyn.robot.joints import ONE_AXIS, kind

MAX_LINKS = 6  # arms with more links stay on Pinocchio
MAX_TREE_REVOLUTE = 7  # URDF robots with more revolute joints stay on Pinocchio
MAX_TREE_JOINTS = 9  # … and with more joints in all
MAX_TILTED_FRAMES = 2  # URDF joint frames off the axes that "auto" still builds code for
AXIS_TOL = 1e-9  # a frame is on the axes when its rotation's entries are this close to 0, ±1


def eligible(robot: Any) -> bool:
    """Return whether ``robot`` may get generated code, from its structure alone.

    An arm from parameters with 1 … MAX_LINKS links, or a URDF robot whose joints are all
    revolute or prismatic (one degree of freedom each), at most MAX_TREE_REVOLUTE of them
    revolute and MAX_TREE_JOINTS in all (UR5, UR10, Panda with its fingers, Kinova,
    7-joint arms such as xArm7 and Z1). Decided before anything is derived; see
    :func:`why_not` for the reason of a refusal.
    """
    return why_not(robot) is None


def floating_reason(robot: Any) -> str | None:
    """Return why a floating robot has no closed form (one sentence), or None (fixed base)."""
    if getattr(robot, "base", "fixed") != "floating":
        return None
    return (
        "it has a floating base (a free-flyer root joint); the closed form, the commands "
        "built on it (derive, check --solution, export), identify and excite are "
        "for fixed bases: --base fixed (base='fixed') welds it to the world"
    )


def require_fixed_base(robot: Any) -> None:
    """Refuse a floating robot where the closed form or a symbolic derivation starts.

    Raises:
        ModelError: The robot has a floating base; the message suggests ``--base fixed``.
    """
    reason = floating_reason(robot)
    if reason is not None:
        raise ModelError(f"{robot.source}: {reason}", value="floating", allowed="fixed")


def why_not(robot: Any) -> str | None:
    """Return why ``robot`` stays on Pinocchio (one sentence), or None when it is eligible."""
    floating = floating_reason(robot)
    if floating is not None:
        return floating
    if robot.arm is not None:
        if 1 <= robot.n <= MAX_LINKS:
            return None
        return f"{robot.n} links; closed forms are generated for at most {MAX_LINKS}"
    names = list(robot.model.names)[1:]
    kinds = [kind(joint) for joint in robot.model.joints[1:]]
    for name, joint_kind in zip(names, kinds):
        if joint_kind not in ONE_AXIS:
            return (
                f"joint '{name}' is {joint_kind}; closed forms are generated for revolute and "
                "prismatic joints only"
            )
    revolute = sum(k[0] == "R" for k in kinds)
    if len(kinds) > MAX_TREE_JOINTS or revolute > MAX_TREE_REVOLUTE:
        return (
            f"{len(kinds)} joints, {revolute} revolute; closed forms are generated for "
            f"at most {MAX_TREE_JOINTS} joints, {MAX_TREE_REVOLUTE} of them revolute"
        )
    return None


def tilted_frames(robot: Any) -> list[str]:
    """Return the joints of a robot whose frames are turned off the coordinate axes.

    A joint's placement rotation is off the axes when an entry is farther than
    :data:`AXIS_TOL` from 0, 1 and −1 (a DH table's α that is no multiple of π/2; never a
    planar arm's). Every robot's closed form is expanded from its model's numbers.
    """
    names = list(robot.model.names)[1:]
    tilted = []
    for name, placement in zip(names, robot.model.jointPlacements[1:]):
        entries = abs(placement.rotation)
        if ((entries > AXIS_TOL) & (abs(entries - 1.0) > AXIS_TOL)).any():
            tilted.append(name)
    return tilted


def why_slow(robot: Any) -> str | None:
    """Return why "auto" keeps an eligible ``robot`` on Pinocchio (one sentence), or None."""
    tilted = tilted_frames(robot)
    if len(tilted) <= MAX_TILTED_FRAMES:
        return None
    return (
        f"{len(tilted)} joint frames are turned off the coordinate axes ('{tilted[0]}', …), "
        f"more than {MAX_TILTED_FRAMES}: its closed form would take minutes to build "
        "(armdyn.build_closed_form builds it on request)"
    )
