"""Sympy expressions as graphs (codegen.sympy_), evaluated with numpy (codegen.evaluate),
against sympy's own arbitrary-precision evaluation."""

from __future__ import annotations

import tracemalloc

import numpy as np
import pytest
import sympy as sp

from armdyn.codegen.evaluate import evaluate
from armdyn.codegen.sympy_ import EvaluationError, from_sympy


def run(exprs, inputs, *values):
    """Return the values of ``exprs`` over the symbols ``inputs`` at ``values``."""
    shape = np.broadcast_shapes(*(np.shape(v) for v in values))
    return evaluate(from_sympy(exprs, inputs), values, shape)


x, y, z = sp.symbols("x y z")
POINTS = np.random.default_rng(5).uniform(-2.0, 2.0, (7, 3))  # rows of (x, y, z)

CASES = {
    "sum and product": 3 * x * y - sp.Rational(1, 3) * z + 2,
    "powers": x**2 * y**3 - z**-1 + (x * y) ** -2 + x**4,
    "trigonometry": sp.sin(x + y) * sp.cos(z) ** 2 - sp.cos(2 * x - sp.pi / 3),
    "pi, e and floats": sp.pi * x - sp.E * y**2 + sp.Float(9.81) * z,
    "fractional powers": sp.sqrt(x**2 + 1) + (y**2 + 2) ** sp.Rational(-3, 2) + (z**2) ** 0.25,
    "shared subtrees": (sp.sin(x) * y + 1) ** 2 + sp.cos(sp.sin(x) * y + 1) * (sp.sin(x) * y),
    "what sympy makes of roots and imaginary angles": sp.Abs(x) ** 3 + sp.cosh(y) * sp.sinh(z),
    "constant": sp.Integer(7),
    "input alone": y,
}


@pytest.mark.parametrize("name", CASES)
def test_values_equal_sympy_at_high_precision(name):
    expr = CASES[name]
    got = run([expr], [x, y, z], *POINTS.T)[0]
    assert got.shape == (len(POINTS),), f"{name}: shape {got.shape}"
    for row, value in zip(POINTS, got):
        exact = float(expr.evalf(30, subs=dict(zip((x, y, z), map(sp.Float, row)))))
        assert abs(value - exact) <= 1e-13 * max(1.0, abs(exact)), (
            f"{name} at {row}: {value!r} != {exact!r}"
        )


def test_several_expressions_share_their_subtrees_and_inputs_broadcast():
    common = sp.sin(x) * sp.cos(y)
    graph = from_sympy([common + z, sp.cos(common), common], [x, y, z])
    distinct = {sp.sin(x), sp.cos(y), common, common + z, sp.cos(common)}
    assert len(graph.ops) == 3 + len(distinct), f"sin(x)cos(y) made once: {graph.ops}"
    a, b, c = evaluate(graph, [np.array([0.1, 0.2]), 0.5, 3.0], (2,))
    want = np.sin([0.1, 0.2]) * np.cos(0.5)
    assert np.array_equal(c, want), f"sin(x)cos(y): {c} != {want}"
    assert np.array_equal(a, want + 3.0), f"sin(x)cos(y) + z: {a}"
    assert np.array_equal(b, np.cos(want)), f"cos(sin(x)cos(y)): {b}"


def test_a_negative_number_to_a_fractional_power_is_nan_and_infinities_stay():
    tiny = sp.Add(sp.pi, -3.141592653589793, evaluate=False)  # 0.0 in floating point
    root, inverse, finite, constant = run(
        [x**0.5, 1 / x, x - x**2, 1 / tiny], [x], np.array([-4.0, 0.0, 4.0])
    )
    assert np.isnan(root[0]) and root[2] == 2.0, f"sqrt: {root}"
    assert np.isposinf(inverse[1]) and inverse[2] == 0.25, f"1/x: {inverse}"
    assert np.array_equal(finite, [-20.0, 0.0, -12.0]), f"x - x²: {finite}"
    assert np.all(np.isposinf(constant)), f"1/(pi - 3.141592653589793): {constant}"


