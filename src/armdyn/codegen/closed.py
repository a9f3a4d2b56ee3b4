"""A robot's closed form M, B, C, G as one shared, nested expression graph.

:func:`armdyn.symbolic.treeform.explicit_polynomials` gives every entry of M, B, C and
G as a polynomial in c_j = cos q_j, s_j = sin q_j (revolute joints) and q_j (prismatic
joints) with the model's numbers as coefficients. Each polynomial is written in nested
(Horner-like) form over the joints, one joint at a time,

    p = Σ_a  k_a · P_a(joint j) · p_a(the remaining joints),

P_a a power product of joint j's variables (made once) and each p_a again such a
polynomial. Sub-polynomials are identified up to a factor (scaled to their largest
coefficient): one that recurs across the entries (a robot's entries share the composite
inertias of their subtrees) is one node of the graph; one used once has its factor
multiplied into its own coefficients. Both joint orders (base first, tip first) are
tried up to :data:`TIP_FIRST_MAX` joints and the smaller graph kept. The outputs are the
flat entries (M row-major, its lower triangle the upper's nodes; B; C; G); entries that
vanish by the chain's structure (:mod:`armdyn.dynamics.structure`) are :data:`ZERO`.
"""

from __future__ import annotations

from collections.abc import Callable

from armdyn.codegen.graph import ZERO, Graph, GraphBuilder
from armdyn.memo import Memo
from armdyn.robot.digest import model_digest
from armdyn.robot.model import Robot
from armdyn.symbolic import treeform
from armdyn.symbolic.treeform import explicit_polynomials

TIP_FIRST_MAX = 6  # joints up to which the tip-first order is tried too
KEPT = 4  # closed-form graphs kept in memory (by model digest)
_GRAPHS = Memo(KEPT)


class _Nester:
    """The shared nested form of many polynomials of one space, split on joints in ``order``."""

    def __init__(self, space, n: int, order: tuple[int, ...]) -> None:
        self.space, self.order = space, order
        self.g = GraphBuilder([f"q{j + 1}" for j in range(n)])
        self.uses: dict[tuple, int] = {}
        self.nodes: dict[tuple, int] = {}
        self.powers: dict[tuple, int] = {}
        self.none = [(0,) * len(slots) for slots in space.slots]
        self.split: dict[tuple, tuple] = {}  # a monomial: its exponents per joint

    def terms(self, poly) -> list[tuple[tuple, float]]:
        """Return the terms of ``poly`` as (exponents per joint, coefficient)."""
        out = []
        for mono, coef in poly.terms.items():
            exps = self.split.get(mono)
            if exps is None:
                flat = self.space.exponents(mono)
                exps = self.split[mono] = tuple(
                    tuple(flat[s] for s in slots) for slots in self.space.slots
                )
            out.append((exps, coef))
        return out

    def key(self, terms: list, depth: int = 0) -> tuple[tuple | None, float]:
        """Return (key, k): the terms are k times the node ``key`` (None: the constant k).

        ``terms`` are (exponents per joint, coefficient); the joints before ``depth`` (in
        the nesting order) are already split off.
        """
        order, none = self.order, self.none
        while True:
            if depth == len(order):
                return None, sum(c for _, c in terms)
            j = order[depth]
            groups: dict[tuple, list] = {}
            for term in terms:
                groups.setdefault(term[0][j], []).append(term)
            if len(groups) > 1 or none[j] not in groups:
                break
            depth += 1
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
        roots = [None if p is None else nester.key(nester.terms(p)) for p in entries]
        for root in roots:
            if root is not None:
                nester.count(root[0])
        outputs = [ZERO if root is None else nester.value(*root) for root in roots]
        graph = nester.g.graph(outputs)
        if best is None or len(graph.ops) < len(best.ops):
            best = graph
    return best


def closed_form_graph(robot: Robot, progress: Callable[[str], None] | None = None) -> Graph:
    """Return the closed-form graph of ``robot``: inputs q1…qn, outputs M, B, C, G flat.

    The last :data:`KEPT` graphs are kept by the model's digest (the kernel, the exported
    code and the explorer's page of one robot are printed from one graph).
    """

    def make() -> Graph:
        space, entries = explicit_polynomials(robot, progress)
        if progress is not None:
            progress("nesting the polynomials")
        return nested_graph(space, entries, robot.n)

    return _GRAPHS.get(model_digest(robot), make)


def forget() -> None:
    """Drop the kept graphs and polynomials (for timing a cold build)."""
    _GRAPHS.clear()
    treeform.forget()
