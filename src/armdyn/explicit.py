"""Khatib's explicit form M(q) q̈ + B(q)[q̇q̇] + C(q)[q̇²] + G(q) = τ from Pinocchio.

M comes from CRBA, G from ``computeGeneralizedGravity`` and B, C from the Christoffel
symbols b_ijk = ½(∂m_ij/∂q_k + ∂m_ik/∂q_j − ∂m_jk/∂q_i). Pinocchio's Coriolis matrix is
Christoffel-consistent, C(q, q̇)[i, j] = Σ_k b_ijk q̇_k, so C(q, e_k)[i, j] = b_ijk.
B[i, (j,k)] = 2 b_ijk for the pairs j < k in lexicographic order; C[i, j] = b_ijj.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import pinocchio as pin

from armdyn.errors import ConfigurationError
from armdyn.model import Robot, load


@lru_cache(maxsize=None)
def pairs(n: int) -> tuple[tuple[int, int], ...]:
    """Return the 0-based pairs (j, k), j < k, in the order of [q̇q̇] (DESIGN.md)."""
    return tuple((j, k) for j in range(n) for k in range(j + 1, n))


@lru_cache(maxsize=None)
def _pair_index(n: int) -> tuple[np.ndarray, np.ndarray]:
    p = pairs(n)
    return (np.array([j for j, _ in p], dtype=np.intp), np.array([k for _, k in p],
                                                                   dtype=np.intp))


@dataclass(frozen=True, eq=False)
class ExplicitForm:
    """The explicit-form terms at one configuration (shape (n,)) or a batch (N, n).

    Attributes:
        q: Joint configuration [rad or m], (n,) or (N, n).
        M: Mass matrix, (n, n) or (N, n, n) [kg·m²].
        B: Coriolis matrix of [q̇q̇], (n, n(n−1)/2) or (N, …) [kg·m²].
        C: Centrifugal matrix of [q̇²], (n, n) or (N, n, n) [kg·m²].
        G: Gravity torques, (n,) or (N, n) [N·m].
        gravity: Gravity vector used [m/s²].
    """

    q: np.ndarray
    M: np.ndarray
    B: np.ndarray
    C: np.ndarray
    G: np.ndarray
    gravity: np.ndarray

    @property
    def n(self) -> int:
        """Number of joints."""
        return self.M.shape[-1]

    @property
    def pairs(self) -> tuple[tuple[int, int], ...]:
        """The 0-based pairs (j, k) of the columns of B."""
        return pairs(self.n)

    @property
    def batched(self) -> bool:
        """Whether the arrays carry a leading batch axis."""
        return self.M.ndim == 3

    def velocity_torques(self, qd: np.ndarray) -> np.ndarray:
        """Return B[q̇q̇] + C[q̇²] for joint velocities ``qd`` (shape of q)."""
        return velocity_torques(self.B, self.C, qd)

    def coriolis_matrix(self, qd: np.ndarray) -> np.ndarray:
        """Return the Christoffel matrix C(q, q̇) = Σ_k b_ijk q̇_k rebuilt from B and C."""
        return christoffel_matrix(self.B, self.C, qd)

    def christoffel(self) -> np.ndarray:
        """Return the symbols b[i, j, k] (…, n, n, n), symmetric in j and k."""
        return christoffel_from_bc(self.B, self.C)


def velocity_torques(B: np.ndarray, C: np.ndarray, qd: np.ndarray) -> np.ndarray:
    """Return B[q̇q̇] + C[q̇²]: the velocity-dependent torques [N·m]."""
    qd = np.asarray(qd, dtype=float)
    j, k = _pair_index(C.shape[-1])
    prods = qd[..., j] * qd[..., k]
    return np.einsum("...ip,...p->...i", B, prods) + np.einsum("...ij,...j->...i", C, qd * qd)


def christoffel_from_bc(B: np.ndarray, C: np.ndarray) -> np.ndarray:
    """Rebuild b[..., i, j, k] from B (2 b_ijk, j < k) and C (b_ijj)."""
    n = C.shape[-1]
    j, k = _pair_index(n)
    b = np.zeros(C.shape[:-2] + (n, n, n))
    diag = np.arange(n)
    b[..., diag, diag] = C
    b[..., j, k] = 0.5 * B
    b[..., k, j] = 0.5 * B
    return b


def christoffel_matrix(B: np.ndarray, C: np.ndarray, qd: np.ndarray) -> np.ndarray:
    """Return Pinocchio's C(q, q̇)[i, j] = Σ_k b_ijk q̇_k from the explicit-form B and C."""
    return np.einsum("...ijk,...k->...ij", christoffel_from_bc(B, C), np.asarray(qd, float))


def as_configuration(robot: Robot, q: object) -> np.ndarray:
    """Return ``q`` as a float array of shape (n,) or (N, n), or raise ConfigurationError."""
    try:
        arr = np.asarray(q, dtype=float)
    except (TypeError, ValueError):
        raise ConfigurationError(f"q {q!r} is not numeric; {robot.n} numbers are allowed",
                                 value=q, allowed=f"{robot.n} numbers") from None
    if arr.ndim not in (1, 2) or arr.shape[-1] != robot.n:
        raise ConfigurationError(
            f"q has shape {arr.shape}; {robot.name} has {robot.n} joints, so (n,) = "
            f"({robot.n},) or (N, {robot.n}) is allowed", value=arr.shape,
            allowed=f"({robot.n},) or (N, {robot.n})")
    if not np.all(np.isfinite(arr)):
        raise ConfigurationError("q has a NaN or infinite entry; finite numbers are allowed",
                                 value=q, allowed="finite numbers")
    return arr


def _single(model: pin.Model, data: pin.Data, q: np.ndarray, eye: np.ndarray,
            b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Fill b[:, :, k] = C(q, e_k); return (M, G)."""
    M = pin.crba(model, data, q)
    M = np.triu(M) + np.triu(M, 1).T
    for k in range(model.nv):
        b[:, :, k] = pin.computeCoriolisMatrix(model, data, q, eye[k])
    G = pin.computeGeneralizedGravity(model, data, q).copy()
    return M, G


def explicit_form(robot: object, q: object) -> ExplicitForm:
    """Return M, B, C, G of ``robot`` at ``q`` (one configuration (n,) or a batch (N, n)).

    Args:
        robot: A :class:`~armdyn.model.Robot` or anything :func:`armdyn.load` takes.
        q: Joint configuration(s) [rad for revolute, m for prismatic joints].
    """
    robot = robot if isinstance(robot, Robot) else load(robot)
    q = as_configuration(robot, q)
    n = robot.n
    model, data = robot.model, robot.data
    eye = np.eye(n)
    j, k = _pair_index(n)
    diag = np.arange(n)
    qs = q.reshape(-1, n)
    N = qs.shape[0]
    M = np.empty((N, n, n))
    B = np.empty((N, n, len(j)))
    C = np.empty((N, n, n))
    G = np.empty((N, n))
    b = np.empty((n, n, n))
    for s in range(N):
        M[s], G[s] = _single(model, data, qs[s], eye, b)
        B[s] = 2.0 * b[:, j, k]
        C[s] = b[:, diag, diag]
    if q.ndim == 1:
        M, B, C, G = M[0], B[0], C[0], G[0]
    return ExplicitForm(q=q.copy(), M=M, B=B, C=C, G=G, gravity=robot.gravity)