def test_whatever_the_solution_parser_accepts_evaluates_as_lambdify_does():
    """Random entries in the solution syntax (numbers, names, shorthands, + - * / ** and
    powers of powers, sin, cos): each parses, and evaluates as sympy.lambdify of it."""
    from armdyn.check.solution import parse_expression
    from armdyn.errors import SolutionError
    from armdyn.symbolic.notation import q_symbols, symbol

    rng = np.random.default_rng(11)
    leaves = ["q1", "q2", "q3", "c12", "s3", "c123", "L2", "r3", "m1", "Izz2", "g", "pi", "2"]
    leaves += ["0.5", "3", "(-1)"]

    def text(depth: int) -> str:
        if depth == 0 or rng.random() < 0.3:
            return str(rng.choice(leaves))
        kind = rng.integers(0, 5)
        if kind == 0:
            return f"{text(depth - 1)} + {text(depth - 1)}"
        if kind == 1:
            return f"{text(depth - 1)}*{text(depth - 1)}"
        if kind == 2:
            return f"({text(depth - 1)})/({text(depth - 1)})"
        if kind == 3:
            return f"({text(depth - 1)})**{rng.choice(['2', '3', '0.5', '(1/2)', '(-1)', '1.5'])}"
        return f"{rng.choice(['sin', 'cos'])}({text(depth - 1)})"

    q = q_symbols(3)
    names = ("L2", "r3", "m1", "Izz2", "g")
    values = {symbol(k): v for k, v in zip(names, (0.7, 0.3, 2.0, 0.1, -9.8))}
    Q = np.random.default_rng(3).uniform(-2.0, 2.0, (6, 3))
    compared, kinds = 0, set()
    for _ in range(600):
        source = text(4)
        try:
            expr = parse_expression(source, 3)
        except SolutionError:
            continue
        inputs = [*q, *values]
        got = run([expr], inputs, *Q.T, *values.values())[0]
        with np.errstate(all="ignore"):
            want = sp.lambdify(inputs, expr, "numpy")(*Q.T, *values.values())
        want = np.broadcast_to(np.asarray(want, dtype=complex), got.shape)
        want = np.where(want.imag == 0, want.real, np.nan)
        same = np.isclose(got, want, rtol=1e-9, atol=1e-12, equal_nan=True)
        assert same.all(), f"{source!r} parsed as {expr}: {got} != lambdify {want}"
        compared += 1
        kinds |= {type(a).__name__ for a in sp.preorder_traversal(expr)}
    assert compared > 400, f"only {compared} of 600 random entries parsed"
    assert "Abs" in kinds, f"no entry became an Abs (kinds seen: {sorted(kinds)})"


@pytest.mark.parametrize(
    ("expr", "inputs", "message"),
    [
        (sp.tan(x), [x], "cannot evaluate tan nodes; allowed: symbols, numbers"),
        (sp.exp(x) + 1, [x], "cannot evaluate exp nodes"),
        (x**y, [x, y], "power x**y has the exponent y, not a real number"),
        (x + z, [x], "symbol 'z' has no value"),
    ],
    ids=["tan", "exp", "symbolic exponent", "unknown symbol"],
)
def test_what_it_cannot_evaluate_is_refused(expr, inputs, message):
    with pytest.raises(EvaluationError) as info:
        from_sympy([expr], inputs)
    assert message in str(info.value), f"{expr}: {info.value}"


def test_wrong_number_of_values_is_refused():
    with pytest.raises(ValueError, match="1 inputs given; the graph takes 2"):
        evaluate(from_sympy([x + y], [x, y]), [1.0])


def test_intermediates_are_dropped_after_their_last_use():
    """A chain of 400 steps on arrays of 100,000 numbers (800 kB each) peaks at a few of
    them, not at the 320 MB that keeping every step would take."""
    expr = x  # built unevaluated: sympy's own checks recurse through deep trees
    for k in range(400):
        expr = sp.Add(sp.sin(expr, evaluate=False), k, evaluate=False)
    graph = from_sympy([expr], [x])
    values = np.linspace(0.0, 1.0, 100_000)
    tracemalloc.start()
    try:
        (got,) = evaluate(graph, [values], values.shape)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    want = values.copy()
    for k in range(400):
        want = np.sin(want) + k
    assert np.array_equal(got, want), "the chain's value"
    assert peak < 10 * values.nbytes, f"peak {peak / 1e6:.1f} MB for 0.8 MB arrays"
