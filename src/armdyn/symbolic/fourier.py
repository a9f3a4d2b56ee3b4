"""Products of cosines and sines of joint angles as sums of cos/sin of angle combinations.

Π_j cos^{a_j}(q_j) sin^{b_j}(q_j) = Σ_k c_k cos(k·q) + s_k sin(k·q) with integer frequency
vectors k, computed exactly from z = e^{iq} (cos q = (z + 1/z)/2, sin q = (z − 1/z)/(2i)):
each joint's factor is a short Laurent polynomial with integer coefficients over 2^(a+b),
and the product over joints runs over every combination of their frequencies. So c23 =
cos(q2 + q3) appears where the solution set has it, and the form is canonical: equal functions
give equal sums.
"""

from __future__ import annotations

from functools import lru_cache
from itertools import product

import sympy as sp


@lru_cache(maxsize=None)
def powers(a: int, b: int) -> tuple[tuple[int, int, int], ...]:
    """Return cos^a(q) sin^b(q) · 2^(a+b) as ((k, re, im), …): Σ (re + i·im) e^{ikq}.

    From cos q = (z + 1/z)/2 and sin q = (z − 1/z)/(2i), z = e^{iq}: the integer
    coefficients of (z + 1/z)^a (z − 1/z)^b, times (−i)^b.
    """
    coeffs = {0: 1}
    for sign in [1] * a + [-1] * b:
        out: dict[int, int] = {}
        for k, c in coeffs.items():
            out[k + 1] = out.get(k + 1, 0) + c
            out[k - 1] = out.get(k - 1, 0) + sign * c
        coeffs = out
    unit = [(1, 0), (0, -1), (-1, 0), (0, 1)][b % 4]  # (−i)^b
    return tuple((k, c * unit[0], c * unit[1]) for k, c in coeffs.items() if c)


@lru_cache(maxsize=None)
def product_to_sum(exponents: tuple[tuple[int, int], ...]) -> tuple:
    """Return Π cos^a(q) sin^b(q) over the joints as ((p, q, kind, k), …): Σ p/q · f.

    f is cos(k·q) (kind ``"c"``), sin(k·q) (``"s"``) or 1 (``"1"``). Each factor is a sum
    over frequencies of e^{ikq} (:func:`powers`); their product runs over every
    combination of frequencies k, and the real function is
    Σ 2 Re(c_k) cos(k·q) − 2 Im(c_k) sin(k·q) over the k whose first nonzero component is
    positive (plus c_0).
    """
    den = 2 ** sum(a + b for a, b in exponents)
    out = []
    for combo in product(*(powers(a, b) for a, b in exponents)):
        k = tuple(term[0] for term in combo)
        first = next((x for x in k if x), 0)
        if first < 0:
            continue
        re, im = 1, 0
        for _, r, i in combo:
            re, im = re * r - im * i, re * i + im * r
        if first == 0:
            if re:
                out.append((re, den, "1", k))
            continue
        if re:
            out.append((2 * re, den, "c", k))
        if im:
            out.append((-2 * im, den, "s", k))
    return tuple(out)


def trig_function(kind: str, k: tuple[int, ...], angles: tuple[sp.Symbol, ...]) -> sp.Expr:
    """Return cos(k·q), sin(k·q) or 1."""
    if kind == "1":
        return sp.Integer(1)
    angle = sp.Add(*[x * q for x, q in zip(k, angles)])
    return sp.cos(angle) if kind == "c" else sp.sin(angle)
