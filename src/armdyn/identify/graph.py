"""The rigid-body regressor as an expression graph: Newton–Euler over graph nodes.

:func:`regressor_graph` runs the regressor recursion of Atkeson et al. and Khalil (the one
``pinocchio.computeJointTorqueRegressor`` runs) with :class:`~armdyn.codegen.graph.
GraphBuilder` nodes as scalars: body velocities and accelerations (gravity as the base's
acceleration) from the base out, each body's 6 × 10 regressor block in its own frame,
then each block carried back to the base through the joints it passes, its rows read on
their motion subspaces. The inputs are q1…qn, qd1…qdn, qdd1…qddn (a revolute joint's q
read through cos and sin); the joint placements, axes and the gravity are the model's
numbers, folded (zeros vanish). The outputs are Y's entries row by row, in Pinocchio's
parameter order (:mod:`armdyn.identify.parameters`), each row only over its span
(:func:`row_spans`: the columns of its joint's subtree; the others are zero by the tree's
structure).
"""

from __future__ import annotations

import numpy as np

from armdyn import __version__
from armdyn.codegen.graph import Graph, GraphBuilder
from armdyn.memo import Memo
from armdyn.robot.digest import model_digest
from armdyn.robot.joints import joint_axis, kind
from armdyn.robot.model import Robot

ROUND_OFF = 1e-15  # placement entries this close to 0 or ±1 are taken as 0 or ±1
KEPT = 4  # regressor graphs kept in memory (by model digest)
_GRAPHS = Memo(KEPT)
# The unit inertias of XX, XY, YY, XZ, YZ, ZZ (Pinocchio's order) as (row, column) pairs.
_INERTIA_UNITS = (((0, 0),), ((0, 1), (1, 0)), ((1, 1),), ((0, 2), (2, 0)), ((1, 2), (2, 1)))
_INERTIA_UNITS += (((2, 2),),)


def why_not(robot: Robot) -> str | None:
    """Return why ``robot``'s regressor has no graph (one sentence), or None when it has.

    A graph is made for fixed-base robots whose joints are all revolute or prismatic, one
    axis each (continuous joints, floating bases and spherical joints stay on Pinocchio).
    """
    model = robot.model
    for name, joint in zip(list(model.names)[1:], model.joints[1:]):
        if joint_axis(joint) is None:
            return (
                f"joint '{name}' is {kind(joint)}; the compiled regressor takes revolute and "
                "prismatic joints only"
            )
    return None


def kinematic_digest(robot: Robot, *extra: str) -> str:
    """Return the digest of what the regressor depends on, and ``extra``.

    The model digest without the inertias (:func:`~armdyn.robot.digest.model_digest`):
    robots that differ in their parameters only (an identified one) share one kernel.
    """
    return model_digest(robot, "armdyn regressor", __version__, *extra, inertias=False)


def _snap(x: float) -> float:
    for target in (0.0, 1.0, -1.0):
        if abs(x - target) < ROUND_OFF:
            return target
    return float(x)


class _Vectors:
    """3-vectors and 3 × 3 matrices of graph nodes on one builder."""

    def __init__(self, g: GraphBuilder) -> None:
        self.g = g

    def const(self, v) -> list[int]:
        return [self.g.num(_snap(x)) for x in v]

    def add(self, a: list[int], b: list[int]) -> list[int]:
        return [self.g.add(x, y) for x, y in zip(a, b)]

    def sub(self, a: list[int], b: list[int]) -> list[int]:
        return [self.g.sub(x, y) for x, y in zip(a, b)]

    def scale(self, k: int, a: list[int]) -> list[int]:
        return [self.g.mul(k, x) for x in a]

    def dot(self, a: list[int], b: list[int]) -> int:
        return self.g.sum([self.g.mul(x, y) for x, y in zip(a, b)])

    def cross(self, a: list[int], b: list[int]) -> list[int]:
        g = self.g
        return [
            g.sub(g.mul(a[1], b[2]), g.mul(a[2], b[1])),
            g.sub(g.mul(a[2], b[0]), g.mul(a[0], b[2])),
            g.sub(g.mul(a[0], b[1]), g.mul(a[1], b[0])),
        ]

    def mat_vec(self, R: list[list[int]], v: list[int]) -> list[int]:
        return [self.dot(row, v) for row in R]

    def mat_t_vec(self, R: list[list[int]], v: list[int]) -> list[int]:
        return [self.dot([R[r][c] for r in range(3)], v) for c in range(3)]

    def mat_mat(self, A: list[list[int]], B: list[list[int]]) -> list[list[int]]:
        return [[self.dot(A[r], [B[k][c] for k in range(3)]) for c in range(3)] for r in range(3)]


def _axis(joint) -> tuple[bool, np.ndarray]:
    revolute, axis, _ = joint_axis(joint)
    return revolute, axis


