"""Polynomials in cos q_i, sin q_i (revolute joints) and q_i (prismatic joints).

The closed form of a URDF robot has float coefficients (the URDF's numbers) and is a
polynomial in c_i = cos q_i, s_i = sin q_i and prismatic q_i. Sympy's expand/simplify on
such expressions is slow; this module keeps them as dicts {monomial: coefficient} in a
canonical form (sin q_i appears at most to the first power: s_i² = 1 − c_i²), so exact
cancellations happen as they are computed and float round-off is chopped. A monomial is
one integer (its exponents packed), so products of monomials are sums of integers.
"""

from __future__ import annotations

from collections.abc import Sequence

Monomial = int  # packed exponents (Space)


BITS = 8  # bits of one variable's exponent in a packed monomial
_MASK = (1 << BITS) - 1


class Space:
    """The variables of one robot: slots of c_i, s_i (revolute) or q_i (prismatic).

    A monomial is packed into one integer, :data:`BITS` bits per slot (slot k's exponent
    is ``(m >> (BITS·k)) & 255``), so a product of monomials is the sum of their keys.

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
        # one bit per sin slot, set where its exponent is 2 or more (canonical ones are ≤ 1)
        self.sin_high = sum(2 << (BITS * s) for s in self.sin_slots)
        self.zero_mono: Monomial = 0
        self.factor_cache: dict[Monomial, list] = {}  # monomial -> sorted sympy factors
        self.factor_keys: dict = {}  # sympy factor -> compare_key

    def unit(self, slot: int) -> int:
        """Return the packed monomial of the one variable of ``slot``."""
        return 1 << (BITS * slot)

    def exponents(self, mono: Monomial) -> tuple[int, ...]:
        """Return the exponent of every slot of the packed ``mono``."""
        return tuple((mono >> (BITS * k)) & _MASK for k in range(self.size))

    def const(self, value: float) -> TrigPoly:
        """Return the constant polynomial ``value``."""
        value = float(value)
        return TrigPoly(self, {0: value} if value else {})

    def var(self, slot: int) -> TrigPoly:
        """Return the polynomial of one variable slot."""
        return TrigPoly(self, {self.unit(slot): 1.0})

    def reduce_into(self, mono: int, coef: float, out: dict) -> None:
        """Add coef·mono to ``out`` with every s² rewritten as 1 − c² (exponents ≤ 3)."""
        if not mono & self.sin_high:
            out[mono] = out.get(mono, 0.0) + coef
            return
        for s in self.sin_slots:
            if (mono >> (BITS * s)) & _MASK >= 2:
                less = mono - (2 << (BITS * s))
                self.reduce_into(less, coef, out)
                self.reduce_into(less + (2 << (BITS * (s - 1))), -coef, out)
                return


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
        get = out.get
        for mono, coef in other.terms.items():
            out[mono] = get(mono, 0.0) + coef
        return TrigPoly(self.space, out)

    def __sub__(self, other: TrigPoly) -> TrigPoly:
        """Return self − other."""
        out = dict(self.terms)
        get = out.get
        for mono, coef in other.terms.items():
            out[mono] = get(mono, 0.0) - coef
        return TrigPoly(self.space, out)

    def scale(self, factor: float) -> TrigPoly:
        """Return factor · self."""
        if factor == 0.0:
            return TrigPoly(self.space, {})
        factor = float(factor)
        return TrigPoly(self.space, {m: c * factor for m, c in self.terms.items()})

    def __mul__(self, other: TrigPoly) -> TrigPoly:
        """Return self · other, reduced to canonical form."""
        space = self.space
        high, reduce_into = space.sin_high, space.reduce_into
        out: dict[Monomial, float] = {}
        get = out.get
        right = list(other.terms.items())
        for m1, c1 in self.terms.items():
            for m2, c2 in right:
                mono = m1 + m2
                if mono & high:
                    reduce_into(mono, c1 * c2, out)
                else:
                    out[mono] = get(mono, 0.0) + c1 * c2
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
        reduce_into = space.reduce_into
        shift = BITS * slots[0]
        if len(slots) == 1:
            for mono, coef in self.terms.items():
                e = (mono >> shift) & _MASK
                if e:
                    reduce_into(mono - (1 << shift), coef * e, out)
            return TrigPoly(space, out)
        c_unit, s_unit = 1 << shift, 1 << (shift + BITS)
        for mono, coef in self.terms.items():
            a, b = (mono >> shift) & _MASK, (mono >> (shift + BITS)) & _MASK
            if a:
                reduce_into(mono - c_unit + s_unit, -coef * a, out)
            if b:
                reduce_into(mono - s_unit + c_unit, coef * b, out)
        return TrigPoly(space, out)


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
