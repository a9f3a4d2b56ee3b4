"""The closed-form engine: a robot's generated code (:mod:`armdyn.engine.loader`).

:class:`ClosedFormEngine` wraps a :class:`~armdyn.engine.loader.ClosedFormModule`. One
configuration is one call of the generated ``single`` (plain floats with :mod:`math`); a
batch is evaluated in chunks by the generated ``batch`` (numpy ufuncs writing into one
workspace, at most about :data:`TEMP_BYTES`), into arrays whose batch axis is last in
memory (:func:`batch_arrays`). Entries that vanish by the chain's structure are set to
0.0 here, whatever the generated code computed for them
(:mod:`armdyn.engine.structure`). The code holds the numbers of one gravity: a robot
whose model gravity differs from it is refused.
"""

from __future__ import annotations

import numpy as np

from armdyn.engine.base import Engine
from armdyn.engine.loader import ClosedFormModule
from armdyn.engine.parallel import run_chunks, workers_for
from armdyn.engine.structure import zero_masks
from armdyn.errors import ModelError
from armdyn.form import ExplicitForm, pairs
from armdyn.model import Robot

TEMP_BYTES = 256 * 2**20  # [B], budget of a batch's workspace
MIN_CHUNK, MAX_CHUNK = 256, 4096  # configurations per chunk of a batch


def batch_arrays(rows: int, n: int) -> tuple[np.ndarray, ...]:
    """Return zero-filled q, M, B, C, G for ``rows`` configurations, batch axis last in memory.

    Shapes (rows, n), (rows, n, n), (rows, n, n(n−1)/2), (rows, n, n), (rows, n): views of
    one block, so each entry's values are contiguous (the generated code writes every
    entry as one run) and the result is one allocation.
    """
    p = n * (n - 1) // 2
    block = np.zeros((n + 2 * n * n + n * p + n, rows))
    q, M, B, C, G = np.split(block, np.cumsum([n, n * n, n * p, n * n]))
    return (
        q.T,
        M.reshape(n, n, rows).transpose(2, 0, 1),
        B.reshape(n, p, rows).transpose(2, 0, 1),
        C.reshape(n, n, rows).transpose(2, 0, 1),
        G.T,
    )


class ClosedFormEngine(Engine):
    """Generated closed-form code of one robot."""

    name = "closed-form"

    def __init__(self, robot: Robot, module: ClosedFormModule) -> None:
        """Wrap ``module``, generated for ``robot``.

        Raises:
            ModelError: The module is for another number of joints.
        """
        n = robot.n
        if module.n != n:
            raise ModelError(
                f"closed form for {module.n} joints given for {robot.name} ({n} joints)",
                value=module.n,
                allowed=n,
            )
        self.robot, self.module, self.n, self.p = robot, module, n, len(pairs(n))
        self.values = module.single
        nn, p = n * n, self.p
        self.cuts = (nn, nn + n * p, 2 * nn + n * p, 2 * nn + n * p + n)
        self.zero_b, self.zero_c = zero_masks(n)
        self.zeros = np.concatenate(
            [nn + np.flatnonzero(self.zero_b), nn + n * p + np.flatnonzero(self.zero_c)]
        )
        self.gravity = list(module.gravity)
        self._motion = robot.model.gravity  # the model's own gravity, not a copy
        self._g = np.array(self.gravity)
        self._g.flags.writeable = False  # shared by the results of single()

    def _gravity(self) -> np.ndarray:
        """Return the code's gravity (read-only), or raise ModelError if the robot's differs."""
        if self._motion.linear.tolist() == self.gravity:
            return self._g
        gravity = self.robot.gravity
        raise ModelError(
            f"the closed form of {self.robot.name} was generated for gravity "
            f"{tuple(self.gravity)} m/s², the robot has {tuple(gravity)}; "
            "compile it again",
            value=tuple(gravity),
            allowed=tuple(self.gravity),
        )

    def single(self, q: np.ndarray) -> ExplicitForm:
        """Return the explicit form at one configuration ``q`` (n,)."""
        gravity = self._gravity()
        n, (a, b, c, total) = self.n, self.cuts
        flat = np.fromiter(self.values(*q.tolist()), float, total)
        flat[self.zeros] = 0.0
        return ExplicitForm(
            q.copy(),
            flat[:a].reshape(n, n),
            flat[a:b].reshape(n, self.p),
            flat[b:c].reshape(n, n),
            flat[c:],
            gravity,
            self.name,
        )

    def chunk(self) -> int:
        """Return the configurations per chunk that keep the workspace under TEMP_BYTES."""
        rows = self.module.rows
        return int(max(MIN_CHUNK, min(MAX_CHUNK, TEMP_BYTES // (8 * (rows + 8)))))

    def batch(self, Q: np.ndarray, workers: int | None = None) -> ExplicitForm:
        """Return the explicit form at every row of ``Q`` (N, n), in chunks.

        Args:
            Q: Configurations (N, n).
            workers: Threads sharing the chunks (:mod:`armdyn.engine.parallel`; None: all
                available cores from PARALLEL_N rows, one below). The chunks do not depend
                on it, so neither do the results.
        """
        gravity = self._gravity()
        Q = np.ascontiguousarray(Q, dtype=float)
        N = Q.shape[0]
        q, M, B, C, G = batch_arrays(N, self.n)
        q[...] = Q
        chunk = min(self.chunk(), max(N, 1))
        threads = workers_for(N, chunk, workers)
        # rows padded by 64 B so that they do not all start at the same offset modulo 4 KiB
        spaces = [np.empty((self.module.rows, chunk + 8))[:, :chunk] for _ in range(threads)]
        run = self.module.batch

        def fill(part: slice, worker: int) -> None:
            run(
                Q[part],
                M[part],
                B[part],
                C[part],
                G[part],
                spaces[worker][:, : part.stop - part.start],
            )

        run_chunks(N, chunk, fill, threads)
        B[:, self.zero_b] = 0.0
        C[:, self.zero_c] = 0.0
        return ExplicitForm(q, M, B, C, G, gravity.copy(), self.name)
