"""Exciting trajectories: a periodic Fourier series that makes the base regressor well conditioned.

Swevers' finite Fourier series (Swevers, Ganseman, Tükel, De Schutter, Van Brussel,
*Optimal robot excitation and identification*, 1997), K harmonics per joint, at rest in
the same pose at t = 0 and t = period (:mod:`armdyn.identify.fourier_series`).

- Within the limits: the URDF's position range (±π where infinite) less 5 % of its width
  at each side, and 90 % of its velocity limit (of 2 rad/s where none). Each joint's
  coefficients are scaled by the largest factor that keeps it within both on a dense grid
  (that of :class:`FourierSeries` while optimising, :data:`FINE` samples and the output's
  for the output); its offset q0 is a variable that slides the motion within the room
  left in its range. The output is checked against the limits themselves.
- The objective: a smooth upper bound of log cond of the base regressor (friction columns
  as enabled) at :data:`COARSE` samples (midpoints), from all the eigenvalues of YᵀY
  (:func:`~armdyn.identify.fourier_series.soft_log_condition`, sharpness
  :data:`SHARPNESS`); L-BFGS-B from :data:`RESTARTS` starting points drawn from the
  seed, then (with two or more) on from the best point seen for :data:`POLISH` of the
  budget (sharpness :data:`POLISH_SHARPNESS`). Its gradient: first-order eigenvalue
  perturbation and the chain rule through each sample's q, q̇, q̈ (3 n + 1 regressors).
  :data:`GRADIENTS` gradients in all per round; a second round (fresh starting points,
  :data:`ROUNDS`) only when the first does not beat the baseline :data:`TARGET`×. The
  point of lowest true log cond seen is kept (or the baseline, should it be better on
  the output grid). Deterministic for a given seed.
- The random baseline: the first starting point's shape (α, β standard normal from the
  seed; same harmonics), each joint scaled in the same way (to its position range or its
  velocity budget, whichever it reaches first) and centred in its range (u = 0).
  ``baseline`` is its condition number on the output grid.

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
from armdyn.identify.base import base_parameters, require
from armdyn.identify.fourier_series import FourierSeries, soft_log_condition
from armdyn.identify.parameters import friction_kinds
from armdyn.identify.regressor import regressor
from armdyn.robot.model import Robot, load

HARMONICS = (2, 20)  # allowed K
MAX_PERIOD = 3600.0  # [s]
MAX_RATE = 10_000.0  # [Hz]
MAX_SAMPLES = 200_000  # rows of the output
COARSE = 80  # samples per period of the objective (at least 16 K)
FINE = 4000  # samples per period on which the output keeps the limits (and its own samples)
BLOCK = 4  # samples per block of the objective's Gram matrix (COARSE's divisor)
RESTARTS = 3
ITERATIONS = 100  # L-BFGS-B iterations per restart, at most
GRADIENTS = 150  # objective-and-gradient calls in all (each 3 n + 1 regressors)
POLISH = 0.6  # of GRADIENTS: the last stage, on from the best point of the restarts
SHARPNESS = 10.0  # p of the soft maximum and minimum of log λ (the restarts)
POLISH_SHARPNESS = 5.0  # p in the polish (smoother: it measured better on the Panda)
STEP = 1e-6  # forward-difference step of the gradient (relative)
SINGULAR = 0.5 * math.log(1e30)  # the objective where YᵀY is singular (no direction known)
ROUNDS = 2  # of restarts and polish, a round more only while the baseline is not beaten
TARGET = 2.0  # ... by this factor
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
    eigh = require("scipy.linalg", "excite needs").eigh
    minimize = require("scipy.optimize", "excite needs").minimize
    robot = robot if isinstance(robot, Robot) else load(robot)
    base = base_parameters(robot, friction, armature)
    series = FourierSeries(robot.model, int(harmonics), float(period))
    # midpoints: at t = 0 q̇ is 0 only to rounding, and sign(q̇) of the Coulomb column jumps
    samples = max(COARSE, 16 * series.K)
    coarse = series.basis((np.arange(samples) + 0.5) * (period / samples))
    columns = list(base.independent)

    def rows(T: np.ndarray) -> np.ndarray:
        """Return the base regressor at a trajectory T = (q, q̇, q̈), (3, samples, n)."""
        return regressor(robot, T[0], T[1], T[2], friction, armature).Y[:, columns]

    def times(Y: np.ndarray, V: np.ndarray) -> np.ndarray:
        """Return Y V by blocks of BLOCK samples (small products: one OpenBLAS thread)."""
        return np.matmul(Y.reshape(-1, BLOCK * series.n, Y.shape[1]), V).reshape(-1, V.shape[1])

    def with_gradient(x: np.ndarray) -> tuple[float, np.ndarray]:
        """Return the soft log cond and its gradient (first-order eigenvalue perturbation).

        cond² = λ_max / λ_min of G = Yᵀ Y; ∂λ_i = 2 (Y v_i)ᵀ (∂Y v_i) at the eigenvectors
        v_i. A sample's rows depend on that sample's q, q̇, q̈ only, so ∂Y comes by the
        chain rule from 3 n forward differences of the regressor (each joint's q, q̇ or q̈
        moved at every sample) and those of the trajectory in x (cheap): 3 n + 1
        regressors per gradient, whatever K.
        """
        if calls[0] >= calls[1]:
            raise _Spent
        calls[0] += 1
        T = series.trajectory(x, coarse)
        Y = rows(T)
        B = Y.reshape(-1, BLOCK * series.n, Y.shape[1])
        try:
            G = np.matmul(B.transpose(0, 2, 1), B).sum(axis=0)
            values, vectors = eigh(G, driver="ev", check_finite=False)  # QR: fast
        except np.linalg.LinAlgError:
            values = np.zeros(1)
        if not values[0] > 0:  # singular at x: no direction known
            return SINGULAR, np.zeros_like(x)
        f, weights = soft_log_condition(values, calls[2])
        YV = times(Y, vectors)
        m, count = len(values), T.shape[1]
        Q = np.empty((count, 3, series.n, m))  # per sample: (Y v)ᵀ ∂Y/∂(q, q̇, q̈)_i v
        for c, i in np.ndindex(3, series.n):
            h = STEP * max(1.0, float(np.abs(T[c, :, i]).max()))
            moved = T.copy()
            moved[c, :, i] += h
            D = times((rows(moved) - Y) / h, vectors)
            Q[:, c, i] = (YV * D).reshape(count, series.n, m).sum(axis=1)
        dT = series.sensitivity(x, coarse, STEP * max(1.0, float(np.abs(x).max())))
        pairs = count // 2  # two samples per product: small products again
        left = dT.transpose(0, 2, 1, 3).reshape(x.size, pairs, 6 * series.n).transpose(1, 0, 2)
        dvalues = 2 * np.matmul(left, Q.reshape(pairs, 6 * series.n, m)).sum(axis=0)
        grad = (dvalues / values) @ weights
        true = 0.5 * math.log(values[-1] / values[0])
        if true < best[0]:
            best[:] = [true, x.copy()]
        return f, grad

    t = np.linspace(0.0, period, intervals + 1)
    grid = series.basis(t)
    check = tuple(map(np.vstack, zip(series.grid(FINE), grid)))

    def sampled(x: np.ndarray):
        a, b, offset = series.scaled(x, check)
        q, qd, qdd = series.evaluate(a, b, grid)
        q = q + offset
        qd[0], qdd[0] = 0.0, 0.0  # exactly at rest (the series gives ~1e-16)
        q[-1], qd[-1], qdd[-1] = q[0], qd[0], qdd[0]  # t = period is t = 0
        cond = _condition(robot, base, q, qd, qdd, friction, armature)
        return q, qd, qdd, cond, np.stack([a.T, b.T]), offset

    options = {"maxiter": ITERATIONS, "maxfun": GRADIENTS}
    rng = np.random.default_rng(seed)
    draw = lambda: np.concatenate([rng.standard_normal(series.size), np.zeros(series.n)])  # noqa: E731
    starts = [draw() for _ in range(restarts)]  # centred: u = 0
    random = sampled(starts[0])
    best: list[Any] = [math.inf, starts[0]]  # the lowest true log cond seen, at its x
    polish = round(POLISH * GRADIENTS) if restarts > 1 else 0
    share = max(5, (GRADIENTS - polish) // restarts)  # per restart, line searches included
    for round_ in range(ROUNDS):
        starts = [draw() for _ in range(restarts)] if round_ else starts
        for x0, budget in [(x, share) for x in starts] + [(None, polish)] * bool(polish):
            calls = [0, budget, SHARPNESS if x0 is not None else POLISH_SHARPNESS]
            with contextlib.suppress(_Spent):
                x0 = best[1] if x0 is None else x0  # the polish: on from the best point seen
                minimize(with_gradient, x0, jac=True, method="L-BFGS-B", options=options)
        found = sampled(best[1])  # kept unless the random one is better on the output grid
        if TARGET * found[3] <= random[3]:
            break
    q, qd, qdd, cond, coefficients, offset = min(found, random, key=lambda r: r[3])
    tolerance = 1e-9 * np.maximum(1.0, np.abs(series.upper - series.lower))
    if np.any(q < series.lower - tolerance) or np.any(q > series.upper + tolerance):
        raise ArithmeticError("excite: the trajectory left the position limits")
    if np.any(np.abs(qd) > series.velocity * (1 + 1e-9)):
        raise ArithmeticError("excite: the trajectory exceeded the velocity limits")
    return Excitation(t, q, qd, qdd, cond, random[3], coefficients, offset, float(period))
