"""Checking a solution file against Pinocchio: every entry it holds at the samples.

Each entry of a parsed :class:`armdyn.check.solution.Solution` is evaluated numerically by
:mod:`armdyn.codegen.evaluate` as one graph (no code generated) at the configurations of
:func:`armdyn.check.samples.sample_configurations`, with the robot's parameter values
(L, r, m, Izz of each link and g, the y-component of gravity), and compared with
:class:`~armdyn.dynamics.reference.PinocchioEngine`, relative to the largest magnitude of
its term. J, Lambda and p (the tip's operational space of a planar parameter arm) are
compared with :mod:`armdyn.check.task_reference`: J at every sample, Lambda and p at the
samples where J M⁻¹ Jᵀ is regular (the others are counted in a note). Wrong entries of
parameter arms also get ``yours − expected`` simplified from the symbolic derivation
(M, B, C, G and J), in the solution-file syntax.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import sympy as sp

from armdyn.check.diagnose import Diagnosis, Difference, diagnose
from armdyn.check.samples import Samples, sample_configurations
from armdyn.check.solution import Solution, SolutionEntry
from armdyn.check.task_reference import regular_note, task_reference
from armdyn.codegen.evaluate import evaluate
from armdyn.codegen.sympy_ import from_sympy
from armdyn.dynamics.eligibility import require_fixed_base
from armdyn.dynamics.reference import PinocchioEngine
from armdyn.errors import SolutionError
from armdyn.limits import (
    DEFAULT_SAMPLES,
    MAX_DIFFERENCE_TERMS,
    MAX_DIFFERENCES_TOTAL,
    SYMBOLIC_MAX_DOF,
)
from armdyn.robot.model import Robot
from armdyn.symbolic.derivation import derive
from armdyn.symbolic.dh import table_values
from armdyn.symbolic.formats import to_solution_syntax
from armdyn.symbolic.notation import q_symbols, symbol
from armdyn.symbolic.opspace import OPSPACE_TERMS, derive_opspace

SOLUTION_TOL = 1e-9  # relative to the largest |entry| of the term over the samples


@dataclass(frozen=True)
class EntryCheck:
    """One entry of a solution compared with Pinocchio at the samples.

    Attributes:
        entry: The entry's name (``m12``, ``2b_312``, ``b_122``, ``G3``).
        position: 1-based (i, j), or (i,) for G.
        term: ``"M"``, ``"B"``, ``"C"``, ``"G"``, ``"J"``, ``"Lambda"`` or ``"p"``.
        ok: Whether it agrees at every sample.
        yours: The solution's value at the worst sample.
        expected: Pinocchio's value there.
        q: The worst sample [rad or m].
        difference: yours − expected, symbolic (parameter arms only), or None.
    """

    entry: str
    position: tuple[int, ...]
    term: str
    ok: bool
    yours: float
    expected: float
    q: tuple[float, ...]
    difference: str | None = None


@dataclass(frozen=True)
class SolutionCheck:
    """The result of :func:`check_solution`."""

    robot: str
    source: str
    solution: str
    n: int
    gravity: tuple[float, float, float]
    samples: Samples
    entries: tuple[EntryCheck, ...]
    notes: tuple[str, ...]
    diagnoses: tuple[Diagnosis, ...] = ()
    task: str | None = None  # the task of J, Lambda, p when the solution holds them

    @property
    def ok(self) -> bool:
        """Whether every entry is right."""
        return all(e.ok for e in self.entries)

    @property
    def wrong(self) -> tuple[EntryCheck, ...]:
        """The wrong entries."""
        return tuple(e for e in self.entries if not e.ok)


def parameter_values(robot: Robot) -> dict[sp.Symbol, float]:
    """Return {sympy symbol: value} of L, r, m, Izz and g (gravity's y) for parameter arms.

    Arms from DH tables give a, d, m, rx, ry, rz, Ixx … Iyz of every link and g, gravity's
    component along the base axis it lies on (none when it is oblique).
    """
    if robot.dh is not None:
        return table_values(robot.dh, tuple(float(x) for x in robot.gravity))
    if robot.arm is None:
        return {}
    values = {symbol("g"): float(robot.gravity[1])}
    for i, link in enumerate(robot.arm.links, start=1):
        for kind in ("L", "r", "m", "Izz"):
            values[symbol(f"{kind}{i}")] = float(getattr(link, kind))
    return values


def _solution_values(robot: Robot, solution: Solution, q: np.ndarray) -> np.ndarray:
    """Evaluate every entry of the solution at the samples: (entries, N)."""
    qs = q_symbols(robot.n)
    values = parameter_values(robot)
    known = set(qs) | set(values)
    for e in solution.entries:
        extra = sorted(str(s) for s in e.expr.free_symbols - known)
        if extra:
            raise SolutionError(
                f"{solution.source}: {e.label} ({e.name}): symbol '{extra[0]}' has no value "
                f"for {robot.name} (a URDF robot has no L, r, m, Izz or g parameters) in "
                f"'{e.text}'; allowed: q1…q{robot.n}, pi, c/s shorthands, numbers",
                value=extra[0],
                allowed=f"q1…q{robot.n}",
            )
    graph = from_sympy([e.expr for e in solution.entries], [*qs, *values])
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):  # Λ where s2 = 0
        return evaluate(graph, [*q.T, *(float(v) for v in values.values())], (q.shape[0],))


def _difference(
    robot: Robot, entry: SolutionEntry, derivation: Any, budget: list[int]
) -> Difference | None:
    """Return yours − expected from the symbolic derivation, or None when too large.

    ``budget`` holds the expansion terms left for the whole check (MAX_DIFFERENCES_TOTAL);
    each difference takes its bound on the number of terms from it.
    """
    expected = getattr(derivation, entry.term)[entry.row, entry.col]
    yours = entry.expr
    if symbol("g") not in derivation.parameters:  # gravity not along y: numeric in G
        yours = yours.subs(symbol("g"), float(robot.gravity[1]))
    diff = yours - expected
    size = expanded_size(diff)
    if size > MAX_DIFFERENCE_TERMS or size > budget[0]:
        return None  # (a + b + …)**7 and the like: expanding would take too long
    budget[0] -= size
    return Difference(sp.expand(diff), expected)


def check_solution(
    robot: Robot,
    solution: Solution,
    *,
    samples: int = DEFAULT_SAMPLES,
    seed: int = 0,
    differences: bool | None = None,
) -> SolutionCheck:
    """Compare every entry of a parsed solution with Pinocchio (explicit and task space).

    Args:
        robot: The robot the solution is for (parameter values come from it).
        solution: A :class:`armdyn.check.solution.Solution` of ``robot.n`` joints.
        samples: Number of random configurations (special ones are added).
        seed: Seed of the random configurations.
        differences: Give wrong entries' symbolic differences (default: for parameter arms
            of up to SYMBOLIC_MAX_DOF joints).

    Raises:
        SolutionError: The solution uses a parameter symbol the robot has no value for.
    """
    require_fixed_base(robot)  # a solution file is a fixed-base closed form
    smp = sample_configurations(robot, samples, seed)
    ref = PinocchioEngine(robot).batch(smp.q)
    refs = {"M": ref.M, "B": ref.B, "C": ref.C, "G": ref.G[:, :, None]}
    judged = {t: np.ones(len(smp.q), dtype=bool) for t in refs}
    notes: list[str] = []
    task = solution.task or "xy"
    opspace = [t for t in solution.terms if t in OPSPACE_TERMS]
    if opspace:
        tr = task_reference(robot, smp.q, task)
        refs |= {"J": tr.J, "Lambda": tr.Lambda, "p": tr.p[:, :, None]}
        judged |= {"J": judged["M"], "Lambda": tr.regular, "p": tr.regular}
        if "Lambda" in opspace or "p" in opspace:
            notes.append(regular_note(task, opspace, tr.regular))
    yours = _solution_values(robot, solution, smp.q)
    scales = {t: _scale(a[judged[t]]) for t, a in refs.items()}
    if differences is None:
        differences = (robot.arm is not None or robot.dh is not None) and (
            robot.n <= SYMBOLIC_MAX_DOF
        )
    derived: dict[str, Any] = {}
    budget = [MAX_DIFFERENCES_TOTAL]
    results = []
    symbolic: dict[str, Difference | None] = {}
    for e, got in zip(solution.entries, yours):
        where = np.flatnonzero(judged[e.term])
        expected = refs[e.term][where, e.row, e.col]
        mine = got[where]
        err = np.where(np.isfinite(mine), np.abs(mine - expected), np.inf)
        worst = int(np.argmax(err)) if len(err) else 0
        ok = bool(err[worst] <= SOLUTION_TOL * scales[e.term]) if len(err) else True
        diff = None
        if not ok and differences and e.term not in ("Lambda", "p"):
            kind = "J" if e.term == "J" else "MBCG"
            if kind not in derived:
                derived[kind] = derive_opspace(robot, task) if kind == "J" else derive(robot)
            symbolic[e.name] = _difference(robot, e, derived[kind], budget)
            if symbolic[e.name] is not None:
                diff = to_solution_syntax(sp.factor_terms(symbolic[e.name].difference), robot.n)
        at = int(where[worst]) if len(where) else 0
        results.append(
            EntryCheck(
                e.name,
                e.position,
                e.term,
                ok,
                float(got[at]) if len(where) else 0.0,
                float(refs[e.term][at, e.row, e.col]) if len(where) else 0.0,
                tuple(float(x) for x in smp.q[at]),
                diff,
            )
        )
    notes += _difference_notes(results, differences)
    found = diagnose(
        robot,
        solution,
        smp.q,
        yours,
        ref,
        [r.ok for r in results],
        rel_tol=SOLUTION_TOL,
        differences=symbolic if differences else None,
        task_terms={t: (refs[t], judged[t]) for t in opspace},
    )
    return SolutionCheck(
        robot=robot.name,
        source=str(robot.source),
        solution=solution.source,
        n=robot.n,
        gravity=tuple(float(g) for g in robot.gravity),
        samples=smp,
        entries=tuple(results),
        notes=tuple(notes),
        diagnoses=found,
        task=task if opspace else None,
    )


def _scale(values: np.ndarray) -> float:
    """Return the largest |value| (1 when there is none or it is 0): a term's scale."""
    largest = float(np.max(np.abs(values))) if values.size else 0.0
    return largest if largest > 0 else 1.0


