"""The physically consistent fit: all standard parameters, every body physically possible.

π = argmin |Y π − τ|² + w |S⁻¹ (π − π0)|² subject to, for every body,
J(π_body) ⪰ :data:`MARGIN` · (its scale), Fv ≥ 0 and Fc ≥ 0 where friction is enabled and
Ia ≥ 0 where the armature is (Wensing, Kim, Slotine, *Linear matrix inequalities for
physically consistent inertial parameter identification*, IEEE RA-L 2017). J is the
pseudo-inertia [[½ tr(Ī) 1 − Ī, h], [hᵀ, m]], Ī the inertia about the joint frame's origin,
h = m c: J ≻ 0 exactly when m > 0 and the inertia about the centre of mass is positive
definite and strictly satisfies the triangle inequalities.

- Size. Y (count·n × p) is reduced to its thin QR's R-factor (by the caller): a QR of
  [Y τ] gives R (p × p) and c with |Y π − τ|² = |R π − c|² + const, so the solver sees p
  unknowns and p rows, however many samples there are.
- Scales S (diagonal, from the robot's own values π0): a body of mass m and radius of
  gyration L = sqrt(tr(Ī) / 2m) about its joint origin scales M by m, MX, MY, MZ by m L
  and the six inertias by m L² (m and L at least :data:`FLOOR` of the robot's largest);
  a drive parameter by the RMS torque over the RMS of its column on its joint's rows, the
  value that alone would explain a typical torque.
- Regularisation. w = :data:`EPSILON` · tr(Sᵀ YᵀY S) / p, the mean curvature of the data
  term in the scaled parameters. A direction of curvature λ moves toward the robot's own
  by the fraction w / λ: about EPSILON · cond(Y S)² for the worst-excited base parameter,
  below 1e-6 up to a condition number of 1e3, so directions the data excites are not
  biased, while those it never sees (the combinations the torques do not determine, the
  parameters of a joint that does not move) stay at the robot's own values (to the
  interior-point solver's precision, ~1e-4 of S where such a parameter meets its bound).
  The data term is first rotated to R's singular vectors, |Σ Vᵀ x − Uᵀ c|, its rows of
  singular value below :data:`ROUNDOFF` of the largest (round-off of a rank-deficient R)
  dropped, and made triangular again (a QR of [Σ Vᵀ, Uᵀ c]): c's part no π can fit goes,
  which makes the objective's minimum small and the small w resolvable, and the solver's
  row scaling meets no rows of pure round-off (whose pattern depends on how R was
  accumulated, and which cost SCS its accuracy).
- Nearest the robot's own values. A second solve takes, among the physically consistent
  π whose whole residual |Y π − τ| is within :data:`BAND` (relative) of the first
  solve's, the one nearest the robot's own in the scaled parameters: the directions the
  data cannot see (a body's mass on a vertical first joint, the parameters of a joint
  that never moves) and those it barely sees go back to the robot's values, the
  well-determined ones stay. On exact data the residual is ~0, so nothing the data
  determines moves. Clarabel only (SCS is not accurate enough on the residual's cone);
  where that solve fails or Clarabel is missing, the directions the data cannot see at all
  (singular values of the scaled R below :data:`UNSEEN` of the largest) alone are moved.
- Margin. J̃ = D J D ⪰ MARGIN · 1 with D = diag(1/L, 1/L, 1/L, 1) / sqrt(m), the
  dimensionless pseudo-inertia, so tiny and large links have the same relative margin.

Solved with cvxpy and Clarabel (SCS where Clarabel is missing or fails): the ``identify``
extra (``pip install "armdyn[identify]"``).
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence

import numpy as np

from armdyn.errors import ArmdynError
from armdyn.identify.base import require
from armdyn.identify.parameters import INERTIAL

EPSILON = 1e-12  # regularisation weight over the data term's mean curvature
UNSEEN = 1e-8  # singular values of the scaled R below this of the largest: unseen directions
ROUNDOFF = 1e-12  # singular values below this of the largest: round-off, dropped from the data
BAND = 1e-3  # the second solve's residual may exceed the first's by this fraction
MARGIN = 1e-6  # dimensionless pseudo-inertia ⪰ MARGIN · 1
FLOOR = 1e-3  # a body's mass and radius scales are at least this of the robot's largest
NONNEGATIVE = ("Ia", "Fv", "Fc")  # drive parameters constrained ≥ 0
ACCEPTED = ("optimal", "optimal_inaccurate")  # solver statuses taken (the second if physical)


class SolverError(ArmdynError):
    """The consistent fit's convex solver failed or found the problem infeasible."""


