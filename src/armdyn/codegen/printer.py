"""The one walk over an expression graph, and the base class of every language's rules.

:func:`walk` visits a :class:`~armdyn.codegen.graph.Graph`'s operations in order and asks
a :class:`Printer` for each one's value: a text printer (C, numpy, JAX, JavaScript)
returns the expression's text and binds it to a temporary (one statement a node, numbers
and inputs written inline); the CasADi printer returns CasADi expressions instead. What
reaches a text is the language's operators, its temporaries' names and numbers printed
from finite floats (``repr``, which round-trips): no name or string of any input.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod

from armdyn.codegen.graph import BINARY, ZERO, Graph, GraphError


class Printer(ABC):
    """How one language writes the graph's operations (subclass per language)."""

    @abstractmethod
    def number(self, x: float) -> object:
        """Return the value of the finite number ``x``."""

    @abstractmethod
    def input(self, k: int) -> object:
        """Return the value of input ``k``."""

    @abstractmethod
    def unary(self, kind: str, a: object) -> object:
        """Return the value of ``kind`` (graph.UNARY) of ``a``."""

    @abstractmethod
    def binary(self, kind: str, a: object, b: object) -> object:
        """Return the value of ``kind`` (graph.BINARY) of ``a`` and ``b``."""

    def bind(self, k: int, value: object) -> object:
        """Return what later operations read for node ``k`` of value ``value``."""
        return value


class TextPrinter(Printer):
    """A printer of statements ``name = expression``, one per operation.

    Subclasses set :attr:`FUNCTIONS` (graph kind: the language's function), :attr:`INFIX`
    and write :meth:`statement`; temporaries are named ``t0``, ``t1``, … .
    """

    FUNCTIONS: dict[str, str] = {}
    INFIX = {"add": "+", "sub": "-", "mul": "*", "div": "/"}
    POWER = "{a} ** {b}"

    def __init__(self) -> None:
        """Start with no statements."""
        self.lines: list[str] = []

    def number(self, x: float) -> str:
        """Return ``x`` as a literal, negative ones in parentheses.

        Raises:
            GraphError: ``x`` is not finite.
        """
        if not math.isfinite(x):
            raise GraphError(f"the number {x!r} cannot be printed; finite numbers can")
        text = repr(float(x))
        return f"({text})" if text.startswith("-") else text

    def unary(self, kind: str, a: str) -> str:
        """Return ``-a`` or the language's function of ``a``."""
        return f"-{a}" if kind == "neg" else f"{self.FUNCTIONS[kind]}({a})"

    def binary(self, kind: str, a: str, b: str) -> str:
        """Return ``a op b`` (or the language's power)."""
        if kind == "pow":
            return self.POWER.format(a=a, b=b)
        return f"{a} {self.INFIX[kind]} {b}"

    def name(self, k: int) -> str:
        """Return the temporary of node ``k``."""
        return f"t{k}"

    @abstractmethod
    def statement(self, name: str, expression: str) -> str:
        """Return the statement that binds ``name`` to ``expression``."""

    def bind(self, k: int, value: str) -> str:
        """Emit ``t<k> = value`` and return its name."""
        name = self.name(k)
        self.lines.append(self.statement(name, value))
        return name


def walk(graph: Graph, printer: Printer) -> list[object]:
    """Return the value of every output of ``graph`` (None for :data:`ZERO`).

    Numbers and inputs are the printer's :meth:`~Printer.number` and
    :meth:`~Printer.input`, never bound; every other operation is bound once
    (:meth:`~Printer.bind`), arguments first.
    """
    values: list[object] = []
    for k, op in enumerate(graph.ops):
        kind = op[0]
        if kind == "num":
            value = printer.number(op[1])
        elif kind == "in":
            value = printer.input(op[1])
        elif kind in BINARY:
            value = printer.bind(k, printer.binary(kind, values[op[1]], values[op[2]]))
        else:
            value = printer.bind(k, printer.unary(kind, values[op[1]]))
        values.append(value)
    return [None if o == ZERO else values[o] for o in graph.outputs]
