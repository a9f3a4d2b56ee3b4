"""The cross-check's solvers that need no derivation: finite differences and identities.

Each comparison is a :class:`CheckRow` (:func:`check_row`): the largest error of a term
over the samples, relative to the largest magnitude of the reference term. ``finite-diff``
(:func:`fd_terms`): Christoffel symbols from central differences of ``pin.crba``;
``identities`` (:func:`identity_rows`): M from ``pin.rnea`` columns, symmetric and positive
definite, Ṁ − 2 C(q, q̇) skew-symmetric, and the torques of ``pin.rnea`` rebuilt from the
explicit form. A floating base (:func:`floating_rows`) checks vᵀ Ṁ v = 2 vᵀ (B[vv] + C[v²])
with Ṁ by central differences along the Lie group, and recovers B and C from ``pin.rnea``
at the unit and pair velocities.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from armdyn.check.samples import Samples
from armdyn.dynamics.form import christoffel_matrix, pair_index, velocity_torques
from armdyn.robot.model import Robot

EXACT_TOL = 1e-10  # relative, where the maths is exact
FD_TOL = 1e-6  # relative, for finite differences
FD_STEP = 1e-5  # [rad or m], central-difference step
SKEW_ROW = "Mdot - 2 C(q,qd) skew, Pinocchio's C"  # C(q, q̇): not the explicit form's C
SKEW_NOTE = (
    "C(q,qd) is Pinocchio's Coriolis matrix (C(q,qd) qd = B[qdqd] + C[qd^2]), not the "
    "explicit form's C; Mdot by central differences"
)


@dataclass(frozen=True)
class CheckRow:
    """One comparison of a solver's term with the reference."""

    solver: str
    term: str
    max_abs: float  # largest |solver − reference| over the samples (units of the term)
    max_rel: float  # max_abs over the largest |reference| of the term
    tolerance: float  # on max_rel
    ok: bool
    note: str = ""
    scale: float = 0.0  # largest |reference| of the term (max_rel = max_abs / scale)
    value: float = math.nan  # a number the row reports: M's smallest eigenvalue


def check_row(
    solver: str, term: str, got: np.ndarray, ref: np.ndarray, tol: float, note: str = ""
) -> CheckRow:
    """Return the row comparing ``got`` with ``ref`` (error relative to ref's largest |entry|)."""
    got, ref = np.asarray(got, float), np.asarray(ref, float)
    if ref.size == 0:
        return CheckRow(solver, term, 0.0, 0.0, tol, got.shape == ref.shape, note or "empty")
    if got.shape != ref.shape:
        return CheckRow(
            solver, term, math.inf, math.inf, tol, False, f"shape {got.shape}, expected {ref.shape}"
        )
    err = np.abs(got - ref)
    max_abs = float(np.max(err)) if np.all(np.isfinite(err)) else math.inf
    scale = float(np.max(np.abs(ref)))
    max_rel = max_abs / scale if scale > 0 else max_abs
    return CheckRow(solver, term, max_abs, max_rel, tol, max_rel <= tol, note, scale)


def _crba(robot: Robot, q: np.ndarray) -> np.ndarray:
    """Return M(q) from CRBA, its upper triangle mirrored (what Pinocchio always fills)."""
    M = pin.crba(robot.model, robot.data, q)
    return np.triu(M) + np.triu(M, 1).T