def _pseudo_inertia(pi: np.ndarray) -> np.ndarray:
    """Return the 4×4 pseudo-inertia J of one body's ten parameters (module docstring)."""
    m, hx, hy, hz, xx, xy, yy, xz, yz, zz = np.asarray(pi, dtype=float)
    inertia = np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])
    J = np.zeros((4, 4))
    J[:3, :3] = 0.5 * np.trace(inertia) * np.eye(3) - inertia
    J[:3, 3] = J[3, :3] = (hx, hy, hz)
    J[3, 3] = m
    return J


def _body_scales(nominal: np.ndarray, bodies: int) -> tuple[np.ndarray, np.ndarray]:
    """Return each body's mass scale [kg] and length scale [m] from the robot's own π."""
    blocks = nominal[: len(INERTIAL) * bodies].reshape(bodies, len(INERTIAL))
    mass = np.abs(blocks[:, 0])
    trace = np.abs(blocks[:, 4] + blocks[:, 6] + blocks[:, 9])
    length = np.sqrt(trace / np.maximum(2 * mass, 1e-300))
    length[mass <= 0] = 0.0
    mass = np.maximum(mass, FLOOR * max(float(mass.max(initial=0.0)), 1e-300) or 1.0)
    biggest = float(length.max(initial=0.0)) or 1.0
    return mass, np.maximum(length, FLOOR * biggest)


def scales(
    R: np.ndarray, nominal: np.ndarray, bodies: int, samples: int, torque: float
) -> np.ndarray:
    """Return S, the typical magnitude of each standard parameter (module docstring).

    Args:
        R: The regressor's R-factor, (p, p): its column norms are the regressor's.
        nominal: The robot's own π, (p,).
        bodies: The number of bodies (10 parameters each, first).
        samples: The samples stacked in the regressor (a joint's rows).
        torque: The RMS measured torque [N·m or N].
    """
    mass, length = _body_scales(nominal, bodies)
    powers = np.array([0, 1, 1, 1, 2, 2, 2, 2, 2, 2])
    rigid = (mass[:, None] * length[:, None] ** powers[None, :]).reshape(-1)
    column = np.linalg.norm(R[:, rigid.size :], axis=0) / np.sqrt(max(samples, 1))
    drive = np.ones(column.size)
    usable = (column > 0) & (torque > 0)
    drive[usable] = torque / column[usable]
    return np.concatenate([rigid, drive])


def _unit_pseudo_inertias(mass: float, length: float, scale: np.ndarray) -> np.ndarray:
    """Return (16, 10): column k is vec(D J(S_k e_k) D), the scaled J linear in x."""
    D = np.diag([1 / length, 1 / length, 1 / length, 1.0]) / np.sqrt(mass)
    return np.column_stack(
        [(D @ _pseudo_inertia(np.eye(10)[k] * scale[k]) @ D).reshape(-1) for k in range(10)]
    )


def _physical(pi: np.ndarray, bodies: int) -> bool:
    """Return whether every body's pseudo-inertia is positive definite."""
    return all(
        float(np.linalg.eigvalsh(_pseudo_inertia(pi[10 * b : 10 * b + 10])).min()) > 0
        for b in range(bodies)
    )


def _solve(
    x, residual, constraints, S: np.ndarray, bodies: int, cp, solvers=("CLARABEL", "SCS")
) -> np.ndarray:
    """Return π, solved with Clarabel, then SCS where that fails (module docstring).

    Clarabel minimises |residual| (a second-order cone: the more accurate form for it), SCS
    |residual|² (a quadratic objective). An "optimal_inaccurate" end is taken only when
    every body is physically consistent.
    """
    installed = cp.installed_solvers()
    status = "no solver"
    for solver, objective, options in (
        (
            "CLARABEL",
            cp.norm(residual),
            {"tol_gap_abs": 1e-10, "tol_gap_rel": 1e-10, "tol_feas": 1e-10},
        ),
        ("SCS", cp.sum_squares(residual), {"eps_abs": 1e-10, "eps_rel": 1e-10}),
    ):
        if solver not in installed or solver not in solvers:
            continue
        problem = cp.Problem(cp.Minimize(objective), constraints)
        try:
            with warnings.catch_warnings():  # an inaccurate solution is judged below
                warnings.simplefilter("ignore")
                problem.solve(solver=solver, **options)
        except cp.error.SolverError:
            status = f"{solver.lower()} failed"
            continue
        status = str(problem.status)
        if status in ACCEPTED and x.value is not None:
            pi = S * np.asarray(x.value, dtype=float)
            if status == "optimal" or _physical(pi, bodies):
                return pi
    raise SolverError(
        f"the consistent fit failed: solver status '{status}' (Clarabel, then SCS)", value=status
    )


