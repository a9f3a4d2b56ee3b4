"""The reference engine: M from CRBA, B and C from Pinocchio's Coriolis matrices, G.

Pinocchio's Coriolis matrix is Christoffel-consistent, C(q, v)[i, j] = Σ_k b_ijk v_k, so
C(q, e_k)[i, j] = b_ijk with b_ijk = ½(∂m_ij/∂q_k + ∂m_ik/∂q_j − ∂m_jk/∂q_i). Then
B[i, (j,k)] = 2 b_ijk for the pairs j < k (DESIGN.md) and C[i, j] = b_ijj.

Only n − 1 matrices are computed: M does not depend on q_1 (the first joint moves the
whole tree rigidly), so b_i11 = −½ ∂m_11/∂q_i = −b_11i, read from C(q, e_i). With the
velocities 2 e_k the matrices hold 2 b_ijk, B's entries as they are (one ``take``), and C
is one ``take`` and one multiply by ±½ (both exact). Entries that vanish by the chain's
structure (:mod:`armdyn.dynamics.structure`) read a slot that is always 0.0.

A floating base (DESIGN.md, "Floating-base robots") has none of these shortcuts: its base
twist is a quasi-velocity, C(q, v) is not Christoffel-symmetric and M depends on the
base's orientation. All nv matrices C(q, e_k) are computed and, from
rnea(q, v, 0) − G = C(q, v) v = Σ_jk v_j v_k C(q, e_k)[:, j],
B[i, (j,k)] = C(q, e_k)[i, j] + C(q, e_j)[i, k] and C[i, j] = C(q, e_j)[i, j].
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from armdyn.dynamics.base import Engine
from armdyn.dynamics.form import ExplicitForm, assemble, pair_index, pairs
from armdyn.dynamics.structure import zero_masks
from armdyn.robot.model import Robot


def christoffel_tables(n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Return idx_b (n, p), idx_c (n, n), scale_c (n, n) of B and C from the stack.

    The stack is the flat concatenation of C(q, 2 e_k) for k = 2 … n (1-based), row-major,
    followed by one 0.0: B = stack.take(idx_b), C = stack.take(idx_c) * scale_c.
    """
    nn, zero = n * n, (n - 1) * n * n
    zero_b, zero_c = zero_masks(n)
    j, k = pair_index(n)
    idx_b = (k - 1) * nn + np.arange(n)[:, None] * n + j
    idx_b[zero_b] = zero
    idx_c = np.empty((n, n), dtype=np.intp)
    for i in range(n):
        idx_c[i, 0] = (i - 1) * nn if i >= 1 else zero  # b_i11 = −b_11i
        for j in range(1, n):
            idx_c[i, j] = (j - 1) * nn + i * n + j
    idx_c[zero_c] = zero
    scale_c = np.full((n, n), 0.5)
    scale_c[:, 0] = -0.5
    scale_c[zero_c] = 0.5  # 0.0 × ½ = +0.0
    return idx_b, idx_c, scale_c


