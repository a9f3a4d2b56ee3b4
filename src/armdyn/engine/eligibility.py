"""Which robots get generated closed-form code: a rule on their structure alone.

Decided before anything is derived, from the joint count and types: an arm from planar
parameters with 1 … :data:`MAX_LINKS` links, or a URDF, erd: or DH robot whose joints are
all revolute or prismatic (one axis each), at most :data:`MAX_TREE_REVOLUTE` revolute and
:data:`MAX_TREE_JOINTS` in all (erd:ur5, ur10, panda with its fingers, kinova, xarm7, z1,
talos_arm; not baxter's 19 joints). Larger robots would take minutes to derive and their
code would not beat Pinocchio. Others stay on Pinocchio, and :func:`why_not` says why.
"""

from __future__ import annotations

from typing import Any

MAX_LINKS = 6  # arms with more links stay on Pinocchio
MAX_TREE_REVOLUTE = 7  # URDF robots with more revolute joints stay on Pinocchio
MAX_TREE_JOINTS = 9  # … and with more joints in all
TREE_BUILD_N = 100_000  # batch size from which a URDF robot gets its closed form built
_ONE_AXIS = {"RX", "RY", "RZ", "PX", "PY", "PZ", "RevoluteUnaligned", "PrismaticUnaligned"}


def eligible(robot: Any) -> bool:
    """Return whether ``robot`` may get generated code, from its structure alone.

    An arm from parameters with 1 … MAX_LINKS links, or a URDF robot whose joints are all
    revolute or prismatic (one degree of freedom each), at most MAX_TREE_REVOLUTE of them
    revolute and MAX_TREE_JOINTS in all (UR5, UR10, Panda with its fingers, Kinova,
    7-joint arms such as xArm7 and Z1). Decided before anything is derived; see
    :func:`why_not` for the reason of a refusal.
    """
    return why_not(robot) is None


def why_not(robot: Any) -> str | None:
    """Return why ``robot`` stays on Pinocchio (one sentence), or None when it is eligible."""
    if robot.arm is not None:
        if 1 <= robot.n <= MAX_LINKS:
            return None
        return f"{robot.n} links; closed forms are generated for at most {MAX_LINKS}"
    names = list(robot.model.names)[1:]
    kinds = [joint.shortname().removeprefix("JointModel") for joint in robot.model.joints[1:]]
    for name, kind in zip(names, kinds):
        if kind not in _ONE_AXIS:
            return (
                f"joint '{name}' is {kind}; closed forms are generated for revolute and "
                "prismatic joints only"
            )
    revolute = sum(kind[0] == "R" for kind in kinds)
    if len(kinds) > MAX_TREE_JOINTS or revolute > MAX_TREE_REVOLUTE:
        return (
            f"{len(kinds)} joints, {revolute} revolute; closed forms are generated for "
            f"at most {MAX_TREE_JOINTS} joints, {MAX_TREE_REVOLUTE} of them revolute"
        )
    return None
