"""The operational-space form of a batch, vectorised over the configurations.

M, B, C, G come from :func:`armdyn.dynamics.engines.explicit_form` (engine "auto": the
compiled closed form for eligible robots), c = B[q̇q̇] + C[q̇²]. The frame's Jacobian J
and J̇q̇ (its classical acceleration at q̈ = 0, LOCAL_WORLD_ALIGNED) are computed with
numpy from the model's joint placements and axes, one joint at a time over the whole
batch (:func:`chain_kinematics`): for the joints k supporting the frame, with world axis
zₖ, origin oₖ, origin velocity vₖ and ωₖ the angular velocity of the body before joint k,
at the frame origin p moving with velocity ṗ::

    revolute:  J_k = (zₖ × (p − oₖ), zₖ)
               J̇_k q̇ₖ = ((ωₖ × zₖ) × (p − oₖ) + zₖ × (ṗ − vₖ), ωₖ × zₖ) q̇ₖ
    prismatic: J_k = (zₖ, 0)        J̇_k q̇ₖ = (ωₖ × zₖ, 0) q̇ₖ

Models with other joints (free flyers, spherical, unbounded, mimic) use Pinocchio per
configuration for J and J̇q̇. Λ, J̄, N, μ, p follow with batched numpy solves.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from armdyn.dynamics.engines import explicit_form
from armdyn.dynamics.form import velocity_torques
from armdyn.robot.joints import joint_axis
from armdyn.robot.model import Robot

WORLD = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
CHUNK = 4096  # rows of a batch computed together

__all__ = ["batch_values", "chain_kinematics", "joint_kind"]


def joint_kind(joint: pin.JointModel) -> tuple[str, np.ndarray, int | None] | None:
    """Return ("R" or "P", unit axis, axis index or None) of a 1-dof joint, else None.

    The axis is in the joint's frame; its index is 0, 1, 2 for the X, Y, Z joints and
    None for unaligned ones.
    """
    found = joint_axis(joint)
    if found is None:
        return None
    return ("R" if found[0] else "P"), found[1], found[2]


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Return a × b of vectors stored component-major, shape (3, count)."""
    return np.stack(
        (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])
    )


