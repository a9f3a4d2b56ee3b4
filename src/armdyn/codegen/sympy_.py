"""Sympy expressions as a graph: one walk over their trees, shared subtrees once.

:func:`from_sympy` turns expressions (a solution's entries, a symbolic derivation's M, B,
C, G) into a :class:`~armdyn.codegen.graph.Graph` over the given symbols, which
:func:`armdyn.codegen.evaluate.evaluate` evaluates and the text printers print: nothing
of the expressions is printed as text and run. Supported nodes: symbols (the inputs),
numbers, π and e, ``+``, ``*``, powers with a real numeric exponent, sin and cos, and
Abs, cosh and sinh (which sympy makes of some allowed solution text, such as
``(r3^2)^0.5`` and ``cos(q1*(-1)^(1/2))``).
"""

from __future__ import annotations

from collections.abc import Sequence

import sympy as sp

from armdyn.codegen.graph import Graph, GraphBuilder
from armdyn.errors import ArmdynError

_FUNCTIONS = {sp.sin: "sin", sp.cos: "cos", sp.Abs: "abs", sp.cosh: "cosh", sp.sinh: "sinh"}
ALLOWED = ["symbols", "numbers", "pi", "E", "+", "*", "**", "sin", "cos", "Abs", "cosh", "sinh"]


class EvaluationError(ArmdynError):
    """An expression holds a node that has no graph operation, or a symbol with no value."""


def _children(node: sp.Basic) -> tuple[sp.Basic, ...]:
    if node.is_Pow:
        return (node.base,)
    if node.is_Add or node.is_Mul or node.func in _FUNCTIONS:
        return node.args
    return ()


def _number(node: sp.Basic) -> float:
    try:
        return float(node)
    except (TypeError, ValueError):  # zoo, nan, complex numbers
        raise EvaluationError(
            f"the number {str(node)[:40]} is not a real number; allowed: real numbers",
            value=str(node)[:40],
            allowed="real numbers",
        ) from None


def _node(g: GraphBuilder, node: sp.Basic, args: list[int], inputs: dict) -> int:
    if node in inputs:
        return g.input(inputs[node])
    if node.is_Number or node.is_NumberSymbol:
        return g.num(_number(node))
    if node.is_Add:
        return g.sum(args)
    if node.is_Mul:
        product = args[0]
        for a in args[1:]:
            product = g.mul(product, a)
        return product
    if node.is_Pow:
        if not (node.exp.is_number and node.exp.is_real):
            raise EvaluationError(
                f"power {str(node)[:60]} has the exponent {str(node.exp)[:40]}, not a real "
                "number; allowed: numeric exponents",
                value=str(node.exp)[:40],
                allowed="numeric exponents",
            )
        exponent = _number(node.exp)
        if exponent == -1.0:
            return g.div(g.num(1.0), args[0])
        return g.pow(args[0], g.num(exponent))
    if node.func in _FUNCTIONS:
        return g.unary(_FUNCTIONS[node.func], args[0])
    if node.is_Symbol:
        raise EvaluationError(
            f"symbol '{str(node)[:40]}' has no value; allowed: the inputs", value=str(node)[:40]
        )
    raise EvaluationError(
        f"cannot evaluate {type(node).__name__} nodes; allowed: {', '.join(ALLOWED)}",
        value=type(node).__name__,
        allowed=ALLOWED,
    )


def from_sympy(exprs: Sequence[object], inputs: Sequence[sp.Symbol]) -> Graph:
    """Return the graph of ``exprs`` over the symbols ``inputs`` (iterative: no recursion).

    Raises:
        EvaluationError: A node other than the supported ones, a non-numeric exponent,
            or a symbol that is not among ``inputs``.
    """
    g = GraphBuilder([str(s) for s in inputs])
    index = {s: k for k, s in enumerate(inputs)}
    done: dict[sp.Basic, int] = {}
    outputs = []
    for expr in map(sp.sympify, exprs):
        stack: list[tuple[sp.Basic, bool]] = [(expr, False)]
        while stack:
            node, ready = stack.pop()
            if node in done:
                continue
            children = () if node in index else _children(node)
            if ready or not children:
                done[node] = _node(g, node, [done[c] for c in children], index)
            else:
                stack.append((node, True))
                stack.extend((c, False) for c in children if c not in done)
        outputs.append(done[expr])
    return g.graph(outputs)
