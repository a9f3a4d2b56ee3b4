"""Safe reading of solution files: TOML matrices of expression strings (DESIGN.md).

A solution file is data, never code. Each entry is parsed with :func:`ast.parse` in
``eval`` mode and the tree is turned into a sympy expression node by node, accepting
only a whitelist: numbers (int, float), the seed's names (:func:`armdyn.notation.
known_symbol`), ``+ - * / **`` (``^`` is read as ``**``), unary ``-``/``+`` and calls
of the bare names ``sin`` and ``cos`` with one argument. Nothing is evaluated, executed,
sympified or imported. The input is bounded so that no file can hang the checker:
entry length, nesting depth, exponent size and the size of integer powers.
"""

from __future__ import annotations

import ast
import json
import math
import os
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import sympy as sp

from armdyn.errors import InputFileError, SolutionError, near_names
from armdyn.notation import allowed_names, known_symbol
from armdyn.util import read_user_text

TERMS = ("M", "B", "C", "G")
METADATA = ("robot", "gravity", "parameters")  # keys of derive's JSON, ignored
MAX_FILE_BYTES = 4_000_000  # a solution file larger than this is refused
MAX_ENTRY_CHARS = 20_000  # characters of one entry
MAX_DEPTH = 100  # nesting levels (chains of + − and of * / count as one level)
MAX_EXPONENT = 16  # |exponent| of a power; exponents must be numbers
MAX_INTEGER_BITS = 1024  # size of an exact integer power such as 2**10
_FUNCTIONS = {"sin": sp.sin, "cos": sp.cos}
_BINARY = (ast.Add, ast.Sub, ast.Mult, ast.Div, ast.Pow)


@dataclass(frozen=True)
class SolutionEntry:
    """One entry of a solution file, as written (``text``) and parsed (``expr``)."""

    term: str  # "M", "B", "C" or "G"
    row: int  # 0-based
    col: int  # 0-based (0 for G)
    name: str  # the seed's name: m12, 2b_312, b_122, G3
    text: str
    expr: sp.Expr

    @property
    def position(self) -> tuple[int, ...]:
        """The 1-based position: (i, j) for M, B, C; (i,) for G."""
        return (self.row + 1,) if self.term == "G" else (self.row + 1, self.col + 1)

    @property
    def label(self) -> str:
        """The entry as indexed in the file, 1-based: ``M[1][2]``, ``G[3]``."""
        return self.term + "".join(f"[{p}]" for p in self.position)


@dataclass(frozen=True)
class Solution:
    """A parsed solution file of an n-joint arm: every entry of M, B, C and G."""

    source: str
    n: int
    entries: tuple[SolutionEntry, ...]

    def term(self, term: str) -> tuple[SolutionEntry, ...]:
        """Return the entries of one term, row by row."""
        return tuple(e for e in self.entries if e.term == term)


def _label(term: str, row: int, col: int | None, n: int) -> str:
    from armdyn.report import entry_name

    index = f"[{row + 1}]" + ("" if col is None else f"[{col + 1}]")
    return f"{term}{index} ({entry_name(term, row, col or 0, n)})"


class _Builder:
    """Turns a whitelisted Python expression tree into a sympy expression."""

    def __init__(self, n: int, where: str, text: str) -> None:
        self.n, self.where, self.text = n, where, text

    def fail(self, problem: str, allowed: str | None = None) -> SolutionError:
        shown = self.text if len(self.text) <= 120 else self.text[:117] + "..."
        extra = f"; allowed: {allowed}" if allowed else ""
        return SolutionError(f"{self.where}: {problem} in '{shown}'{extra}", value=self.text,
                             allowed=allowed)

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
        raise self.fail(f"{_describe(node)} is not allowed",
                        "numbers, names, + - * / ** ^, sin(...), cos(...)")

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
            raise self.fail(f"exponent '{exponent}' is not a number",
                            f"numeric exponents up to {MAX_EXPONENT} in size")
        if abs(float(exponent)) > MAX_EXPONENT:
            raise self.fail(f"exponent {exponent} is larger than {MAX_EXPONENT}",
                            f"numeric exponents up to {MAX_EXPONENT} in size")
        if isinstance(base, sp.Rational) and isinstance(exponent, sp.Integer):
            bits = max(abs(base.p).bit_length(), base.q.bit_length()) * abs(int(exponent))
            if bits > MAX_INTEGER_BITS:
                raise self.fail(f"the power is a number of more than {MAX_INTEGER_BITS} bits")
        return base**exponent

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
            hint = near_names(name, ["g", "pi", "sin", "cos"]
                              + [f"{k}{i}" for k in ("q", "L", "r", "m", "Izz")
                                 for i in range(1, self.n + 1)])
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
        raise builder.fail(f"{type(text).__name__} value is not an expression",
                           "a string such as \"m1*r1**2 + Izz1\" or a number")
    if len(text) > MAX_ENTRY_CHARS:
        raise builder.fail(f"entry of {len(text)} characters is longer than {MAX_ENTRY_CHARS}")
    if not text.strip():
        raise builder.fail("empty entry", "an expression such as 0")
    source = text.replace("^", "**").strip()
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
    if expr.has(sp.I):
        raise builder.fail("expression is complex (a negative number to a fractional power?)")
    return expr


