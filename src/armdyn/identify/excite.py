"""Exciting trajectories: a periodic Fourier series that makes the base regressor well conditioned.

Swevers' finite Fourier series (Swevers, Ganseman, Tükel, De Schutter, Van Brussel,
*Optimal robot excitation and identification*, 1997), per joint i, ω = 2π / period:

    q_i(t) = q0_i + Σ_k (a_ik / (ω k)) sin(ω k t) − (b_ik / (ω k)) cos(ω k t),  k = 1…K
    q̇_i(t) = Σ_k a_ik cos(ω k t) + b_ik sin(ω k t)
    q̈_i(t) = Σ_k ω k (b_ik cos(ω k t) − a_ik sin(ω k t))

- At rest at t = 0 (and so at t = period, the same pose): Σ_k a_ik = 0 (q̇ = 0) and
  Σ_k k b_ik = 0 (q̈ = 0). The coefficients are a = N_a α, b = N_b β with N_a, N_b
  orthonormal bases of those null spaces, so the optimiser is free in (α, β): K − 1 each
  per joint (K ≥ 2 is needed for any motion).
- Within the limits: the position range is the URDF's limits (±π where one is infinite)
  shrunk by :data:`POSITION_MARGIN` of its width at each side, the velocity budget
  (1 − :data:`VELOCITY_MARGIN`) × the velocity limit (:data:`DEFAULT_VELOCITY` where the
  limit is not finite and positive). Each joint's coefficients are scaled by the largest
  factor that keeps it within both on a dense grid (:data:`DENSE` samples per period
  while optimising; :data:`FINE` and the output's own samples for the output), and q0
  centres its motion in the range. The output is checked against the limits themselves.
- The objective: log cond of the base regressor (friction columns as enabled) stacked at
  :data:`COARSE` samples of the period (midpoints), minimised with L-BFGS-B from
  :data:`RESTARTS` starting points drawn from the seed. Its gradient: forward differences
  of the Rayleigh quotients at the extreme eigenvectors of YᵀY (found by power iteration,
  not LAPACK's threaded eigen-solvers, slow on a loaded machine). At most
  :data:`GRADIENTS` gradients in all restarts (the time is bounded: about 120 · 2 (K − 1) n
  evaluations of the objective); the best is kept (or the baseline, should it be better
  on the output grid). Deterministic for a given seed.
- The random baseline: the first starting point (α, β standard normal from the seed),
  scaled in the same way (each joint to its position range or velocity budget,
  whichever it reaches first). ``baseline`` is its condition number on the output grid.

Needs scipy (``pip install "armdyn[identify]"``).
"""

from __future__ import annotations

import contextlib
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from armdyn.errors import ConfigurationError
from armdyn.files import atomic_write_text, plural
from armdyn.identify.base import INSTALL, MissingDependencyError, base_parameters
from armdyn.identify.parameters import friction_kinds
from armdyn.identify.regressor import regressor
from armdyn.robot.model import Robot, load

HARMONICS = (2, 20)  # allowed K
MAX_PERIOD = 3600.0  # [s]
MAX_RATE = 10_000.0  # [Hz]
MAX_SAMPLES = 200_000  # rows of the output
DEFAULT_VELOCITY = 2.0  # [rad/s or m/s] where the URDF gives no velocity limit
POSITION_MARGIN = 0.05  # of the position range's width, at each side
VELOCITY_MARGIN = 0.1  # of the velocity limit
COARSE = 80  # samples per period of the objective (at least 16 K)
DENSE = 200  # samples per period on which the optimiser keeps the limits (at least 40 K)
FINE = 4000  # samples per period on which the output keeps them (and its own samples)
BLOCK = 4  # samples per block of the objective's Gram matrix (COARSE's divisor)
RESTARTS = 3
ITERATIONS = 40  # L-BFGS-B iterations per restart, at most
GRADIENTS = 120  # objective-and-gradient calls in all restarts (each 2 (K − 1) n + 1 values)
STEP = 1e-6  # forward-difference step of the gradient (relative)
SQUARINGS = 12  # of the power iteration for the extreme eigenvalues (ratio^4096)
CHUNK = 10_000  # samples per block of the output's condition number


