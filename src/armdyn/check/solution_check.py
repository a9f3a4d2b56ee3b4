"""Checking a solution file against Pinocchio: every entry of M, B, C, G at the samples.

Each entry of a parsed :class:`armdyn.check.solution.Solution` is evaluated numerically by
:mod:`armdyn.codegen.evaluate` as one graph (no code generated) at the configurations of
:func:`armdyn.check.crosscheck.sample_configurations`, with the robot's parameter values
(L, r, m, Izz of each link and g, the y-component of gravity), and compared with
:class:`~armdyn.dynamics.reference.PinocchioEngine`, relative to the largest magnitude of
its term. Wrong entries of parameter arms also get ``yours − expected`` simplified from
the symbolic derivation, in the solution-file syntax.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import sympy as sp

from armdyn.check.crosscheck import Samples, sample_configurations
from armdyn.check.diagnose import Diagnosis, Difference, diagnose
from armdyn.check.solution import Solution, SolutionEntry
from armdyn.codegen.evaluate import evaluate
from armdyn.codegen.sympy_ import from_sympy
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

SOLUTION_TOL = 1e-9  # relative to the largest |entry| of the term over the samples


@dataclass(frozen=True)
class EntryCheck:
    """One entry of a solution compared with Pinocchio at the samples.

    Attributes:
        entry: The entry's name (``m12``, ``2b_312``, ``b_122``, ``G3``).
        position: 1-based (i, j), or (i,) for G.
        term: ``"M"``, ``"B"``, ``"C"`` or ``"G"``.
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
    """Compare every entry of a parsed solution with Pinocchio's explicit form.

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
    smp = sample_configurations(robot, samples, seed)
    ref = PinocchioEngine(robot).batch(smp.q)
    yours = _solution_values(robot, solution, smp.q)
    refs = {"M": ref.M, "B": ref.B, "C": ref.C, "G": ref.G[:, :, None]}
    scales = {t: float(np.max(np.abs(a))) if a.size else 1.0 for t, a in refs.items()}
    notes: list[str] = []
    if differences is None:
        differences = (robot.arm is not None or robot.dh is not None) and (
            robot.n <= SYMBOLIC_MAX_DOF
        )
    derivation = None
    budget = [MAX_DIFFERENCES_TOTAL]
    results = []
    symbolic: dict[str, Difference | None] = {}
    for e, got in zip(solution.entries, yours):
        expected = refs[e.term][:, e.row, e.col]
        err = np.where(np.isfinite(got), np.abs(got - expected), np.inf)
        worst = int(np.argmax(err))
        scale = scales[e.term] if scales[e.term] > 0 else 1.0
        ok = bool(err[worst] <= SOLUTION_TOL * scale)
        diff = None
        if not ok and differences:
            if derivation is None:
                derivation = derive(robot)
            symbolic[e.name] = _difference(robot, e, derivation, budget)
            if symbolic[e.name] is not None:
                diff = to_solution_syntax(sp.factor_terms(symbolic[e.name].difference), robot.n)
        results.append(
            EntryCheck(
                e.name,
                e.position,
                e.term,
                ok,
                float(got[worst]),
                float(expected[worst]),
                tuple(float(x) for x in smp.q[worst]),
                diff,
            )
        )
    if any(not r.ok for r in results) and not differences:
        notes.append(
            "yours − expected is given symbolically only for arms from parameters "
            f"of up to {SYMBOLIC_MAX_DOF} joints"
        )
    elif any(not r.ok and r.difference is None for r in results):
        notes.append(
            "yours − expected: difference too large to print where it is not given "
            f"(more than {MAX_DIFFERENCE_TERMS} terms, or {MAX_DIFFERENCES_TOTAL} in all)"
        )
    found = diagnose(
        robot,
        solution,
        smp.q,
        yours,
        ref,
        [r.ok for r in results],
        rel_tol=SOLUTION_TOL,
        differences=symbolic if differences else None,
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
    )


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
