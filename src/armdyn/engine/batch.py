"""Per-robot work buffers and the evaluation paths behind :func:`armdyn.explicit_form`.

A :class:`Work` holds, for one robot, its own Pinocchio Data, the velocities and index
tables that turn the stacked Coriolis matrices C(q, 2e_k) into B and C, the robot's call
plan (:mod:`armdyn.engine.callplan`: fewer Coriolis matrices) once found, and the closed-form code
of :mod:`armdyn.engine.fast` once it is compiled. One configuration costs CRBA, n − 1 (or the
plan's) Coriolis matrices and the gravity plus a few array operations, in a closure of
:mod:`armdyn.engine.singles`; a batch is evaluated in chunks, so the temporaries stay bounded for
any N (:data:`PIN_CHUNK` configurations on the Pinocchio path, about :data:`TEMP_BYTES`
of workspace, allocated once per batch, on the closed-form path).
"""

from __future__ import annotations

import weakref

import numpy as np
import pinocchio as pin

from armdyn.engine import callplan, eligibility, fast, parallel, singles
from armdyn.engine.explicit import WORKS
from armdyn.form import ExplicitForm, pairs
from armdyn.model import Robot

PIN_CHUNK = 4096  # configurations per chunk of the Pinocchio batch path
TEMP_BYTES = 256 * 2**20  # [B], budget for the closed-form path's workspace
HOT_SINGLE_CALLS = 2000  # single calls after which an eligible arm gets its closed form
BATCH_BUILD_N = 20000  # batch size from which an eligible arm gets its closed form
PLAN_AFTER = 50  # single calls (or batch rows) after which a URDF robot gets its call plan

def work_of(robot: Robot) -> Work:
    """Return the robot's :class:`Work`, made on first use (and dropped with the robot)."""
    work = WORKS.get(id(robot))
    if work is None:
        work = WORKS[id(robot)] = Work(robot)
        weakref.finalize(robot, WORKS.pop, id(robot), None)
    return work


