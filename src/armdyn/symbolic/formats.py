"""Renderings of a derivation: markdown, LaTeX, Python, JSON, TOML and solution syntax.

The solution syntax (DESIGN.md) writes cos/sin of joint-angle sums with the course's
shorthands (c1 = cos(q1), s23 = sin(q2 + q3), c123 = cos(q1 + q2 + q3)), numbers (floats
with every digit, so they read back exactly), + − * / ** and parentheses.
"""

from __future__ import annotations

import json
import textwrap
from functools import lru_cache
from typing import Any

import sympy as sp
from sympy.printing.latex import LatexPrinter
from sympy.printing.precedence import PRECEDENCE
from sympy.printing.str import StrPrinter

from armdyn.dynamics.form import entry_name, pairs
from armdyn.symbolic.notation import q_symbols

MARKDOWN_WIDTH = 100  # [columns] of a markdown line (entries wrap, indented)
_TERMS = (
    ("M", "M(q): kinetic energy matrix, entries m_ij [kg·m²]"),
    ("B", "B(q): Coriolis matrix, entries 2b_ijk (j < k) [kg·m²]"),
    ("C", "C(q): centrifugal matrix, entries b_ijj [kg·m²]"),
    ("G", "G(q): gravity vector, entries G_i [N·m]"),
)


@lru_cache(maxsize=4096)
def shorthand_name(func: sp.Function, n: int) -> str | None:
    """Return ``c12``/``s3`` when func is cos/sin of a sum of distinct q's (n ≤ 9), else None."""
    if n > 9 or not isinstance(func, (sp.cos, sp.sin)):
        return None
    q = q_symbols(n)
    terms = sp.Add.make_args(func.args[0])
    if not all(t in q for t in terms) or len(set(terms)) != len(terms):
        return None
    digits = "".join(str(i) for i in sorted(q.index(t) + 1 for t in terms))
    return ("c" if isinstance(func, sp.cos) else "s") + digits


@lru_cache(maxsize=1 << 16)
def factor_key(factor: sp.Expr, n: int) -> tuple:
    """Return the sort key of a product's factor for an n-joint robot (printed once each).

    Numbers first, then m, L, r, Izz, q, sin/cos (by their printed shorthand), g, the rest.
    """
    base = factor.base if factor.is_Pow else factor
    if base.is_Number:
        return (-1, 0, "", str(factor))
    if base.is_Symbol:
        kind = base.name.rstrip("0123456789")
        rank = {"m": 0, "L": 1, "r": 2, "Izz": 3, "q": 4, "g": 6}.get(kind, 7)
        return (rank, len(base.name), base.name, "")
    if isinstance(base, (sp.sin, sp.cos)):
        return (5, 0, SolutionPrinter(n).doprint(base), "")
    return (8, 0, "", str(factor))


@lru_cache(maxsize=1 << 14)
def add_text(expr: sp.Add, n: int) -> str:
    """Return a sum in the solution syntax for an n-joint robot, its terms in sympy's order.

    Printed once each: a DH arm's entries hold the same parameter polynomials many times
    (the Stanford arm's 168 entries: 4,262 sums, 374 of them different), and ordering a
    sum's terms is the costly part of printing it.
    """
    return StrPrinter._print_Add(SolutionPrinter(n), expr)


class SolutionPrinter(StrPrinter):
    """Prints the solution syntax: shorthands, exact floats, ``**`` powers."""

    def __init__(self, n: int, order: str | None = None) -> None:
        """Print for an n-joint robot (``order="none"``: as stored, fast for huge sums)."""
        super().__init__({"order": order} if order else {})
        self.n = n

    def _print_Float(self, expr: sp.Float) -> str:
        return repr(float(expr))

    def _print_Function(self, expr: sp.Function) -> str:
        name = shorthand_name(expr, self.n)
        return name if name else super()._print_Function(expr)

    _print_cos = _print_Function
    _print_sin = _print_Function

    def _print_Add(self, expr: sp.Add, order: str | None = None) -> str:
        if order is None and self._settings.get("order") is None:
            return add_text(expr, self.n)
        return super()._print_Add(expr, order)

    def _print_Mul(self, expr: sp.Mul) -> str:
        """Print factors as the solution set does: m, L, r, Izz, sin/cos, then g (m3*L2*r3*s3)."""
        if self._settings["order"] == "none":
            return super()._print_Mul(expr)
        coeff, rest = expr.as_coeff_Mul()
        num, den = [], []
        for factor in sp.Mul.make_args(rest):
            if factor.is_Pow and factor.exp.is_Rational and factor.exp.is_negative:
                den.append(sp.Pow(factor.base, -factor.exp))
            else:
                num.append(factor)
        if coeff.is_Rational and coeff.q != 1:
            den.insert(0, sp.Integer(coeff.q))
            coeff = sp.Integer(coeff.p)
        sign, number, one = _sign_and_size(coeff, self._print)
        prec = PRECEDENCE["Mul"]
        num.sort(key=self._factor_key)
        parts = [self.parenthesize(f, prec, strict=False) for f in num]
        if not one or not parts:
            parts.insert(0, number)
        text = sign + "*".join(parts)
        if den:
            lower = [
                self.parenthesize(f, prec, strict=False) for f in sorted(den, key=self._factor_key)
            ]
            text += "/" + (lower[0] if len(lower) == 1 else "(" + "*".join(lower) + ")")
        return text

    def _factor_key(self, factor: sp.Expr) -> tuple:
        """Return the sort key of a product's factor (its base is unique in the product)."""
        return factor_key(factor, self.n)

    def _print_Pow(self, expr: sp.Pow, rational: bool = False) -> str:
        if expr.exp.is_Rational and not expr.exp.is_Integer:  # no sqrt(): not in the syntax
            base = self.parenthesize(expr.base, PRECEDENCE["Pow"], strict=True)
            return f"{base}**({expr.exp.p}/{expr.exp.q})"
        return super()._print_Pow(expr, rational)