def _rows(value: Any, term: str, rows: int, cols: int, n: int, src: str) -> list[list[Any]]:
    shape = f"{rows}×{cols}"
    what = f"{src}: {term} must be {shape} ({rows} rows of {cols} expressions) for {n} joints"
    if cols == 0 and value == []:
        return [[] for _ in range(rows)]
    if not isinstance(value, list) or len(value) != rows:
        got = f"{len(value)} rows" if isinstance(value, list) else type(value).__name__
        raise SolutionError(f"{what}; it has {got}", value=term, allowed=shape)
    for i, row in enumerate(value):
        if not isinstance(row, list) or len(row) != cols:
            got = f"{len(row)} entries" if isinstance(row, list) else f"a {type(row).__name__}"
            raise SolutionError(f"{what}; row {term}[{i + 1}] has {got}", value=term,
                                allowed=shape)
    return value


def solution_from_dict(data: Any, n: int, *, source: str = "<python>") -> Solution:
    """Build a :class:`Solution` from parsed TOML (keys M, B, C, G) for an n-joint arm.

    Raises:
        SolutionError: Unknown or missing keys, wrong shapes, or a bad entry.
    """
    from armdyn.explicit import pairs
    from armdyn.report import entry_name

    if not isinstance(data, dict):
        raise SolutionError(f"{source}: must be a table with keys M, B, C, G", value=source)
    for key in data:
        if key not in TERMS and key not in METADATA:
            raise SolutionError(f"{source}: unknown key '{key}'{near_names(str(key), TERMS)}; "
                                "allowed: M, B, C, G (and robot, gravity, parameters, which "
                                "are ignored)", value=key, allowed=list(TERMS))
    for key in TERMS:
        if key not in data:
            raise SolutionError(f"{source}: {key} is missing; M, B, C and G are required",
                                value=key, allowed=list(TERMS))
    entries = []
    cols = {"M": n, "B": len(pairs(n)), "C": n}
    for term in ("M", "B", "C"):
        for i, row in enumerate(_rows(data[term], term, n, cols[term], n, source)):
            for j, text in enumerate(row):
                expr = parse_expression(text, n, where=f"{source}: {_label(term, i, j, n)}")
                entries.append(SolutionEntry(term, i, j, entry_name(term, i, j, n), str(text),
                                             expr))
    G = data["G"]
    if not isinstance(G, list) or len(G) != n or any(isinstance(x, list) for x in G):
        got = f"{len(G)} items" if isinstance(G, list) else f"a {type(G).__name__}"
        raise SolutionError(f"{source}: G must be a flat array of {n} expressions for {n} "
                            f"joints; it has {got}", value="G", allowed=f"{n} expressions")
    for i, text in enumerate(G):
        expr = parse_expression(text, n, where=f"{source}: {_label('G', i, None, n)}")
        entries.append(SolutionEntry("G", i, 0, entry_name("G", i, 0, n), str(text), expr))
    return Solution(source=source, n=n, entries=tuple(entries))


def read_solution(path: str | os.PathLike[str], n: int) -> Solution:
    """Read and parse a solution file for an n-joint arm (at most MAX_FILE_BYTES).

    TOML, or JSON for a ``.json`` file (what ``armdyn derive --format json`` prints).

    Raises:
        InputFileError: The file is missing, unreadable, too large or malformed.
        SolutionError: Unknown or missing keys, wrong shapes, or a bad entry.
    """
    path = Path(path)
    text = read_user_text(path, max_bytes=MAX_FILE_BYTES)
    kind = "JSON" if path.suffix.lower() == ".json" else "TOML"
    try:
        data = json.loads(text) if kind == "JSON" else tomllib.loads(text)
    except (ValueError, tomllib.TOMLDecodeError) as exc:
        raise InputFileError(f"{path}: malformed {kind}: {exc}", value=str(path)) from None
    return solution_from_dict(data, n, source=str(path))

