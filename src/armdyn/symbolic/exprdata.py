"""Expressions as data: a table of nodes, each distinct subexpression written once.

:func:`encode` turns sympy expressions into ``{"nodes": [...], "roots": [...]}``, JSON of
a few node kinds: ``["S", name]``, ``["I", digits]``, ``["R", p, q]``, ``["F", repr]``,
``["pi"]``, and ``["Add" | "Mul" | "Pow" | "cos" | "sin" | "tan", i, …]`` whose arguments
are indices of earlier nodes. A robot's entries share their subtrees (a 9-joint
derivation has ~70k distinct nodes and would be 1.3M written as trees), so the table is
small and is read in one pass.

:func:`decode` is the reader of hostile data: it knows only those kinds, symbol names of
:data:`SYMBOL_NAME`, integers of at most :data:`MAX_DIGITS` digits, powers with rational
exponents of at most :data:`MAX_EXPONENT`, numbers of at most :data:`MAX_BITS` bits
anywhere (powers cannot grow them), sums and products in sympy's canonical form (at
most one number, first; no sum in a sum, product in a product or repeated term), at
most :data:`MAX_NODES` nodes, each referring only to
nodes before it, nested at most :data:`MAX_DEPTH` deep and at most :data:`MAX_TREE`
nodes written out as trees (shared subtrees can double the size at each level); no
infinities, nan, or powers that make i. Nothing is evaluated beyond
sympy's construction of a node from its arguments.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from typing import Any

import sympy as sp

# q1, L2, Izz3, g, rx1; x120, _c12; treecode's _n31 and power products _p2_1_1_0
SYMBOL_NAME = re.compile(r"_?[A-Za-z]{1,4}[0-9]{0,6}(?:_[0-9]{1,4}){0,12}")
MAX_DIGITS = 40  # of an integer, numerator or denominator
MAX_EXPONENT = 64  # numerator and denominator of a power's rational exponent
MAX_BITS = 4096  # of any integer, numerator or denominator a node holds
MAX_NODES = 1_000_000  # nodes in one table (a 9-joint robot's derivation: ~70k)
MAX_DEPTH = 100  # nesting of a node (armdyn writes at most ~15; deeper recursion fails)
MAX_TREE = 2_000_000  # nodes of the roots written out as trees (the Panda's: 1.29M)
_NOT_REAL = frozenset(type(x) for x in (sp.zoo, sp.nan, sp.oo, -sp.oo, sp.I))
_FUNCS = {"cos": sp.cos, "sin": sp.sin, "tan": sp.tan}
_OPS = {"Add": sp.Add, "Mul": sp.Mul}
_INTEGER = re.compile(rf"-?[0-9]{{1,{MAX_DIGITS}}}")


def encode(exprs: Sequence[sp.Expr]) -> dict[str, list]:
    """Return the node table of ``exprs``; raise ValueError for a kind it does not know."""
    index: dict[sp.Basic, int] = {}
    nodes: list[list] = []

    def visit(expr: sp.Basic) -> int:
        found = index.get(expr)
        if found is not None:
            return found
        nodes.append(_node(expr, visit))
        index[expr] = len(nodes) - 1
        return len(nodes) - 1

    roots = [visit(sp.sympify(e)) for e in exprs]
    return {"nodes": nodes, "roots": roots}


def _node(expr: sp.Basic, visit) -> list:
    if isinstance(expr, sp.Symbol):
        return ["S", expr.name]
    if isinstance(expr, sp.Integer):
        return ["I", str(int(expr))]
    if isinstance(expr, sp.Rational):
        return ["R", str(expr.p), str(expr.q)]
    if isinstance(expr, sp.Float):
        return ["F", repr(float(expr))]
    if expr is sp.pi:
        return ["pi"]
    for name, op in (*_OPS.items(), ("Pow", sp.Pow)):
        if isinstance(expr, op):
            return [name, *[visit(a) for a in expr.args]]
    for name, func in _FUNCS.items():
        if isinstance(expr, func):
            return [name, visit(expr.args[0])]
    raise ValueError(f"cannot encode {type(expr).__name__}")


def symbols_of(exprs: Sequence[sp.Expr]) -> set[sp.Symbol]:
    """Return the symbols of ``exprs``, each distinct subexpression visited once.

    (``free_symbols`` walks a shared subtree again at every use: a 9-joint robot's
    entries are ~70k distinct nodes, 1.3M as trees.)
    """
    seen: set[sp.Basic] = set()
    found: set[sp.Symbol] = set()
    stack = list(exprs)
    while stack:
        e = stack.pop()
        if e in seen:
            continue
        seen.add(e)
        if e.is_Symbol:
            found.add(e)
        else:
            stack.extend(e.args)
    return found


def decode(
    table: Any, symbols: Mapping[str, sp.Symbol] | None = None, found: set | None = None
) -> list[sp.Expr]:
    """Return the expressions of a node table; raise ValueError on anything else.

    A name of ``symbols`` becomes that symbol, another DESIGN.md name armdyn's symbol
    (:func:`armdyn.symbolic.notation.symbol`), any other a plain symbol. ``found``, when
    given, receives every symbol of the table.
    """
    if not isinstance(table, dict):
        raise ValueError("malformed expression table")
    nodes, roots = table.get("nodes"), table.get("roots")
    if not isinstance(nodes, list) or not isinstance(roots, list):
        raise ValueError("malformed expression table")
    if len(nodes) > MAX_NODES:
        raise ValueError("too many expression nodes")
    built: list[sp.Expr] = []
    depth: list[int] = []
    size: list[int] = []  # of each node as a tree, capped just above MAX_TREE
    for node in nodes:
        if not isinstance(node, list) or not node or not isinstance(node[0], str):
            raise ValueError("malformed expression node")
        kind, args = node[0], node[1:]
        leaf = _leaf(kind, args, symbols)
        if leaf is not None:
            built.append(leaf)
            depth.append(1)
            size.append(1)
            if found is not None and leaf.is_Symbol:
                found.add(leaf)
        else:
            parts = [_earlier(a, built) for a in args]
            if kind in _OPS and len(set(args)) != len(args):  # x + x is 2*x, x*x is x**2
                raise ValueError("a sum or product not in canonical form")
            depth.append(1 + max((depth[a] for a in args), default=0))
            size.append(min(1 + sum(size[a] for a in args), MAX_TREE + 1))
            if depth[-1] > MAX_DEPTH:
                raise ValueError("expression nested too deeply")
            if size[-1] > MAX_TREE:
                raise ValueError("expressions too large written out as trees")
            built.append(_compound(kind, parts))
        _bounded(built[-1])
    out = [_earlier(r, built) for r in roots]
    if sum(size[r] for r in roots) > MAX_TREE:  # shared subtrees cost their tree size later
        raise ValueError("expressions too large written out as trees")
    return out


def _leaf(kind: str, args: list, symbols: Mapping[str, sp.Symbol] | None) -> sp.Expr | None:
    """Return the symbol or number of a leaf node (None for another kind)."""
    from armdyn.symbolic.notation import symbol

    if kind == "S" and len(args) == 1 and isinstance(args[0], str):
        if not SYMBOL_NAME.fullmatch(args[0]):
            raise ValueError("unknown symbol name in an expression table")
        if symbols and args[0] in symbols:
            return symbols[args[0]]
        try:
            return symbol(args[0])
        except KeyError:
            return sp.Symbol(args[0])
    if kind == "I" and len(args) == 1:
        return sp.Integer(_integer(args[0]))
    if kind == "R" and len(args) == 2:
        p, q = _integer(args[0]), _integer(args[1])
        if q == 0:
            raise ValueError("a rational of denominator 0 in an expression table")
        return sp.Rational(p, q)
    if kind == "F" and len(args) == 1 and isinstance(args[0], str) and len(args[0]) <= 32:
        value = float(args[0])
        if not math.isfinite(value):
            raise ValueError("a float that is not finite in an expression table")
        return sp.Float(value)
    if kind == "pi" and not args:
        return sp.pi
    return None


def _compound(kind: str, parts: list[sp.Expr]) -> sp.Expr:
    if kind in _OPS and len(parts) >= 2:
        op = _OPS[kind]
        # a sum in a sum (a product in a product), or a number after the first argument
        if op in map(type, parts) or any(p.is_Number for p in parts[1:]):
            raise ValueError("a sum or product not in canonical form")
        # Written by encode in sympy's canonical order: rebuilt as is, not re-evaluated
        # (every symbol a table can name is commutative, so is every node).
        return op._from_args(parts, is_commutative=True)
    if kind == "Pow" and len(parts) == 2:
        base, exp = parts
        if not _small_exponent(exp) or (base.is_Number and not exp.is_Integer and base < 0):
            raise ValueError("power out of range in an expression table")
        if base.is_Mul and exp.is_Integer:  # sympy distributes it: never in a canonical table
            raise ValueError("a power of a product in an expression table")
        power = sp.Pow(base, exp)
        factors = sp.Mul.make_args(power)  # (x**16)**16 is x**256
        if any(f.is_Pow and not _small_exponent(f.exp) for f in factors):
            raise ValueError("power out of range in an expression table")
        return power
    if kind in _FUNCS and len(parts) == 1:
        return _FUNCS[kind](parts[0])
    raise ValueError(f"unknown expression node {kind[:20]!r}")


def _small_exponent(exp: sp.Expr) -> bool:
    """Return whether ``exp`` is a rational of numerator and denominator ≤ MAX_EXPONENT."""
    return bool(exp.is_Rational) and abs(exp.p) <= MAX_EXPONENT and exp.q <= MAX_EXPONENT


def _earlier(ref: Any, built: list) -> sp.Expr:
    if type(ref) is not int or not 0 <= ref < len(built):
        raise ValueError("an expression node refers to no earlier node")
    return built[ref]


def _bounded(expr: sp.Expr) -> None:
    """Raise ValueError for a node holding a number of more than MAX_BITS bits, or ∞, nan, i."""
    if type(expr) in _NOT_REAL or (expr.is_Mul and not _NOT_REAL.isdisjoint(map(type, expr.args))):
        raise ValueError("a number that is not finite and real in an expression table")
    head = expr.args[0] if expr.is_Mul and expr.args else expr
    if head.is_Rational and max(abs(head.p).bit_length(), head.q.bit_length()) > MAX_BITS:
        raise ValueError("number out of range in an expression table")


def _integer(text: Any) -> int:
    """Return a decimal integer of at most MAX_DIGITS digits, or raise ValueError."""
    if not isinstance(text, str) or not _INTEGER.fullmatch(text):
        raise ValueError("integer out of range in an expression table")
    return int(text)
