"""Expression graphs: the one form every printer and the numpy evaluator walk.

A :class:`Graph` is a topologically ordered list of operations on float64 values, each
reading earlier operations only, and a list of outputs (one node per value asked for,
:data:`ZERO` for a value that is exactly 0.0 and never computed). Operations:

    ("in", k)        the k-th input (a joint variable, or a named parameter)
    ("num", x)       the number x (printers refuse one that is not finite)
    ("add", a, b)  ("sub", a, b)  ("mul", a, b)  ("div", a, b)
    ("neg", a)  ("cos", a)  ("sin", a)  ("sqrt", a)  ("abs", a)  ("cosh", a)  ("sinh", a)
    ("pow", a, b)    a to the power of node b (numpy's real power)

:class:`GraphBuilder` makes them: every operation is hash-consed (the same operation on
the same nodes is one node, so common subexpressions are shared as they are built), and
operations on numbers are folded. Nothing here prints or runs text.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

ZERO = -1  # the output index of an exact 0.0
UNARY = ("neg", "cos", "sin", "sqrt", "abs", "cosh", "sinh")
BINARY = ("add", "sub", "mul", "div", "pow")
KINDS = ("in", "num", *UNARY, *BINARY)
_FOLD = {
    "neg": lambda a: -a,
    "cos": math.cos,
    "sin": math.sin,
    "abs": abs,
    "cosh": math.cosh,
    "sinh": math.sinh,
}


class GraphError(ValueError):
    """An operation that is not one of :data:`KINDS`, or that reads a later node."""


@dataclass(frozen=True)
class Graph:
    """Operations in evaluation order and the outputs asked for (module docstring).

    Attributes:
        inputs: The inputs' names, in the order the operations ``("in", k)`` number them.
        ops: The operations; the arguments of each are earlier indices.
        outputs: One node index per output, or :data:`ZERO`.
    """

    inputs: tuple[str, ...]
    ops: tuple[tuple, ...]
    outputs: tuple[int, ...]

    def __post_init__(self) -> None:
        """Check that every operation is known and reads earlier nodes only.

        Raises:
            GraphError: An operation of another kind or shape, or an output of no node.
        """
        for k, op in enumerate(self.ops):
            kind = op[0] if isinstance(op, tuple) and op else None
            args = op[1:] if kind is not None else ()
            if kind == "in":
                ok = len(args) == 1 and type(args[0]) is int and 0 <= args[0] < len(self.inputs)
            elif kind == "num":
                ok = len(args) == 1 and type(args[0]) is float
            else:
                arity = 1 if kind in UNARY else 2 if kind in BINARY else -1
                ok = len(args) == arity and all(type(a) is int and 0 <= a < k for a in args)
            if not ok:
                raise GraphError(f"operation {k} {str(op)[:60]} is not allowed; kinds: {KINDS}")
        if any(
            not (type(o) is int and (o == ZERO or 0 <= o < len(self.ops))) for o in self.outputs
        ):
            raise GraphError("an output names no operation")

    def last_uses(self) -> list[int]:
        """Return, per node, the last operation that reads it (len(ops) for outputs)."""
        last = list(range(len(self.ops)))
        for k, op in enumerate(self.ops):
            if op[0] not in ("in", "num"):
                for a in op[1:]:
                    last[a] = k
        for o in self.outputs:
            if o != ZERO:
                last[o] = len(self.ops)
        return last

    def live(self) -> Graph:
        """Return the graph without the operations no output depends on."""
        keep = [False] * len(self.ops)
        for o in self.outputs:
            if o != ZERO:
                keep[o] = True
        for k in reversed(range(len(self.ops))):
            if keep[k] and self.ops[k][0] not in ("in", "num"):
                for a in self.ops[k][1:]:
                    keep[a] = True
        new: dict[int, int] = {}
        ops = []
        for k, op in enumerate(self.ops):
            if keep[k]:
                new[k] = len(ops)
                ops.append(op if op[0] in ("in", "num") else (op[0], *(new[a] for a in op[1:])))
        outputs = tuple(ZERO if o == ZERO else new[o] for o in self.outputs)
        return Graph(self.inputs, tuple(ops), outputs)


class GraphBuilder:
    """Hash-consed, constant-folded construction of a :class:`Graph`.

    Args:
        inputs: The inputs' names; ``self.input(k)`` is the node of input k.
    """

    def __init__(self, inputs: Sequence[str]) -> None:
        """Start an empty graph over ``inputs``."""
        self.inputs = tuple(inputs)
        self.ops: list[tuple] = []
        self._index: dict[tuple, int] = {}
        self._inputs = [self._op(("in", k)) for k in range(len(self.inputs))]

    def _op(self, op: tuple) -> int:
        node = self._index.get(op)
        if node is None:
            node = self._index[op] = len(self.ops)
            self.ops.append(op)
        return node

    def input(self, k: int) -> int:
        """Return the node of input ``k``."""
        return self._inputs[k]

    def number(self, node: int) -> float | None:
        """Return the value of a number node, None for any other node."""
        op = self.ops[node]
        return op[1] if op[0] == "num" else None

    def num(self, x: float) -> int:
        """Return the node of the number ``x`` (0.0 and −0.0 are one node)."""
        return self._op(("num", float(x) + 0.0))

    def unary(self, kind: str, a: int) -> int:
        """Return the node of ``kind`` (one of :data:`UNARY`) of node ``a``."""
        x = self.number(a)
        if x is not None and kind in _FOLD:
            try:
                return self.num(_FOLD[kind](x))
            except (OverflowError, ValueError):  # cosh(1e3), cos(inf): left to the evaluator
                pass
        if kind == "neg" and self.ops[a][0] == "neg":
            return self.ops[a][1]
        return self._op((kind, a))

    def add(self, a: int, b: int) -> int:
        """Return the node of a + b."""
        x, y = self.number(a), self.number(b)
        if x is not None and y is not None:
            return self.num(x + y)
        if x == 0.0:
            return b
        if y == 0.0:
            return a
        return self._op(("add", min(a, b), max(a, b)))

    def sub(self, a: int, b: int) -> int:
        """Return the node of a − b."""
        x, y = self.number(a), self.number(b)
        if x is not None and y is not None:
            return self.num(x - y)
        if y == 0.0:
            return a
        if x == 0.0:
            return self.unary("neg", b)
        return self._op(("sub", a, b))

    def mul(self, a: int, b: int) -> int:
        """Return the node of a · b."""
        x, y = self.number(a), self.number(b)
        if x is not None and y is not None:
            return self.num(x * y)
        if x is not None or y is not None:
            k, other = (x, b) if x is not None else (y, a)
            if k == 0.0:
                return self.num(0.0)
            if k == 1.0:
                return other
            if k == -1.0:
                return self.unary("neg", other)
        return self._op(("mul", min(a, b), max(a, b)))

    def scale(self, k: float, a: int) -> int:
        """Return the node of the number ``k`` times node ``a``."""
        return self.mul(self.num(k), a)

    def div(self, a: int, b: int) -> int:
        """Return the node of a / b."""
        y = self.number(b)
        if y == 1.0:
            return a
        return self._op(("div", a, b))

    def pow(self, a: int, b: int) -> int:
        """Return the node of a ** b (exponent 2 as a product, ½ as a square root)."""
        y = self.number(b)
        if y == 1.0:
            return a
        if y == 2.0:
            return self.mul(a, a)
        if y == 0.5:
            return self.unary("sqrt", a)
        return self._op(("pow", a, b))

    def sum(self, nodes: Sequence[int]) -> int:
        """Return the node of the sum of ``nodes`` (0.0 for none), added left to right."""
        total = self.num(0.0)
        for node in nodes:
            total = self.add(total, node)
        return total

    def graph(self, outputs: Sequence[int]) -> Graph:
        """Return the graph of ``outputs`` (a number node 0.0 becomes :data:`ZERO`)."""
        zero = self._index.get(("num", 0.0))
        outs = tuple(ZERO if o in (ZERO, zero) else o for o in outputs)
        return Graph(self.inputs, tuple(self.ops), outs).live()
