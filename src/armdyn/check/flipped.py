"""The Christoffel symbols with the third term's sign flipped, from Pinocchio's ∂M/∂q.

b_ijk = ½ (∂m_ij/∂q_k + ∂m_ik/∂q_j − ∂m_jk/∂q_i) is the right one (DESIGN.md); a published
set of notes prints + on the last term. :func:`flipped_christoffel` builds B and C of
that alternative, so that :mod:`armdyn.check.diagnose` can recognise a solution made with it.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from armdyn.dynamics.form import pairs
from armdyn.robot.model import Robot


def mass_derivatives(robot: Robot, q: np.ndarray) -> np.ndarray:
    """Return dM[s, i, j, k] = ∂m_ij/∂q_k at the configurations q (N, n), from Pinocchio.

    Pinocchio's analytic RNEA derivatives at zero velocity: ∂τ/∂q at q̈ = e_j minus ∂τ/∂q
    at q̈ = 0 is ∂(M e_j)/∂q, since τ(q, 0, q̈) = M(q) q̈ + G(q).
    """
    model, data, n = robot.model, robot.model.createData(), robot.n
    zero, unit = np.zeros(n), np.eye(n)
    out = np.empty((len(q), n, n, n))
    for s, qs in enumerate(np.asarray(q, dtype=float)):
        pin.computeRNEADerivatives(model, data, qs, zero, zero)
        base = np.array(data.dtau_dq)
        for j in range(n):
            pin.computeRNEADerivatives(model, data, qs, zero, unit[j])
            out[s, :, j, :] = np.array(data.dtau_dq) - base
    return out


def flipped_christoffel(dM: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Return B and C built from b_ijk = ½ (∂m_ij/∂q_k + ∂m_ik/∂q_j + ∂m_jk/∂q_i).

    The third term's sign flipped, as a published set of notes prints it.
    """
    n = dM.shape[-1]
    # b[s, i, j, k] = ½ (dM[s, i, j, k] + dM[s, i, k, j] + dM[s, j, k, i])
    b = 0.5 * (dM + dM.transpose(0, 1, 3, 2) + dM.transpose(0, 3, 1, 2))
    p = pairs(n)
    B = np.stack([2 * b[:, :, j, k] for j, k in p], axis=-1) if p else np.zeros((len(dM), n, 0))
    C = np.einsum("sijj->sij", b)
    return B, C
