"""Products of cos/sin of joint angles as sums: exact, against sympy's own product-to-sum."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
import sympy as sp

from armdyn.symbolic.fourier import powers, product_to_sum, trig_function

ANGLES = sp.symbols("q1:4", real=True)


def as_sympy(exponents) -> sp.Expr:
    return sp.Add(
        *[
            sp.Rational(p, q) * trig_function(kind, k, ANGLES[: len(exponents)])
            for p, q, kind, k in product_to_sum(tuple(exponents))
        ]
    )


@pytest.mark.parametrize(
    "exponents",
    [
        ((0, 0),),
        ((2, 0),),
        ((0, 2),),
        ((1, 1),),
        ((3, 2),),
        ((1, 0), (1, 0)),
        ((2, 1), (0, 3)),
        ((1, 1), (2, 0), (0, 1)),
        ((0, 0), (1, 0), (0, 2)),
    ],
)
def test_equals_the_product(exponents):
    product = sp.Integer(1)
    for (a, b), q in zip(exponents, ANGLES):
        product *= sp.cos(q) ** a * sp.sin(q) ** b
    got = as_sympy(exponents)
    rng = np.random.default_rng(len(exponents))
    for _ in range(5):
        at = {q: sp.Float(x, 30) for q, x in zip(ANGLES, rng.uniform(-3, 3, 3))}
        assert abs(float((got - product).subs(at).evalf(30))) < 1e-25, (
            f"{exponents}: {got} is not {product}"
        )
    assert sp.expand(sp.expand_trig(got) - sp.expand_trig(product)).equals(0), exponents


def test_canonical_terms_only():
    for exponents in itertools.product([(1, 1), (2, 0), (0, 1)], repeat=2):
        terms = product_to_sum(exponents)
        keys = [(kind, k) for _, _, kind, k in terms]
        assert len(keys) == len(set(keys)), f"{exponents}: one term per function"
        assert all(next((x for x in k if x), 0) >= 0 for _, k in keys), (
            f"{exponents}: first frequency positive"
        )


def test_powers_of_one_joint():
    assert powers(1, 0) == ((1, 1, 0), (-1, 1, 0)), "cos q = (z + 1/z)/2"
    assert sorted(powers(0, 1)) == [(-1, 0, 1), (1, 0, -1)], "sin q = (z − 1/z)/(2i)"
