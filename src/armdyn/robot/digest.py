"""A robot model's digest: a SHA-256 of every number its dynamics are made from.

Joint types, parents, axes and placements, every body's mass, centre of mass and inertia,
the armature and the gravity: two robots with the same digest have the same M, B, C, G.
The kernel cache and the in-process memo of derivations are keyed by it.
"""

from __future__ import annotations

import hashlib

import numpy as np


def model_digest(robot: object, *extra: str, inertias: bool = True) -> str:
    """Return the hex SHA-256 of ``robot``'s model numbers and gravity, and ``extra``.

    ``inertias=False`` leaves out the bodies' inertias and the armature: the digest of the
    kinematics and gravity alone (what the regressor depends on).
    """
    model = robot.model
    h = hashlib.sha256("\0".join(("armdyn model", *extra)).encode("utf-8", "replace"))
    for k in range(1, model.njoints):
        joint = model.joints[k]
        h.update(f"\n{joint.shortname()} {model.parents[k]}".encode())
        inner = joint.extract()
        if hasattr(inner, "axis"):
            h.update(np.asarray(inner.axis, dtype=float).tobytes())
        h.update(model.jointPlacements[k].homogeneous.tobytes())
        if inertias:
            inertia = model.inertias[k]
            h.update(np.array([inertia.mass, *inertia.lever, *inertia.inertia.ravel()]).tobytes())
    if inertias:
        h.update(np.asarray(model.armature, dtype=float).tobytes())
    h.update(np.asarray(robot.gravity, dtype=float).tobytes())
    return h.hexdigest()