def fd_terms(robot: Robot, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """B and C from Christoffel symbols of central differences of CRBA."""
    N, n = q.shape
    dM = np.empty((N, n, n, n))  # dM[s, i, j, k] = ∂m_ij/∂q_k
    for s in range(N):
        for k in range(n):
            step = np.zeros(n)
            step[k] = FD_STEP
            dM[s, :, :, k] = (_crba(robot, q[s] + step) - _crba(robot, q[s] - step)) / (2 * FD_STEP)
    b = 0.5 * (dM + dM.transpose(0, 1, 3, 2) - dM.transpose(0, 3, 1, 2))
    j, k = pair_index(n)
    d = np.arange(n)
    return 2.0 * b[:, :, j, k], b[:, :, d, d]


def _mdot(robot: Robot, q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Return dM/dt along v at q by central differences on the Lie group (pin.integrate)."""
    model = robot.model
    ahead = pin.integrate(model, q, FD_STEP * v)
    behind = pin.integrate(model, q, -FD_STEP * v)
    return (_crba(robot, ahead) - _crba(robot, behind)) / (2 * FD_STEP)


def floating_rows(robot: Robot, smp: Samples, ref) -> list[CheckRow]:
    """The finite-difference and pair-velocity rows of a floating base (module docstring)."""
    model, data = robot.model, robot.data
    q, qd = smp.q, smp.qd
    N, n = qd.shape
    zero, eye = np.zeros(n), np.eye(n)
    j, k = pair_index(n)
    energy, energy_ref = np.empty(N), np.empty(N)
    C_rnea, B_rnea = np.empty((N, n, n)), np.empty((N, n, len(j)))
    vel = velocity_torques(ref.B, ref.C, qd)
    for s in range(N):
        energy[s] = qd[s] @ _mdot(robot, q[s], qd[s]) @ qd[s]
        energy_ref[s] = 2.0 * qd[s] @ vel[s]
        g = pin.computeGeneralizedGravity(model, data, q[s])
        unit = np.array([pin.rnea(model, data, q[s], e, zero) for e in eye]) - g  # (n, n)
        C_rnea[s] = unit.T
        for p, (a, b) in enumerate(zip(j, k)):
            both = pin.rnea(model, data, q[s], eye[a] + eye[b], zero) - g
            B_rnea[s, :, p] = both - unit[a] - unit[b]
    note = "Mdot by central differences along the Lie group (pin.integrate)"
    return [
        check_row("finite-diff", "v'Mdot v = 2 v'(B[vv]+C[v^2])", energy, energy_ref, FD_TOL, note),
        check_row("identities", "C = rnea(q,e_j,0) - G", C_rnea, ref.C, EXACT_TOL),
        check_row("identities", "B = rnea(q,e_j+e_k,0) - pair terms", B_rnea, ref.B, EXACT_TOL),
    ]


def identity_rows(robot: Robot, smp: Samples, ref) -> list[CheckRow]:
    """The identities' rows: M and G from rnea, M symmetric and positive definite, and more."""
    model, data = robot.model, robot.data
    q, qd, qdd = smp.q, smp.qd, smp.qdd
    N, n = qd.shape
    zero, eye = np.zeros(n), np.eye(n)
    M_rnea = np.empty((N, n, n))
    G_rnea, rnea_v, rnea_va, Mdot = (
        np.empty((N, n)),
        np.empty((N, n)),
        np.empty((N, n)),
        np.empty((N, n, n)),
    )
    for s in range(N):
        G_rnea[s] = pin.rnea(model, data, q[s], zero, zero)
        for k in range(n):
            M_rnea[s, :, k] = pin.rnea(model, data, q[s], zero, eye[k]) - G_rnea[s]
        rnea_v[s] = pin.rnea(model, data, q[s], qd[s], zero)
        rnea_va[s] = pin.rnea(model, data, q[s], qd[s], qdd[s])
        Mdot[s] = _mdot(robot, q[s], qd[s])
        if robot.base == "floating":  # Pinocchio's own C(q, v): no Christoffel form here
            Mdot[s] -= 2.0 * pin.computeCoriolisMatrix(model, data, q[s], qd[s])
    vel = velocity_torques(ref.B, ref.C, qd)
    if robot.base == "floating":
        skew = Mdot
    else:
        skew = Mdot - 2.0 * christoffel_matrix(ref.B, ref.C, qd)
    eig_min = float(np.min(np.linalg.eigvalsh(ref.M)))
    scale = float(np.max(np.abs(ref.M)))
    pd = CheckRow(
        "identities",
        "M positive definite",
        max(0.0, -eig_min),
        max(0.0, -eig_min) / scale,
        0.0,
        eig_min > 0.0,
        f"smallest eigenvalue {eig_min:.3g}",
        scale,
        eig_min,
    )
    return [
        check_row("identities", "M = rnea(q,0,e_k) - G", M_rnea, ref.M, EXACT_TOL),
        check_row("identities", "M symmetric", M_rnea, M_rnea.transpose(0, 2, 1), EXACT_TOL),
        pd,
        check_row("identities", "G = rnea(q,0,0)", G_rnea, ref.G, EXACT_TOL),
        check_row(
            "identities",
            SKEW_ROW,
            skew,
            -skew.transpose(0, 2, 1),
            FD_TOL,
            SKEW_NOTE,
        ),
        check_row("identities", "B[qdqd]+C[qd^2]+G = rnea(q,qd,0)", vel + ref.G, rnea_v, EXACT_TOL),
        check_row(
            "identities",
            "M qdd+B[qdqd]+C[qd^2]+G = rnea",
            (np.einsum("sij,sj->si", ref.M, qdd) + vel + ref.G),
            rnea_va,
            EXACT_TOL,
        ),
    ]