class Work:
    """Buffers and index tables of one robot; see the module docstring."""

    def __init__(self, robot: Robot) -> None:
        """Prepare the buffers of ``robot`` (its model is shared, its Data is not)."""
        n = robot.n
        self._robot = weakref.ref(robot)  # WORKS must not keep the robot alive
        self.model = robot.model
        self.data = robot.model.createData()
        self.n, self.p, self.shape1 = n, len(pairs(n)), (n,)
        # The first joint's C(q, e_1) is never computed: M does not depend on q1 (that joint
        # moves the whole tree rigidly), so b_i11 = −½ ∂m_11/∂q_i = −b_11i, read from
        # C(q, e_i). Velocities 2 e_k: C(q, 2 e_k) = 2 b_··k are B's entries as they are
        # (one take), and C is one take and one multiply (by ½) of the same stack.
        self.units = [np.ascontiguousarray(2.0 * e) for e in np.eye(n)[1:]]
        self.stack_shape = ((n - 1) * n + 1, n)  # row (k−1)n + i, column j: 2 b_ijk; last row 0
        self.idx_b, self.idx_c, self.scale_c = _christoffel_tables(n)
        probe = pin.crba(self.model, self.data, np.linspace(0.3, 0.9, n))
        self._mirror = not np.array_equal(probe, probe.T)  # pin 4 returns M whole already
        lo = np.tril_indices(n, -1)
        self.flat_l = np.ravel_multi_index(lo, (n, n))
        self.flat_u = np.ravel_multi_index((lo[1], lo[0]), (n, n))
        self.gravity = robot.gravity
        self.gravity.setflags(write=False)
        self.calls = 0
        self.hot = eligibility.eligible(robot) and robot.arm is not None  # single calls are counted
        self.plan: callplan.CallPlan | None = None  # fewer Coriolis calls (armdyn.engine.callplan)
        self.planning = robot.arm is None and 3 <= n <= callplan.MAX_JOINTS
        self.closed = fast.closed_form(robot, build=False)

    @property
    def robot(self) -> Robot:
        """The robot these buffers belong to (alive whenever the Work is used)."""
        return self._robot()

    @property
    def closed(self) -> fast.ClosedForm | None:
        """The robot's generated code in use, or None (Pinocchio)."""
        return self._closed

    @closed.setter
    def closed(self, form: fast.ClosedForm | None) -> None:
        self._closed = form
        self.hot = self.hot and form is None
        self._refresh()

    def _count(self) -> None:
        """Count a single Pinocchio call; build the call plan or the closed form when due."""
        self.calls += 1
        if self.planning and self.calls >= PLAN_AFTER:
            self.use_plan(callplan.find_plan(self.model))
        if self.hot and self.calls >= HOT_SINGLE_CALLS:
            self.hot = False
            self.closed = fast.closed_form(self.robot, build=True)

    def use_plan(self, plan: callplan.CallPlan | None) -> None:
        """Evaluate B and C with ``plan``'s Coriolis calls (None: C(q, e_k), k ≥ 2)."""
        self.plan, self.planning = plan, False
        self._refresh()

    # -- one configuration -------------------------------------------------------------
    @property
    def mirror(self) -> bool:
        """Whether CRBA fills only M's upper triangle (then single mirrors it)."""
        return self._mirror

    @mirror.setter
    def mirror(self, value: bool) -> None:
        self._mirror = bool(value)
        self._refresh()

    def _refresh(self) -> None:
        """Bind ``single`` to the path in use (armdyn.engine.singles), counting while it must."""
        if self._closed is not None and self._closed.fast_single:
            self.single = singles.closed_single(self)
            return
        self.lean = singles.pinocchio_single(self)
        self.single = self._counted if self.hot or self.planning else self.lean

    def _counted(self, q: np.ndarray, qs: list[float]) -> ExplicitForm:
        """Count the call (a plan or the closed form may be due), then evaluate it."""
        self._count()
        return self.lean(q, qs) if self.hot or self.planning else self.single(q, qs)

    # -- a batch -------------------------------------------------------------------------
    def batch(self, Q: np.ndarray, workers: int | None = None) -> ExplicitForm:
        """Return the explicit form at every row of ``Q`` (N, n), evaluated in chunks.

        The closed-form path shares its chunks among ``workers`` threads
        (:mod:`armdyn.engine.parallel`; None: all available cores from PARALLEL_N rows).
        """
        Q = np.ascontiguousarray(Q)
        N, n, p = Q.shape[0], self.n, self.p
        closed = self.closed
        if closed is None and N >= (BATCH_BUILD_N if self.robot.arm is not None
                                    else eligibility.TREE_BUILD_N):
            closed = self.closed = fast.closed_form(self.robot, build=True)
        if closed is None and self.planning and N >= PLAN_AFTER:
            self.use_plan(callplan.find_plan(self.model))
        gravity = self.robot.gravity  # re-read: a batch notices a changed model gravity
        if not np.array_equal(gravity, self.gravity):
            gravity.setflags(write=False)
            self.gravity = gravity
            self._refresh()
        if closed is not None and not closed.gravity_matches(self.model):
            closed = self.closed = None
        # Zero pages cost nothing until written (the closed form skips its 0 entries); for
        # the closed form the batch axis is last in memory (fast.batch_arrays).
        if closed is not None:
            q, M, B, C, G = fast.batch_arrays(N, n)
            q[...] = Q  # the result's own copy of Q, in the same block
            chunk = closed.chunk(TEMP_BYTES)
        else:
            q = None
            M, B = np.zeros((N, n, n)), np.zeros((N, n, p))
            C, G = np.zeros((N, n, n)), np.zeros((N, n))
            chunk = PIN_CHUNK
        if closed is not None:
            threads = parallel.workers_for(N, chunk, workers)
            spaces = [closed.workspace(min(chunk, N)) for _ in range(threads)]
            parallel.run_chunks(N, chunk, lambda part, k: closed.batch_into(
                Q[part], M[part], B[part], C[part], G[part], spaces[k]), threads)
        else:
            parallel.workers_for(N, chunk, workers)  # a bad value is refused on every path
            for start in range(0, N, chunk):
                part = slice(start, min(N, start + chunk))
                self._pin_chunk(Q[part], M[part], B[part], C[part], G[part])
        return ExplicitForm._make(Q.copy() if q is None else q, M, B, C, G, self.gravity)

    def _pin_chunk(self, Q: np.ndarray, M: np.ndarray, B: np.ndarray, C: np.ndarray,
                   G: np.ndarray) -> None:
        """Fill M, B, C, G (views of one chunk) from the Pinocchio calls, row by row."""
        model, data, plan = self.model, self.data, self.plan
        velocities = self.units if plan is None else plan.velocities
        m, n = Q.shape
        stack = np.zeros((m, len(velocities) * n + (plan is None), n))
        crba, coriolis = pin.crba, pin.computeCoriolisMatrix
        gravity, concatenate = pin.computeGeneralizedGravity, np.concatenate
        rows = len(velocities) * n
        for s in range(m):
            q = Q[s]
            M[s] = crba(model, data, q)
            if velocities:
                concatenate([coriolis(model, data, q, v) for v in velocities],
                            out=stack[s, :rows])
            G[s] = gravity(model, data, q)
        if self.mirror:
            Mf = M.reshape(m, n * n)
            Mf[:, self.flat_l] = Mf[:, self.flat_u]
        flat = stack.reshape(m, -1)
        if plan is not None:
            bc = plan.decode(flat).reshape(m, n, self.p + n)  # [B | C] row by row
            B[...] = bc[:, :, : self.p]
            C[...] = bc[:, :, self.p :]
            return
        B[...] = flat[:, self.idx_b]
        np.multiply(flat[:, self.idx_c], self.scale_c, out=C)


def _christoffel_tables(n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Return idx_b (n, p), idx_c (n, n), scale_c (n, n): B = b.take(idx_b), C = ….

    ``b`` is the (n−1)n + 1 by n stack of C(q, 2 e_k), k ≥ 1 (entries 2 b_ijk), whose last
    row is zero. B[i, (j,k)] = 2 b_ijk (k ≥ 1); C = b.take(idx_c) * scale_c with
    C[i, j] = b_ijj for j ≥ 1, C[i, 0] = −b_00i (b_i00 = −½ ∂m_00/∂q_i) and C[0, 0] = 0.
    """
    nn, zero = n * n, (n - 1) * n * n
    idx_b = np.array([[(k - 1) * nn + i * n + j for j, k in pairs(n)] for i in range(n)],
                     dtype=np.intp).reshape(n, len(pairs(n)))
    idx_c = np.array([[(i - 1) * nn if i >= 1 else zero]
                      + [(j - 1) * nn + i * n + j for j in range(1, n)] for i in range(n)],
                     dtype=np.intp)
    scale_c = np.full((n, n), 0.5)
    scale_c[:, 0] = -0.5
    return idx_b, idx_c, scale_c
