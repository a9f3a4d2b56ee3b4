"""The configurations of a cross-check: special ones first, then reproducible random ones.

Special ones: zero, all joints at ±π/2, each joint alone at ±π/2, clipped to the joint
limits; random ones inside finite joint limits, else [−π, π]. A floating base sits at the
origin, unrotated, in the special ones and at a random position with a random unit
quaternion in the random ones. Velocities and accelerations (for the identities) are
uniform in [−2, 2].
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from armdyn.dynamics.simulate import joint_ranges
from armdyn.limits import DEFAULT_SAMPLES
from armdyn.robot.model import Robot


@dataclass(frozen=True, eq=False)
class Samples:
    """The configurations of a check: ``special`` fixed ones first, then ``random`` ones.

    Attributes:
        q: Configurations (N, nq) [rad or m] (a floating base: position, quaternion, joints).
        qd: Velocities (N, n) [rad/s], for the identities.
        qdd: Accelerations (N, n) [rad/s²], for the identities.
    """

    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    special: int
    random: int
    seed: int


def sample_configurations(robot: Robot, count: int = DEFAULT_SAMPLES, seed: int = 0) -> Samples:
    """Return the special configurations and ``count`` random ones (reproducible from seed).

    Special ones: zero, all joints at ±π/2, each joint alone at ±π/2, each clipped to the
    joint limits (so a joint whose range excludes 0 sits at its nearest limit). A floating
    base sits at the origin, unrotated, in the special ones and at a random position in
    [−1, 1]³ m with a random unit quaternion in the random ones.
    """
    if robot.base == "floating":
        return _floating_samples(robot, count, seed)
    n = robot.n
    half = np.full(n, math.pi / 2)
    special = [np.zeros(n), half, -half]
    for j in range(n):
        for sign in (1.0, -1.0):
            q = np.zeros(n)
            q[j] = sign * math.pi / 2
            special.append(q)
    rng = np.random.default_rng(seed)
    lo, hi = joint_ranges(robot)
    rand = lo + (hi - lo) * rng.random((count, n))
    q = np.vstack([np.clip(np.array(special), lo, hi), rand])
    qd = rng.uniform(-2.0, 2.0, q.shape)
    qdd = rng.uniform(-2.0, 2.0, q.shape)
    return Samples(q=q, qd=qd, qdd=qdd, special=len(special), random=count, seed=seed)


def _floating_samples(robot: Robot, count: int, seed: int) -> Samples:
    """Return the samples of a floating robot (see :func:`sample_configurations`)."""
    nq, nv = robot.model.nq, robot.n
    joints = nq - 7
    with np.errstate(over="ignore", invalid="ignore"):  # the base's limits are ±DBL_MAX
        lo, hi = joint_ranges(robot)
    lo, hi = lo[7:], hi[7:]
    special = [np.zeros(joints), np.full(joints, math.pi / 2), np.full(joints, -math.pi / 2)]
    for j in range(joints):
        for sign in (1.0, -1.0):
            q = np.zeros(joints)
            q[j] = sign * math.pi / 2
            special.append(q)
    rng = np.random.default_rng(seed)
    rand = lo + (hi - lo) * rng.random((count, joints))
    body = np.vstack([np.clip(np.array(special).reshape(-1, joints), lo, hi), rand])
    base = np.zeros((len(body), 7))
    base[:, 6] = 1.0
    base[len(special) :, :3] = rng.uniform(-1.0, 1.0, (count, 3))
    quat = rng.normal(size=(count, 4))
    base[len(special) :, 3:] = quat / np.linalg.norm(quat, axis=1, keepdims=True)
    q = np.hstack([base, body])
    qd = rng.uniform(-2.0, 2.0, (len(q), nv))
    qdd = rng.uniform(-2.0, 2.0, (len(q), nv))
    return Samples(q=q, qd=qd, qdd=qdd, special=len(special), random=count, seed=seed)
