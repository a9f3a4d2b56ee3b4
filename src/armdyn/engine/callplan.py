"""The fewest Coriolis matrices that give a robot's Christoffel symbols.

The symbols b_ijk = ½(D_ijk + D_ikj − D_jki), D_ijk = ∂m_ij/∂q_k, are linear in the
derivatives D, and Pinocchio's C(q, v)[i, j] = Σ_k b_ijk v_k is linear in v. Many D_ijk
vanish identically: M does not depend on q_1, m_ij depends only on the joints after
min(i, j) in the tree, and a robot's geometry adds its own (parallel axes, a prismatic
finger that moves its own mass along its own axis). With those zeros fewer than n − 1
matrices C(q, v) can determine every b_ijk: the UR5 needs 4 instead of 5, the Panda 7
instead of 8.

:func:`find_plan` finds the zeros (D at :data:`SAMPLES` random configurations, relative
to its largest entry), searches for a small set of velocities v (each the sum of the unit
vectors of a group of joints; groups merged or dropped while the stacked C(q, v) still
determine every nonzero D) and the sparse decoding of B and C from those matrices, and
keeps the plan only if it reproduces B and C of all n unit-velocity matrices at
:data:`CHECKS` further configurations to 1e-12 relative. Otherwise (and for more than
:data:`MAX_JOINTS` joints, where the search would cost more than it saves) there is no
plan and :mod:`armdyn.engine.batch` uses C(q, e_k), k ≥ 2.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from armdyn.form import pairs

SAMPLES = 4  # configurations the zeros of D are read at
CHECKS = 3  # further configurations the plan is checked at
ZERO = 1e-12  # |D| below this times the largest |D| counts as identically zero
MAX_JOINTS = 9  # more joints: no search
MERGE_JOINTS = 6  # up to this many joints, groups are also merged (not only dropped)
BEAM = 4  # candidate sets kept per step of the search


@dataclass(frozen=True, eq=False)
class CallPlan:
    """Velocities of the Coriolis calls and the decoding of B and C from their results.

    Attributes:
        velocities: The v of each call C(q, v) [rad/s], in call order.
        index: (T,) positions in the flat stack of the results.
        weight: (T,) factors of those entries.
        starts: (n·(p + n),) where each output entry's terms begin: entry r is
            Σ weight[t] · stack[index[t]] for t in starts[r] ≤ t < starts[r + 1],
            row by row [B_i | C_i], so the output reshaped to (n, p + n) is [B | C].
        rows: (T,) the output entry of each term (the same map as ``starts``).
        single: Whether every entry has exactly one term (no sum needed).
    """

    velocities: tuple[np.ndarray, ...]
    index: np.ndarray
    weight: np.ndarray
    starts: np.ndarray
    rows: np.ndarray
    single: bool

    def decode(self, stack: np.ndarray) -> np.ndarray:
        """Return [B | C] flat (…, n·(p + n)) from the results (…, calls·n·n), a new array."""
        values = stack.take(self.index, axis=-1)
        values *= self.weight
        if self.single:
            return values
        if values.ndim == 1:  # bincount sums a 1-D array faster than reduceat
            return np.bincount(self.rows, weights=values, minlength=len(self.starts))
        return np.add.reduceat(values, self.starts, axis=-1)


def _christoffel(model, data, q: np.ndarray) -> np.ndarray:
    """Return b[i, j, k] from the n unit-velocity Coriolis matrices."""
    return np.stack([pin.computeCoriolisMatrix(model, data, q, e) for e in np.eye(model.nv)],
                    axis=-1)


def _split(b: np.ndarray) -> np.ndarray:
    """Return [B | C] flat (n·(p + n), row by row) of one Christoffel tensor b[i, j, k]."""
    n = b.shape[0]
    return np.array([x for i in range(n) for x in
                     [2.0 * b[i, j, k] for j, k in pairs(n)] + [b[i, j, j] for j in range(n)]])


def _basis(D: np.ndarray) -> np.ndarray:
    """Return Γ (U, n, n, n): the symbols made by each nonzero D_ijk (i ≤ j) alone."""
    n = D.shape[0]
    unknowns = [(i, j, k) for i in range(n) for j in range(i, n) for k in range(n)
                if D[i, j, k]]
    unit = np.zeros((len(unknowns), n, n, n))
    for u, (i, j, k) in enumerate(unknowns):
        unit[u, i, j, k] = unit[u, j, i, k] = 1.0
    return 0.5 * (unit + unit.transpose(0, 1, 3, 2) - unit.transpose(0, 3, 1, 2))


def _rows(gamma: np.ndarray, velocities) -> np.ndarray:
    """Return A: the stacked C(q, v) entries (rows) as linear maps of the unknowns."""
    U, n = gamma.shape[0], gamma.shape[1]
    return np.concatenate([np.einsum("uijk,k->iju", gamma, np.asarray(v, float))
                           .reshape(n * n, U) for v in velocities])


def _determined(A: np.ndarray) -> bool:
    s = np.linalg.svd(A, compute_uv=False)
    return A.shape[0] >= A.shape[1] and s[-1] > 1e-9 * s[0]


def _direct(A: np.ndarray, out_map: np.ndarray) -> list[int | None]:
    """For each output row, a measurement row proportional to it (or None)."""
    An = A / np.maximum(np.linalg.norm(A, axis=1, keepdims=True), 1e-300)
    On = out_map / np.maximum(np.linalg.norm(out_map, axis=1, keepdims=True), 1e-300)
    cos = On @ An.T
    best = np.abs(cos).argmax(axis=1)
    return [int(t) if abs(cos[r, t]) > 1 - 1e-12 else None for r, t in enumerate(best)]


def _search(gamma: np.ndarray, out_map: np.ndarray) -> tuple[tuple[int, ...], ...]:
    """Return the smallest set of joint groups found (each a tuple of joints)."""
    n = gamma.shape[1]
    merge = n <= MERGE_JOINTS

    def vector(group: tuple[int, ...]) -> np.ndarray:
        v = np.zeros(n)
        v[list(group)] = 1.0
        return v

    def score(state) -> int:
        A = _rows(gamma, [vector(g) for g in state])
        return sum(t is not None for t in _direct(A, out_map))

    start = frozenset((k,) for k in range(n))
    level, best = [start], start
    while level:
        children: dict[frozenset, int] = {}
        for state in level:
            groups = sorted(state)
            cands = [state - {g} for g in groups]
            if merge:
                cands += [(state - {a, b}) | {tuple(sorted(a + b))}
                          for a, b in itertools.combinations(groups, 2)]
            for c in cands:
                if c and c not in children and _determined(
                        _rows(gamma, [vector(g) for g in sorted(c)])):
                    children[c] = score(c)
        level = sorted(children, key=lambda c: (-children[c], sorted(c)))[:BEAM]
        if level:
            best = level[0]
    return tuple(sorted(best))


def _decoding(A: np.ndarray, out_map: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Return index, weight, starts of the sparse map [B | C] = decode(stack)."""
    direct, full = _direct(A, out_map), None
    index, weight, starts = [], [], []
    for r, t in enumerate(direct):
        starts.append(len(index))
        if not out_map[r].any():
            index.append(0)
            weight.append(0.0)
        elif t is not None:
            index.append(t)
            weight.append(float(out_map[r] @ A[t] / (A[t] @ A[t])))
        else:
            full = np.linalg.pinv(A) if full is None else full
            row = out_map[r] @ full
            keep = np.flatnonzero(np.abs(row) > 1e-12 * np.abs(row).max())
            index.extend(int(x) for x in keep)
            weight.extend(float(row[x]) for x in keep)
    return (np.array(index, dtype=np.intp), np.array(weight), np.array(starts, dtype=np.intp))


