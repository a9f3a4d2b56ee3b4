"""JavaScript source of a robot's closed form: one more target of the code generator.

:func:`armdyn.symbolic.codegen.batch_parts` gives the common-subexpression-eliminated
entries that the numpy ``batch`` is printed from, as (definitions, outputs); this module
prints the same (definitions, outputs) as one JavaScript function

    function (q, w, out) { w[0] = q[0]; …; w[7] = Math.cos(w[0]); …; out[4] = w[7]*w[9]; }

``q`` holds the n joint values, ``w`` is a Float64Array workspace of :attr:`JsCode.rows`
numbers and ``out`` a zero-filled Float64Array of M (row-major), B, C, G (the layout of
codegen's ``single``); entries identically 0 are never written. The text holds numbers
(every float with 17 significant digits), the names ``q``, ``w``, ``out`` and the
functions ``Math.cos``, ``Math.sin``, ``Math.tan``, ``Math.sqrt`` and ``Math.pow`` only:
every sympy symbol becomes a workspace slot (a new one at each definition, so a symbol
defined again never overwrites a slot still in use), and a symbol that is neither a joint
nor defined before use, or a function outside that list, is refused. URDF robots'
entries come in the numpy batch's shared nested form
(:mod:`armdyn.symbolic.treecode`).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

import sympy as sp
from sympy.printing.jscode import JavascriptCodePrinter
from sympy.printing.precedence import precedence

FUNCTIONS = {"cos": "Math.cos", "sin": "Math.sin", "tan": "Math.tan"}
_TARGET = re.compile(r"^([MBCG])\[:, (\d+)(?:, (\d+))?\]$")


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
        """Check the sizes."""
        p = self.n * (self.n - 1) // 2
        if self.n < 1 or self.size != 2 * self.n * self.n + self.n * p + self.n:
            raise ValueError(f"JsCode: size {self.size} does not fit n = {self.n}")
        if self.rows < self.n:
            raise ValueError(f"JsCode: {self.rows} workspace rows < n = {self.n}")


class _Printer(JavascriptCodePrinter):
    """Prints symbols as workspace slots, floats exactly, small powers as products."""

    def __init__(self, slots: dict[sp.Symbol, int]) -> None:
        super().__init__({"strict": False})
        self.slots = slots

    def _print_Symbol(self, expr: sp.Symbol) -> str:
        if expr not in self.slots:
            raise ValueError(f"jscode: symbol {expr.name!r} is used before it is defined")
        return f"w[{self.slots[expr]}]"

    def _number(self, value: float) -> str:
        if not math.isfinite(value):
            raise ValueError(f"jscode: the number {value} is not finite")
        text = repr(value)
        return f"({text})" if value < 0 else text

    def _print_Float(self, expr: sp.Float) -> str:
        return self._number(float(expr))

    def _print_Rational(self, expr: sp.Rational) -> str:
        return self._number(float(expr))

    def _print_Integer(self, expr: sp.Integer) -> str:
        return self._number(float(expr))

    _print_One = _print_NegativeOne = _print_Zero = _print_Half = _print_Integer

    def _print_Infinity(self, expr: sp.Expr) -> str:
        raise ValueError(f"jscode: the number {expr} is not finite")

    _print_NegativeInfinity = _print_NaN = _print_ComplexInfinity = _print_Infinity

    def _print_Pow(self, expr: sp.Pow) -> str:
        base, exp = expr.args
        b = self.parenthesize(base, precedence(expr))
        if exp.is_Integer and 2 <= int(exp) <= 4:
            return "*".join([b] * int(exp))
        if exp == -1:
            return f"1/{b}"
        if exp == sp.S.Half:
            return f"Math.sqrt({self._print(base)})"
        return f"Math.pow({self._print(base)}, {self._print(exp)})"

    def _print_Function(self, expr: sp.Function) -> str:
        name = type(expr).__name__
        if name not in FUNCTIONS or len(expr.args) != 1:
            raise ValueError(f"jscode: function {name} is not one of {sorted(FUNCTIONS)}")
        return f"{FUNCTIONS[name]}({self._print(expr.args[0])})"

    _print_cos = _print_sin = _print_tan = _print_Function


def output_index(target: str, n: int) -> int:
    """Return the index in ``out`` of a codegen target such as ``"B[:, 2, 1]"``."""
    match = _TARGET.match(target)
    p = n * (n - 1) // 2
    if match is None:
        raise ValueError(f"jscode: unknown target {target!r}")
    term, i, j = match.group(1), int(match.group(2)), match.group(3)
    cols = {"M": n, "B": p, "C": n}.get(term, 1)
    offset = {"M": 0, "B": n * n, "C": n * n + n * p, "G": 2 * n * n + n * p}[term]
    col = 0 if j is None else int(j)
    if i >= n or col >= cols or (term == "G") != (j is None):
        raise ValueError(f"jscode: target {target!r} is outside an {n}-joint form")
    return offset + i * cols + col


def function_source(q: tuple[sp.Symbol, ...], definitions: list, outputs: list) -> JsCode:
    """Return the JavaScript function of (definitions, outputs) for joints ``q``.

    Args:
        q: The joint symbols q1 … qn (slots 0 … n−1 of the workspace).
        definitions: (symbol, expression) pairs in evaluation order.
        outputs: (target, expression) pairs, targets as in
            :func:`armdyn.symbolic.codegen.batch_parts`.
    """
    n = len(q)
    slots = {s: k for k, s in enumerate(q)}
    printer = _Printer(slots)
    lines = ["function (q, w, out) {"]
    lines += [f"w[{k}] = q[{k}];" for k in range(n)]
    rows = n
    for symbol, expr in definitions:  # a symbol defined again gets a new slot
        text = printer.doprint(sp.sympify(expr))
        slots[symbol] = rows
        lines.append(f"w[{rows}] = {text};")
        rows += 1
    for target, expr in outputs:
        lines.append(f"out[{output_index(target, n)}] = {printer.doprint(sp.sympify(expr))};")
    lines.append("}")
    p = n * (n - 1) // 2
    return JsCode(n=n, rows=rows, size=2 * n * n + n * p + n, source="\n".join(lines))


def closed_form_js(derivation: object) -> JsCode:
    """Return the JavaScript closed form of a derivation (its parameters' values in place).

    The eliminated entries are :func:`armdyn.symbolic.codegen.batch_parts`', the numpy
    batch's own (cached as data by :func:`armdyn.symbolic.codegen.reduced`).
    """
    from armdyn.symbolic.codegen import batch_parts

    return function_source(tuple(derivation.q), *batch_parts(derivation))
