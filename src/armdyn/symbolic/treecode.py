"""Straight-line code for a robot's closed form as nested, shared trigonometric polynomials.

The numeric derivation of a robot (:func:`armdyn.symbolic.derivation.derive` with the
URDF's numbers, ``symbolic=False``) gives every entry of M, B, C, G as a polynomial in
c_j = cos q_j, s_j = sin q_j (revolute joints) and q_j (prismatic joints) with float
coefficients. Printed term by term a 6-joint arm costs thousands of vector operations.
Here every polynomial is written in nested (Horner-like) form over the joints, one joint
at a time,

    p = Σ_a  k_a · P_a(joint j) · p_a(the remaining joints),

where P_a is a power product of joint j's variables (c_j² s_j, q_j, …, computed once per
batch) and each p_a is again such a polynomial. Sub-polynomials are identified up to a
factor (scaled to their largest coefficient): one that recurs across the entries of M, B,
C and G (a robot's entries share the composite inertias of their subtrees) is evaluated
once into a row of its own; one used once is written inline, its factor multiplied into
its own coefficients (no extra product). Both joint orders (base first, tip first) are
built and the one with fewer operations is kept (UR5: tip first, ~1.5k operations);
above :data:`TIP_FIRST_MAX` joints only base first (Panda, 9 joints: ~10.6k operations
base first, ~50k tip first, which also takes three times as long to build). The result
is a list of definitions ``symbol = expression`` and the flat entries (M row-major, B, C,
G) as expressions of those symbols: the elimination :mod:`armdyn.symbolic.codegen`
prints for numeric derivations.
"""

from __future__ import annotations

from collections.abc import Sequence

import sympy as sp

_LAST: list = []  # [(key, definitions, outputs)] of the last call of nested
TIP_FIRST_MAX = 6  # joints up to which the tip-first order is tried too
Monomial = tuple[int, ...]
Terms = dict[Monomial, float]


def polynomial(expr: sp.Expr, q: Sequence[sp.Symbol], memo: dict | None = None) -> Terms:
    """Return ``expr`` as {exponents: coefficient}, exponents (c_j, s_j, q_j) per joint.

    ``memo`` ({product of factors: exponents}) may be shared by the calls of one ``q``:
    a robot's entries hold the same products of cos, sin and q many times.

    Raises:
        NotImplementedError: A term that is not a number times powers of cos q_j, sin q_j
            and q_j (e.g. a sum of angles): the caller uses another generator.
    """
    slot = {}
    for j, s in enumerate(q):
        slot[sp.cos(s)], slot[sp.sin(s)], slot[s] = 3 * j, 3 * j + 1, 3 * j + 2
    memo = {} if memo is None else memo
    out: Terms = {}
    for term in sp.Add.make_args(sp.sympify(expr)):
        coef, rest = term.as_coeff_Mul()
        if coef == 0:
            continue
        key = memo.get(rest)
        if key is None:
            mono = [0] * (3 * len(q))
            for factor in sp.Mul.make_args(rest):
                base, exp = factor.as_base_exp()
                if base not in slot or not exp.is_Integer or int(exp) < 1:
                    if factor == 1:
                        continue
                    raise NotImplementedError(f"not a polynomial in cos, sin and q: {factor}")
                mono[slot[base]] += int(exp)
            key = memo[rest] = tuple(mono)
        out[key] = out.get(key, 0.0) + float(coef)
    return {m: c for m, c in out.items() if c != 0.0}