@dataclass(frozen=True, eq=False)
class Excitation:
    """An exciting trajectory, sampled on its output grid (module docstring).

    Attributes:
        t: Times, (N + 1,), 0 to the period [s].
        q: Positions, (N + 1, n) [rad or m].
        qd: Velocities, (N + 1, n) [rad/s or m/s].
        qdd: Accelerations, (N + 1, n) [rad/s² or m/s²].
        condition: The base regressor's condition number on the output grid.
        baseline: That of the random baseline (same harmonics, constraints and budgets).
        coefficients: (2, n, K): a then b of the series, [rad/s or m/s].
        offset: q0, (n,) [rad or m].
        period: The period [s].
    """

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    condition: float
    baseline: float
    coefficients: np.ndarray
    offset: np.ndarray
    period: float

    def __post_init__(self) -> None:
        """Check the shapes against each other."""
        rows, n = self.q.shape
        if self.t.shape != (rows,) or not self.q.shape == self.qd.shape == self.qdd.shape:
            raise ValueError(f"t {self.t.shape}, q {self.q.shape}, qd, qdd differ")
        if self.coefficients.shape[:2] != (2, n) or self.offset.shape != (n,):
            raise ValueError(f"coefficients {self.coefficients.shape}, offset {self.offset.shape}")

    def csv(self) -> str:
        """Return the DATA CSV text: header ``t,q1…,qd1…,qdd1…``, full precision."""
        n = self.q.shape[1]
        header = ["t"] + [f"{kind}{i}" for kind in ("q", "qd", "qdd") for i in range(1, n + 1)]
        table = np.column_stack([self.t, self.q, self.qd, self.qdd])
        lines = [",".join(header)]
        lines += [",".join(repr(float(x)) for x in row) for row in table]
        return "\n".join(lines) + "\n"

    def write_csv(self, path: str | Path) -> Path:
        """Write :meth:`csv` to ``path`` atomically; return the path."""
        return atomic_write_text(path, self.csv())


class _Spent(Exception):
    """The optimiser's budget of calls is spent (caught in :func:`excite`)."""


def _null(row: np.ndarray) -> np.ndarray:
    """Return an orthonormal basis (K, K − 1) of the vectors orthogonal to ``row``."""
    _, _, Vt = np.linalg.svd(row[None, :])
    return Vt[1:].T


