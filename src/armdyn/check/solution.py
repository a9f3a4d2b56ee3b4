"""Safe parsing of the expressions of solution files (DESIGN.md); files: solutionfile.

A solution file is data, never code. Each entry is parsed with :func:`ast.parse` in
``eval`` mode and the tree is turned into a sympy expression node by node, accepting
only a whitelist: numbers (int, float), the solution set's names (:func:`armdyn.symbolic.notation.
known_symbol`), ``+ - * / **`` (``^`` is read as ``**``), unary ``-``/``+`` and calls
of the bare names ``sin`` and ``cos`` with one argument. Nothing is evaluated, executed,
sympified or imported. The input is bounded so that no file can hang the checker:
entry length, nesting depth, exponent size and the size of integer powers.
"""

from __future__ import annotations

import ast
import math
from dataclasses import dataclass
from typing import Any

import sympy as sp

from armdyn.dynamics.form import entry_name
from armdyn.errors import SolutionError, near_names
from armdyn.symbolic.notation import allowed_names, known_symbol
from armdyn.symbolic.opspace import OPSPACE_TERMS, opspace_name

MAX_ENTRY_CHARS = 20_000  # characters of one entry
MAX_DEPTH = 100  # nesting levels (chains of + − and of * / count as one level)
MAX_EXPONENT = 16  # |exponent| of a power; exponents must be numbers
MAX_INTEGER_BITS = 1024  # size of an exact integer power such as 2**10
_FUNCTIONS = {"sin": sp.sin, "cos": sp.cos}
ALL_TERMS = ("M", "B", "C", "G", "J", "Lambda", "p")  # the keys a solution file may hold
VECTORS = ("G", "p")  # the terms that are flat arrays
_BINARY = (ast.Add, ast.Sub, ast.Mult, ast.Div, ast.Pow)


def term_entry_name(term: str, row: int, col: int, n: int) -> str:
    """Return the name of an entry (0-based): m12, 2b_123, b_122, G1, J12, Lambda12, p1."""
    return opspace_name(term, row, col) if term in OPSPACE_TERMS else entry_name(term, row, col, n)


@dataclass(frozen=True)
class SolutionEntry:
    """One entry of a solution file, as written (``text``) and parsed (``expr``)."""

    term: str  # "M", "B", "C", "G", "J", "Lambda" or "p"
    row: int  # 0-based
    col: int  # 0-based (0 for G and p)
    name: str  # the entry's name: m12, 2b_312, b_122, G3, J12, Lambda21, p1
    text: str
    expr: sp.Expr

    @property
    def position(self) -> tuple[int, ...]:
        """The 1-based position: (i, j) for M, B, C, J, Lambda; (i,) for G and p."""
        return (self.row + 1,) if self.term in VECTORS else (self.row + 1, self.col + 1)

    @property
    def label(self) -> str:
        """The entry as indexed in the file, 1-based: ``M[1][2]``, ``G[3]``."""
        return self.term + "".join(f"[{p}]" for p in self.position)


@dataclass(frozen=True)
class Solution:
    """A parsed solution file of an n-joint arm: every entry of the terms it holds.

    Attributes:
        source: The file (or ``<python>``).
        n: Number of joints.
        entries: The entries of M, B, C, G, J, Lambda and p present, in that order.
        task: The task of J, Lambda and p (``xy``, ``xyphi``), None when it has none.
    """

    source: str
    n: int
    entries: tuple[SolutionEntry, ...]
    task: str | None = None

    @property
    def terms(self) -> tuple[str, ...]:
        """The terms present, in the order M, B, C, G, J, Lambda, p."""
        present = {e.term for e in self.entries}
        return tuple(t for t in ALL_TERMS if t in present)