class _Builder:
    """The shared nested form of many polynomials, splitting on joints in ``order``."""

    def __init__(self, q: Sequence[sp.Symbol], order: Sequence[int]) -> None:
        self.q, self.order = tuple(q), tuple(order)
        self.definitions: list[tuple[sp.Symbol, sp.Expr]] = []
        self.uses: dict[tuple, int] = {}
        self.symbols: dict[tuple, sp.Symbol] = {}
        self.powers: dict[tuple[int, tuple[int, int, int]], sp.Symbol] = {}
        self.trig: dict[int, tuple[sp.Symbol, sp.Symbol]] = {}

    def _trig_of(self, j: int) -> tuple[sp.Symbol, sp.Symbol]:
        if j not in self.trig:
            c, s = sp.Symbol(f"_c{j + 1}"), sp.Symbol(f"_s{j + 1}")
            self.definitions += [(c, sp.cos(self.q[j])), (s, sp.sin(self.q[j]))]
            self.trig[j] = (c, s)
        return self.trig[j]

    def _power(self, j: int, exps: tuple[int, int, int]) -> sp.Expr:
        """Return the symbol of c_j^a s_j^b q_j^e, defined from smaller powers."""
        a, b, e = exps
        if a + b + e == 1:
            if e:
                return self.q[j]
            return self._trig_of(j)[0 if a else 1]
        key = (j, exps)
        if key not in self.powers:
            if a:
                smaller, unit = (a - 1, b, e), (1, 0, 0)
            elif b:
                smaller, unit = (a, b - 1, e), (0, 1, 0)
            else:
                smaller, unit = (a, b, e - 1), (0, 0, 1)
            value = self._power(j, smaller) * self._power(j, unit)
            sym = sp.Symbol(f"_p{j + 1}_{a}_{b}_{e}")
            self.definitions.append((sym, value))
            self.powers[key] = sym
        return self.powers[key]

    def node(self, terms: Terms, depth: int = 0) -> tuple[tuple | None, float]:
        """Return (key, k): the polynomial is k times the node ``key`` (None: the constant k)."""
        if len(terms) == 1:
            ((mono, coef),) = terms.items()
            if not any(mono):
                return None, coef
        while not any(m[3 * self.order[depth] + i] for m in terms for i in range(3)):
            depth += 1
        j = self.order[depth]
        groups: dict[tuple[int, int, int], Terms] = {}
        for mono, coef in terms.items():
            rest = list(mono)
            rest[3 * j : 3 * j + 3] = (0, 0, 0)
            groups.setdefault(tuple(mono[3 * j : 3 * j + 3]), {})[tuple(rest)] = coef
        parts = [(exps, *self.node(g, depth + 1)) for exps, g in sorted(groups.items())]
        lead = max((k for _, _, k in parts), key=abs)
        key = (j, *((exps, child, k / lead) for exps, child, k in parts))
        return key, lead

    def count(self, key: tuple | None) -> None:
        """Count one use of node ``key`` (and, on its first, the uses of its children)."""
        if key is None:
            return
        self.uses[key] = self.uses.get(key, 0) + 1
        if self.uses[key] == 1:
            for _, child, _ in key[1:]:
                self.count(child)

    def value(self, key: tuple | None, scale: float) -> sp.Expr:
        """Return scale × node ``key``: a symbol of its own when it is used more than once."""
        if key is None:
            return _number(scale)
        if self.uses[key] == 1:
            return self._expand(key, scale)
        if key not in self.symbols:
            expr = self._expand(key, 1.0)
            self.symbols[key] = sym = sp.Symbol(f"_n{len(self.symbols)}")
            self.definitions.append((sym, expr))
        return _number(scale) * self.symbols[key]

    def _expand(self, key: tuple, scale: float) -> sp.Expr:
        j, *parts = key
        terms = []
        for exps, child, ratio in parts:
            power = self._power(j, exps) if any(exps) else sp.Integer(1)
            terms.append(power * self.value(child, scale * ratio))
        return sp.Add(*terms)


def _number(x: float) -> sp.Expr:
    """Return x as a sympy number, an Integer when it is one (no product by 1.0)."""
    return sp.Integer(int(x)) if float(x).is_integer() else sp.Float(float(x))


def _cost(definitions: list, outputs: list) -> int:
    """Return a count of the vector operations: the arguments of every sum and product."""

    def ops(e: sp.Expr) -> int:
        if e.is_Atom:
            return 0
        return len(e.args) - 1 + sum(ops(a) for a in e.args)

    return sum(ops(e) for _, e in definitions) + sum(ops(e) for e in outputs)


def nested(entries: Sequence[sp.Expr], q: Sequence[sp.Symbol]) -> tuple[list, list]:
    """Return (definitions, outputs) of the flat entries in shared nested form.

    M's lower triangle is read as its upper one (the caller passes the entries row-major,
    M first, n² of them): the same expression, so both are bit-for-bit equal.

    Raises:
        NotImplementedError: An entry that is not a polynomial (see :func:`polynomial`).
    """
    key = (tuple(entries), tuple(q))
    last = _LAST[0] if _LAST else None
    if last is not None and last[0] == key:  # the single and the batch of a build share it
        return list(last[1]), list(last[2])
    definitions, outputs = _nested(entries, q)
    _LAST[:] = [(key, definitions, outputs)]
    return list(definitions), list(outputs)


def _nested(entries: Sequence[sp.Expr], q: Sequence[sp.Symbol]) -> tuple[list, list]:
    n = len(q)
    memo: dict = {}
    polys = [polynomial(e, q, memo) for e in entries]
    for i in range(n):
        for j in range(i):
            polys[i * n + j] = polys[j * n + i]
    best = None
    orders = [tuple(range(n))] + ([tuple(reversed(range(n)))] if n <= TIP_FIRST_MAX else [])
    for order in orders:
        builder = _Builder(q, order)
        roots = [builder.node(p) if p else None for p in polys]
        for root in roots:
            if root is not None:
                builder.count(root[0])
        outputs = [sp.Integer(0) if root is None else builder.value(*root) for root in roots]
        cost = _cost(builder.definitions, outputs)
        if best is None or cost < best[0]:
            best = (cost, builder.definitions, outputs)
    return best[1], best[2]
