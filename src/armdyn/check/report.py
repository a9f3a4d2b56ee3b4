"""Text and JSON renderings of results, with the entries' names; the CLI only calls these.

The explicit form at one configuration, the engine cross-check and the solution check
(with its diagnoses). Text lines stay within :data:`WIDTH` columns for every robot:
matrices wider than that are printed in blocks of columns, as numpy does, and long
lists wrap. In text, entries within :data:`ROUND_OFF` of their term's scale print as 0
(round-off is not data); JSON keeps every number. The scale of M, B and C is the largest
magnitude among all three (B and C are M's derivatives: their round-off is M's, also
where they are zero throughout); G's is the largest |G_i| any direction of the gravity
would give (:func:`armdyn.dynamics.reference.gravity_scale`), when the caller gives it.
"""

from __future__ import annotations

import textwrap
import unicodedata
from collections.abc import Sequence
from typing import Any

import numpy as np

from armdyn.dynamics.form import ExplicitForm, entry_name, pairs
from armdyn.files import plural

WIDTH = 100  # [columns] of every text line
ROUND_OFF = 1e-12  # relative to the term's scale: |entry| ≤ ROUND_OFF × scale prints as 0
_ROW_LABEL = 7  # columns of "  τ12  " before the first cell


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


def wrap(text: str, indent: str = "  ") -> list[str]:
    """Return one line of text wrapped to WIDTH columns, continuation lines indented."""
    if _width(text) <= WIDTH:
        return [text]
    return textwrap.wrap(
        text, WIDTH, subsequent_indent=indent, break_long_words=False, break_on_hyphens=False
    )


def _fmt(x: float, scale: float) -> str:
    return f"{x: .10g}" if abs(x) > ROUND_OFF * scale else " 0"


def _largest(*arrays: np.ndarray) -> float:
    return max((float(np.max(np.abs(a))) for a in arrays if a.size), default=0.0)


