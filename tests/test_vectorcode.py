"""Workspace code of armdyn.symbolic.vectorcode against sympy's own numpy evaluation."""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp

from armdyn.symbolic.vectorcode import Program

x, y, z = sp.symbols("x y z")
EXPRESSIONS = {
    "sum": x + y + z,
    "difference": x - 3 * y - z,
    "all negative": -x - y,
    "negated product": -x * y * z,
    "scaled product": sp.Rational(2, 7) * x * y,
    "square of a sum": (x + y) ** 2,
    "cube of a sum": (x + 2 * y) ** 3,
    "fourth power": z**4,
    "reciprocal": 1 / (1 + x * x),
    "inverse square": (2 + y) ** -2,
    "square root": sp.sqrt(2 + x * y),
    "other power": (3 + z) ** sp.Rational(3, 2),
    "trigonometry": sp.cos(x + y) * sp.sin(z) - sp.tan(x / 2),
    "nested": (x * (y + z * (x - y)) - sp.cos(2 * z)) / (2 + sp.sin(y) ** 2),
}


def run(program, work, out):
    """Execute the program on the workspace ``work`` (inputs in its first rows)."""
    names = ", ".join(f"w{k}" for k in range(program.rows))
    source = ["def run(W, out):", f"    {names}, *_ = W"]
    source += [f"    {line}" for line in program.lines]
    namespace = {"_np": np}
    exec("\n".join(source), namespace)  # our own generated code
    namespace["run"](work, out)
    return out


@pytest.mark.parametrize(("case", "expr"), EXPRESSIONS.items(), ids=list(EXPRESSIONS))
def test_expression_equals_sympy_lambdify(case, expr):
    rng = np.random.default_rng(3)
    m = 257
    prog = Program()
    for s in (x, y, z):
        prog.input(s)
    prog.output("out[0]", expr)
    work = np.empty((prog.rows, m))
    work[:3] = rng.uniform(0.2, 1.5, (3, m))
    inputs = work[:3].copy()
    out = np.zeros((1, m))
    run(prog, work, out)
    want = sp.lambdify((x, y, z), expr, "numpy")(*inputs)
    assert np.allclose(out[0], want, rtol=1e-14, atol=0), f"{case}: {expr}"


def test_rows_are_reused_once_released():
    prog = Program()
    prog.input(x)
    for k in range(50):  # a chain: each step reads only the one before
        s = sp.Symbol(f"t{k}")
        prog.define(s, (sp.Symbol(f"t{k - 1}") if k else x) * 1.5 + 1)
        if k:
            prog.release(sp.Symbol(f"t{k - 1}"))
    assert prog.rows <= 3, f"a 50-step chain needs at most 3 rows, used {prog.rows}"


def test_a_power_never_overwrites_its_base_early():
    prog = Program()
    prog.input(x)
    prog.output("out[0]", (x + 1) ** 3 + (x + 1) ** 2)
    work = np.empty((prog.rows, 5))
    work[0] = np.arange(5.0)
    out = np.zeros((1, 5))
    run(prog, work, out)
    base = np.arange(5.0) + 1
    assert np.array_equal(out[0], base**3 + base**2), f"(x+1)³ + (x+1)² at 0…4: {out[0]}"


def test_unknown_functions_are_refused():
    prog = Program()
    prog.input(x)
    with pytest.raises(NotImplementedError, match="no vectorised form for exp"):
        prog.output("out[0]", sp.exp(x))
