"""Text and JSON renderings of the explicit form, with the seed's entry names."""

from __future__ import annotations

import unicodedata
from typing import Any

import numpy as np

from armdyn.form import ExplicitForm, entry_name, pairs


def column_labels(term: str, n: int) -> list[str]:
    """Return what each column multiplies: q̈j, q̇jq̇k or q̇j²."""
    if term == "M":
        return [f"q̈{j + 1}" for j in range(n)]
    if term == "B":
        return [f"q̇{j + 1}q̇{k + 1}" for j, k in pairs(n)]
    return [f"q̇{j + 1}²" for j in range(n)]


def _width(text: str) -> int:
    """Return the display width of text (combining dots over q take no column)."""
    return sum(not unicodedata.combining(ch) for ch in text)


def _pad(text: str, width: int) -> str:
    return text + " " * (width - _width(text))


def _fmt(x: float) -> str:
    return f"{x: .10g}" if x != 0 else " 0"


def _matrix(term: str, title: str, mat: np.ndarray) -> list[str]:
    n = mat.shape[0]
    labels = column_labels(term, n)
    cells = [[f"{entry_name(term, i, c, n)} = {_fmt(mat[i, c])}" for c in range(mat.shape[1])]
             for i in range(n)]
    width = max([len(x) for row in cells for x in row] + [_width(x) for x in labels]) + 2
    lines = [title, "       " + "".join(_pad(label, width) for label in labels).rstrip()]
    for i, row in enumerate(cells):
        lines.append(f"  τ{i + 1:<3} " + "".join(_pad(cell, width) for cell in row).rstrip())
    return lines


def explicit_text(form: ExplicitForm, *, robot: str, source: str) -> str:
    """Return the explicit form at one configuration as labelled text."""
    n = form.n
    lines = [
        f"robot: {robot} ({source}), n = {n}",
        "q = (" + ", ".join(f"{x:g}" for x in form.q) + ")",
        "gravity = (" + ", ".join(f"{g:g}" for g in form.gravity) + ") m/s²",
        f"engine: {form.engine}",
        "",
        "M(q) q̈ + B(q)[q̇q̇] + C(q)[q̇²] + G(q) = τ",
        "",
    ]
    lines += _matrix("M", "M(q): kinetic energy matrix, entries m_ij [kg·m²]", form.M)
    lines.append("")
    if n > 1:
        lines += _matrix("B", "B(q): Coriolis matrix, entries 2 b_ijk (j < k) [kg·m²]", form.B)
    else:
        lines.append("B(q): Coriolis matrix: empty (one joint has no pairs j < k)")
    lines.append("")
    lines += _matrix("C", "C(q): centrifugal matrix, entries b_ijj [kg·m²]", form.C)
    lines.append("")
    lines.append("G(q): gravity vector [N·m]")
    lines += [f"  τ{i + 1:<3}  G{i + 1} = {_fmt(form.G[i])}" for i in range(n)]
    return "\n".join(lines)


def explicit_json(form: ExplicitForm, *, robot: str) -> dict[str, Any]:
    """Return the DESIGN.md JSON object of the explicit form at one configuration."""
    def plain(a: np.ndarray) -> list:
        return (np.asarray(a) + 0.0).tolist()  # + 0.0 turns -0.0 into 0.0

    return {
        "robot": robot,
        "q": plain(form.q),
        "gravity": plain(form.gravity),
        "engine": form.engine,
        "pairs": [[j + 1, k + 1] for j, k in form.pairs],
        "M": plain(form.M),
        "B": plain(form.B),
        "C": plain(form.C),
        "G": plain(form.G),
    }
