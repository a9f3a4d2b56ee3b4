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

Errors are relative to the largest magnitude of the reference term over all samples.
"""

from __future__ import annotations

import math
import weakref
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from armdyn.check.planar3 import SeedParameters, seed_explicit
from armdyn.codegen.evaluate import evaluate
from armdyn.dynamics.form import christoffel_matrix, pair_index, velocity_torques
from armdyn.dynamics.reference import PinocchioEngine
from armdyn.dynamics.simulate import joint_ranges
from armdyn.limits import (
    DEFAULT_SAMPLES,
    MAX_CHECK_WORK,
    SYMBOLIC_MAX_DOF,
    check_cost,
    special_configurations,
)
from armdyn.robot.model import Robot

EXACT_TOL = 1e-10  # relative, where the maths is exact
FD_TOL = 1e-6  # relative, for finite differences
FD_STEP = 1e-5  # [rad or m], central-difference step
PLANAR3 = "planar3"  # the solver of the 3-link arm's closed form written by hand
SKEW_ROW = "Mdot - 2 C(q,qd) skew, Pinocchio's C"  # C(q, q̇): not the explicit form's C
SKEW_NOTE = (
    "C(q,qd) is Pinocchio's Coriolis matrix (C(q,qd) qd = B[qdqd] + C[qd^2]), not the "
    "explicit form's C; Mdot by central differences"
)


@dataclass(frozen=True, eq=False)
class Samples:
    """The configurations of a check: ``special`` fixed ones first, then ``random`` ones.

    Attributes:
        q: Configurations (N, nq) [rad or m] (a floating base: position, quaternion, joints).
        qd: Velocities (N, n) [rad/s], for the identities.
        qdd: Accelerations (N, n) [rad/s²], for the identities.
    """

    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    special: int
    random: int
    seed: int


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


def sample_configurations(robot: Robot, count: int = DEFAULT_SAMPLES, seed: int = 0) -> Samples:
    """Return the special configurations and ``count`` random ones (reproducible from seed).

    Special ones: zero, all joints at ±π/2, each joint alone at ±π/2, each clipped to the
    joint limits (so a joint whose range excludes 0 sits at its nearest limit). A floating
    base sits at the origin, unrotated, in the special ones and at a random position in
    [−1, 1]³ m with a random unit quaternion in the random ones.
    """
    if robot.base == "floating":
        return _floating_samples(robot, count, seed)
    n = robot.n
    half = np.full(n, math.pi / 2)
    special = [np.zeros(n), half, -half]
    for j in range(n):
        for sign in (1.0, -1.0):
            q = np.zeros(n)
            q[j] = sign * math.pi / 2
            special.append(q)
    rng = np.random.default_rng(seed)
    lo, hi = joint_ranges(robot)
    rand = lo + (hi - lo) * rng.random((count, n))
    q = np.vstack([np.clip(np.array(special), lo, hi), rand])
    qd = rng.uniform(-2.0, 2.0, q.shape)
    qdd = rng.uniform(-2.0, 2.0, q.shape)
    return Samples(q=q, qd=qd, qdd=qdd, special=len(special), random=count, seed=seed)


def _floating_samples(robot: Robot, count: int, seed: int) -> Samples:
    """Return the samples of a floating robot (see :func:`sample_configurations`)."""
    nq, nv = robot.model.nq, robot.n
    joints = nq - 7
    with np.errstate(over="ignore", invalid="ignore"):  # the base's limits are ±DBL_MAX
        lo, hi = joint_ranges(robot)
    lo, hi = lo[7:], hi[7:]
    special = [np.zeros(joints), np.full(joints, math.pi / 2), np.full(joints, -math.pi / 2)]
    for j in range(joints):
        for sign in (1.0, -1.0):
            q = np.zeros(joints)
            q[j] = sign * math.pi / 2
            special.append(q)
    rng = np.random.default_rng(seed)
    rand = lo + (hi - lo) * rng.random((count, joints))
    body = np.vstack([np.clip(np.array(special).reshape(-1, joints), lo, hi), rand])
    base = np.zeros((len(body), 7))
    base[:, 6] = 1.0
    base[len(special) :, :3] = rng.uniform(-1.0, 1.0, (count, 3))
    quat = rng.normal(size=(count, 4))
    base[len(special) :, 3:] = quat / np.linalg.norm(quat, axis=1, keepdims=True)
    q = np.hstack([base, body])
    qd = rng.uniform(-2.0, 2.0, (len(q), nv))
    qdd = rng.uniform(-2.0, 2.0, (len(q), nv))
    return Samples(q=q, qd=qd, qdd=qdd, special=len(special), random=count, seed=seed)


def _row(
    solver: str, term: str, got: np.ndarray, ref: np.ndarray, tol: float, note: str = ""
) -> CheckRow:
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


_UPPER_ONLY: weakref.WeakKeyDictionary[Robot, bool] = weakref.WeakKeyDictionary()


def _crba(robot: Robot, q: np.ndarray) -> np.ndarray:
    """Return M(q) from CRBA, mirrored where Pinocchio fills only the upper triangle."""
    M = pin.crba(robot.model, robot.data, q)
    upper = _UPPER_ONLY.get(robot)
    if upper is None:
        upper = _UPPER_ONLY[robot] = PinocchioEngine(robot).mirror
    return np.triu(M) + np.triu(M, 1).T if upper else M.copy()


def _fd_terms(robot: Robot, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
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


def _floating_rows(robot: Robot, smp: Samples, ref) -> list[CheckRow]:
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
        _row("finite-diff", "v'Mdot v = 2 v'(B[vv]+C[v^2])", energy, energy_ref, FD_TOL, note),
        _row("identities", "C = rnea(q,e_j,0) - G", C_rnea, ref.C, EXACT_TOL),
        _row("identities", "B = rnea(q,e_j+e_k,0) - pair terms", B_rnea, ref.B, EXACT_TOL),
    ]


def _identity_rows(robot: Robot, smp: Samples, ref) -> list[CheckRow]:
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
        _row("identities", "M = rnea(q,0,e_k) - G", M_rnea, ref.M, EXACT_TOL),
        _row("identities", "M symmetric", M_rnea, M_rnea.transpose(0, 2, 1), EXACT_TOL),
        pd,
        _row("identities", "G = rnea(q,0,0)", G_rnea, ref.G, EXACT_TOL),
        _row(
            "identities",
            SKEW_ROW,
            skew,
            -skew.transpose(0, 2, 1),
            FD_TOL,
            SKEW_NOTE,
        ),
        _row("identities", "B[qdqd]+C[qd^2]+G = rnea(q,qd,0)", vel + ref.G, rnea_v, EXACT_TOL),
        _row(
            "identities",
            "M qdd+B[qdqd]+C[qd^2]+G = rnea",
            (np.einsum("sij,sj->si", ref.M, qdd) + vel + ref.G),
            rnea_va,
            EXACT_TOL,
        ),
    ]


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
        rows += [_row(PLANAR3, t, got, r, EXACT_TOL) for t, got, r in zip(names, seed_terms, refs)]
    if symbolic:
        sym_terms = _symbolic_terms(robot, smp.q)
        rows += [
            _row("symbolic", t, got, r, EXACT_TOL) for t, got, r in zip(names, sym_terms, refs)
        ]
    if robot.base == "floating":
        rows += _floating_rows(robot, smp, ref)
    else:
        B_fd, C_fd = _fd_terms(robot, smp.q)
        rows += [
            _row("finite-diff", "B", B_fd, ref.B, FD_TOL, "Christoffel symbols of dM/dq"),
            _row("finite-diff", "C", C_fd, ref.C, FD_TOL, "Christoffel symbols of dM/dq"),
        ]
    rows += _identity_rows(robot, smp, ref)
    return rows
