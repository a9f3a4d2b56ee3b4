"""Polynomials in cos q_i, sin q_i (revolute joints) and q_i (prismatic joints).

The closed form of a URDF robot has float coefficients (the URDF's numbers) and is a
polynomial in c_i = cos q_i, s_i = sin q_i and prismatic q_i. Sympy's expand/simplify on
such expressions is slow; this module keeps them as dicts {monomial: coefficient} in a
canonical form (sin q_i appears at most to the first power: s_i² = 1 − c_i²), so exact
cancellations happen as they are computed and float round-off is chopped.
"""

from __future__ import annotations

from collections.abc import Sequence

import sympy as sp
from sympy.core.basic import Basic, ordering_of_classes

Monomial = tuple[int, ...]
_RANK = {name: i for i, name in enumerate(ordering_of_classes)}
_UNKNOWN = len(ordering_of_classes) + 1


def compare_key(expr: Basic, memo: dict) -> tuple:
    """Return a sort key that orders expressions as sympy's ``Basic.compare`` does.

    ``compare`` ranks the class (by ``ordering_of_classes``, else by name), then the
    length of the hashable content, then its items in turn; the key is that triple as a
    tuple, so one key per argument replaces the comparisons of ``_addsort`` and
    ``_mulsort`` (the canonical order of a sum's terms and of a product's factors).
    ``memo`` keeps the keys of subexpressions (shared factors).
    """
    key = memo.get(expr)
    if key is None:
        name = type(expr).__name__
        rank = _RANK.get(name, _UNKNOWN)
        content = expr._hashable_content()
        items = tuple(compare_key(x, memo) if isinstance(x, Basic) else x for x in content)
        key = ((rank, name if rank == _UNKNOWN else ""), len(content), items)
        memo[expr] = key
    return key


class Space:
    """The variables of one robot: slots of c_i, s_i (revolute) or q_i (prismatic).

    Args:
        revolute: For each joint (0-based), whether it is revolute (else prismatic).
    """

    def __init__(self, revolute: Sequence[bool]) -> None:
        """Lay out the slots joint by joint."""
        self.revolute = tuple(bool(r) for r in revolute)
        self.slots: list[tuple[int, ...]] = []
        size = 0
        for rev in self.revolute:
            self.slots.append((size, size + 1) if rev else (size,))
            size += 2 if rev else 1
        self.size = size
        self.sin_slots = tuple(s[1] for s in self.slots if len(s) == 2)
        self.zero_mono: Monomial = (0,) * size
        self.factor_cache: dict[Monomial, list] = {}  # monomial -> sorted sympy factors
        self.factor_keys: dict[sp.Basic, tuple] = {}  # factor -> compare_key

    def const(self, value: float) -> TrigPoly:
        """Return the constant polynomial ``value``."""
        value = float(value)
        return TrigPoly(self, {self.zero_mono: value} if value else {})

    def var(self, slot: int) -> TrigPoly:
        """Return the polynomial of one variable slot."""
        mono = [0] * self.size
        mono[slot] = 1
        return TrigPoly(self, {tuple(mono): 1.0})


def _add_reduced(space: Space, mono: list[int], coef: float, out: dict) -> None:
    """Add coef·mono to ``out`` with every sin power ≥ 2 rewritten by s² = 1 − c²."""
    for s in space.sin_slots:
        if mono[s] >= 2:
            mono[s] -= 2
            _add_reduced(space, mono.copy(), coef, out)
            mono[s - 1] += 2
            _add_reduced(space, mono, -coef, out)
            return
    key = tuple(mono)
    out[key] = out.get(key, 0.0) + coef


