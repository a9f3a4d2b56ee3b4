"""The finite Fourier series of :mod:`armdyn.identify.excite`: basis, limits and scaling.

Per joint i, ω = 2π / period, k = 1…K (Swevers et al., 1997):

    q_i(t) = q0_i + Σ_k (a_ik / (ω k)) sin(ω k t) − (b_ik / (ω k)) cos(ω k t)
    q̇_i(t) = Σ_k a_ik cos(ω k t) + b_ik sin(ω k t)
    q̈_i(t) = Σ_k ω k (b_ik cos(ω k t) − a_ik sin(ω k t))

with a = N_a α, b = N_b β (N_a, N_b orthonormal bases of Σ_k a_k = 0 and Σ_k k b_k = 0:
at rest at t = 0). The free variables x of the optimiser are α, β ((K − 1) n each) and
u (n,), which places each joint's motion within the room its range leaves:
q0 = centre − s (min + max) / 2 + slack tanh(u), slack = half-width − s × half-excursion,
where s is the per-joint scale (:meth:`FourierSeries.scaled`). u = 0 centres the motion.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

DEFAULT_VELOCITY = 2.0  # [rad/s or m/s] where the URDF gives no velocity limit
POSITION_MARGIN = 0.05  # of the position range's width, at each side
VELOCITY_MARGIN = 0.1  # of the velocity limit
DENSE = 200  # samples per period on which the optimiser keeps the limits (at least 40 K)


def null_basis(row: np.ndarray) -> np.ndarray:
    """Return an orthonormal basis (K, K − 1) of the vectors orthogonal to ``row``."""
    _, _, Vt = np.linalg.svd(row[None, :])
    return Vt[1:].T


class FourierSeries:
    """The Fourier basis of one problem: limits, budgets, grids and the variables' map.

    Attributes:
        K: Harmonics.
        n: Joints.
        size: Shape variables (α, β): 2 (K − 1) n; x has ``size + n`` entries (then u).
        lower, upper: The position range, (n,) [rad or m] (±π where a limit is infinite).
        velocity: The velocity limits, (n,) [rad/s or m/s].
        half: Half the usable range (the margins taken off), (n,) [rad or m].
        budget: The velocity budget, (n,) [rad/s or m/s].
    """

    def __init__(self, model: Any, harmonics: int, period: float) -> None:
        """Read the limits of a Pinocchio model; build the null-space bases and grids."""
        self.K, self.n = harmonics, model.nv
        self.size = 2 * (harmonics - 1) * self.n
        self.wk = 2 * math.pi / period * np.arange(1, harmonics + 1)  # ω k [rad/s]
        self.Na = null_basis(np.ones(harmonics))
        self.Nb = null_basis(np.arange(1.0, harmonics + 1))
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
        """Return the unscaled a, b (K, n) of the variables x (their first ``size``)."""
        x = x[: self.size].reshape(2, self.K - 1, self.n)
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

    def scaled(self, x: np.ndarray, grid: tuple[np.ndarray, np.ndarray] | None = None):
        """Return a, b and q0 of the variables x, each joint within its budgets on ``grid``.

        Each joint's coefficients are scaled by the largest factor s that keeps its
        excursion within the usable range and its |q̇| within the velocity budget on the
        grid (the dense one by default); q0 then places the motion by u (module docstring).
        """
        a, b = self.coefficients(x)
        q, qd, _ = self.evaluate(a, b, self.dense if grid is None else grid)
        low, high = q.min(axis=0), q.max(axis=0)
        excursion = np.maximum((high - low) / 2, 1e-300)
        peak = np.maximum(np.abs(qd).max(axis=0), 1e-300)
        s = np.minimum(self.half / excursion, self.budget / peak)
        slack = np.maximum(self.half - s * excursion, 0.0)
        u = x[self.size :] if x.size > self.size else np.zeros(self.n)
        offset = (self.lower + self.upper) / 2 - s * (low + high) / 2 + slack * np.tanh(u)
        return a * s, b * s, offset

    def trajectory(self, x: np.ndarray, grid: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
        """Return q, q̇, q̈ of the variables x at the samples of ``grid``: (3, samples, n)."""
        a, b, offset = self.scaled(x)
        q, qd, qdd = self.evaluate(a, b, grid)
        return np.stack([q + offset, qd, qdd])

    def sensitivity(self, x: np.ndarray, grid, step: float) -> np.ndarray:
        """Return ∂ :meth:`trajectory` / ∂x by forward differences: (x.size, 3, samples, n)."""
        here = self.trajectory(x, grid)
        out = np.empty((x.size, *here.shape))
        for j in range(x.size):
            moved = x.copy()
            moved[j] += step
            out[j] = (self.trajectory(moved, grid) - here) / step
        return out


def soft_log_condition(values: np.ndarray, sharpness: float) -> tuple[float, np.ndarray]:
    """Return a smooth upper bound of log cond from a Gram matrix's eigenvalues, and its weights.

    With z = log λ (λ > 0): f = ½ (LSE_p(z) + LSE_p(−z)), LSE_p(z) = log Σ exp(p z) / p,
    p = ``sharpness``; ½ (max z − min z) ≤ f ≤ that + log(len(λ)) / p. The weights are
    ∂f/∂z (a softmax at each end, opposite signs), so df = weights · dz.
    """
    z = np.log(values)
    high = np.exp(sharpness * (z - z.max()))
    low = np.exp(-sharpness * (z - z.min()))
    f = 0.5 * (z.max() - z.min() + (math.log(high.sum()) + math.log(low.sum())) / sharpness)
    return f, 0.5 * (high / high.sum() - low / low.sum())