def floating_tables(n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Return idx_b1, idx_b2 (n, p) and idx_c (n, n) of a floating base's B and C.

    The stack is the flat concatenation of C(q, e_k) for k = 1 … n, row-major:
    B = stack.take(idx_b1) + stack.take(idx_b2), C = stack.take(idx_c).
    """
    nn = n * n
    j, k = pair_index(n)
    i = np.arange(n)[:, None]
    idx_b1 = k * nn + i * n + j  # C(q, e_k)[i, j]
    idx_b2 = j * nn + i * n + k  # C(q, e_j)[i, k]
    d = np.arange(n)
    idx_c = d * nn + i * n + d  # C(q, e_j)[i, j]
    return idx_b1, idx_b2, idx_c


class PinocchioEngine(Engine):
    """The reference: CRBA, n − 1 Coriolis matrices and the generalized gravity.

    Each engine has its own Pinocchio Data and work buffer, so one engine must not be
    used by two threads at once (make one engine per thread).
    """

    name = "pinocchio"

    def __init__(self, robot: Robot) -> None:
        """Prepare the Data, the velocities 2 e_k and the index tables of ``robot``."""
        n = robot.n
        self.robot = robot
        self.model = robot.model
        self.data = robot.model.createData()
        self.n, self.p = n, len(pairs(n))
        self.floating = robot.base == "floating"
        if self.floating:
            self.velocities = [np.ascontiguousarray(e) for e in np.eye(n)]
            self.idx_b, self.idx_b2, self.idx_c = floating_tables(n)
            self.stack = np.zeros(n * n * n)
            count = n
        else:
            self.velocities = [np.ascontiguousarray(2.0 * e) for e in np.eye(n)[1:]]
            self.idx_b, self.idx_c, self.scale_c = christoffel_tables(n)
            self.stack = np.zeros((n - 1) * n * n + 1)
            count = n - 1
        self.blocks = [self.stack[k * n * n : (k + 1) * n * n].reshape(n, n) for k in range(count)]
        probe_q = pin.normalize(self.model, np.linspace(0.3, 0.9, self.model.nq))
        probe = pin.crba(self.model, self.data, probe_q)
        self.mirror = not np.array_equal(probe, probe.T)  # older Pinocchio: upper only
        self._motion = robot.model.gravity  # the model's own gravity, not a copy
        self._seen: tuple[pin.Motion, np.ndarray] | None = None  # its last value, as given

    def terms(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Return new arrays M (n, n), B (n, p), C (n, n), G (n,) at one configuration."""
        model, data = self.model, self.data
        M = pin.crba(model, data, q)
        if self.mirror:
            M = np.triu(M) + np.triu(M, 1).T
        for block, v in zip(self.blocks, self.velocities):
            block[...] = pin.computeCoriolisMatrix(model, data, q, v)
        if self.floating:
            B = self.stack.take(self.idx_b)
            B += self.stack.take(self.idx_b2)
            return M, B, self.stack.take(self.idx_c), pin.computeGeneralizedGravity(model, data, q)
        C = self.stack.take(self.idx_c)
        C *= self.scale_c
        return M, self.stack.take(self.idx_b), C, pin.computeGeneralizedGravity(model, data, q)

    def single(self, q: np.ndarray) -> ExplicitForm:
        """Return the explicit form at one configuration ``q`` (nq,)."""
        M, B, C, G = self.terms(q)
        return assemble(q.copy(), M, B, C, G, self._gravity(), self.name)

    def _gravity(self) -> np.ndarray:
        """Return the model's gravity now [m/s²], read-only (shared while it is unchanged)."""
        seen = self._seen
        if seen is None or seen[0] != self._motion:
            linear = self._motion.linear.copy()
            linear.flags.writeable = False
            seen = self._seen = (pin.Motion(self._motion), linear)
        return seen[1]

    def batch(self, Q: np.ndarray, workers: int | None = None) -> ExplicitForm:
        """Return the explicit form at every row of ``Q`` (N, nq), row by row."""
        N, n = Q.shape[0], self.n
        M, B = np.empty((N, n, n)), np.empty((N, n, self.p))
        C, G = np.empty((N, n, n)), np.empty((N, n))
        if self.floating:  # written in place: B is large (nv × nv(nv−1)/2)
            model, data, stack = self.model, self.data, self.stack
            for s in range(N):
                q = Q[s]
                M[s] = pin.crba(model, data, q)
                for block, v in zip(self.blocks, self.velocities):
                    block[...] = pin.computeCoriolisMatrix(model, data, q, v)
                np.take(stack, self.idx_b, out=B[s])
                B[s] += stack.take(self.idx_b2)
                np.take(stack, self.idx_c, out=C[s])
                G[s] = pin.computeGeneralizedGravity(model, data, q)
            if self.mirror:
                M = np.triu(M) + np.swapaxes(np.triu(M, 1), 1, 2)
            return ExplicitForm(Q.copy(), M, B, C, G, self.robot.gravity, self.name)
        for s in range(N):
            M[s], B[s], C[s], G[s] = self.terms(Q[s])
        return ExplicitForm(Q.copy(), M, B, C, G, self.robot.gravity, self.name)


def pinocchio_terms(robot: Robot, q: object) -> tuple[np.ndarray, ...]:
    """Return M, B, C, G of ``robot`` at ``q`` ((nq,) or (N, nq)) from :class:`PinocchioEngine`.

    The one Pinocchio reference of B and C used across armdyn (checks, build-time checks
    of generated code, tests).
    """
    engine = PinocchioEngine(robot)
    Q = np.asarray(q, dtype=float)
    form = engine.single(Q) if Q.ndim == 1 else engine.batch(Q)
    return form.M, form.B, form.C, form.G


def gravity_scale(robot: Robot, q: object) -> float:
    """Return the largest |G_i| that gravity of the robot's magnitude gives at q, any direction.

    G(q) = −Σ_b m_b J_vbᵀ g = −m J_comᵀ g (m the total mass, J_com the Jacobian of the
    centre of mass), so |G_i| ≤ |g| m ‖J_com[:, i]‖, with equality for g along that column
    [N·m, or N for prismatic joints]. Round-off in G is relative to this, not to G itself:
    the G of an arm hanging straight down is round-off of this size times ε.
    """
    model = robot.model
    data = model.createData()
    J = pin.jacobianCenterOfMass(model, data, np.asarray(q, dtype=float), False)
    column = np.max(np.linalg.norm(J, axis=0), initial=0.0)
    return float(np.linalg.norm(robot.gravity) * data.mass[0] * column)