def _sign_and_size(number: sp.Expr, show) -> tuple[str, str, bool]:
    """Return ("-" or "", the printed absolute value, whether it is 1) of a number.

    Floats (every coefficient of a URDF robot's entries) are read as Python floats, which
    prints them as ``show`` would and skips sympy's slow Float arithmetic.
    """
    if number.is_Float:
        value = float(number)
        return ("-" if value < 0 else ""), repr(abs(value)), abs(value) == 1.0
    size = abs(number)
    return ("-" if number < 0 else ""), show(size), size == 1


LARGE = 200  # sums with more terms are printed in stored order (sorting them is slow)


def to_solution_syntax(expr: sp.Expr, n: int) -> str:
    """Return ``expr`` in the solution-file syntax with the course's shorthands (c12, s123)."""
    expr = sp.sympify(expr)
    if not (expr.is_Add and len(expr.args) > LARGE):
        return SolutionPrinter(n).doprint(expr)
    printer = SolutionPrinter(n, "none")
    memo: dict[sp.Expr, str] = {}
    out = []
    for term in expr.args:  # large sums: one term at a time, factors printed once
        coef, rest = term.as_coeff_Mul()
        factors = []
        for f in sp.Mul.make_args(rest) if rest != 1 else ():
            if f not in memo:
                memo[f] = printer.parenthesize(f, PRECEDENCE["Mul"], strict=False)
            factors.append(memo[f])
        sign, number, _ = _sign_and_size(coef, printer.doprint)
        body = "*".join(factors if number == "1" and factors else [number, *factors])
        out.append(("- " if sign else "+ ") + body)
    text = " ".join(out)
    return text[2:] if text.startswith("+ ") else "-" + text[2:]


def _header(d: Any) -> list[str]:
    gravity = "(" + ", ".join(f"{g:g}" for g in d.gravity) + ") m/s²"
    lines = [f"robot: {d.robot_name} ({d.source}), n = {d.n}", f"gravity: {gravity}"]
    if d.g_symbolic:
        axis = next((k for k, x in enumerate(d.gravity) if x), 1)  # DH arms: often z
        vector = " ".join("g" if k == axis else "0" for k in range(3))
        lines.append(
            f"G uses g = [{vector}]ᵀ with g = {d.gravity[axis]:g} m/s² (the "
            f"{'xyz'[axis]}-component)"
        )
    if d.parameters:
        lines.append("parameters: " + ", ".join(f"{s} = {v:g}" for s, v in d.parameters.items()))
    else:
        lines.append("parameters: the URDF's numbers")
    return lines


def _entries(d: Any, term: str):
    """Yield (name, expr or None for symmetric duplicates, alias) of one term's entries."""
    mat = getattr(d, term)
    for i in range(d.n):
        for c in range(mat.shape[1] if term != "G" else 1):
            name = entry_name(term, i, c, d.n)
            if term == "M" and c < i:
                yield name, None, entry_name("M", c, i, d.n)
            else:
                yield name, mat[i, c], None


