"""Polynomials in cos, sin and prismatic q: their algebra and their sympy form."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
import sympy as sp

from armdyn.symbolic.trigpoly import Space, TrigPoly
from armdyn.symbolic.trigsympy import compare_key, to_sympy

SPACES = {
    "revolute 3": (True, True, True),
    "mixed 4": (True, False, True, False),
    "prismatic 2": (False, False),
}


def rebuilt(expr: sp.Basic) -> sp.Basic:
    """Return ``expr`` built again bottom-up by sympy's own evaluation (canonical order)."""
    if not expr.args:
        return expr
    return expr.func(*[rebuilt(a) for a in expr.args])


def random_poly(space: Space, rng: np.random.Generator, terms: int) -> TrigPoly:
    """Return a polynomial of ``terms`` random monomials and coefficients (±1, integers,
    floats) over the space's slots."""
    out: dict = {}
    for _ in range(terms):
        mono = tuple(int(k) for k in rng.integers(0, 3, space.size))
        coef = rng.choice([1.0, -1.0, 2.0, -3.0, float(rng.normal()), float(rng.normal()) * 1e-3])
        out[mono] = out.get(mono, 0.0) + coef
    poly = space.const(0.0)
    for mono, coef in out.items():
        term = space.const(coef)
        for slot, power in enumerate(mono):
            for _ in range(power):
                term = term * space.var(slot)
        poly = poly + term
    return poly


@pytest.mark.parametrize("name", SPACES)
@pytest.mark.parametrize("seed", range(4))
def test_sympy_form_is_what_sympy_itself_builds(name, seed):
    """The sum and its products are built unevaluated; sympy's evaluation of the same
    arguments gives the identical expression (equality compares arguments in order)."""
    space = Space(SPACES[name])
    q = sp.symbols(f"q1:{len(SPACES[name]) + 1}")
    poly = random_poly(space, np.random.default_rng(seed), terms=40)
    expr = to_sympy(poly, q)
    again = rebuilt(expr)
    assert expr == again, f"{name} seed {seed}: argument order differs from sympy's"


def test_compare_key_orders_as_basic_compare():
    x, y = sp.symbols("x y")
    exprs = [
        sp.Integer(2),
        sp.Integer(-1),
        sp.Rational(1, 3),
        sp.Float(0.25),
        sp.Float(-7.5),
        sp.pi,
        x,
        y,
        x**2,
        y**3,
        sp.cos(x),
        sp.sin(x),
        sp.cos(y) ** 2,
        2 * x * sp.sin(y),
        sp.Float(0.5) * x * y,
        x * sp.cos(x),
        x + y,
        sp.tan(x),
    ]
    for a, b in itertools.product(exprs, repeat=2):
        want = a.compare(b)
        ka, kb = compare_key(a, {}), compare_key(b, {})
        got = (ka > kb) - (ka < kb)
        assert got == want, f"compare({a}, {b}) = {want}, the keys give {got}"


def test_sines_above_the_first_power_are_rewritten():
    space = Space((True,))
    c, s = space.var(0), space.var(1)
    q = sp.symbols("q1")
    got = to_sympy((s * s * s + c * c * s), [q])
    assert got == sp.sin(q), f"s³ + c²s = s, got {got}"
    assert to_sympy((s * s + c * c), [q]) == 1, "s² + c² = 1"


@pytest.mark.parametrize("name", SPACES)
def test_products_and_derivatives_evaluate_as_sympy_does(name):
    """a·b, a − b and ∂a/∂q_j of packed polynomials equal sympy's at random angles."""
    revolute = SPACES[name]
    space = Space(revolute)
    q = sp.symbols(f"q1:{len(revolute) + 1}")
    rng = np.random.default_rng(7)
    a, b = random_poly(space, rng, 12), random_poly(space, rng, 12)
    ea, eb = to_sympy(a, q), to_sympy(b, q)
    point = dict(zip(q, rng.uniform(-3, 3, len(q))))
    for label, got, want in [
        ("product", a * b, ea * eb),
        ("difference", a - b, ea - eb),
        *((f"d/dq{j + 1}", a.diff(j), sp.diff(ea, q[j])) for j in range(len(q))),
    ]:
        x, y = float(to_sympy(got, q).subs(point)), float(want.subs(point))
        assert abs(x - y) <= 1e-9 * max(1.0, abs(y)), f"{name} {label}: {x} != {y}"
