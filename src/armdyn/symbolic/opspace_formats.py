"""Renderings of a symbolic operational space (J, Λ, p): markdown, LaTeX, JSON, TOML, Python.

The same solution syntax as :mod:`armdyn.symbolic.formats` (c12, s123, exact floats); the
JSON and TOML forms are solution files for ``armdyn check --solution`` (keys J, Lambda, p
and ``task``).
"""

from __future__ import annotations

import json
import textwrap
from typing import Any

import sympy as sp
from sympy.printing.pycode import PythonCodePrinter

from armdyn.symbolic.formats import MARKDOWN_WIDTH, LatexNotation, to_solution_syntax
from armdyn.symbolic.opspace import OpspaceDerivation, opspace_name

__all__ = ["to_json", "to_latex", "to_markdown", "to_python", "to_toml"]


def _entries(od: OpspaceDerivation, term: str):
    """Yield (name, expr or None for Λ's symmetric duplicates, alias) of one term."""
    mat = getattr(od, term)
    for i in range(mat.shape[0]):
        for j in range(mat.shape[1]):
            if term == "Lambda" and j < i:
                yield opspace_name(term, i, j), None, opspace_name(term, j, i)
            else:
                yield opspace_name(term, i, j), mat[i, j], None


_TITLES = (
    ("J", "J(q): task Jacobian, ẋ = J q̇, entries J_ij [m or 1]"),
    ("Lambda", "Λ(q): task-space inertia (J M⁻¹ Jᵀ)⁻¹, entries Lambda_ij [kg, kg·m, kg·m²]"),
    ("p", "p(q): task-space gravity force J̄ᵀ G, entries p_i [N or N·m]"),
)


def _header(od: OpspaceDerivation) -> list[str]:
    gravity = "(" + ", ".join(f"{g:g}" for g in od.gravity) + ") m/s²"
    rows = ", ".join(od.labels)
    lines = [
        f"robot: {od.robot_name} ({od.source}), n = {od.n}",
        f"task: {od.task} (rows {rows} of the tip, (L{od.n}, 0, 0) in frame {od.n}; base axes)",
        f"gravity: {gravity}" + (f"; g = {od.gravity[1]:g} m/s²" if od.g_symbolic else ""),
        "parameters: " + ", ".join(f"{s} = {v:g}" for s, v in od.parameters.items()),
    ]
    if not od.closed:
        lines.append(
            f"Lambda: (J M⁻¹ Jᵀ)⁻¹ for {len(od.labels)} rows of {od.n} joints, as "
            "det(M) adj(A) / det(A) with A = J adj(M) Jᵀ, written out"
        )
    return lines


def to_markdown(od: OpspaceDerivation) -> str:
    """Return J, Λ and p as markdown: a heading per term."""
    lines = [f"# Operational space of {od.robot_name}", ""]
    lines += [f"- {x}" for x in _header(od)]
    lines += [
        "",
        "Λ(q) ẍ + μ(q, q̇) + p(q) = F; shorthands: c1 = cos(q1), s12 = sin(q1 + q2) …",
        "",
    ]
    for term, title in _TITLES:
        lines += [f"## {title}", "", "```text"]
        for name, expr, alias in _entries(od, term):
            text = alias if expr is None else to_solution_syntax(expr, od.n)
            lines += textwrap.wrap(
                f"{name} = {text}",
                MARKDOWN_WIDTH,
                subsequent_indent=" " * (len(name) + 3),
                break_long_words=False,
                break_on_hyphens=False,
            )
        lines += ["```", ""]
    return "\n".join(lines)


def to_latex(od: OpspaceDerivation) -> str:
    """Return LaTeX fragments (amsmath ``align*``) of J, Λ and p."""
    printer = LatexNotation(od.n)
    lines = [f"% {x}" for x in _header(od)]
    for term, title in _TITLES:
        lines += ["", f"% {title}", r"\begin{align*}"]
        rows = []
        for name, expr, alias in _entries(od, term):
            rhs = _latex_name(alias) if expr is None else printer.doprint(expr)
            rows.append(f"{_latex_name(name)} &= {rhs}")
        lines += [" \\\\\n".join(rows), r"\end{align*}"]
    return "\n".join(lines) + "\n"


