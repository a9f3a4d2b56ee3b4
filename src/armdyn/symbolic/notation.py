"""The solution set's symbols (L1, Izz3, c12), shared by the derivation and the solution parser.

Names (1-based, DESIGN.md): q1…qn, L1…, r1…, m1…, Izz1…, g (planar arms); a1…, d1…, rx1,
ry1, rz1 …, Ixx1, Iyy1, Izz1, Ixy1, Ixz1, Iyz1 … (arms from DH tables); the shorthands cN…/sN…
stand for cos/sin of the sum of the named joints (c12 = cos(q1 + q2), s123 =
sin(q1 + q2 + q3)). For n ≥ 10 the digit strings are ambiguous, so shorthands are only
defined for arms of up to 9 joints.
"""

from __future__ import annotations

import re
from functools import lru_cache

import sympy as sp

_SHORTHAND = re.compile(r"^([cs])([1-9]+)$")
_INDEXED = re.compile(r"^(q|L|r|m|Izz|a|d|rx|ry|rz|Ixx|Iyy|Ixy|Ixz|Iyz)([1-9][0-9]*)$")
KINDS = ("q", "L", "r", "m", "Izz")
DH_KINDS = ("a", "d", "m", "rx", "ry", "rz", "Ixx", "Iyy", "Izz", "Ixy", "Ixz", "Iyz")
_REAL = ("q", "r", "a", "d", "rx", "ry", "rz", "Ixy", "Ixz", "Iyz")


@lru_cache(maxsize=None)
def symbol(name: str) -> sp.Symbol:
    """Return the sympy symbol of a name (``q2``, ``L1``, ``Izz3``, ``g``).

    Joint variables, g, r, the DH offsets a and d, the centre of mass rx, ry, rz and the
    products of inertia are real; lengths L, masses and moments of inertia positive.
    """
    m = _INDEXED.match(name)
    if name == "g" or (m and m.group(1) in _REAL):
        return sp.Symbol(name, real=True)
    if m:
        return sp.Symbol(name, positive=True)
    raise KeyError(name)


def q_symbols(n: int) -> tuple[sp.Symbol, ...]:
    """Return (q1, …, qn)."""
    return tuple(symbol(f"q{i}") for i in range(1, n + 1))


def parameter_symbols(n: int) -> dict[str, tuple[sp.Symbol, ...]]:
    """Return {"L": (L1…Ln), "r": …, "m": …, "Izz": …}."""
    return {k: tuple(symbol(f"{k}{i}") for i in range(1, n + 1)) for k in KINDS[1:]}


def shorthand(name: str, n: int) -> sp.Expr | None:
    """Return cos/sin(q_a + q_b + …) for a shorthand like ``c12`` or ``s3``, else None.

    The digits must name distinct joints 1…n in increasing order (``c21`` is refused).
    """
    m = _SHORTHAND.match(name)
    if not m or n > 9:
        return None
    digits = [int(d) for d in m.group(2)]
    if any(d > n for d in digits) or digits != sorted(set(digits)):
        return None
    angle = sum(symbol(f"q{d}") for d in digits)
    return sp.cos(angle) if m.group(1) == "c" else sp.sin(angle)


def known_symbol(name: str, n: int) -> sp.Expr | None:
    """Return the expression a name stands for in an n-joint solution file, or None."""
    if name == "g":
        return symbol("g")
    if name == "pi":
        return sp.pi
    m = _INDEXED.match(name)
    if m:
        return symbol(name) if int(m.group(2)) <= n else None
    return shorthand(name, n)


def allowed_names(n: int) -> str:
    """Describe the allowed names of an n-joint solution file, for error messages."""
    return (
        f"q1…q{n}, L1…L{n}, r1…r{n}, m1…m{n}, Izz1…Izz{n}, g, pi, "
        f"c/s shorthands such as c1, s12 (joints 1…{n}), sin, cos; for DH arms also "
        f"a1…a{n}, d1…d{n}, rx1, ry1, rz1 …, Ixx1, Iyy1, Ixy1, Ixz1, Iyz1 …"
    )
