"""Least squares from small factors: the tall regressor decomposed once, then p × p work.

The fit's regressor Y (count · n rows of p columns, tens of thousands of samples) is
reduced, joint by joint, to the R-factor of [Y_j τ_j] (:func:`factors`, by
:func:`~armdyn.identify.base.r_factor`); every later quantity comes from those
(p + 1)² numbers per joint: the base regressor's R-factor and right-hand side with any
per-joint weights (:func:`stacked`), each joint's residual |Y_j x − τ_j|² for any x
(:func:`squares`), the standard deviations and singular values (:func:`deviations`), the
condition number. The numbers equal those of a QR or least squares of the whole matrix to
round-off, and the time does not depend on BLAS threading (module ``base``, ``r_factor``).
"""

from __future__ import annotations

import numpy as np

from armdyn.identify.base import r_factor


def factors(Y: np.ndarray, tau: np.ndarray) -> np.ndarray:
    """Return F (n, p + 1, p + 1): per joint j, |Y_j x − τ_j|² = |F_j [x; −1]|² for every x.

    F_j is the R-factor of [Y_j τ_j], joint j's rows of the (count, n, p) regressor and its
    torques (:func:`~armdyn.identify.base.r_factor`): the one pass over the tall matrix.
    """
    return np.stack([r_factor(Y[:, j], tau[:, j]) for j in range(Y.shape[1])])


def stacked(F: np.ndarray, columns: list[int], weights: np.ndarray) -> tuple:
    """Return (R, c): Σ_j w_j² |Y_j[:, columns] x − τ_j|² = |R x − c|² + const."""
    p = F.shape[2] - 1
    R = r_factor((F[:, :, [*columns, p]] * weights[:, None, None]).reshape(-1, len(columns) + 1))
    return R[: len(columns), : len(columns)], R[: len(columns), len(columns)]


def squares(F: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Return per joint |Y_j x − τ_j|² from the factors F (:func:`factors`)."""
    return np.sum((F @ np.append(x, -1.0)) ** 2, axis=1)


def condition_number(s: np.ndarray) -> float | None:
    """Return s[0] / s[-1] of singular values s (largest first); None when singular."""
    return float(s[0] / s[-1]) if s.size and s[-1] > 0 and np.isfinite(s[0] / s[-1]) else None


def deviations(R: np.ndarray, rows: int) -> tuple[np.ndarray, np.ndarray]:
    """Return (sqrt diag((Y_wᵀ Y_w)⁻¹), R's singular values) from Y_w's R-factor R.

    σ_β is σ times the first; a parameter touched by R's null space is not determined (inf).
    """
    _, s, Vt = np.linalg.svd(R, full_matrices=False)
    determined = s > s[0] * max(rows, R.shape[1]) * np.finfo(float).eps
    V = Vt[determined].T / s[determined]
    std = np.sqrt(np.sum(V**2, axis=1))
    null = Vt[~determined]
    std[np.any(np.abs(null) > 1e-8, axis=0)] = np.inf
    return std, s


def nrmse(predicted: np.ndarray, measured: np.ndarray) -> list[float]:
    """Return per joint RMS(predicted − measured) / std(measured) of (count, n) arrays."""
    rms = np.sqrt(np.mean((predicted - measured) ** 2, axis=0))
    return [float(x) for x in rms / np.maximum(np.std(measured, axis=0), 1e-300)]