class _Series:
    """The Fourier basis of one problem: limits, budgets, grids and the coefficient map."""

    def __init__(self, model: Any, harmonics: int, period: float) -> None:
        self.K, self.n = harmonics, model.nv
        self.wk = 2 * math.pi / period * np.arange(1, harmonics + 1)  # ω k [rad/s]
        self.Na = _null(np.ones(harmonics))
        self.Nb = _null(np.arange(1.0, harmonics + 1))
        lower, upper = np.array(model.lowerPositionLimit), np.array(model.upperPositionLimit)
        bounded = np.isfinite(lower) & np.isfinite(upper) & (upper > lower)
        self.lower = np.where(bounded, lower, -math.pi)
        self.upper = np.where(bounded, upper, math.pi)
        limit = np.array(model.velocityLimit, dtype=float)
        self.velocity = np.where(np.isfinite(limit) & (limit > 0), limit, DEFAULT_VELOCITY)
        self.half = (self.upper - self.lower) * (0.5 - POSITION_MARGIN)
        self.budget = self.velocity * (1 - VELOCITY_MARGIN)
        self.period = period
        self.dense = self.grid(max(DENSE, 40 * harmonics))

    def coefficients(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Return the unscaled a, b (K, n) of the free parameters x (2 (K − 1) n,)."""
        x = x.reshape(2, self.K - 1, self.n)
        return self.Na @ x[0], self.Nb @ x[1]

    def grid(self, count: int) -> tuple[np.ndarray, np.ndarray]:
        """Return the :meth:`basis` at ``count`` uniform samples of the period."""
        return self.basis(np.linspace(0.0, self.period, count, endpoint=False))

    def basis(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Return sin(ω k t) and cos(ω k t), each (len(t), K)."""
        return np.sin(np.outer(t, self.wk)), np.cos(np.outer(t, self.wk))

    def evaluate(self, a, b, t) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Return q − q0, q̇, q̈ at times t (or their :meth:`basis`), each (len(t), n)."""
        S, C = self.basis(t) if isinstance(t, np.ndarray) else t
        w = self.wk[:, None]
        return S @ (a / w) - C @ (b / w), C @ a + S @ b, C @ (b * w) - S @ (a * w)

    def scaled(self, a, b, grid: tuple[np.ndarray, np.ndarray] | None = None):
        """Return a, b scaled per joint to the budgets on ``grid``, and q0 centring the motion."""
        q, qd, _ = self.evaluate(a, b, self.dense if grid is None else grid)
        low, high = q.min(axis=0), q.max(axis=0)
        excursion = np.maximum((high - low) / 2, 1e-300)
        peak = np.maximum(np.abs(qd).max(axis=0), 1e-300)
        s = np.minimum(self.half / excursion, self.budget / peak)
        offset = (self.lower + self.upper) / 2 - s * (low + high) / 2
        return a * s, b * s, offset


def _dominant(A: np.ndarray) -> np.ndarray:
    """Return the unit eigenvector of the largest eigenvalue of a symmetric PSD matrix.

    By repeated squaring (A^(2^SQUARINGS), normalised): small products only, none of the
    LAPACK eigen-solvers, whose threads are slow on a loaded machine.
    """
    for _ in range(SQUARINGS):
        A = A @ A
        A /= np.abs(A).max()
    v = A[:, int(np.argmax(np.sum(A * A, axis=0)))]
    return v / np.linalg.norm(v)


def _extremes(G: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """Return ([λ_min, λ_max], [v_min, v_max]) of a Gram matrix; None when it is singular."""
    try:
        inverse = np.linalg.inv(np.linalg.cholesky(G))  # G⁻¹ = inverseᵀ inverse
    except np.linalg.LinAlgError:
        return None
    ends = np.column_stack([_dominant(inverse.T @ inverse), _dominant(G / np.abs(G).max())])
    values = np.einsum("ij,ik,kj->j", ends, G, ends)
    if not values[0] > 0:
        return None
    return values, ends


def _integer(name: str, value: Any, low: int, high: float = math.inf, why: str = "") -> None:
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        raise ConfigurationError(f"{name} {value!r}: an integer", value=value)
    if not low <= value <= high:
        top = f" to {high}" if high < math.inf else " or more"
        raise ConfigurationError(
            f"{name} {value}: allowed {low}{top}{why}", value=value, allowed=(low, high)
        )


def check_arguments(harmonics: Any, period: Any, rate: Any, seed: Any) -> int:
    """Validate the arguments; return the number of sample intervals N of the output."""
    _integer("harmonics", harmonics, *HARMONICS, " (at rest at t = 0 takes 2 per joint)")
    for name, value, top in (("period", period, MAX_PERIOD), ("rate", rate, MAX_RATE)):
        if isinstance(value, bool) or not isinstance(value, int | float | np.number):
            raise ConfigurationError(f"{name} {value!r}: a number", value=value)
        if not (math.isfinite(value) and 0 < value <= top):
            raise ConfigurationError(
                f"{name} {value:g}: allowed above 0 to {top:g}", value=value, allowed=(0, top)
            )
    _integer("seed", seed, 0)
    intervals = round(period * rate)
    if not 4 * harmonics <= intervals <= MAX_SAMPLES:
        raise ConfigurationError(
            f"period {period:g} s × rate {rate:g} Hz gives {plural(intervals, 'sample interval')}; "
            f"{4 * harmonics} (4 per harmonic) to {MAX_SAMPLES} are allowed",
            value=intervals,
            allowed=(4 * harmonics, MAX_SAMPLES),
        )
    return intervals


def _condition(robot, base, q, qd, qdd, friction, armature) -> float:
    """Return cond of the base regressor at the samples, block by block (R of a QR)."""
    R = np.zeros((0, len(base.names)))
    for start in range(0, q.shape[0], CHUNK):
        part = slice(start, start + CHUNK)
        Y = regressor(robot, q[part], qd[part], qdd[part], friction, armature).Y
        R = np.linalg.qr(np.vstack([R, base.columns(Y)]), mode="r")
    return float(np.linalg.cond(R))


def excite(
    robot: Any,
    harmonics: int = 5,
    period: float = 10.0,
    rate: float = 100.0,
    seed: int = 0,
    friction: Any = ("viscous", "coulomb", "offset"),
    armature: bool = False,
    *,
    restarts: int = RESTARTS,
) -> Excitation:
    """Return an exciting trajectory of ``robot`` (module docstring).

    Args:
        robot: A Robot or anything :func:`armdyn.load` takes.
        harmonics: K, the number of harmonics (2 to 20).
        period: The period [s], the trajectory's duration (above 0, at most 3600).
        rate: The sampling rate [Hz] of the output (at most 10 kHz), rounded so that a
            whole number N of intervals fills the period: t = 0, period / N, …, period.
        seed: Seed of the starting points and of the random baseline.
        friction: Friction kinds whose columns the base regressor has.
        armature: Whether the armature column (Ia) is in the base regressor.
        restarts: Starting points of the optimiser (the first is the random baseline).

    Raises:
        ConfigurationError: An argument out of range, an unknown friction kind.
        MissingDependencyError: scipy is not installed.
        ModelError: A robot with a floating base.
    """
    intervals = check_arguments(harmonics, period, rate, seed)
    friction = friction_kinds(friction)
    _integer("restarts", restarts, 1)
    try:
        from scipy.optimize import minimize
    except ImportError:
        raise MissingDependencyError(
            f"excite needs scipy, which is not installed; install it with {INSTALL}",
            value="scipy",
        ) from None
    robot = robot if isinstance(robot, Robot) else load(robot)
    base = base_parameters(robot, friction, armature)
    series = _Series(robot.model, int(harmonics), float(period))
    # midpoints: at t = 0 q̇ is 0 only to rounding, and sign(q̇) of the Coulomb column jumps
    samples = max(COARSE, 16 * series.K)
    coarse = series.basis((np.arange(samples) + 0.5) * (period / samples))
    columns = list(base.independent)

    def rows(x: np.ndarray) -> np.ndarray:
        """Return the base regressor at the coarse samples of the scaled series of x."""
        a, b, offset = series.scaled(*series.coefficients(x))
        q, qd, qdd = series.evaluate(a, b, coarse)
        return regressor(robot, q + offset, qd, qdd, friction, armature).Y[:, columns]

    def with_gradient(x: np.ndarray) -> tuple[float, np.ndarray]:
        """Return log cond and its gradient (forward differences of the extreme eigenvalues).

        cond² = λ_max / λ_min of G = Yᵀ Y. The eigenvalues' derivatives are those of the
        Rayleigh quotients |Y v|² at their eigenvectors v (first-order perturbation), so a
        gradient takes one eigen-decomposition, not one per coordinate.
        """
        if calls[0] >= share:
            raise _Spent
        calls[0] += 1
        Y = rows(x)
        blocks = Y.reshape(-1, BLOCK * series.n, Y.shape[1])  # small products: no threads
        found = _extremes(np.matmul(blocks.transpose(0, 2, 1), blocks).sum(axis=0))
        if found is None:  # singular at x: no direction known
            return 0.5 * math.log(1e30), np.zeros_like(x)
        extreme, ends = found
        h = STEP * max(1.0, float(np.abs(x).max()))
        grad = np.empty_like(x)
        for j in range(x.size):
            step = x.copy()
            step[j] += h
            low, high = np.maximum(np.sum((rows(step) @ ends) ** 2, axis=0), 1e-300) / extreme
            grad[j] = 0.5 * (math.log(high) - math.log(low)) / h
        f = 0.5 * math.log(extreme[1] / extreme[0])
        if f < best[0]:
            best[:] = [f, x.copy()]
        return f, grad

    options = {"maxiter": ITERATIONS, "maxfun": GRADIENTS}
    rng = np.random.default_rng(seed)
    size = 2 * (series.K - 1) * series.n
    starts = [rng.standard_normal(size) for _ in range(restarts)]
    best: list[Any] = [math.inf, starts[0]]  # the lowest objective seen, at its x
    share = max(5, GRADIENTS // restarts)  # calls per restart; its line searches included
    for x0 in starts:
        calls = [0]
        with contextlib.suppress(_Spent):
            minimize(with_gradient, x0, jac=True, method="L-BFGS-B", options=options)
    best_x = best[1]
    t = np.linspace(0.0, period, intervals + 1)
    grid = series.basis(t)
    check = tuple(map(np.vstack, zip(series.grid(FINE), grid)))

    def sampled(x: np.ndarray):
        a, b, offset = series.scaled(*series.coefficients(x), check)
        q, qd, qdd = series.evaluate(a, b, grid)
        q = q + offset
        qd[0], qdd[0] = 0.0, 0.0  # exactly at rest (the series gives ~1e-16)
        q[-1], qd[-1], qdd[-1] = q[0], qd[0], qdd[0]  # t = period is t = 0
        cond = _condition(robot, base, q, qd, qdd, friction, armature)
        return q, qd, qdd, cond, np.stack([a.T, b.T]), offset

    random = sampled(starts[0])
    found = sampled(best_x)  # kept unless the random one is better on the output grid
    q, qd, qdd, cond, coefficients, offset = min(found, random, key=lambda r: r[3])
    baseline = random[3]
    tolerance = 1e-9 * np.maximum(1.0, np.abs(series.upper - series.lower))
    if np.any(q < series.lower - tolerance) or np.any(q > series.upper + tolerance):
        raise ArithmeticError("excite: the trajectory left the position limits")
    if np.any(np.abs(qd) > series.velocity * (1 + 1e-9)):
        raise ArithmeticError("excite: the trajectory exceeded the velocity limits")
    return Excitation(t, q, qd, qdd, cond, baseline, coefficients, offset, float(period))
