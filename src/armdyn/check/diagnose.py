"""Likely causes of a wrong solution: one explanation per term, in the explicit form's terms.

A student's mistakes are systematic: B written with b_ijk instead of 2 b_ijk, g taken as
+9.81, C transposed, B's columns in another pair order, two entries swapped, one term
dropped, or the Christoffel symbols with + on the third partial derivative. Each is
decided numerically at the sample configurations of the check, with the check's own
tolerance (relative to the largest magnitude of the term), so it works for any robot; the
symbolic difference is used only to name a missing monomial. A term gets at most one
diagnosis, and a term none of these explains gets none: nothing is guessed. The
operational-space terms J, Lambda and p get the ones that fit them (sign, factor,
transposed for a square J, swapped, missing-term for J), decided at the samples where
they are judged.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from fractions import Fraction

import numpy as np
import sympy as sp

from armdyn.check.flipped import flipped_christoffel, mass_derivatives
from armdyn.check.solution import ALL_TERMS, Solution, term_entry_name
from armdyn.dynamics.form import ExplicitForm, pairs
from armdyn.robot.model import Robot
from armdyn.symbolic.formats import to_solution_syntax

KINDS = (
    "factor",
    "sign",
    "transposed",
    "pair-order",
    "swapped",
    "missing-term",
    "christoffel-sign",
)
TERMS = ALL_TERMS  # M, B, C, G, J, Lambda, p
_RATIONAL_DENOMINATOR = 12  # a factor is named as p/q with q up to this when it is one
_RATIONAL_TOL = 1e-9  # relative: how close a factor must be to p/q to be named so


@dataclass(frozen=True)
class Diagnosis:
    """One explanation of the wrong entries of one term.

    Attributes:
        kind: One of KINDS.
        term: ``"M"``, ``"B"``, ``"C"``, ``"G"``, ``"J"``, ``"Lambda"`` or ``"p"``.
        entries: The wrong entries it explains, by name (m12, 2b_112, G1, J12).
        message: The explanation in the explicit form's terms.
    """

    kind: str
    term: str
    entries: tuple[str, ...]
    message: str

    def __post_init__(self) -> None:
        """Validate kind, term and entries."""
        if self.kind not in KINDS:
            raise ValueError(f"diagnosis kind {self.kind!r}; allowed: {', '.join(KINDS)}")
        if self.term not in TERMS:
            raise ValueError(f"diagnosis term {self.term!r}; allowed: {', '.join(TERMS)}")
        if not self.entries:
            raise ValueError("a diagnosis explains at least one entry")

    def as_json(self) -> dict[str, object]:
        """Return the DESIGN.md object ``{"kind", "term", "entries", "message"}``."""
        return {
            "kind": self.kind,
            "term": self.term,
            "entries": list(self.entries),
            "message": self.message,
        }


@dataclass(frozen=True)
class Difference:
    """The symbolic side of one wrong entry: yours − expected, and the expected entry."""

    difference: sp.Expr
    expected: sp.Expr


class _Term:
    """Yours and expected of one term at the samples, and what is wrong in it."""

    def __init__(
        self,
        term: str,
        yours: np.ndarray,
        expected: np.ndarray,
        tol: float,
        wrong: list[tuple[int, int]],
        n: int,
    ) -> None:
        self.term, self.yours, self.expected, self.tol = term, yours, expected, tol
        self.wrong, self.n = wrong, n

    def name(self, cell: tuple[int, int]) -> str:
        return term_entry_name(self.term, cell[0], cell[1], self.n)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(self.name(c) for c in self.wrong)

    def close(self, a: np.ndarray, b: np.ndarray) -> bool:
        return bool(np.all(np.abs(a - b) <= self.tol))

    def wrong_close(self, other: np.ndarray) -> bool:
        """Whether every wrong entry of yours equals ``other`` (same shape as expected)."""
        rows, cols = zip(*self.wrong)
        return self.close(self.yours[:, rows, cols], other[:, rows, cols])


def _g_text(robot: Robot) -> str:
    g = robot.gravity
    axes = np.flatnonzero(g)
    if len(axes) != 1:
        return "with gravity (" + ", ".join(f"{x:g}" for x in g) + ") m/s²"
    vec = ["0", "0", "0"]
    vec[int(axes[0])] = "g"
    value = f"{g[axes[0]]:g}".replace("-", "−")
    return f"with g = [{' '.join(vec)}]ᵀ and g = {value}"


def _factor_name(c: float) -> str:
    f = Fraction(c).limit_denominator(_RATIONAL_DENOMINATOR)
    if abs(float(f) - c) <= _RATIONAL_TOL * abs(c):
        return str(f.numerator) if f.denominator == 1 else f"{f.numerator}/{f.denominator}"
    return f"{c:.6g}"


def _sign(t: _Term, robot: Robot) -> tuple[str, str] | None:
    if not t.wrong_close(-t.expected):
        return None
    if t.term == "G":
        nonzero = {(i, 0) for i in range(t.n) if np.any(np.abs(t.expected[:, i, 0]) > t.tol)}
        if nonzero <= set(t.wrong):
            return "sign", (f"your G has the opposite sign: {_g_text(robot)}, G = −Σ m Jᵀ g")
    if len(t.wrong) == 1:
        return "sign", f"{t.names[0]} has the opposite sign"
    return "sign", (
        f"your {t.term} has the opposite sign: {', '.join(t.names)} are −1 × the expected entries"
    )


def _factor(t: _Term) -> tuple[str, str] | None:
    rows, cols = zip(*t.wrong)
    y, e = t.yours[:, rows, cols], t.expected[:, rows, cols]
    norm = float(np.sum(e * e))
    if norm == 0.0:
        return None
    c = float(np.sum(y * e)) / norm
    if abs(c) < _RATIONAL_TOL or abs(c + 1) < _RATIONAL_TOL or not t.close(y, c * e):
        return None
    name = _factor_name(c)
    if t.term == "B" and name == "1/2":
        return "factor", "your B is b_ijk; the explicit form's B holds 2 b_ijk"
    if t.term == "C" and name == "2":
        return "factor", "your C holds 2 b_ijj; the explicit form's C is b_ijj"
    return "factor", (
        f"every wrong entry of your {t.term} is {name} × the expected one ({', '.join(t.names)})"
    )


_TRANSPOSED = {"M": "m_ij", "B": "2 b_ijk", "C": "b_ijj", "J": "∂x_i/∂q_j"}


def _transposed(t: _Term) -> tuple[str, str] | None:
    if t.term not in _TRANSPOSED or t.yours.shape[1] != t.yours.shape[2] or t.n < 2:
        return None
    if not t.close(t.yours, t.expected.transpose(0, 2, 1)):  # the whole term, not part
        return None
    also = ""
    if t.wrong_close(-t.expected):
        also = f" (for this robot {t.term}ᵀ = −{t.term}, so it is also {t.term} negated)"
    row = "row i (task row x_i)" if t.term == "J" else "row τi"
    return "transposed", (
        f"your {t.term} is transposed: {row} must hold "
        f"{_TRANSPOSED[t.term]}, yours holds column i there{also}"
    )


def _pair_order(t: _Term) -> tuple[str, str] | None:
    if t.term != "B" or t.n < 3:
        return None
    y, e = t.yours, t.expected
    cols = y.shape[2]
    fixed = {c for c in range(cols) if t.close(y[:, :, c], e[:, :, c])}
    free = [c for c in range(cols) if c not in fixed]
    targets = [d for d in range(cols) if d not in fixed]
    match = {c: [d for d in targets if t.close(y[:, :, c], e[:, :, d])] for c in free}
    owner: dict[int, int] = {}

    def assign(c: int, seen: set[int]) -> bool:
        for d in match[c]:
            if d not in seen:
                seen.add(d)
                if d not in owner or assign(owner[d], seen):
                    owner[d] = c
                    return True
        return False

    if not free or not all(assign(c, set()) for c in free):
        return None
    order = {c: c for c in fixed} | {c: d for d, c in owner.items()}
    p = pairs(t.n)

    def text(idx: Sequence[int]) -> str:
        return ",".join(f"({p[i][0] + 1},{p[i][1] + 1})" for i in idx)

    return "pair-order", (
        f"B's columns are in the order {text([order[c] for c in range(cols)])}"
        f"; the explicit form uses {text(range(cols))}"
    )


def _christoffel(t: _Term, flipped: np.ndarray) -> tuple[str, str] | None:
    if not t.close(t.yours, flipped):
        return None
    what = "2 b_ijk" if t.term == "B" else "b_ijj"
    return "christoffel-sign", (
        f"your {t.term} holds {what} with b_ijk = ½ (∂m_ij/∂q_k + "
        "∂m_ik/∂q_j + ∂m_jk/∂q_i); the Christoffel symbols have "
        "− ∂m_jk/∂q_i"
    )


def _swapped(t: _Term) -> tuple[str, str] | None:
    left = list(t.wrong)
    found = []
    while left:
        a = left.pop(0)
        for b in left:
            if t.close(t.yours[:, a[0], a[1]], t.expected[:, b[0], b[1]]) and t.close(
                t.yours[:, b[0], b[1]], t.expected[:, a[0], a[1]]
            ):
                left.remove(b)
                found.append(f"{t.name(a)} and {t.name(b)} are swapped")
                break
        else:
            return None
    return "swapped", "; ".join(found)


def _missing(
    t: _Term, differences: Mapping[str, Difference | None], n: int
) -> tuple[str, str] | None:
    said: dict[str, list[str]] = {}
    for name in t.names:
        d = differences.get(name)
        if d is None or d.difference == 0 or d.difference.is_Add:
            return None
        parts = [
            sp.Mul.make_args(x.as_coeff_Mul()[1]) for x in sp.Add.make_args(sp.expand(d.expected))
        ]
        missing = -d.difference
        if sp.Mul.make_args(missing.as_coeff_Mul()[1]) in parts:
            said.setdefault(
                f"lack{'' if len(t.names) > 1 else 's'} {to_solution_syntax(missing, n)}", []
            ).append(name)
        else:
            said.setdefault(
                f"ha{'ve' if len(t.names) > 1 else 's'} the extra term "
                f"{to_solution_syntax(d.difference, n)}",
                [],
            ).append(name)
    lines = []
    for what, names in said.items():
        if len(names) == 1:
            what = what.replace("lack ", "lacks ").replace("have ", "has ")
        lines.append(f"{' and '.join(names)} {what}")
    return "missing-term", "; ".join(lines)


def diagnose(
    robot: Robot,
    solution: Solution,
    q: np.ndarray,
    yours: np.ndarray,
    expected: ExplicitForm,
    ok: Sequence[bool],
    *,
    rel_tol: float,
    differences: Mapping[str, Difference | None] | None = None,
    task_terms: Mapping[str, tuple[np.ndarray, np.ndarray]] | None = None,
) -> tuple[Diagnosis, ...]:
    """Explain the wrong entries of a checked solution, at most one diagnosis per term.

    Args:
        robot: The robot the solution is for.
        solution: The parsed solution.
        q: The sample configurations (N, n) [rad or m].
        yours: The solution's values, (entries, N), in ``solution.entries`` order.
        expected: Pinocchio's explicit form at q (a batch).
        ok: Whether each entry (``solution.entries`` order) is right.
        rel_tol: The check's tolerance, relative to each term's largest magnitude.
        differences: Per wrong entry's name, yours − expected and the expected entry
            symbolically (parameter arms), used only to name a missing monomial.
        task_terms: Per operational-space term present (J, Lambda, p), Pinocchio's values
            (N, rows, cols) and the (N,) mask of the samples at which it is judged.

    Returns:
        The diagnoses in the order M, B, C, G, J, Lambda, p; empty when nothing fits.
    """
    n = robot.n
    refs = {"M": expected.M, "B": expected.B, "C": expected.C, "G": expected.G[:, :, None]}
    judged = {t: np.ones(len(q), dtype=bool) for t in refs}
    for term, (values, mask) in (task_terms or {}).items():
        refs[term], judged[term] = values, np.asarray(mask, dtype=bool)
    flipped: tuple[np.ndarray, np.ndarray] | None = None
    out = []
    for term in TERMS:
        entries = [
            (e, good) for e, good in zip(range(len(ok)), ok) if solution.entries[e].term == term
        ]
        wrong = [
            (solution.entries[e].row, solution.entries[e].col) for e, good in entries if not good
        ]
        if not wrong:
            continue
        keep = judged[term]
        ref = refs[term][keep]
        if not len(ref):
            continue
        mine = np.empty_like(ref)
        for e, _ in entries:
            entry = solution.entries[e]
            mine[:, entry.row, entry.col] = yours[e][keep]
        scale = float(np.max(np.abs(ref))) if ref.size else 0.0
        t = _Term(term, mine, ref, rel_tol * (scale if scale > 0 else 1.0), wrong, n)
        found = None
        if np.all(np.isfinite(mine)):
            found = _transposed(t)
            if found is None and term in ("B", "C") and n > 1:
                if flipped is None:
                    flipped = flipped_christoffel(mass_derivatives(robot, q))
                found = _christoffel(t, flipped[0] if term == "B" else flipped[1])
            found = found or _sign(t, robot) or _factor(t) or _pair_order(t) or _swapped(t)
        if found is None and differences is not None:
            found = _missing(t, differences, n)
        if found is not None:
            out.append(Diagnosis(found[0], term, t.names, found[1]))
    return tuple(out)