def _skew(a: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


def _times(R: np.ndarray, C: np.ndarray) -> np.ndarray:
    """Return R C for rotations R of shape (3, 3, count) and a constant 3 × 3 C."""
    return np.matmul(C.T, R)


def _apply(R: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Return R x, shape (3, count), for R of shape (3, 3, count) and a constant x (3,)."""
    return R[:, 0] * x[0] + R[:, 1] * x[1] + R[:, 2] * x[2]


def _turn(Rp: np.ndarray, kind: tuple, q: np.ndarray) -> np.ndarray:
    """Return Rp R(axis, q): Rp (3, 3, count) turned by the joint angles q (count,)."""
    _, axis, index = kind
    s, c = np.sin(q), np.cos(q)
    if index is not None:
        b, d = (index + 1) % 3, (index + 2) % 3
        R = np.empty_like(Rp)
        R[:, index] = Rp[:, index]
        R[:, b] = c * Rp[:, b] + s * Rp[:, d]
        R[:, d] = c * Rp[:, d] - s * Rp[:, b]
        return R
    K = _skew(axis)
    return Rp + s * _times(Rp, K) + (1.0 - c) * _times(Rp, K @ K)


def chain_kinematics(
    model: pin.Model, fid: int, Q: np.ndarray, QD: np.ndarray
) -> tuple[np.ndarray, np.ndarray] | None:
    """Return the frame's J (count, 6, nv) and J̇q̇ (count, 6), or None if not supported.

    Rows are (vx, vy, vz, ωx, ωy, ωz) in base axes at the frame origin (Pinocchio's
    LOCAL_WORLD_ALIGNED); None for a model with a joint other than 1-dof revolute or
    prismatic ones on the frame's support. Inside, vectors are stored component-major
    (3, count) and rotations (3, 3, count), so that every operation runs on whole rows.
    """
    frame = model.frames[fid]
    chain = list(model.supports[frame.parentJoint])[1:]
    kinds = [joint_kind(model.joints[j]) for j in chain]
    if any(k is None for k in kinds):
        return None
    count = Q.shape[0]
    Qt, QDt = np.ascontiguousarray(Q.T), np.ascontiguousarray(QD.T)
    zeros = np.zeros((3, count))
    R = {0: np.ascontiguousarray(np.broadcast_to(np.eye(3)[:, :, None], (3, 3, count)))}
    o, w, v = {0: zeros}, {0: zeros}, {0: zeros}  # origin, ω after joint j, origin velocity
    axes, before = {}, {}
    for j, kind in zip(chain, kinds):
        parent = model.parents[j]
        place = model.jointPlacements[j]
        iq, iv = model.joints[j].idx_q, model.joints[j].idx_v
        Rp = _times(R[parent], place.rotation)
        z = Rp[:, kind[2]] if kind[2] is not None else _apply(Rp, kind[1])
        o_j = o[parent] + _apply(R[parent], place.translation)
        qj, qdj = Qt[iq], QDt[iv]
        if kind[0] == "R":
            R[j] = _turn(Rp, kind, qj)
            w[j] = w[parent] + z * qdj
            v_j = v[parent] + _cross(w[parent], o_j - o[parent])
        else:
            R[j] = Rp
            o_j = o_j + z * qj
            w[j] = w[parent]
            v_j = v[parent] + _cross(w[parent], o_j - o[parent]) + z * qdj
        o[j], v[j], axes[j], before[j] = o_j, v_j, z, w[parent]
    last = frame.parentJoint
    p = o[last] + _apply(R[last], frame.placement.translation)
    pdot = v[last] + _cross(w[last], p - o[last])
    J = np.zeros((6, model.nv, count))
    a = np.zeros((6, count))
    for j, kind in zip(chain, kinds):
        iv = model.joints[j].idx_v
        z, qdj = axes[j], QDt[iv]
        zdot = _cross(before[j], z)
        if kind[0] == "R":
            r = p - o[j]
            J[:3, iv] = _cross(z, r)
            J[3:, iv] = z
            a[:3] += (_cross(zdot, r) + _cross(z, pdot - v[j])) * qdj
            a[3:] += zdot * qdj
        else:
            J[:3, iv] = z
            a[:3] += zdot * qdj
    return np.ascontiguousarray(J.transpose(2, 0, 1)), np.ascontiguousarray(a.T)


def _pinocchio_kinematics(
    model: pin.Model, fid: int, Q: np.ndarray, QD: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Return J and J̇q̇ of the frame from Pinocchio, one configuration at a time."""
    data = model.createData()
    zero = np.zeros(model.nv)
    J = np.empty((Q.shape[0], 6, model.nv))
    a = np.empty((Q.shape[0], 6))
    for k in range(Q.shape[0]):
        J[k] = pin.computeFrameJacobian(model, data, Q[k], fid, WORLD)
        pin.forwardKinematics(model, data, Q[k], QD[k], zero)
        a[k] = pin.getFrameClassicalAcceleration(model, data, fid, WORLD).vector
    return J, a


def _inverse(A: np.ndarray, singular_below: float) -> tuple[np.ndarray, np.ndarray]:
    """Return (A⁻¹, indices of the rows where σ_min/σ_max of A is below the bound).

    For symmetric A of size m, e = 1 / (‖A‖_F ‖A⁻¹‖_F) lies in [σ_min/(m σ_max),
    σ_min/σ_max], so rows with e at or above the bound are not singular; only the others
    are decided by their eigenvalues (σ = |λ| for a symmetric matrix).
    """
    try:
        inverse = np.linalg.inv(A)
        e = 1.0 / np.sqrt(np.einsum("kij,kij->k", A, A) * np.einsum("kij,kij->k", inverse, inverse))
        check = np.flatnonzero(~(e >= singular_below))
    except np.linalg.LinAlgError:
        inverse, check = None, np.arange(A.shape[0])
    if check.size:
        s = np.abs(np.linalg.eigvalsh(A[check]))
        top = s.max(axis=1)
        bad = check[~(s.min(axis=1) >= singular_below * top) | ~(top > 0)]
        if bad.size:
            return A, bad
    if inverse is None:  # exactly singular in floating point, yet not by its eigenvalues
        inverse = np.linalg.pinv(A, hermitian=True)
    return inverse, np.empty(0, dtype=np.intp)


def _chunk_values(
    robot: Robot,
    fid: int,
    rows: tuple[int, ...],
    Q: np.ndarray,
    QD: np.ndarray,
    damping: float,
    singular_below: float,
) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """Return :func:`batch_values` of one chunk of the batch."""
    model = robot.model
    n, m = model.nv, len(rows)
    form = explicit_form(robot, Q)
    M, G = form.M, form.G
    c = velocity_torques(form.B, form.C, QD)
    kin = chain_kinematics(model, fid, Q, QD)
    J6, a6 = kin if kin is not None else _pinocchio_kinematics(model, fid, Q, QD)
    J = J6 if m == 6 else np.ascontiguousarray(J6[:, list(rows)])
    Jdot_qd = a6 if m == 6 else np.ascontiguousarray(a6[:, list(rows)])
    Jt = J.transpose(0, 2, 1)
    Minv_Jt = np.linalg.solve(M, Jt)
    A = J @ Minv_Jt
    A = (A + A.transpose(0, 2, 1)) / 2
    if damping == 0.0:
        if m > n:
            return {}, np.arange(Q.shape[0])
        Lambda, bad = _inverse(A, singular_below)
        if bad.size:
            return {}, bad
    else:
        Lambda = np.linalg.inv(A + damping**2 * np.eye(m))
    Lambda = (Lambda + Lambda.transpose(0, 2, 1)) / 2
    Jbar = Minv_Jt @ Lambda
    JbarT = Jbar.transpose(0, 2, 1)
    values = {
        "J": J,
        "Jdot_qd": Jdot_qd,
        "Lambda": Lambda,
        "Jbar": Jbar,
        "N": np.eye(n) - Jbar @ J,
        "mu": np.einsum("kij,kj->ki", JbarT, c) - np.einsum("kij,kj->ki", Lambda, Jdot_qd),
        "p": np.einsum("kij,kj->ki", JbarT, G),
    }
    return values, np.empty(0, dtype=np.intp)


def batch_values(
    robot: Robot,
    fid: int,
    rows: tuple[int, ...],
    Q: np.ndarray,
    QD: np.ndarray,
    damping: float,
    singular_below: float,
) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """Return the batch's J, Jdot_qd, Lambda, Jbar, N, mu, p and the singular row indices.

    Without damping the rows where J M⁻¹ Jᵀ has σ_min/σ_max below ``singular_below`` (or
    more task rows than joints) are singular; the arrays are then not returned (an empty
    dict) and the indices of every singular row are. The batch is computed in chunks of
    :data:`CHUNK` rows (their arrays stay in the CPU's caches); the rows do not depend
    on the chunking.
    """
    count = Q.shape[0]
    out: dict[str, np.ndarray] = {}
    bad = []
    for start in range(0, count, CHUNK):
        stop = min(count, start + CHUNK)
        values, where = _chunk_values(
            robot, fid, rows, Q[start:stop], QD[start:stop], damping, singular_below
        )
        if where.size:
            bad.append(where + start)
        if bad:
            continue
        for key, value in values.items():
            if key not in out:
                out[key] = np.empty((count, *value.shape[1:]))
            out[key][start:stop] = value
    if bad:
        return {}, np.concatenate(bad)
    return out, np.empty(0, dtype=np.intp)