def _difference_notes(results: list[EntryCheck], differences: bool) -> list[str]:
    """Return the notes on the symbolic differences of the wrong entries."""
    notes = []
    wrong = [r for r in results if not r.ok]
    if any(r.term in ("Lambda", "p") for r in wrong):
        notes.append(
            "yours − expected is not given for Lambda and p (ratios of trigonometric sums)"
        )
    wrong = [r for r in wrong if r.term not in ("Lambda", "p")]
    if wrong and not differences:
        notes.append(
            "yours − expected is given symbolically only for arms from parameters "
            f"of up to {SYMBOLIC_MAX_DOF} joints"
        )
    elif any(r.difference is None for r in wrong):
        notes.append(
            "yours − expected: difference too large to print where it is not given "
            f"(more than {MAX_DIFFERENCE_TERMS} terms, or {MAX_DIFFERENCES_TOTAL} in all)"
        )
    return notes


def expanded_size(expr: sp.Expr) -> int:
    """Return an upper bound on the number of terms of ``sp.expand(expr)``.

    Used to refuse expanding expressions such as ``(a + b + …)**16`` whose expansion
    would take too long.
    """
    if expr.is_Atom:
        return 1
    if expr.is_Add:
        return sum(expanded_size(a) for a in expr.args)
    if expr.is_Mul:
        return math.prod(expanded_size(a) for a in expr.args)
    if expr.is_Pow:
        base, exp = expr.args
        size = expanded_size(base)
        if exp.is_Integer and exp > 0:
            return math.comb(size + int(exp) - 1, int(exp))
        return size
    return 1 + sum(expanded_size(a) for a in expr.args)
