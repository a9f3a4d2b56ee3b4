"""Cross-checks of the explicit form: independent solvers, and solution files, vs Pinocchio.

The reference engine (:class:`~armdyn.dynamics.reference.PinocchioEngine`, never generated
code, so a check stays independent of the derivation it checks) is compared at
reproducible random
configurations (within finite joint limits, else [−π, π]) plus special ones (zero, all
joints at ±π/2, each joint alone at ±π/2; clipped to the limits) with every solver that
applies:

- ``planar3``: the closed form of the planar 3-link arm of the CS223A solution set
  (Khatib's explicit form, written by hand in :mod:`armdyn.check.planar3`), for 3-link
  planar parameter arms;
- ``symbolic``: the symbolic derivation evaluated numerically (:mod:`armdyn.symbolic.derivation`);
- ``finite-diff``: Christoffel symbols from central differences of ``pin.crba``;
- ``identities``: M from ``pin.rnea`` columns, symmetric and positive definite,
  Ṁ − 2 C(q, q̇) skew-symmetric (C(q, q̇) is Pinocchio's Coriolis matrix, with
  C(q, q̇) q̇ = B[q̇q̇] + C[q̇²]; not the explicit form's C), B[q̇q̇] + C[q̇²] + G =
  rnea(q, q̇, 0) and M q̈ + B[q̇q̇] + C[q̇²] + G = rnea(q, q̇, q̈).

A floating base (DESIGN.md, "Floating-base robots") has no Christoffel symbols of its
base twist: ``finite-diff`` checks vᵀ Ṁ v = 2 vᵀ (B[vv] + C[v²]) (Ṁ − 2 C(q, v) is
skew-symmetric), Ṁ by central differences along the Lie group (``pin.integrate``), and the
identities recover B and C from ``pin.rnea`` at the unit and pair velocities. Its
configurations carry random unit quaternions (the special ones: the identity).

Errors are relative to the largest magnitude of the reference term over all samples. The
configurations come from :mod:`armdyn.check.samples`, the ``finite-diff`` and
``identities`` rows from :mod:`armdyn.check.identities`; their names stay importable here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from armdyn.check.identities import (
    EXACT_TOL,
    FD_STEP,
    FD_TOL,
    SKEW_NOTE,
    SKEW_ROW,
    CheckRow,
    check_row,
    fd_terms,
    floating_rows,
    identity_rows,
)
from armdyn.check.planar3 import SeedParameters, seed_explicit
from armdyn.check.samples import Samples, sample_configurations
from armdyn.codegen.evaluate import evaluate
from armdyn.dynamics.reference import PinocchioEngine
from armdyn.limits import (
    DEFAULT_SAMPLES,
    MAX_CHECK_WORK,
    SYMBOLIC_MAX_DOF,
    check_cost,
    special_configurations,
)
from armdyn.robot.model import Robot

__all__ = [  # defined in armdyn.check.samples and .identities, importable from here
    "CHUNK_WORK",
    "EXACT_TOL",
    "FD_STEP",
    "FD_TOL",
    "MIN_SAMPLES",
    "PLANAR3",
    "SKEW_NOTE",
    "SKEW_ROW",
    "CheckRow",
    "CrossCheck",
    "Samples",
    "cross_check",
    "evaluate_derivation",
    "fitted_samples",
    "sample_configurations",
]

PLANAR3 = "planar3"  # the solver of the 3-link arm's closed form written by hand


@dataclass(frozen=True)
class CrossCheck:
    """The result of :func:`cross_check`."""

    robot: str
    source: str
    n: int
    gravity: tuple[float, float, float]
    samples: Samples
    rows: tuple[CheckRow, ...]
    notes: tuple[str, ...]

    @property
    def ok(self) -> bool:
        """Whether every solver agrees with Pinocchio."""
        return all(row.ok for row in self.rows)

    def solver_verdicts(self) -> dict[str, bool]:
        """Return {solver: all its terms agree}."""
        out: dict[str, bool] = {}
        for row in self.rows:
            out[row.solver] = out.get(row.solver, True) and row.ok
        return out


def _merged(rows: list[CheckRow]) -> CheckRow:
    """Return one row of the same check over several chunks of samples."""
    first = rows[0]
    if not math.isnan(first.value):  # M positive definite: the smallest eigenvalue wins
        return min(rows, key=lambda r: r.value)
    max_abs = max(r.max_abs for r in rows)
    scale = max(r.scale for r in rows)
    max_rel = max_abs / scale if scale > 0 else max_abs
    ok = max_rel <= first.tolerance
    if any(r.max_rel == math.inf and not r.ok for r in rows):  # a shape mismatch
        return next(r for r in rows if r.max_rel == math.inf)
    return CheckRow(
        first.solver, first.term, max_abs, max_rel, first.tolerance, ok, first.note, scale
    )


def _seed_terms(robot: Robot, q: np.ndarray) -> tuple[np.ndarray, ...] | None:
    """The planar 3-link arm's closed form written by hand, or None when it does not apply."""
    if robot.arm is None or robot.n != 3 or robot.gravity[0] != 0.0:
        return None
    return seed_explicit(SeedParameters.from_arm(robot.arm, robot.gravity), q)


def _symbolic_terms(robot: Robot, q: np.ndarray) -> tuple[np.ndarray, ...]:
    """The derivation's entries at the samples, evaluated as a graph (no code generated)."""
    from armdyn.symbolic.derivation import derive  # imports sympy (~1 s), only for derivations

    return evaluate_derivation(derive(robot), q)