def consistent_fit(
    R: np.ndarray,
    c: np.ndarray,
    nominal: np.ndarray,
    names: Sequence[str],
    bodies: int,
    samples: int,
    torque: float,
    floor: float = 0.0,
) -> np.ndarray:
    """Return the physically consistent standard parameters π (module docstring).

    Args:
        R: The R-factor of the stacked regressor Y, (p, p) (of [Y τ], its first p columns).
        c: Qᵀ τ, (p,) (that QR's last column): |Y π − τ|² = |R π − c|² + const.
        nominal: The robot's own π, (p,), the regularisation's centre.
        names: The p parameters' names (M1 … ZZ<bodies>, then Ia, Fv, Fc, Fo with suffixes).
        bodies: The number of bodies (ten parameters each, first in π).
        samples: The samples stacked in Y (n rows each).
        torque: The RMS measured torque [N·m or N] (the drive parameters' scales).
        floor: The least residual |Y π − τ| over every π (unconstrained): with
            |R π − c|, the whole residual.

    Raises:
        MissingDependencyError: cvxpy is not installed.
        SolverError: The solver failed, or ended with a status other than optimal.
    """
    cp = require("cvxpy", "the consistent method needs")
    p = len(names)
    S = scales(R, nominal, bodies, samples, torque)
    A = R * S
    mean = float(np.sum(A**2)) / p or 1.0
    A, c = A / np.sqrt(mean), c / np.sqrt(mean)
    U, sigma, Vt = np.linalg.svd(A)
    kept = sigma >= ROUNDOFF * sigma[0]  # all of them when R = 0
    kept_rows = np.column_stack([sigma[kept, None] * Vt[kept], U[:, kept].T @ c])
    F = np.linalg.qr(kept_rows, mode="r")  # triangular again: SCS is more accurate on it
    A, c = F[:, :p], F[:, p]
    x0 = nominal / S
    mass, length = _body_scales(nominal, bodies)
    units = [
        _unit_pseudo_inertias(mass[b], length[b], S[len(INERTIAL) * b : len(INERTIAL) * (b + 1)])
        for b in range(bodies)
    ]
    signed = [
        k for k in range(len(INERTIAL) * bodies, p) if names[k].rstrip("0123456789") in NONNEGATIVE
    ]

    def physical(x) -> list:
        """Return the constraints on x (a cvxpy expression of the p scaled parameters)."""
        constraints = []
        for b, G in enumerate(units):
            Z = cp.Variable((4, 4), symmetric=True)
            block = x[len(INERTIAL) * b : len(INERTIAL) * (b + 1)]
            constraints += [Z == cp.reshape(G @ block, (4, 4), order="C"), Z >> MARGIN * np.eye(4)]
        return constraints + ([x[signed] >= 0] if signed else [])

    x = cp.Variable(p)
    residual = cp.hstack([A @ x - c, np.sqrt(EPSILON) * (x - x0)])
    pi = _solve(x, residual, physical(x), S, bodies, cp)
    x1, floor = pi / S, floor / np.sqrt(mean)
    first = float(np.linalg.norm(A @ x1 - c))
    allowed = np.sqrt(max(((1 + BAND) * np.hypot(first, floor)) ** 2 - floor**2, first**2))
    near = cp.Variable(p)
    fitted = [cp.norm(A @ near - c) <= allowed]
    try:
        return _solve(near, near - x0, physical(near) + fitted, S, bodies, cp, ("CLARABEL",))
    except SolverError:
        pass
    unseen = Vt[sigma <= UNSEEN * sigma[0]] if sigma.size and sigma[0] > 0 else np.eye(p)
    if not unseen.shape[0]:
        return pi
    z = cp.Variable(unseen.shape[0])
    moved = x1 + unseen.T @ z  # the torques are the same for every z
    try:
        return _solve(moved, unseen @ (moved - x0), physical(moved), S, bodies, cp)
    except SolverError:
        return pi
