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

import json
import math
import re
from dataclasses import dataclass
from pathlib import Path

import sympy as sp
from sympy.printing.jscode import JavascriptCodePrinter
from sympy.printing.precedence import precedence

FUNCTIONS = {"cos": "Math.cos", "sin": "Math.sin", "tan": "Math.tan"}
_TARGET = re.compile(r"^([MBCG])\[:, (\d+)(?:, (\d+))?\]$")
_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]{0,30}")
FORMAT = 2  # of the cached eliminated entries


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


def _parts_file(cache_key: str) -> Path:
    from armdyn.util import cache_dir

    return cache_dir() / "js" / f"{cache_key}-{FORMAT}.json"


def _load_parts(cache_key: str) -> tuple[list, list] | None:
    """Return cached (definitions, outputs), or None (missing, stale or malformed)."""
    from armdyn.symbolic.cache import decode

    try:
        data = json.loads(_parts_file(cache_key).read_text(encoding="utf-8"))
        memo: dict = {}
        definitions = [
            (sp.Symbol(_NAME.fullmatch(name).group(0)), decode(tree, memo))
            for name, tree in data["definitions"]
        ]
        outputs = [
            (_TARGET.fullmatch(t).group(0), decode(tree, memo)) for t, tree in data["outputs"]
        ]
        return definitions, outputs
    except (OSError, ValueError, KeyError, TypeError, AttributeError, RecursionError):
        return None


def _store_parts(cache_key: str, definitions: list, outputs: list) -> None:
    """Write (definitions, outputs) to the cache; skipped silently when it cannot."""
    from armdyn.symbolic.cache import encode
    from armdyn.util import atomic_write_text

    memo: dict = {}
    try:
        data = {
            "definitions": [[s.name, encode(e, memo)] for s, e in definitions],
            "outputs": [[t, encode(sp.sympify(e), memo)] for t, e in outputs],
        }
        path = _parts_file(cache_key)
        path.parent.mkdir(parents=True, exist_ok=True)
        atomic_write_text(path, json.dumps(data))
    except Exception:  # noqa: BLE001 - the cache is best effort, never an error
        return


def closed_form_js(derivation: object, cache_key: str | None = None) -> JsCode:
    """Return the JavaScript closed form of a derivation (its parameters' values in place).

    With ``cache_key`` (the derivation's key, :func:`armdyn.symbolic.cache.key`) the
    eliminated entries are kept on disk as expression trees (the common-subexpression
    elimination of a 9-joint URDF takes minutes); a cached file is data: its trees are
    rebuilt by :func:`armdyn.symbolic.cache.decode`, its names checked, and the source is
    printed from the expressions, never copied from the file.
    """
    from armdyn.symbolic.codegen import batch_parts

    parts = _load_parts(cache_key) if cache_key else None
    if parts is None:
        parts = batch_parts(derivation)
        if cache_key:
            _store_parts(cache_key, *parts)
    return function_source(tuple(derivation.q), *parts)