def find_plan(model) -> CallPlan | None:
    """Return a checked plan with fewer calls than C(q, e_k), k ≥ 2, or None."""
    n = model.nv
    if not 2 <= n <= MAX_JOINTS or model.nq != n:
        return None
    data, rng = model.createData(), np.random.default_rng(20261213)
    D = np.array([b + b.transpose(1, 0, 2) for b in
                  (_christoffel(model, data, q) for q in rng.uniform(-3, 3, (SAMPLES, n)))])
    size = np.abs(D).max(axis=0)
    gamma = _basis(size > ZERO * max(size.max(), 1e-300))
    if gamma.shape[0] == 0:
        return None
    out_map = np.stack([_split(g) for g in gamma], axis=1)  # outputs as maps of the unknowns
    groups = _search(gamma, out_map)
    if len(groups) >= n - 1:
        return None
    velocities = [np.zeros(n) for _ in groups]
    for v, g in zip(velocities, groups):
        v[list(g)] = 1.0
    A = _rows(gamma, velocities)
    index, weight, starts = _decoding(A, out_map)
    terms = np.diff(np.append(starts, len(index)))
    plan = CallPlan(tuple(velocities), index, weight, starts,
                    np.repeat(np.arange(len(starts)), terms), bool(np.all(terms == 1)))
    for q in rng.uniform(-3, 3, (CHECKS, n)):
        want = _split(_christoffel(model, data, q))
        stack = np.concatenate([pin.computeCoriolisMatrix(model, data, q, v).ravel()
                                for v in velocities])
        if np.abs(plan.decode(stack) - want).max() > 1e-12 * max(np.abs(want).max(), 1e-300):
            return None
    return plan