def to_markdown(d: Any) -> str:
    """Return the closed form as markdown: a heading per term, M, B, C then G."""
    lines = [f"# Explicit form of {d.robot_name}", ""]
    lines += [w for x in _header(d) for w in _wrap(f"- {x}")]
    lines += [
        "",
        *_wrap(
            "M(q) q̈ + B(q)[q̇q̇] + C(q)[q̇²] + G(q) = τ, [q̇q̇] = ("
            + ", ".join(f"q̇{j + 1}q̇{k + 1}" for j, k in pairs(d.n))
            + ")"
        ),
        "",
        "Shorthands: c1 = cos(q1), s12 = sin(q1 + q2), c123 = cos(q1 + q2 + q3) …",
        "",
    ]
    for term, title in _TERMS:
        lines += [f"## {title}", ""]
        if term == "B" and d.n == 1:
            lines += ["B is empty: one joint has no pairs j < k.", ""]
            continue
        lines.append("```text")
        for name, expr, alias in _entries(d, term):
            text = alias if expr is None else to_solution_syntax(expr, d.n)
            lines += _wrap(f"{name} = {text}", " " * (len(name) + 3))
        lines += ["```", ""]
    return "\n".join(lines)


def _wrap(line: str, indent: str = "  ") -> list[str]:
    """Return a markdown line wrapped at spaces to MARKDOWN_WIDTH columns (text, not code)."""
    if len(line) <= MARKDOWN_WIDTH:
        return [line]
    return textwrap.wrap(
        line,
        MARKDOWN_WIDTH,
        subsequent_indent=indent,
        break_long_words=False,
        break_on_hyphens=False,
    )


class _Latex(LatexPrinter):
    def __init__(self, n: int) -> None:
        super().__init__()
        self.n = n

    def _print_Symbol(self, expr: sp.Symbol, style: str = "plain") -> str:
        name = expr.name
        for kind in ("Izz", "L", "r", "m", "q"):
            if name.startswith(kind) and name[len(kind) :].isdigit():
                index = name[len(kind) :]
                return f"I_{{zz_{{{index}}}}}" if kind == "Izz" else f"{kind}_{{{index}}}"
        return super()._print_Symbol(expr)

    def _print_Function(self, expr: sp.Function, exp: str | None = None) -> str:
        name = shorthand_name(expr, self.n)
        if name is None:
            return super()._print_Function(expr, exp)
        text = f"{name[0]}_{{{name[1:]}}}"
        return f"{text}^{{{exp}}}" if exp else text

    def _print_Float(self, expr: sp.Float) -> str:
        mantissa, _, exponent = repr(float(expr)).partition("e")
        return rf"{mantissa} \cdot 10^{{{int(exponent)}}}" if exponent else mantissa


LatexNotation = _Latex  # the course's notation in LaTeX (c_{12}, I_{zz_{1}}), for opspace


def to_latex(d: Any) -> str:
    """Return LaTeX fragments (amsmath ``align*``) of the closed form."""
    printer = _Latex(d.n)
    lines = [f"% {x}" for x in _header(d)]
    for term, title in _TERMS:
        lines += ["", f"% {title}"]
        if term == "B" and d.n == 1:
            lines.append("% B is empty: one joint has no pairs j < k.")
            continue
        lines.append(r"\begin{align*}")
        rows = []
        for name, expr, alias in _entries(d, term):
            label = _latex_name(name)
            rhs = _latex_name(alias) if expr is None else printer.doprint(expr)
            rows.append(f"{label} &= {rhs}")
        lines.append(" \\\\\n".join(rows))
        lines.append(r"\end{align*}")
    return "\n".join(lines) + "\n"


def _latex_name(name: str) -> str:
    """Return m_{12}, 2b_{123}, b_{122}, G_{1} for an entry name."""
    if name.startswith("2b_"):
        return f"2b_{{{name[3:]}}}"
    if name.startswith("b_"):
        return f"b_{{{name[2:]}}}"
    return f"{name[0]}_{{{name[1:]}}}"


def to_json(d: Any) -> dict[str, Any]:
    """Return {"robot", "gravity", "parameters", "M", "B", "C", "G"} in solution syntax."""

    def rows(mat: sp.Matrix) -> list[list[str]]:
        return [
            [to_solution_syntax(mat[i, j], d.n) for j in range(mat.shape[1])]
            for i in range(mat.shape[0])
        ]

    return {
        "robot": d.robot_name,
        "gravity": list(d.gravity),
        "parameters": {s.name: v for s, v in d.parameters.items()},
        "M": rows(d.M),
        "B": rows(d.B),
        "C": rows(d.C),
        "G": [to_solution_syntax(x, d.n) for x in d.G],
    }


def to_toml(d: Any) -> str:
    """Return a solution file (TOML) of the closed form, for ``armdyn check --solution``."""
    data = to_json(d)
    lines = [f"# {x}" for x in _header(d)]
    for term in ("M", "B", "C"):
        body = ",\n".join("  [" + ", ".join(json.dumps(x) for x in row) + "]" for row in data[term])
        lines.append(f"{term} = [\n{body},\n]" if body else f"{term} = []")
    lines.append("G = [" + ", ".join(json.dumps(x) for x in data["G"]) + "]")
    return "\n".join(lines) + "\n"
