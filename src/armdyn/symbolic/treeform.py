"""M(q) and G(q) of a URDF robot as polynomials in cos/sin of its joint angles.

Read from the URDF's numbers as Pinocchio holds them (``model.jointPlacements``,
``model.inertias`` with fixed links merged, the joint axes), never from Pinocchio's
dynamics. Serial chains and trees (panda's two fingers) of revolute and prismatic joints
with any origins, rotations and axes.

Every quantity of the entries of row i is expressed in joint i's frame, so m_ij depends
only on the joints after i and stays small. With a_i joint i's axis (at the origin),
b, o joint j's axis and origin, and the composite body of joint j's subtree (mass m_c,
first moment h = Σ m_k p_k, inertia J = Σ I_k + m_k(|p_k|² 1 − p_k p_kᵀ) about the origin):

    rev–rev  m_ij = aᵀ J b − (a × h)·(b × o)      rev–pri  m_ij = (a × h)·b
    pri–rev  m_ij = a·(b × (h − m_c o))           pri–pri  m_ij = m_c a·b

and G_i = −(a_i × h_i)·g⁽ⁱ⁾ (revolute) or −m_c a_i·g⁽ⁱ⁾ (prismatic), g⁽ⁱ⁾ gravity in
frame i. These are M = Σ m J_vᵀ J_v + J_ωᵀ R I Rᵀ J_ω and G = −Σ m J_vᵀ g written per entry.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from armdyn.dynamics.form import pairs
from armdyn.dynamics.structure import zero_masks
from armdyn.errors import ModelError
from armdyn.memo import Memo
from armdyn.robot.digest import model_digest
from armdyn.robot.joints import joint_axis
from armdyn.robot.model import Robot
from armdyn.symbolic.trigpoly import (
    Space,
    TrigPoly,
    cross,
    dot,
    mat_mul,
    mat_vec,
    transpose,
    vec_add,
)

ROUND_OFF = 1e-15  # absolute chop of kinematic intermediates (entries ≲ 1, lengths in m)
CHOP = 1e-14  # relative round-off chopped from the explicit form's polynomials
KEPT = 4  # robots whose explicit-form polynomials are kept in memory (by model digest)
_KEPT = Memo(KEPT)


def joint_axes(robot: Robot) -> tuple[list[bool], list[np.ndarray]]:
    """Return (revolute?, unit axis in the joint frame) of every joint, base to tip."""
    revolute, axes = [], []
    for joint, name in zip(robot.model.joints[1:], robot.model.names[1:]):
        found = joint_axis(joint)
        if found is None:
            raise ModelError(
                f"{robot.source}: joint '{name}' is {joint.shortname()}; the symbolic "
                "derivation supports revolute and prismatic joints",
                value=name,
                allowed="revolute, continuous, prismatic",
            )
        revolute.append(found[0])
        axes.append(found[1])
    return revolute, axes


def _const_vec(space: Space, v: np.ndarray) -> list[TrigPoly]:
    return [space.const(x) for x in v]


def _const_mat(space: Space, a: np.ndarray) -> list[list[TrigPoly]]:
    return [[space.const(x) for x in row] for row in a]


def _chop_mat(a: list[list[TrigPoly]]) -> list[list[TrigPoly]]:
    return [[p.chop(ROUND_OFF) for p in row] for row in a]


def _chop_vec(v: list[TrigPoly]) -> list[TrigPoly]:
    return [p.chop(ROUND_OFF) for p in v]


def _joint_transform(space: Space, j: int, placement, revolute: bool, axis: np.ndarray):
    """Return (R, p) of the joint placement followed by the joint's motion."""
    rot0 = _const_mat(space, placement.rotation)
    p0 = _const_vec(space, placement.translation)
    if not revolute:
        slide = _const_vec(space, placement.rotation @ axis)
        q = space.var(space.slots[j][0])
        return rot0, vec_add(p0, [s * q for s in slide])
    c, s = space.var(space.slots[j][0]), space.var(space.slots[j][1])
    one_c = space.const(1.0) - c
    x, y, z = axis
    skew = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    outer = np.outer(axis, axis)
    rot = [
        [
            space.const(float(i == k)) * c + s.scale(skew[i, k]) + one_c.scale(outer[i, k])
            for k in range(3)
        ]
        for i in range(3)
    ]
    return _chop_mat(mat_mul(rot0, rot)), p0