def evaluate_derivation(derivation: object, q: np.ndarray) -> tuple[np.ndarray, ...]:
    """Return (M, B, C, G) of a derivation at q (n,) or (N, n), at its parameter values.

    Its entries are one graph (:func:`armdyn.codegen.sympy_.from_sympy`) evaluated with
    numpy (:func:`armdyn.codegen.evaluate.evaluate`); a batch has a leading N axis.
    """
    from armdyn.codegen.sympy_ import from_sympy  # imports sympy (~1 s), only for derivations

    d, q = derivation, np.asarray(q, dtype=float)
    batch = q.reshape(-1, d.n)
    terms = (d.M, d.B, d.C, d.G)
    graph = from_sympy([e for t in terms for e in t], [*d.q, *d.parameters])
    inputs = [*batch.T, *(float(v) for v in d.parameters.values())]
    values = evaluate(graph, inputs, (len(batch),))
    out, start = [], 0
    for t in terms:
        size = t.rows * t.cols
        out.append(values[start : start + size].T.reshape(len(batch), t.rows, t.cols))
        start += size
    out[3] = out[3].reshape(len(batch), d.n)
    return tuple(a if q.ndim == 2 else a[0] for a in out)


CHUNK_WORK = 2_000_000  # check_cost units of samples checked at once (about 60 MB)
MIN_SAMPLES = 5  # the fewest random configurations a default check takes


def fitted_samples(n: int) -> int:
    """Return the default ``--samples`` of a robot of n joints: DEFAULT_SAMPLES, fitted.

    As many random configurations as fit MAX_CHECK_WORK with the special ones, at most
    DEFAULT_SAMPLES and never fewer than MIN_SAMPLES (large robots, such as erd:tiago_dual,
    then take longer than the budget's estimate, not more memory: samples are checked in
    chunks of CHUNK_WORK).
    """
    room = MAX_CHECK_WORK // check_cost(n) - special_configurations(n)
    return max(MIN_SAMPLES, min(DEFAULT_SAMPLES, room))


def cross_check(
    robot: Robot, *, samples: int = DEFAULT_SAMPLES, seed: int = 0, symbolic: bool | None = None
) -> CrossCheck:
    """Compare Pinocchio's explicit form with every independent solver that applies.

    The samples are checked in chunks of at most CHUNK_WORK units of work (memory stays
    bounded on large robots); each row merges the chunks' errors.

    Args:
        robot: The robot (see :func:`armdyn.load`).
        samples: Number of random configurations (special ones are added).
        seed: Seed of the random configurations.
        symbolic: Run the symbolic solver (default: when n ≤ SYMBOLIC_MAX_DOF).
    """
    smp = sample_configurations(robot, samples, seed)
    notes: list[str] = []
    if robot.base == "floating" or robot.arm is None or robot.n != 3 or robot.gravity[0] != 0.0:
        notes.append(
            f"{PLANAR3}: not applicable (only for a 3-link planar arm from parameters "
            "with gravity in the y direction)"
        )
    if symbolic is None and robot.base == "floating":
        symbolic = False
        notes.append("symbolic: not applicable (a floating base; derivations are fixed-base)")
    if symbolic is None:
        symbolic = robot.n <= SYMBOLIC_MAX_DOF
        if not symbolic:
            notes.append(
                f"symbolic: skipped, {robot.n} joints is more than "
                f"{SYMBOLIC_MAX_DOF} (the derivation would be slow)"
            )
    size = max(1, CHUNK_WORK // check_cost(robot.n))
    chunks, engine = [], PinocchioEngine(robot)
    for start in range(0, len(smp.q), size):
        part = slice(start, start + size)
        sub = Samples(smp.q[part], smp.qd[part], smp.qdd[part], 0, 0, seed)
        chunks.append(_chunk_rows(robot, engine, sub, symbolic))
    rows = [_merged(list(same)) for same in zip(*chunks)]
    return CrossCheck(
        robot=robot.name,
        source=str(robot.source) + ("; base: floating" if robot.base == "floating" else ""),
        n=robot.n,
        gravity=tuple(float(g) for g in robot.gravity),
        samples=smp,
        rows=tuple(rows),
        notes=tuple(notes),
    )


def _chunk_rows(
    robot: Robot, engine: PinocchioEngine, smp: Samples, symbolic: bool
) -> list[CheckRow]:
    """Return the rows of every solver at the configurations of ``smp``."""
    ref = engine.batch(smp.q)
    rows: list[CheckRow] = []
    names = ("M", "B", "C", "G")
    refs = (ref.M, ref.B, ref.C, ref.G)
    seed_terms = None if robot.base == "floating" else _seed_terms(robot, smp.q)
    if seed_terms is not None:
        rows += [
            check_row(PLANAR3, t, got, r, EXACT_TOL) for t, got, r in zip(names, seed_terms, refs)
        ]
    if symbolic:
        sym_terms = _symbolic_terms(robot, smp.q)
        rows += [
            check_row("symbolic", t, got, r, EXACT_TOL) for t, got, r in zip(names, sym_terms, refs)
        ]
    if robot.base == "floating":
        rows += floating_rows(robot, smp, ref)
    else:
        B_fd, C_fd = fd_terms(robot, smp.q)
        rows += [
            check_row("finite-diff", "B", B_fd, ref.B, FD_TOL, "Christoffel symbols of dM/dq"),
            check_row("finite-diff", "C", C_fd, ref.C, FD_TOL, "Christoffel symbols of dM/dq"),
        ]
    rows += identity_rows(robot, smp, ref)
    return rows
