"""A robot's closed form M, B, C, G as one shared, nested expression graph.

:func:`armdyn.symbolic.treeform.tree_form` gives m_ij and G_i as polynomials in
c_j = cos q_j, s_j = sin q_j (revolute joints) and q_j (prismatic joints) with the
model's numbers as coefficients; B and C are their Christoffel symbols
(B[i,(j,k)] = 2 b_ijk, C[i,j] = b_ijj, b_ijk = ½(∂m_ij/∂q_k + ∂m_ik/∂q_j − ∂m_jk/∂q_i)),
differentiated exactly on the polynomials. Each polynomial is then written in nested
(Horner-like) form over the joints, one joint at a time,

    p = Σ_a  k_a · P_a(joint j) · p_a(the remaining joints),

P_a a power product of joint j's variables (made once) and each p_a again such a
polynomial. Sub-polynomials are identified up to a factor (scaled to their largest
coefficient): one that recurs across the entries (a robot's entries share the composite
inertias of their subtrees) is one node of the graph; one used once has its factor
multiplied into its own coefficients. Both joint orders (base first, tip first) are
tried up to :data:`TIP_FIRST_MAX` joints and the smaller graph kept. The outputs are the
flat entries (M row-major, its lower triangle the upper's nodes; B; C; G); entries that
vanish by the chain's structure (:mod:`armdyn.engine.structure`) are :data:`ZERO`.
"""

from __future__ import annotations

from collections.abc import Callable

from armdyn.codegen.graph import ZERO, Graph, GraphBuilder
from armdyn.engine.structure import zero_masks
from armdyn.form import pairs
from armdyn.model import Robot

TIP_FIRST_MAX = 6  # joints up to which the tip-first order is tried too
CHOP = 1e-14  # relative round-off chopped from the derived polynomials


def polynomials(robot: Robot, progress: Callable[[str], None] | None = None):
    """Return (space, entries): the flat M, B, C, G of ``robot`` as TrigPoly (None: zero)."""
    from armdyn.symbolic.treeform import tree_form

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


class _Nester:
    """The shared nested form of many polynomials of one space, split on joints in ``order``."""

    def __init__(self, space, n: int, order: tuple[int, ...]) -> None:
        self.space, self.order = space, order
        self.g = GraphBuilder([f"q{j + 1}" for j in range(n)])
        self.uses: dict[tuple, int] = {}
        self.nodes: dict[tuple, int] = {}
        self.powers: dict[tuple, int] = {}

    def key(self, terms: dict, depth: int = 0) -> tuple[tuple | None, float]:
        """Return (key, k): the polynomial is k times the node ``key`` (None: the constant k)."""
        slots = self.space.slots
        if len(terms) == 1:
            ((mono, coef),) = terms.items()
            if not any(mono):
                return None, coef
        while not any(m[s] for m in terms for s in slots[self.order[depth]]):
            depth += 1
        j = self.order[depth]
        mine = slots[j]
        groups: dict[tuple, dict] = {}
        for mono, coef in terms.items():
            rest = list(mono)
            for s in mine:
                rest[s] = 0
            groups.setdefault(tuple(mono[s] for s in mine), {})[tuple(rest)] = coef
        parts = [(exps, *self.key(g, depth + 1)) for exps, g in sorted(groups.items())]
        lead = max((k for _, _, k in parts), key=abs)
        return (j, *((exps, child, k / lead) for exps, child, k in parts)), lead

    def count(self, key: tuple | None) -> None:
        """Count one use of node ``key`` (and, on its first, the uses of its children)."""
        if key is None:
            return
        self.uses[key] = self.uses.get(key, 0) + 1
        if self.uses[key] == 1:
            for _, child, _ in key[1:]:
                self.count(child)

    def power(self, j: int, exps: tuple[int, ...]) -> int:
        """Return the node of joint j's power product (c^a s^b, or q^e)."""
        g = self.g
        if sum(exps) == 1:
            q = g.input(j)
            if len(exps) == 1:
                return q
            return g.unary("cos", q) if exps[0] else g.unary("sin", q)
        node = self.powers.get((j, exps))
        if node is None:
            k = next(i for i, e in enumerate(exps) if e)
            smaller = tuple(e - (i == k) for i, e in enumerate(exps))
            unit = tuple(int(i == k) for i in range(len(exps)))
            node = self.powers[(j, exps)] = g.mul(self.power(j, smaller), self.power(j, unit))
        return node

    def value(self, key: tuple | None, scale: float) -> int:
        """Return the node of scale × ``key``: a node of its own when it is used twice."""
        g = self.g
        if key is None:
            return g.num(scale)
        if self.uses[key] == 1:
            return self.expand(key, scale)
        node = self.nodes.get(key)
        if node is None:
            node = self.nodes[key] = self.expand(key, 1.0)
        return g.scale(scale, node)

    def expand(self, key: tuple, scale: float) -> int:
        """Return the node of scale × ``key`` written out: Σ power · child."""
        g = self.g
        j, *parts = key
        terms = []
        for exps, child, ratio in parts:
            value = self.value(child, scale * ratio)
            terms.append(g.mul(self.power(j, exps), value) if any(exps) else value)
        return g.sum(terms)


def nested_graph(space, entries: list, n: int) -> Graph:
    """Return the graph of the polynomials ``entries`` (None: zero) in shared nested form."""
    orders = [tuple(range(n))] + ([tuple(reversed(range(n)))] if n <= TIP_FIRST_MAX else [])
    best = None
    for order in orders:
        nester = _Nester(space, n, order)
        roots = [None if p is None else nester.key(p.terms) for p in entries]
        for root in roots:
            if root is not None:
                nester.count(root[0])
        outputs = [ZERO if root is None else nester.value(*root) for root in roots]
        graph = nester.g.graph(outputs)
        if best is None or len(graph.ops) < len(best.ops):
            best = graph
    return best


def closed_form_graph(robot: Robot, progress: Callable[[str], None] | None = None) -> Graph:
    """Return the closed-form graph of ``robot``: inputs q1…qn, outputs M, B, C, G flat."""
    space, entries = polynomials(robot, progress)
    if progress is not None:
        progress("nesting the polynomials")
    return nested_graph(space, entries, robot.n)
