"""Per-robot work buffers and the evaluation paths behind :func:`armdyn.explicit_form`.

A :class:`Work` holds, for one robot, its own Pinocchio Data, unit velocities, the index
tables that turn the stacked Coriolis matrices C(q, e_k) into B and C, and the closed-form
code of :mod:`armdyn.fast` once it is compiled. One configuration costs CRBA, n Coriolis
matrices and the gravity (the calls that give that information) plus a few array
operations; a batch is evaluated in chunks, so the temporaries stay bounded for any N
(:data:`PIN_CHUNK` configurations on the Pinocchio path, about :data:`TEMP_BYTES` of
temporaries on the closed-form path).
"""

from __future__ import annotations

import weakref

import numpy as np
import pinocchio as pin

from armdyn import fast
from armdyn.explicit import ExplicitForm, pairs
from armdyn.model import Robot

PIN_CHUNK = 4096  # configurations per chunk of the Pinocchio batch path
TEMP_BYTES = 256 * 2**20  # [B], budget for one chunk's temporaries on the closed-form path
HOT_SINGLE_CALLS = 2000  # single calls after which an eligible arm gets its closed form
BATCH_BUILD_N = 20000  # batch size from which an eligible arm gets its closed form

_WORK: weakref.WeakKeyDictionary[Robot, Work] = weakref.WeakKeyDictionary()


def work_of(robot: Robot) -> Work:
    """Return the robot's :class:`Work`, made on first use."""
    work = _WORK.get(robot)
    if work is None:
        work = _WORK[robot] = Work(robot)
    return work


class Work:
    """Buffers and index tables of one robot; see the module docstring."""

    def __init__(self, robot: Robot) -> None:
        """Prepare the buffers of ``robot`` (its model is shared, its Data is not)."""
        n = robot.n
        self.robot = robot
        self.model = robot.model
        self.data = robot.model.createData()
        self.n, self.p, self.shape1 = n, len(pairs(n)), (n,)
        self.units = [np.ascontiguousarray(e) for e in np.eye(n)]
        j = np.array([a for a, _ in pairs(n)], dtype=np.intp)
        k = np.array([b for _, b in pairs(n)], dtype=np.intp)
        rows = np.arange(n)[:, None]  # b[k, i, j] = C(q, e_k)[i, j] = b_ijk, flat
        self.idx_b = (k[None, :] * n * n + rows * n + j[None, :]).astype(np.intp)
        self.idx_c = (np.arange(n)[None, :] * (n * n + 1) + rows * n).astype(np.intp)
        lo = np.tril_indices(n, -1)
        self.flat_l = np.ravel_multi_index(lo, (n, n))
        self.flat_u = np.ravel_multi_index((lo[1], lo[0]), (n, n))
        self.gravity = robot.gravity
        self.gravity.setflags(write=False)
        self.sizes = [int(x) for x in np.cumsum([0, n * n, n * self.p, n * n, n])]
        self.total, self.cube = self.sizes[-1], n == 3
        self.closed: fast.ClosedForm | None = fast.closed_form(robot, build=False)
        self.calls = 0

    # -- one configuration -------------------------------------------------------------
    def single(self, q: np.ndarray, qs: list[float]) -> ExplicitForm:
        """Return the explicit form at ``q`` (a private copy; ``qs`` is ``q.tolist()``)."""
        closed = self.closed
        if closed is not None:
            out = np.fromiter(closed.values(*qs), float, self.total)
            if self.cube:  # n == 3: M, B, C are the three 3 × 3 blocks of one cube
                M, B, C = out[:27].reshape(3, 3, 3)
                return ExplicitForm._make(q, M, B, C, out[27:], self.gravity)
            n, s = self.n, self.sizes
            return ExplicitForm._make(q, out[:s[1]].reshape(n, n),
                                      out[s[1]:s[2]].reshape(n, self.p),
                                      out[s[2]:s[3]].reshape(n, n), out[s[3]:], self.gravity)
        self.calls += 1
        if self.calls == HOT_SINGLE_CALLS:
            self.closed = fast.closed_form(self.robot, build=True)
        model, data, coriolis = self.model, self.data, pin.computeCoriolisMatrix
        M = pin.crba(model, data, q)
        Mf = M.reshape(-1)
        Mf[self.flat_l] = Mf[self.flat_u]
        b = np.concatenate([coriolis(model, data, q, e) for e in self.units])
        B = b.take(self.idx_b)
        B *= 2.0
        return ExplicitForm._make(q, M, B, b.take(self.idx_c),
                                  pin.computeGeneralizedGravity(model, data, q), self.gravity)

    # -- a batch -------------------------------------------------------------------------
    def batch(self, Q: np.ndarray) -> ExplicitForm:
        """Return the explicit form at every row of ``Q`` (N, n), evaluated in chunks."""
        Q = np.ascontiguousarray(Q)
        N, n, p = Q.shape[0], self.n, self.p
        closed = self.closed
        if closed is None and N >= BATCH_BUILD_N:
            closed = self.closed = fast.closed_form(self.robot, build=True)
        gravity = self.robot.gravity  # re-read: a batch notices a changed model gravity
        if not np.array_equal(gravity, self.gravity):
            gravity.setflags(write=False)
            self.gravity = gravity
        if closed is not None and not closed.gravity_matches(self.model):
            closed = self.closed = None
        M, B = np.empty((N, n, n)), np.empty((N, n, p))
        C, G = np.empty((N, n, n)), np.empty((N, n))
        chunk = closed.chunk(TEMP_BYTES) if closed is not None else PIN_CHUNK
        for start in range(0, N, chunk):
            part = slice(start, min(N, start + chunk))
            if closed is not None:
                closed.batch_into(Q[part], M[part], B[part], C[part], G[part])
            else:
                self._pin_chunk(Q[part], M[part], B[part], C[part], G[part])
        return ExplicitForm._make(Q.copy(), M, B, C, G, self.gravity)

    def _pin_chunk(self, Q: np.ndarray, M: np.ndarray, B: np.ndarray, C: np.ndarray,
                   G: np.ndarray) -> None:
        """Fill M, B, C, G (views of one chunk) from the Pinocchio calls, row by row."""
        model, data, units = self.model, self.data, self.units
        m, n = Q.shape
        bc = np.empty((m, n, n, n))
        crba, coriolis = pin.crba, pin.computeCoriolisMatrix
        gravity = pin.computeGeneralizedGravity
        for s in range(m):
            q = Q[s]
            M[s] = crba(model, data, q)
            bs = bc[s]
            for k in range(n):
                bs[k] = coriolis(model, data, q, units[k])
            G[s] = gravity(model, data, q)
        Mf = M.reshape(m, n * n)
        Mf[:, self.flat_l] = Mf[:, self.flat_u]
        flat = bc.reshape(m, n * n * n)
        np.multiply(flat[:, self.idx_b], 2.0, out=B)
        C[...] = flat[:, self.idx_c]