def tree_form(robot: Robot, progress: Callable[[str], None] | None = None):
    """Return (space, M, G): m_ij (i ≤ j, dict) and G_i as TrigPoly, plus the parents.

    Returns:
        (space, M, G, parents) with M[(i, j)] for i ≤ j (0-based; absent entries are 0)
        and parents[j] the 0-based parent joint of j (−1 for the base).
    """
    model = robot.model
    n = robot.n
    revolute, axes = joint_axes(robot)
    space = Space(revolute)
    parents = [int(model.parents[j + 1]) - 1 for j in range(n)]
    local = [
        _joint_transform(space, j, model.jointPlacements[j + 1], revolute[j], axes[j])
        for j in range(n)
    ]
    children = [[k for k in range(n) if parents[k] == j] for j in range(n)]
    subtree = [[] for _ in range(n)]
    for j in reversed(range(n)):
        subtree[j] = [j] + [k for c in children[j] for k in subtree[c]]
    eye = _const_mat(space, np.eye(3))
    zero = _const_vec(space, np.zeros(3))
    # Rotation of each joint frame in the world, for gravity.
    world_rot: list = []
    for j in range(n):
        parent = eye if parents[j] < 0 else world_rot[parents[j]]
        world_rot.append(_chop_mat(mat_mul(parent, local[j][0])))
    gvec = robot.gravity
    M: dict[tuple[int, int], TrigPoly] = {}
    G: list[TrigPoly] = []
    for i in range(n):
        if progress is not None:
            progress(f"deriving row {i + 1} of {n} of M and G")
        frames = {i: (eye, zero)}
        for k in subtree[i][1:]:
            rp, pp = frames[parents[k]]
            rk, pk = local[k]
            frames[k] = (_chop_mat(mat_mul(rp, rk)), _chop_vec(vec_add(mat_vec(rp, pk), pp)))
        mass, first, inertia = {}, {}, {}
        for k in subtree[i]:
            rot, pos = frames[k]
            body = model.inertias[k + 1]
            pc = _chop_vec(vec_add(mat_vec(rot, _const_vec(space, body.lever)), pos))
            rot_i = mat_mul(mat_mul(rot, _const_mat(space, body.inertia)), transpose(rot))
            sq = dot(pc, pc)
            jk = [
                [
                    rot_i[a][b]
                    + (sq if a == b else space.const(0.0)).scale(body.mass)
                    - (pc[a] * pc[b]).scale(body.mass)
                    for b in range(3)
                ]
                for a in range(3)
            ]
            mass[k], first[k] = body.mass, [p.scale(body.mass) for p in pc]
            inertia[k] = _chop_mat(jk)
        a = _const_vec(space, axes[i])
        for j in subtree[i]:
            mc = sum(mass[k] for k in subtree[j])
            h = [sum((first[k][c] for k in subtree[j][1:]), first[j][c]) for c in range(3)]
            rot, o = frames[j]
            b = _chop_vec(mat_vec(rot, _const_vec(space, axes[j])))
            if revolute[i] and revolute[j]:
                jc = [
                    [
                        sum((inertia[k][r][c] for k in subtree[j][1:]), inertia[j][r][c])
                        for c in range(3)
                    ]
                    for r in range(3)
                ]
                m_ij = dot(a, mat_vec(jc, b)) - dot(cross(a, h), cross(b, o))
            elif revolute[i]:
                m_ij = dot(cross(a, h), b)
            elif revolute[j]:
                m_ij = dot(a, cross(b, [h[c] - o[c].scale(mc) for c in range(3)]))
            else:
                m_ij = dot(a, b).scale(mc)
            M[(i, j)] = m_ij
        g_i = mat_vec(transpose(world_rot[i]), _const_vec(space, gvec))
        mc = sum(mass[k] for k in subtree[i])
        h = [sum((first[k][c] for k in subtree[i][1:]), first[i][c]) for c in range(3)]
        G.append((dot(cross(a, h), g_i) if revolute[i] else dot(a, g_i).scale(mc)).scale(-1))
    return space, M, G, parents


def explicit_polynomials(robot: Robot, progress: Callable[[str], None] | None = None):
    """Return (space, entries): the flat M, B, C, G of ``robot`` as TrigPoly (None: zero).

    M row-major (its lower triangle the upper's polynomials; the armature on its
    diagonal), then B, C and G; B and C from the Christoffel symbols
    b_ijk = ½(∂m_ij/∂q_k + ∂m_ik/∂q_j − ∂m_jk/∂q_i) differentiated exactly on the
    polynomials, B[i,(j,k)] = 2 b_ijk and C[i,j] = b_ijj. Entries that vanish by the
    chain's structure (:mod:`armdyn.dynamics.structure`) and round-off below
    :data:`CHOP` of each term's largest coefficient are None. The last :data:`KEPT`
    robots' polynomials are kept by model digest (the closed form and the derivation of
    one robot share them); the polynomials are not to be changed.
    """
    space, entries = _KEPT.get(model_digest(robot), lambda: _explicit_polynomials(robot, progress))
    return space, list(entries)


def forget() -> None:
    """Drop the kept polynomials (for timing a cold build)."""
    _KEPT.clear()


def _explicit_polynomials(robot: Robot, progress: Callable[[str], None] | None):
    """Return (space, entries) of :func:`explicit_polynomials`, derived."""
    n, model = robot.n, robot.model
    space, mpoly, gpoly, _ = tree_form(robot, progress)
    for i in range(n):
        if model.armature[i]:
            mpoly[(i, i)] = mpoly.get((i, i), space.const(0.0)) + space.const(model.armature[i])
    scale = max((p.max_coef() for p in mpoly.values()), default=0.0)
    tol_m = CHOP * scale
    tol_g = CHOP * max((p.max_coef() for p in gpoly), default=0.0)
    if progress is not None:
        progress("differentiating M (Christoffel symbols)")
    dm = {}
    for k in range(n):
        for (i, j), p in mpoly.items():
            if k > i:  # m_ij (i ≤ j) depends only on the joints after i
                dm[(k, i, j)] = dm[(k, j, i)] = p.diff(k)
    zero = space.const(0.0)

    def b(i: int, j: int, k: int):
        d = dm.get((k, i, j), zero) + dm.get((j, i, k), zero) - dm.get((i, j, k), zero)
        return d.scale(0.5).chop(tol_m)

    zero_b, zero_c = zero_masks(n)
    entries: list = []
    for i in range(n):
        for j in range(n):
            entries.append(mpoly.get((min(i, j), max(i, j)), zero).chop(tol_m))
    for i in range(n):
        for p, (j, k) in enumerate(pairs(n)):
            entries.append(None if zero_b[i, p] else b(i, j, k).scale(2.0))
    for i in range(n):
        for j in range(n):
            entries.append(None if zero_c[i, j] else b(i, j, j))
    entries += [p.chop(tol_g) for p in gpoly]
    return space, [None if e is None or not e.terms else e for e in entries]