class _Builder:
    """Turns a whitelisted Python expression tree into a sympy expression."""

    def __init__(self, n: int, where: str, text: str) -> None:
        self.n, self.where, self.text = n, where, text

    def fail(self, problem: str, allowed: str | None = None) -> SolutionError:
        shown = self.text if len(self.text) <= 120 else self.text[:117] + "..."
        extra = f"; allowed: {allowed}" if allowed else ""
        return SolutionError(
            f"{self.where}: {problem} in '{shown}'{extra}", value=self.text, allowed=allowed
        )

    def build(self, node: ast.AST, depth: int = 0) -> sp.Expr:
        if depth > MAX_DEPTH:
            raise self.fail(f"nesting deeper than {MAX_DEPTH} levels")
        if isinstance(node, ast.Expression):
            return self.build(node.body, depth)
        if isinstance(node, ast.BinOp) and isinstance(node.op, _BINARY):
            return self._binop(node, depth)
        if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)):
            value = self.build(node.operand, depth + 1)
            return -value if isinstance(node.op, ast.USub) else value
        if isinstance(node, ast.Constant):
            return self._number(node.value)
        if isinstance(node, ast.Name):
            return self._name(node.id)
        if isinstance(node, ast.Call):
            return self._call(node, depth)
        raise self.fail(
            f"{_describe(node)} is not allowed", "numbers, names, + - * / ** ^, sin(...), cos(...)"
        )

    def _binop(self, node: ast.BinOp, depth: int) -> sp.Expr:
        if isinstance(node.op, ast.Pow):
            base = self.build(node.left, depth + 1)
            return self._power(base, self.build(node.right, depth + 1))
        # Walk the left spine of a chain such as a + b - c + … without recursion.
        additive = isinstance(node.op, (ast.Add, ast.Sub))
        kinds = (ast.Add, ast.Sub) if additive else (ast.Mult, ast.Div)
        chain: list[tuple[ast.operator, ast.AST]] = []
        while isinstance(node, ast.BinOp) and isinstance(node.op, kinds):
            chain.append((node.op, node.right))
            node = node.left
        parts = [self.build(node, depth + 1)]
        for op, right in reversed(chain):
            value = self.build(right, depth + 1)
            if isinstance(op, ast.Sub):
                value = -value
            elif isinstance(op, ast.Div):
                value = 1 / value
            parts.append(value)
        return sp.Add(*parts) if additive else sp.Mul(*parts)

    def _power(self, base: sp.Expr, exponent: sp.Expr) -> sp.Expr:
        if not exponent.is_number or not exponent.is_real:
            raise self.fail(
                f"exponent '{exponent}' is not a number",
                f"numeric exponents up to {MAX_EXPONENT} in size",
            )
        if abs(float(exponent)) > MAX_EXPONENT:
            raise self.fail(
                f"exponent {exponent} is larger than {MAX_EXPONENT}",
                f"numeric exponents up to {MAX_EXPONENT} in size",
            )
        if isinstance(base, sp.Rational) and isinstance(exponent, sp.Integer):
            bits = max(abs(base.p).bit_length(), base.q.bit_length()) * abs(int(exponent))
            if bits > MAX_INTEGER_BITS:
                raise self.fail(f"the power is a number of more than {MAX_INTEGER_BITS} bits")
        power = base**exponent
        if power.is_Pow and power.exp.is_number and abs(float(power.exp)) > MAX_EXPONENT:
            raise self.fail(
                f"the power {power} has an exponent larger than {MAX_EXPONENT}",
                f"numeric exponents up to {MAX_EXPONENT} in size",
            )
        return power

    def _number(self, value: Any) -> sp.Expr:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise self.fail(f"constant {value!r} is not allowed", "int and float numbers")
        if isinstance(value, float):
            if not math.isfinite(value):
                raise self.fail(f"number {value!r} is not finite", "finite numbers")
            return sp.Float(value)
        if value.bit_length() > MAX_INTEGER_BITS:
            raise self.fail(f"integer of more than {MAX_INTEGER_BITS} bits")
        return sp.Integer(value)

    def _name(self, name: str) -> sp.Expr:
        expr = known_symbol(name, self.n)
        if expr is None:
            hint = near_names(
                name,
                ["g", "pi", "sin", "cos"]
                + [f"{k}{i}" for k in ("q", "L", "r", "m", "Izz") for i in range(1, self.n + 1)],
            )
            raise self.fail(f"unknown symbol '{name}'{hint}", allowed_names(self.n))
        return expr

    def _call(self, node: ast.Call, depth: int) -> sp.Expr:
        func = node.func
        if not isinstance(func, ast.Name) or func.id not in _FUNCTIONS:
            raise self.fail(f"call of {_describe(func)} is not allowed", "sin(x), cos(x)")
        if node.keywords or len(node.args) != 1 or isinstance(node.args[0], ast.Starred):
            raise self.fail(f"{func.id}() takes exactly one argument", f"{func.id}(x)")
        return _FUNCTIONS[func.id](self.build(node.args[0], depth + 1))


def _describe(node: ast.AST) -> str:
    if isinstance(node, ast.Name):
        return f"'{node.id}'"
    if isinstance(node, ast.Attribute):
        return f"attribute access '.{node.attr}'"
    if isinstance(node, (ast.BinOp, ast.UnaryOp)):
        return f"operator {type(node.op).__name__}"
    return f"Python {type(node).__name__}"


def parse_expression(text: Any, n: int, *, where: str = "expression") -> sp.Expr:
    """Parse one entry of a solution file into a sympy expression, without evaluating it.

    Args:
        text: The entry: a string in the solution-file syntax, or an int/float.
        n: Number of joints (decides which names exist: q1…qn, c12 …).
        where: What to call the entry in error messages (``"file.toml: M[1][2] (m12)"``).

    Raises:
        SolutionError: Syntax error, unknown symbol, anything outside the whitelist or
            beyond the size bounds; the message names ``where`` and the text.
    """
    builder = _Builder(n, where, str(text))
    if isinstance(text, (int, float)) and not isinstance(text, bool):
        return builder._number(text)
    if not isinstance(text, str):
        raise builder.fail(
            f"{type(text).__name__} value is not an expression",
            'a string such as "m1*r1**2 + Izz1" or a number',
        )
    if len(text) > MAX_ENTRY_CHARS:
        raise builder.fail(f"entry of {len(text)} characters is longer than {MAX_ENTRY_CHARS}")
    if not text.strip():
        raise builder.fail("empty entry", "an expression such as 0")
    source = " ".join(text.replace("^", "**").split())  # newlines of multi-line strings too
    try:
        tree = ast.parse(source, mode="eval")
    except SyntaxError as exc:
        raise builder.fail(f"syntax error ({exc.msg})") from None
    except (RecursionError, MemoryError, ValueError):
        raise builder.fail("expression nested too deeply or too long") from None
    try:
        expr = builder.build(tree)
    except RecursionError:
        raise builder.fail("expression nested too deeply") from None
    if expr.has(sp.zoo, sp.nan, sp.oo, -sp.oo):
        raise builder.fail("expression is infinite or undefined (a division by zero?)")
    if any(not math.isfinite(float(abs(a))) for a in expr.atoms(sp.Number)):
        raise builder.fail("a number in it is beyond the floating-point range (about 1e308)")
    if any(abs(float(p.exp)) > 4 * MAX_EXPONENT for p in expr.atoms(sp.Pow) if p.exp.is_number):
        raise builder.fail(f"a power in it has an exponent above {4 * MAX_EXPONENT}")
    if expr.has(sp.I) or any(p.is_real is False for p in expr.atoms(sp.Pow) if p.is_number):
        raise builder.fail("expression is complex (a negative number to a fractional power?)")
    return expr
