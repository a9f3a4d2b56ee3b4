"""JavaScript rules of the printer: the explorer page's closed form.

:func:`function_source` prints a :class:`~armdyn.codegen.graph.Graph` whose inputs are
the n joint values and whose outputs are M (row-major), B, C, G flat (the graph of
:func:`armdyn.codegen.closed.closed_form_graph`) as one JavaScript function expression

    function (q, w, out) { w[0] = Math.cos(q[0]); …; w[3] = w[1] * w[2]; out[4] = w[3]; }

``q`` holds the n joint values, ``w`` is a Float64Array workspace of :attr:`JsCode.rows`
numbers and ``out`` a zero-filled Float64Array of :attr:`JsCode.size` numbers, the graph's
outputs in order; outputs that are exactly 0.0 (:data:`~armdyn.codegen.graph.ZERO`) are
never written. Each operation is one statement into a workspace slot, and a slot is
reused once the last reader of its node has run (:meth:`Graph.last_uses`), so ``rows`` is
the graph's widest cut rather than its length. The text holds the names ``q``, ``w``,
``out``, the functions of :attr:`JsPrinter.FUNCTIONS` and ``Math.pow``, and numbers
printed from finite floats (``repr``, which round-trips): no name or string of any input.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from armdyn.codegen.closed import closed_form_graph
from armdyn.codegen.graph import Graph
from armdyn.codegen.printer import TextPrinter, walk


@dataclass(frozen=True)
class JsCode:
    """A generated JavaScript closed form.

    Attributes:
        n: Number of joints.
        rows: Length of the workspace ``w`` the function needs.
        size: Length of ``out``: n² + n·n(n−1)/2 + n² + n.
        source: ``function (q, w, out) {…}``, an expression (no name bound).
    """

    n: int
    rows: int
    size: int
    source: str

    def __post_init__(self) -> None:
        """Check the sizes.

        Raises:
            ValueError: ``size`` is not that of M, B, C, G of n joints, or ``rows`` < 0.
        """
        p = self.n * (self.n - 1) // 2
        if self.n < 1 or self.size != 2 * self.n * self.n + self.n * p + self.n:
            raise ValueError(f"JsCode: size {self.size} does not fit n = {self.n}")
        if self.rows < 0:
            raise ValueError(f"JsCode: {self.rows} workspace rows")


class JsPrinter(TextPrinter):
    """JavaScript statements ``w[slot] = …;`` with slots reused after a node's last use.

    Args:
        graph: The graph to be walked (its operations and last uses choose the slots).
    """

    FUNCTIONS = {
        "cos": "Math.cos",
        "sin": "Math.sin",
        "sqrt": "Math.sqrt",
        "abs": "Math.abs",
        "cosh": "Math.cosh",
        "sinh": "Math.sinh",
    }
    POWER = "Math.pow({a}, {b})"

    def __init__(self, graph: Graph) -> None:
        """Start with an empty workspace."""
        super().__init__()
        self.ops = graph.ops
        self.last = graph.last_uses()
        self.slots: dict[int, int] = {}  # node: its slot, while the node is still read
        self.free: list[int] = []
        self.rows = 0

    def input(self, k: int) -> str:
        """Return the JavaScript expression of joint ``k`` (0-based)."""
        return f"q[{k}]"

    def name(self, k: int) -> str:
        """Return the slot of node ``k``: a freed one (an argument's, read last here) or new."""
        for a in sorted(set(self.ops[k][1:])):
            if self.last[a] == k and a in self.slots:
                self.free.append(self.slots.pop(a))
        if self.free:
            slot = self.free.pop()
        else:
            slot, self.rows = self.rows, self.rows + 1
        self.slots[k] = slot
        return f"w[{slot}]"

    def statement(self, name: str, expression: str) -> str:
        """Return ``name = expression;``."""
        return f"{name} = {expression};"


def function_source(graph: Graph) -> JsCode:
    """Return ``graph`` printed as the page's ``function (q, w, out)`` (module docstring).

    Args:
        graph: Inputs the n joints; outputs M (row-major), B, C, G flat.

    Raises:
        GraphError: The graph holds a number that is not finite.
        ValueError: Its outputs are not M, B, C, G of its n inputs.
    """
    printer = JsPrinter(graph)
    values = walk(graph, printer)
    writes = [f"out[{row}] = {value};" for row, value in enumerate(values) if value is not None]
    source = "\n".join(["function (q, w, out) {", *printer.lines, *writes, "}"])
    return JsCode(n=len(graph.inputs), rows=printer.rows, size=len(graph.outputs), source=source)


def closed_form_js(robot: object, progress: Callable[[str], None] | None = None) -> JsCode:
    """Return the JavaScript closed form of ``robot`` (a :class:`~armdyn.robot.model.Robot`).

    Its numbers (parameters, gravity) are in the text; the graph is
    :func:`armdyn.codegen.closed.closed_form_graph`'s, the one every engine evaluates.
    """
    return function_source(closed_form_graph(robot, progress))
