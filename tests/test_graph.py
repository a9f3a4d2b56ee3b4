"""Expression graphs (armdyn.codegen.graph): hash-consing, folding, validation, live()."""

from __future__ import annotations

import math

import numpy as np
import pytest

from armdyn.codegen.evaluate import evaluate
from armdyn.codegen.graph import ZERO, Graph, GraphBuilder, GraphError


def test_the_same_operation_on_the_same_nodes_is_one_node():
    g = GraphBuilder(["x", "y"])
    x, y = g.input(0), g.input(1)
    assert g.add(x, y) == g.add(y, x) and g.mul(x, y) == g.mul(y, x), "+ and * commute"
    assert g.sub(x, y) != g.sub(y, x) and g.div(x, y) != g.div(y, x), "- and / do not"
    assert g.unary("cos", x) == g.unary("cos", x) != g.unary("sin", x), "cos(x) once"
    assert g.num(0.0) == g.num(-0.0) and g.num(2) == g.num(2.0), "one node per number"
    before = len(g.ops)
    g.add(g.mul(x, y), g.unary("cos", x))
    g.add(g.mul(y, x), g.unary("cos", x))
    assert len(g.ops) == before + 1, f"x·y + cos x built twice: {len(g.ops) - before} new ops"


def test_operations_on_numbers_and_units_are_folded():
    g = GraphBuilder(["x"])
    x, zero, one = g.input(0), g.num(0.0), g.num(1.0)
    folded = {
        "2 + 3": (g.add(g.num(2.0), g.num(3.0)), g.num(5.0)),
        "7 - 2": (g.sub(g.num(7.0), g.num(2.0)), g.num(5.0)),
        "2 · 2.5": (g.mul(g.num(2.0), g.num(2.5)), g.num(5.0)),
        "cos 0": (g.unary("cos", zero), one),
        "x + 0": (g.add(x, zero), x),
        "0 + x": (g.add(zero, x), x),
        "x - 0": (g.sub(x, zero), x),
        "0 - x": (g.sub(zero, x), g.unary("neg", x)),
        "x · 1": (g.mul(x, one), x),
        "x · 0": (g.mul(x, zero), zero),
        "x · -1": (g.mul(x, g.num(-1.0)), g.unary("neg", x)),
        "--x": (g.unary("neg", g.unary("neg", x)), x),
        "x / 1": (g.div(x, one), x),
        "x ** 1": (g.pow(x, one), x),
        "x ** 2": (g.pow(x, g.num(2.0)), g.mul(x, x)),
        "x ** 0.5": (g.pow(x, g.num(0.5)), g.unary("sqrt", x)),
        "sum of none": (g.sum([]), zero),
    }
    for case, (got, want) in folded.items():
        assert got == want, f"{case}: node {g.ops[got]}, not {g.ops[want]}"
    big = g.unary("cosh", g.num(1e3))
    assert g.ops[big][0] == "cosh", "cosh(1000) overflows: left to the evaluator, not folded"
    assert np.isposinf(evaluate(g.graph([big]), [0.0])[0]), "cosh(1000) evaluates to inf"


def test_number_outputs_of_zero_become_ZERO_and_live_drops_the_rest():
    g = GraphBuilder(["x", "y"])
    x, y = g.input(0), g.input(1)
    g.unary("sin", g.mul(x, y))  # used by no output
    kept = g.add(g.unary("cos", x), y)
    graph = g.graph([kept, g.num(0.0), g.mul(x, g.num(0.0)), g.num(3.0)])
    assert graph.outputs[1:3] == (ZERO, ZERO), f"0.0 outputs are ZERO: {graph.outputs}"
    kinds = [op[0] for op in graph.ops]
    assert "sin" not in kinds and "mul" not in kinds, f"sin(x·y) is dropped: {graph.ops}"
    assert graph.live() == graph, "live() of a live graph is itself"
    values = evaluate(graph, [0.5, 2.0])
    assert values.tolist() == [math.cos(0.5) + 2.0, 0.0, 0.0, 3.0], f"values {values}"


BAD = {
    "an unknown kind": [("in", 0), ("exec", 0)],
    "a later node": [("in", 0), ("add", 0, 2), ("neg", 0)],
    "itself": [("in", 0), ("neg", 1)],
    "too many arguments": [("in", 0), ("neg", 0, 0)],
    "too few arguments": [("in", 0), ("add", 0)],
    "an int as a number": [("num", 1)],
    "a string as a number": [("num", "1.0")],
    "an input out of range": [("in", 1)],
    "a negative input": [("in", -1)],
    "a float index": [("in", 0), ("cos", 0.5)],
    "a string index": [("in", 0), ("cos", "0")],
    "a string input": [("in", "0")],
    "an empty operation": [()],
}


@pytest.mark.parametrize("case", list(BAD))
def test_an_operation_of_another_shape_is_refused(case):
    with pytest.raises(GraphError, match="is not allowed; kinds: "):
        Graph(("x",), tuple(BAD[case]), (0,))


@pytest.mark.parametrize("outputs", [(1,), (-2,), (0, 5)], ids=str)
def test_an_output_naming_no_operation_is_refused(outputs):
    with pytest.raises(GraphError, match="an output names no operation"):
        Graph(("x",), (("in", 0),), outputs)