def _rotation(V: _Vectors, axis: np.ndarray, c: int, s: int) -> list[list[int]]:
    """Return R(q) = u uᵀ + c (1 − u uᵀ) + s [u]×, entry by entry (exact zeros kept)."""
    g = V.g
    skew = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    rows = []
    for r in range(3):
        row = []
        for k in range(3):
            uu = _snap(axis[r] * axis[k])
            terms = [
                g.num(uu),
                g.scale(_snap(float(r == k) - uu), c),
                g.scale(_snap(skew[r, k]), s),
            ]
            row.append(g.sum(terms))
        rows.append(row)
    return rows


def _body_block(V: _Vectors, v, w, av, aw) -> list[tuple[list[int], list[int]]]:
    """Return the 10 columns (f linear, f angular) of a body's regressor in its frame."""
    g = V.g
    zero = V.const((0.0, 0.0, 0.0))
    columns = [(V.add(av, V.cross(w, v)), zero)]
    for k in range(3):
        h = V.const(np.eye(3)[k])
        lin = V.add(V.cross(aw, h), V.cross(w, V.cross(w, h)))
        ang = V.add(V.add(V.cross(h, av), V.cross(w, V.cross(h, v))), V.cross(v, V.cross(w, h)))
        columns.append((lin, ang))
    for unit in _INERTIA_UNITS:
        inertia = [[g.num(1.0 if (r, k) in unit else 0.0) for k in range(3)] for r in range(3)]
        columns.append((zero, V.add(V.mat_vec(inertia, aw), V.cross(w, V.mat_vec(inertia, w)))))
    return columns


def row_spans(model) -> list[tuple[int, int, int]]:
    """Return (row, first column, end column) of each joint's row of Y that can be nonzero.

    Row ``idx_v`` of joint i reads the bodies of i's subtree only: the columns from body
    i's first to the last body of the subtree (Pinocchio numbers a subtree after its root).
    """
    last = list(range(model.njoints))
    for j in reversed(range(1, model.njoints)):
        parent = model.parents[j]
        if parent > 0:
            last[parent] = max(last[parent], last[j])
    return [(model.joints[i].idx_v, 10 * (i - 1), 10 * last[i]) for i in range(1, model.njoints)]


def _build(robot: Robot) -> Graph:
    model = robot.model
    n, bodies = model.nv, model.njoints - 1
    names = [f"{kind}{j + 1}" for kind in ("q", "qd", "qdd") for j in range(n)]
    g = GraphBuilder(names)
    V = _Vectors(g)
    zero = V.const((0.0, 0.0, 0.0))
    frames = [None]  # per joint: (R, p) of its frame in its parent's, revolute?, axis
    motion = [(zero, zero, V.const(-np.asarray(model.gravity.linear)), zero)]  # v, w, a_v, a_w
    for i in range(1, bodies + 1):
        joint, placement = model.joints[i], model.jointPlacements[i]
        revolute, axis = _axis(joint)
        k = joint.idx_v
        q, qd, qdd = g.input(k), g.input(n + k), g.input(2 * n + k)
        R0 = [V.const(row) for row in placement.rotation]
        p = V.const(placement.translation)
        u = V.const(axis)
        if revolute:
            R = V.mat_mat(R0, _rotation(V, axis, g.unary("cos", q), g.unary("sin", q)))
        else:
            R = R0
            p = V.add(p, V.scale(q, V.mat_vec(R0, u)))
        frames.append((R, p, revolute, u))
        pv, pw, pav, paw = motion[model.parents[i]]
        w = V.mat_t_vec(R, pw)
        v = V.mat_t_vec(R, V.sub(pv, V.cross(p, pw)))
        aw = V.mat_t_vec(R, paw)
        av = V.mat_t_vec(R, V.sub(pav, V.cross(p, paw)))
        sd, sdd = V.scale(qd, u), V.scale(qdd, u)
        if revolute:
            w = V.add(w, sd)
            av = V.add(av, V.cross(v, sd))
            aw = V.add(V.add(aw, sdd), V.cross(w, sd))
        else:
            v = V.add(v, sd)
            av = V.add(V.add(av, sdd), V.cross(w, sd))
        motion.append((v, w, av, aw))
    Y = [[g.num(0.0)] * (10 * bodies) for _ in range(n)]
    for j in range(1, bodies + 1):
        columns = _body_block(V, *motion[j])
        i = j
        while i > 0:
            R, p, revolute, u = frames[i]
            row = model.joints[i].idx_v
            for c, (lin, ang) in enumerate(columns):
                Y[row][10 * (j - 1) + c] = V.dot(u, ang if revolute else lin)
            if model.parents[i] > 0:
                moved = []
                for lin, ang in columns:
                    lin = V.mat_vec(R, lin)
                    moved.append((lin, V.add(V.mat_vec(R, ang), V.cross(p, lin))))
                columns = moved
            i = model.parents[i]
    spans = sorted(row_spans(model))
    return g.graph([entry for row, lo, hi in spans for entry in Y[row][lo:hi]])


def regressor_graph(robot: Robot) -> Graph:
    """Return the graph of ``robot``'s rigid regressor (module docstring); kept by digest.

    Raises:
        ValueError: A joint :func:`why_not` refuses.
    """
    reason = why_not(robot)
    if reason is not None:
        raise ValueError(reason)
    return _GRAPHS.get(kinematic_digest(robot, "graph"), lambda: _build(robot))