class TrigPoly:
    """A canonical polynomial in the variables of a :class:`Space` with float coefficients."""

    __slots__ = ("space", "terms")

    def __init__(self, space: Space, terms: dict[Monomial, float]) -> None:
        """Wrap ``terms`` (already canonical)."""
        self.space = space
        self.terms = terms

    def __add__(self, other: TrigPoly) -> TrigPoly:
        """Return self + other."""
        out = dict(self.terms)
        for mono, coef in other.terms.items():
            out[mono] = out.get(mono, 0.0) + coef
        return TrigPoly(self.space, out)

    def __sub__(self, other: TrigPoly) -> TrigPoly:
        """Return self − other."""
        return self + other.scale(-1.0)

    def scale(self, factor: float) -> TrigPoly:
        """Return factor · self."""
        if factor == 0.0:
            return TrigPoly(self.space, {})
        factor = float(factor)
        return TrigPoly(self.space, {m: c * factor for m, c in self.terms.items()})

    def __mul__(self, other: TrigPoly) -> TrigPoly:
        """Return self · other, reduced to canonical form."""
        space = self.space
        out: dict[Monomial, float] = {}
        sin_slots = space.sin_slots
        for m1, c1 in self.terms.items():
            for m2, c2 in other.terms.items():
                mono = [a + b for a, b in zip(m1, m2)]
                if any(mono[s] >= 2 for s in sin_slots):
                    _add_reduced(space, mono, c1 * c2, out)
                else:
                    key = tuple(mono)
                    out[key] = out.get(key, 0.0) + c1 * c2
        return TrigPoly(space, out)

    def chop(self, tol: float) -> TrigPoly:
        """Return self without the terms of magnitude ≤ ``tol`` (round-off)."""
        return TrigPoly(self.space, {m: c for m, c in self.terms.items() if abs(c) > tol})

    def max_coef(self) -> float:
        """Return the largest coefficient magnitude (0 for the zero polynomial)."""
        return max((abs(c) for c in self.terms.values()), default=0.0)

    def diff(self, joint: int) -> TrigPoly:
        """Return ∂/∂q_joint (d c = −s dq, d s = c dq for revolute joints)."""
        space = self.space
        slots = space.slots[joint]
        out: dict[Monomial, float] = {}
        for mono, coef in self.terms.items():
            if len(slots) == 1:
                e = mono[slots[0]]
                if e:
                    m = list(mono)
                    m[slots[0]] -= 1
                    _add_reduced(space, m, coef * e, out)
                continue
            ci, si = slots
            a, b = mono[ci], mono[si]
            if a:
                m = list(mono)
                m[ci] -= 1
                m[si] += 1
                _add_reduced(space, m, -coef * a, out)
            if b:
                m = list(mono)
                m[si] -= 1
                m[ci] += 1
                _add_reduced(space, m, coef * b, out)
        return TrigPoly(space, out)

    def to_sympy(self, q: Sequence[sp.Symbol]) -> sp.Expr:
        """Return the sympy expression in cos(q_i), sin(q_i) and q_i.

        Built directly in sympy's canonical form (the argument order sympy itself would
        choose), which is many times faster than evaluating Add and Mul on large sums.
        """
        factors = []
        for j, slots in enumerate(self.space.slots):
            if len(slots) == 2:
                factors += [(slots[0], sp.cos(q[j])), (slots[1], sp.sin(q[j]))]
            else:
                factors.append((slots[0], q[j]))
        terms = []
        cache = self.space.factor_cache
        for mono, coef in self.terms.items():
            if coef == 0.0:
                continue
            if mono not in cache:
                args = [f if mono[s] == 1 else sp.Pow(f, mono[s]) for s, f in factors if mono[s]]
                args.sort(key=lambda f: compare_key(f, self.space.factor_keys))
                cache[mono] = args
            args = list(cache[mono])
            coef = float(coef)
            number = sp.Integer(int(coef)) if float(coef).is_integer() else sp.Float(coef)
            if number != 1 or not args:
                args.insert(0, number)
            terms.append(args[0] if len(args) == 1 else sp.Mul._from_args(args))
        if not terms:
            return sp.Integer(0)
        memo: dict[sp.Basic, tuple] = {}
        terms.sort(key=lambda t: compare_key(t, memo))
        return terms[0] if len(terms) == 1 else sp.Add._from_args(terms)


# 3-vectors and 3×3 matrices of TrigPoly: lists (rows).


def mat_mul(a: list[list[TrigPoly]], b: list[list[TrigPoly]]) -> list[list[TrigPoly]]:
    """Return the matrix product a·b."""
    return [[_sum([a[i][k] * b[k][j] for k in range(3)]) for j in range(3)] for i in range(3)]


def mat_vec(a: list[list[TrigPoly]], v: list[TrigPoly]) -> list[TrigPoly]:
    """Return a·v."""
    return [_sum([a[i][k] * v[k] for k in range(3)]) for i in range(3)]


def transpose(a: list[list[TrigPoly]]) -> list[list[TrigPoly]]:
    """Return aᵀ."""
    return [[a[j][i] for j in range(3)] for i in range(3)]


def dot(u: list[TrigPoly], v: list[TrigPoly]) -> TrigPoly:
    """Return u·v."""
    return _sum([u[i] * v[i] for i in range(3)])


def cross(u: list[TrigPoly], v: list[TrigPoly]) -> list[TrigPoly]:
    """Return u × v."""
    return [u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]]


def vec_add(u: list[TrigPoly], v: list[TrigPoly]) -> list[TrigPoly]:
    """Return u + v."""
    return [u[i] + v[i] for i in range(3)]


def _sum(polys: list[TrigPoly]) -> TrigPoly:
    out = polys[0]
    for p in polys[1:]:
        out = out + p
    return out
