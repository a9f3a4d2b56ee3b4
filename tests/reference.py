"""Independent references for the dynamics tests: a DH arm's frames, energy and terms by its
own numpy kinematics, and M, B, C, G of finite differences of Pinocchio's CRBA.

None of these call armdyn's engines; the tests compare armdyn's results with them.
"""

from __future__ import annotations

import numpy as np


def _rx(a: float):
    c, s = np.cos(a), np.sin(a)
    return np.array([[1, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1.0]])


def _rz(a: float):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])


def _tr(x: float, z: float):
    t = np.eye(4)
    t[0, 3], t[2, 3] = x, z
    return t


def dh_frames(arm, q):
    """Return frames 1…n of a DH arm at q (4 × 4, base frame), straight from the table."""
    frames = []
    t = np.eye(4)
    for link, qi in zip(arm.links, q):
        theta = link.theta + (0.0 if link.joint == "prismatic" else qi)
        d = link.d + (qi if link.joint == "prismatic" else 0.0)
        if arm.convention == "dh":
            t = t @ _rz(theta) @ _tr(0.0, d) @ _tr(link.a, 0.0) @ _rx(link.alpha)
        else:
            t = t @ _rx(link.alpha) @ _tr(link.a, 0.0) @ _rz(theta) @ _tr(0.0, d)
        frames.append(t)
    return frames


def dh_potential(arm, q, gravity):
    """Return the potential energy −Σ m gᵀ p_c of a DH arm at q [J]."""
    total = 0.0
    for f, link in zip(dh_frames(arm, q), arm.links):
        total -= link.m * float(np.dot(gravity, f[:3, :3] @ np.array(link.com) + f[:3, 3]))
    return total


def _cross(a, b):
    """Return the cross product of two 3-vectors (numpy's np.cross is slow on one pair)."""
    return np.array(
        [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
    )


def dh_reference(arm, q, gravity):
    """Return (M, B, C, G) of a DH arm by its own numpy kinematics, independent of Pinocchio.

    The frames come straight from the table's fields; M = Σ m Jvᵀ Jv + Jωᵀ R I Rᵀ Jω plus the
    armature on the diagonal, G = −Σ m Jvᵀ g, and the velocity terms h(q, q̇) =
    Σ m Jvᵀ J̇v q̇ + Jωᵀ (I α + ω × I ω) evaluated at q̇ = e_j and e_j + e_k give
    C[:, j] = h(e_j) and B[:, (j,k)] = h(e_j + e_k) − h(e_j) − h(e_k).
    """
    n = arm.n
    q = np.asarray(q, dtype=float)
    frames = dh_frames(arm, q)  # joint i's axis: z of frame i − 1 (dh) or of frame i (mdh)
    joints = frames if arm.convention == "mdh" else [np.eye(4), *frames[:-1]]
    axes, points = [f[:3, 2] for f in joints], [f[:3, 3] for f in joints]
    revolute = [link.joint == "revolute" for link in arm.links]
    coms = [f[:3, :3] @ np.array(link.com) + f[:3, 3] for f, link in zip(frames, arm.links)]
    inertias = [f[:3, :3] @ link.inertia @ f[:3, :3].T for f, link in zip(frames, arm.links)]

    def jv(point, upto):
        cols = np.zeros((3, n))
        for j in range(upto + 1):
            cols[:, j] = _cross(axes[j], point - points[j]) if revolute[j] else axes[j]
        return cols

    def jw(upto):
        cols = np.zeros((3, n))
        for j in range(upto + 1):
            if revolute[j]:
                cols[:, j] = axes[j]
        return cols

    jvs = [jv(c, k) for k, c in enumerate(coms)]
    jws = [jw(k) for k in range(n)]
    M = np.diag([link.Jm * link.gear**2 for link in arm.links])
    G = np.zeros(n)
    for link, jvk, jwk, ik in zip(arm.links, jvs, jws, inertias):
        M = M + link.m * jvk.T @ jvk + jwk.T @ ik @ jwk
        G -= link.m * jvk.T @ np.asarray(gravity, dtype=float)

    pjvs = [jv(points[j], j - 1) if j > 0 else np.zeros((3, n)) for j in range(n)]

    def h(qd):
        # per joint j: the rate of its axis (it turns with the links before it) and of
        # its origin; then each link's acceleration and angular acceleration at q̈ = 0
        udots = [_cross(jws[j - 1] @ qd, axes[j]) if j > 0 else np.zeros(3) for j in range(n)]
        pdots = [pjv @ qd for pjv in pjvs]
        out = np.zeros(n)
        for k, (link, c) in enumerate(zip(arm.links, coms)):
            omega = jws[k] @ qd
            cdot = jvs[k] @ qd
            acc = np.zeros(3)
            alpha = np.zeros(3)
            for j in range(k + 1):
                udot = udots[j]
                if revolute[j]:
                    arm_rate = _cross(udot, c - points[j]) + _cross(axes[j], cdot - pdots[j])
                    acc += arm_rate * qd[j]
                    alpha += udot * qd[j]
                else:
                    acc += udot * qd[j]
            out += link.m * jvs[k].T @ acc
            out += jws[k].T @ (inertias[k] @ alpha + _cross(omega, inertias[k] @ omega))
        return out

    eye = np.eye(n)
    C = np.column_stack([h(eye[j]) for j in range(n)])
    pairs = [(j, k) for j in range(n) for k in range(j + 1, n)]
    B = np.zeros((n, len(pairs)))
    for p, (j, k) in enumerate(pairs):
        B[:, p] = h(eye[j] + eye[k]) - C[:, j] - C[:, k]
    return M, B, C, G


def finite_difference_terms(robot, q, step=1e-6):
    """Return M (CRBA), B, C (Christoffel symbols of central differences of M) and G (RNEA).

    Independent of armdyn's engines: only ``pin.crba`` and ``pin.rnea`` at zero velocity.
    """
    import pinocchio as pin

    model, data, n = robot.model, robot.model.createData(), robot.n

    def mass(x):
        m = pin.crba(model, data, x)
        return np.triu(m) + np.triu(m, 1).T

    dM = np.empty((n, n, n))
    for k in range(n):
        e = np.zeros(n)
        e[k] = step
        dM[:, :, k] = (mass(q + e) - mass(q - e)) / (2 * step)
    b = 0.5 * (dM + dM.transpose(0, 2, 1) - dM.transpose(2, 1, 0))
    pairs = [(j, k) for j in range(n) for k in range(j + 1, n)]
    B = np.array([[2 * b[i, j, k] for j, k in pairs] for i in range(n)]).reshape(n, len(pairs))
    C = np.array([[b[i, j, j] for j in range(n)] for i in range(n)])
    return mass(q), B, C, pin.rnea(model, data, q, np.zeros(n), np.zeros(n))
