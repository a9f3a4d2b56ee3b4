"""A graph evaluated with numpy operations directly: no text is printed or run.

:func:`evaluate` walks a :class:`~armdyn.codegen.graph.Graph` in order, one numpy ufunc
per operation on whole arrays, and drops each intermediate after its last use, so the
memory held is the graph's widest cut times the batch. It is the closed form's engine
where no C compiler is installed, and it evaluates solution entries and symbolic
derivations (through :func:`armdyn.codegen.sympy_.from_sympy`). A negative number to a
fractional power is NaN (numpy's real power), a division by zero ±inf.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from armdyn.codegen.graph import ZERO, Graph

_UNARY = {
    "neg": np.negative,
    "cos": np.cos,
    "sin": np.sin,
    "sqrt": np.sqrt,
    "abs": np.abs,
    "cosh": np.cosh,
    "sinh": np.sinh,
}
_BINARY = {
    "add": np.add,
    "sub": np.subtract,
    "mul": np.multiply,
    "div": np.divide,
    "pow": np.power,
}


def evaluate(graph: Graph, inputs: Sequence[object], shape: tuple[int, ...] = ()) -> np.ndarray:
    """Return the graph's outputs at ``inputs``, stacked: shape (outputs, *shape).

    Args:
        graph: The graph.
        inputs: One value per graph input, each a number or an array broadcasting to
            ``shape``.
        shape: The shape of each output (that of the inputs broadcast together).
    """
    if len(inputs) != len(graph.inputs):
        raise ValueError(f"{len(inputs)} inputs given; the graph takes {len(graph.inputs)}")
    out = np.zeros((len(graph.outputs), *shape))
    wanted: dict[int, list[int]] = {}
    for row, node in enumerate(graph.outputs):
        if node != ZERO:
            wanted.setdefault(node, []).append(row)
    last = graph.last_uses()
    drops: list[list[int]] = [[] for _ in graph.ops]
    for node, k in enumerate(last):
        if k < len(graph.ops) and graph.ops[node][0] not in ("in", "num"):
            drops[k].append(node)
    values: dict[int, object] = {}
    with np.errstate(all="ignore"):
        for k, op in enumerate(graph.ops):
            kind = op[0]
            if kind == "in":
                value = np.asarray(inputs[op[1]], dtype=float)
            elif kind == "num":
                value = op[1]
            elif kind in _UNARY:
                value = _UNARY[kind](values[op[1]])
            else:
                value = _BINARY[kind](values[op[1]], values[op[2]])
            values[k] = value
            for row in wanted.get(k, ()):
                out[row] = value
            for node in drops[k]:
                del values[node]
    return out