def _matrix(term: str, title: str, mat: np.ndarray, scale: float) -> list[str]:
    n, cols = mat.shape
    labels = column_labels(term, n)
    cells = [
        [f"{entry_name(term, i, c, n)} = {_fmt(mat[i, c], scale)}" for c in range(cols)]
        for i in range(n)
    ]
    width = max([len(x) for row in cells for x in row] + [_width(x) for x in labels]) + 2
    per_block = max(1, (WIDTH - _ROW_LABEL) // width)
    lines = [title]
    for start in range(0, cols, per_block):
        stop = min(cols, start + per_block)
        if cols > per_block:
            lines.append(f"  columns {start + 1}–{stop} of {cols}")
        lines.append(
            " " * _ROW_LABEL + "".join(_pad(label, width) for label in labels[start:stop]).rstrip()
        )
        for i, row in enumerate(cells):
            lines.append(
                f"  τ{i + 1:<3} " + "".join(_pad(cell, width) for cell in row[start:stop]).rstrip()
            )
    return lines


def _q_text(q: Sequence[float], digits: str = "g") -> str:
    values = [f"{x:{digits}}" for x in q]
    return values[0] if len(values) == 1 else "(" + ", ".join(values) + ")"


def explicit_text(
    form: ExplicitForm,
    *,
    robot: str,
    source: str,
    joints: Sequence[str] = (),
    gravity_scale: float = 0.0,
    linear: Sequence[bool] = (),
) -> str:
    """Return the explicit form at one configuration as labelled text.

    Args:
        form: The explicit form at one configuration.
        robot: The robot's name.
        source: Where it was loaded from.
        joints: The joint names in q's order (printed when given).
        gravity_scale: G's scale for round-off (:func:`armdyn.dynamics.reference.
            gravity_scale` at form.q); G's own largest magnitude when larger or not given.
        linear: Per velocity coordinate, whether it is linear (a prismatic joint, a base's
            translation: m, N) rather than an angle (rad, N·m); the units say which.
    """
    n = form.n
    moved = [str(i + 1) for i, flag in enumerate(linear) if flag]
    inertia, force = "[kg·m²]", "[N·m]"
    if moved:
        inertia = f"[kg·m², kg·m or kg where indices are linear: {', '.join(moved)} (m)]"
        force = f"[N·m, N in row{'s' if len(moved) > 1 else ''} {', '.join(moved)}]"
    lines = [f"robot: {robot} ({source}), n = {n}"]
    if joints:
        lines += wrap(("joint: " if n == 1 else "joints (q's order): ") + ", ".join(joints))
    lines += wrap("q = " + _q_text(form.q))
    lines += [
        "gravity = (" + ", ".join(f"{g:g}" for g in form.gravity) + ") m/s²",
        f"engine: {form.engine}",
        "",
        "M(q) q̈ + B(q)[q̇q̇] + C(q)[q̇²] + G(q) = τ",
        "",
    ]
    scale = _largest(form.M, form.B, form.C)  # one scale: B and C are derivatives of M
    lines += _matrix("M", f"M(q): kinetic energy matrix, entries m_ij {inertia}", form.M, scale)
    lines.append("")
    if n > 1:
        title = f"B(q): Coriolis matrix, entries 2 b_ijk (j < k) {inertia}"
        lines += _matrix("B", title, form.B, scale)
    else:
        lines.append("B(q): Coriolis matrix: empty (one joint has no pairs j < k)")
    lines.append("")
    lines += _matrix("C", f"C(q): centrifugal matrix, entries b_ijj {inertia}", form.C, scale)
    lines.append("")
    lines.append(f"G(q): gravity vector {force}")
    scale = max(_largest(form.G), gravity_scale)
    lines += [f"  τ{i + 1:<3}  G{i + 1} = {_fmt(form.G[i], scale)}" for i in range(n)]
    return "\n".join(lines)


def _plain(a: np.ndarray) -> list:
    return (np.asarray(a) + 0.0).tolist()  # + 0.0 turns -0.0 into 0.0


def explicit_json(form: ExplicitForm, *, robot: str, joints: Sequence[str] = ()) -> dict[str, Any]:
    """Return the DESIGN.md JSON object of the explicit form at one configuration.

    ``"joints"`` names the joints in q's order (empty when not given).
    """
    return {
        "robot": robot,
        "joints": list(joints),
        "q": _plain(form.q),
        "gravity": _plain(form.gravity),
        "engine": form.engine,
        "pairs": [[j + 1, k + 1] for j, k in form.pairs],
        "M": _plain(form.M),
        "B": _plain(form.B),
        "C": _plain(form.C),
        "G": _plain(form.G),
    }


def _num(x: float) -> str:
    return f"{x:.3g}"


def _header(result: Any) -> list[str]:
    s = result.samples
    return [
        f"robot: {result.robot} ({result.source}), n = {result.n}",
        f"samples: {s.random} random (seed {s.seed}) + {s.special} special "
        f"(zero, ±π/2) = {plural(s.random + s.special, 'configuration')}",
        "gravity = (" + ", ".join(f"{g:g}" for g in result.gravity) + ") m/s²",
    ]


def crosscheck_text(result: Any) -> str:
    """Return the table of a :class:`armdyn.check.crosscheck.CrossCheck` and its verdict line."""
    head = ("solver", "term", "max abs error", "max rel error", "tolerance", "verdict")
    cells = [
        (
            r.solver,
            r.term,
            _num(r.max_abs),
            _num(r.max_rel),
            "λmin > 0" if r.term == "M positive definite" else _num(r.tolerance),
            "ok" if r.ok else "MISMATCH",
        )
        for r in result.rows
    ]
    widths = [max(len(row[c]) for row in [head, *cells]) for c in range(len(head))]
    lines = _header(result) + [""]
    lines += [
        "  ".join(f"{x:<{w}}" for x, w in zip(row, widths)).rstrip() for row in [head, *cells]
    ]
    for r in result.rows:
        always = r.term == "M positive definite" or r.term.startswith("Mdot")  # what they mean
        if always or (r.note and not r.ok):
            lines += wrap(f"note: {r.solver} {r.term}: {r.note}")
    for note in result.notes:
        lines += wrap(f"note: {note}")
    lines += wrap(crosscheck_verdict(result))
    return "\n".join(lines)


def crosscheck_verdict(result: Any) -> str:
    """Return the one-line verdict of an engine cross-check."""
    solvers = result.solver_verdicts()
    if result.ok:
        return (
            f"verdict: ok: {plural(len(solvers), 'solver')} ({', '.join(solvers)}) agree "
            f"with Pinocchio in {plural(len(result.rows), 'check')}"
        )
    bad = [f"{r.solver} {r.term}" for r in result.rows if not r.ok]
    return f"verdict: MISMATCH: {len(bad)} of {len(result.rows)} checks: {'; '.join(bad)}"


def _position(e: Any) -> str:
    return e.term + "[" + ",".join(str(p) for p in e.position) + "]"


def solution_text(result: Any) -> str:
    """Return the report of a :class:`armdyn.check.solution_check.SolutionCheck`.

    The entry-by-entry verdict, then the verdict line, then the likely causes (the
    diagnoses), when any explains the wrong entries.
    """
    # imports sympy (~1 s), only to check a solution
    from armdyn.check.solution_check import SOLUTION_TOL

    lines = _header(result) + [
        f"solution: {result.solution}",
        f"tolerance: {SOLUTION_TOL:g} relative to the largest value of each term over the samples",
        "",
    ]
    wrong = result.wrong
    if wrong:
        lines.append(f"wrong ({len(wrong)}):")
    for e in wrong:
        lines += wrap(
            f"  {e.entry} ({_position(e)}): at q = {_q_text(e.q, '.4g')}: "
            f"yours = {e.yours:.10g}, expected = {e.expected:.10g}",
            "      ",
        )
        if e.difference is not None:
            lines += wrap(f"      {e.entry}: yours − expected = {e.difference}", "        ")
    right = [e for e in result.entries if e.ok]
    lines += wrap(f"right ({len(right)}): " + (", ".join(e.entry for e in right) or "none"))
    for note in result.notes:
        lines += wrap(f"note: {note}")
    total = plural(len(result.entries), "entry", "entries")
    if result.ok:
        lines.append(f"verdict: ok: all {total} agree with Pinocchio")
    else:
        lines += wrap(
            f"verdict: MISMATCH: {len(wrong)} of {total} wrong: {', '.join(e.entry for e in wrong)}"
        )
    if result.diagnoses:
        lines.append("")
        lines.append("likely cause:")
        for d in result.diagnoses:
            lines += wrap(f"  {d.term}: {d.message} ({d.kind}: {', '.join(d.entries)})", "    ")
    return "\n".join(lines)


def _json_head(result: Any) -> dict[str, Any]:
    s = result.samples
    return {
        "robot": result.robot,
        "source": result.source,
        "n": result.n,
        "gravity": list(result.gravity),
        "samples": {"random": s.random, "special": s.special, "seed": s.seed},
    }


def _finite(x: float) -> float | None:
    return x if x == x and abs(x) != float("inf") else None


def crosscheck_json(result: Any) -> dict[str, Any]:
    """Return the JSON object of an engine cross-check."""
    out = _json_head(result)
    out["checks"] = [
        {
            "solver": r.solver,
            "term": r.term,
            "max_abs_error": _finite(r.max_abs),
            "max_rel_error": _finite(r.max_rel),
            "tolerance": r.tolerance,
            "ok": r.ok,
            "note": r.note,
        }
        for r in result.rows
    ]
    out["solvers"] = result.solver_verdicts()
    out["notes"] = list(result.notes)
    out["ok"] = result.ok
    return out


def solution_json(result: Any) -> dict[str, Any]:
    """Return the JSON object of a solution check, with ``"diagnoses"`` (DESIGN.md)."""
    out = _json_head(result)
    out["solution"] = result.solution
    out["entries"] = [
        {
            "entry": e.entry,
            "position": list(e.position),
            "term": e.term,
            "ok": e.ok,
            "yours": _finite(e.yours),
            "expected": e.expected,
            "q": list(e.q),
            "difference": e.difference,
        }
        for e in result.entries
    ]
    out["diagnoses"] = [d.as_json() for d in result.diagnoses]
    out["notes"] = list(result.notes)
    out["ok"] = result.ok
    return out