def _latex_name(name: str) -> str:
    for term, tex in (("Lambda", r"\Lambda"), ("J", "J"), ("p", "p")):
        if name.startswith(term):
            return f"{tex}_{{{name[len(term) :]}}}"
    return name


def to_json(od: OpspaceDerivation) -> dict[str, Any]:
    """Return {"robot", "gravity", "parameters", "task", "J", "Lambda", "p"} (solution syntax)."""

    def rows(mat: sp.Matrix) -> list[list[str]]:
        return [
            [to_solution_syntax(mat[i, j], od.n) for j in range(mat.shape[1])]
            for i in range(mat.shape[0])
        ]

    return {
        "robot": od.robot_name,
        "gravity": list(od.gravity),
        "parameters": {s.name: v for s, v in od.parameters.items()},
        "task": od.task,
        "J": rows(od.J),
        "Lambda": rows(od.Lambda),
        "p": [to_solution_syntax(x, od.n) for x in od.p],
    }


def to_toml(od: OpspaceDerivation) -> str:
    """Return a solution file (TOML) of J, Λ and p, for ``armdyn check --solution``."""
    data = to_json(od)
    lines = [f"# {x}" for x in _header(od)] + [f'task = "{od.task}"']
    for term in ("J", "Lambda"):
        body = ",\n".join("  [" + ", ".join(json.dumps(x) for x in row) + "]" for row in data[term])
        lines.append(f"{term} = [\n{body},\n]")
    lines.append("p = [" + ", ".join(json.dumps(x) for x in data["p"]) + "]")
    return "\n".join(lines) + "\n"


def to_python(od: OpspaceDerivation) -> str:
    """Return a self-contained Python module (math only) with ``operational_space(q)``."""
    names = [s.name for s in od.parameters]
    exprs = [*od.J, *od.Lambda, *od.p]
    shared, reduced = sp.cse(exprs, symbols=sp.numbered_symbols("t"))
    printer = PythonCodePrinter({"fully_qualified_modules": True, "standard": "python3"})
    body = [f"    {s} = {printer.doprint(e)}" for s, e in shared]
    m, n = od.J.shape
    out = [printer.doprint(e) for e in reduced]
    J = [out[i * n : (i + 1) * n] for i in range(m)]
    Lam = [out[m * n + i * m : m * n + (i + 1) * m] for i in range(m)]
    p = out[m * n + m * m :]

    def listed(rows: list[list[str]]) -> str:
        return "[" + ", ".join("[" + ", ".join(r) + "]" for r in rows) + "]"

    params = {s.name: float(v) for s, v in od.parameters.items()}
    lines = [
        f'"""Operational space of {od.robot_name}, task {od.task}: J, Lambda, p at q.',
        "",
        "Generated by armdyn (derive --opspace); needs only the standard library. TASK_ROWS",
        "names the rows; GRAVITY is the gravity used [m/s^2].",
        '"""',
        "",
        "import math",
        "",
        f"TASK = {od.task!r}",
        f"TASK_ROWS = {list(od.labels)!r}",
        f"GRAVITY = {tuple(float(x) for x in od.gravity)!r}",
        f"PARAMETERS = {params!r}",
        "",
        "",
        "def operational_space(q, parameters=None):",
        '    """Return {"J", "Lambda", "p"} (nested lists) at q (radians)."""',
        "    values = dict(PARAMETERS, **(parameters or {}))",
        *(f"    {k} = values[{k!r}]" for k in names),
        *(f"    q{i + 1} = q[{i}]" for i in range(od.n)),
        *body,
        f"    return {{'J': {listed(J)}, 'Lambda': {listed(Lam)}, 'p': [{', '.join(p)}]}}",
    ]
    return "\n".join(lines) + "\n"
