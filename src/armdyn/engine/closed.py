"""The closed-form engine: a robot's generated code (:mod:`armdyn.engine.loader`).

:class:`ClosedFormEngine` wraps a :class:`~armdyn.engine.loader.ClosedFormModule` and,
where one was compiled, its native kernel (:mod:`armdyn.engine.native`). With a kernel,
one configuration is one kernel call on a per-thread block, and a batch one block filled
by the kernel on threads (guided chunks of at least :data:`NATIVE_CHUNK`). Without, one
configuration is one call of the generated ``single`` (plain floats with :mod:`math`);
a batch is evaluated in chunks by the generated ``batch`` (numpy ufuncs writing into one
workspace, at most about :data:`TEMP_BYTES`). Either way the result's arrays have the
batch axis last in memory (:func:`batch_arrays`), and entries that vanish by the chain's
structure are 0.0 whatever the generated code computes for them
(:mod:`armdyn.engine.structure`). The code holds the numbers of one gravity: a robot
whose model gravity differs from it is refused.
"""

from __future__ import annotations

import threading
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from armdyn.engine.base import Engine
from armdyn.engine.ctranslate import block_rows
from armdyn.engine.loader import ClosedFormModule
from armdyn.engine.parallel import run_chunks, workers_for, zeros
from armdyn.engine.structure import zero_masks
from armdyn.errors import ModelError
from armdyn.form import ExplicitForm, assemble, pairs
from armdyn.model import Robot

if TYPE_CHECKING:  # the kernel's module (ctypes, subprocess) is imported when one is built
    from armdyn.engine.native import NativeKernel

TEMP_BYTES = 256 * 2**20  # [B], budget of a batch's workspace
MIN_CHUNK, MAX_CHUNK = 256, 4096  # configurations per chunk of a numpy batch
NATIVE_CHUNK = 8192  # configurations a thread takes at a time at least in a native batch
NATIVE_PARALLEL_N = 4 * NATIVE_CHUNK  # configurations from which a native batch is threaded
FRESH_BYTES = 64 * 2**20  # [B], a native block from this size is zero-filled by the OS
MARKER = 0x7FF4_0000_DEAD_BEEF  # the bits of a NaN that no arithmetic produces


def batch_arrays(rows: int, n: int) -> tuple[np.ndarray, ...]:
    """Return zero-filled q, M, B, C, G for ``rows`` configurations, batch axis last in memory.

    Shapes (rows, n), (rows, n, n), (rows, n, n(n−1)/2), (rows, n, n), (rows, n): views of
    one block, so each entry's values are contiguous (the generated code writes every
    entry as one run) and the result is one allocation.
    """
    block = batch_block(rows, n)
    return (block[:n].T, *term_views(block[n:], n))


def batch_block(rows: int, n: int, workers: int = 1) -> np.ndarray:
    """Return the zero-filled block (n + 2n² + n·n(n−1)/2 + n, rows) of :func:`batch_arrays`.

    Its memory is :func:`armdyn.engine.parallel.zeros` for ``workers``.
    """
    return zeros((block_rows(n), rows), workers)


def term_views(block: np.ndarray, n: int) -> tuple[np.ndarray, ...]:
    """Return M, B, C, G as views of ``block`` (rows 2n² + n·n(n−1)/2 + n, one a column)."""
    rows, p = block.shape[1], n * (n - 1) // 2
    M, B, C, G = np.split(block, np.cumsum([n * n, n * p, n * n]))
    return (
        M.reshape(n, n, rows).transpose(2, 0, 1),
        B.reshape(n, p, rows).transpose(2, 0, 1),
        C.reshape(n, n, rows).transpose(2, 0, 1),
        G.T,
    )


def zero_entries(n: int) -> np.ndarray:
    """Return the indices of the structurally zero entries in M, B, C, G flat (term rows)."""
    zero_b, zero_c = zero_masks(n)
    nn, p = n * n, n * (n - 1) // 2
    return np.concatenate([nn + np.flatnonzero(zero_b), nn + n * p + np.flatnonzero(zero_c)])


def zero_rows(n: int) -> frozenset[int]:
    """Return the rows of the block (:func:`batch_block`) of the structurally zero entries."""
    return frozenset(int(k) for k in n + zero_entries(n))


class ClosedFormEngine(Engine):
    """Generated closed-form code of one robot."""

    name = "closed-form"

    def __init__(
        self, robot: Robot, module: ClosedFormModule, kernel: NativeKernel | None = None
    ) -> None:
        """Wrap ``module``, generated for ``robot``, and its compiled ``kernel`` if any.

        With a kernel (:mod:`armdyn.engine.native`), single configurations and batches
        are evaluated by it; without, by the module's Python and numpy functions. It must
        be the translation of ``module``'s ``batch`` with the structurally zero rows
        skipped (:func:`zero_rows`).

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
        self.zeros = zero_entries(n)
        self.gravity = list(module.gravity)
        self._motion = robot.model.gravity  # the model's own gravity, not a copy
        self._code_motion = pin.Motion(np.array([*self.gravity, 0.0, 0.0, 0.0]))
        self._g = np.array(self.gravity)
        self._g.flags.writeable = False  # shared by the results of single()
        self._written: tuple[ClosedFormModule, np.ndarray] | None = None
        self.kernel = kernel
        self._kernel_rows: np.ndarray | None = None
        self._local = threading.local()  # each thread's scratch block of a native single

    @property
    def native(self) -> bool:
        """Whether a compiled kernel evaluates this closed form."""
        return self.kernel is not None

    def _scratch(self) -> tuple:
        """Return this thread's one-configuration arrays as (q, kernel call, M, B, C, G).

        The kernel reads q and writes a block (n + terms,) of which M, B, C, G are views;
        the rows it skips stay 0.0.
        """
        scratch = getattr(self._local, "scratch", None)
        if scratch is None:
            n, (a, b, c, _) = self.n, self.cuts
            block, into = np.zeros(n + self.cuts[-1]), np.zeros(n)
            terms = block[n:]
            scratch = self._local.scratch = (
                into,
                self.kernel.single_call(block, into),
                terms[:a].reshape(n, n),
                terms[a:b].reshape(n, self.p),
                terms[b:c].reshape(n, n),
                terms[c:],
            )
        return scratch

    def _gravity(self) -> np.ndarray:
        """Return the code's gravity (read-only), or raise ModelError if the robot's differs."""
        if self._motion == self._code_motion:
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
        if self.kernel is not None:
            into, call, M, B, C, G = self._scratch()
            into[...] = q
            call()
            return assemble(q.copy(), M.copy(), B.copy(), C.copy(), G.copy(), gravity, self.name)
        n, (a, b, c, total) = self.n, self.cuts
        flat = np.fromiter(self.values(*q.tolist()), float, total)
        flat[self.zeros] = 0.0
        return assemble(
            q.copy(),
            flat[:a].reshape(n, n),
            flat[a:b].reshape(n, self.p),
            flat[b:c].reshape(n, n),
            flat[c:],
            gravity,
            self.name,
        )

    def written(self) -> np.ndarray:
        """Return the rows of the term block (M, B, C, G flat) that the code writes.

        Found once by running it on one configuration over a block of a marker value;
        the code is straight-line, so it writes the same entries at every call.
        """
        if self._written is None or self._written[0] is not self.module:
            bits = np.full((self.cuts[-1], 1), MARKER, dtype=np.uint64)
            with np.errstate(all="ignore"):
                self.module.batch(np.zeros((1, self.n)), *term_views(bits.view(float), self.n))
            self._written = (self.module, np.flatnonzero(bits[:, 0] != MARKER))
        return self._written[1]

    def _unwritten(self) -> np.ndarray:
        """Return the block rows the kernel never writes (0.0 in every result)."""
        if self._kernel_rows is None:
            n, zero = self.n, zero_rows(self.n)
            written = {int(k) for k in n + self.written()} - zero
            unwritten = [k for k in range(n, n + self.cuts[-1]) if k not in written]
            self._kernel_rows = np.array(unwritten, dtype=np.intp)
        return self._kernel_rows

    def chunk(self) -> int:
        """Return the configurations per chunk that keep the workspace under TEMP_BYTES."""
        rows = self.module.rows
        return int(max(MIN_CHUNK, min(MAX_CHUNK, TEMP_BYTES // (8 * (rows + 8)))))

    def batch(self, Q: np.ndarray, workers: int | None = None) -> ExplicitForm:
        """Return the explicit form at every row of ``Q`` (N, n), in chunks.

        Args:
            Q: Configurations (N, n).
            workers: Threads of the kernel (:data:`NATIVE_PARALLEL_N`), or processes of
                the numpy code (:mod:`armdyn.engine.parallel`), sharing the chunks; None:
                all available cores from that many rows, one below. Every row is
                computed by the same code whichever worker takes it, so the results do
                not depend on it.

        Raises:
            WorkerError: A worker process failed (``workers=1`` shows the exception).
        """
        gravity = self._gravity()
        Q = np.ascontiguousarray(Q, dtype=float)
        N, n = Q.shape[0], self.n
        if self.kernel is not None:
            # each row written once: q and the entries by the kernel, the rest 0.0 here (a
            # big block comes zero-filled from the OS, the rows never written unmapped)
            shape = (n + self.cuts[-1], N)
            if 8 * shape[0] * N >= FRESH_BYTES:
                block = np.zeros(shape)
            else:
                block = np.empty(shape)
                block[self._unwritten()] = 0.0
            threads = workers_for(N, NATIVE_CHUNK, workers, NATIVE_PARALLEL_N)
            self.kernel.run(block, Q, threads, NATIVE_CHUNK)
            M, B, C, G = term_views(block[n:], n)
            return ExplicitForm(block[:n].T, M, B, C, G, gravity.copy(), self.name)
        chunk = min(self.chunk(), max(N, 1))
        workers = workers_for(N, chunk, workers)
        block = batch_block(N, n, workers)
        M, B, C, G = term_views(block[n:], n)
        rows, run = self.module.rows, self.module.batch
        spaces: dict[int, np.ndarray] = {}  # worker: workspace, allocated in its process

        def fill(part: slice, worker: int, dest: np.ndarray) -> None:
            space = spaces.get(worker)
            if space is None:
                # rows padded by 64 B so that they do not all start at one offset modulo 4 KiB
                space = spaces[worker] = zeros((rows, chunk + 8), workers)[:, :chunk]
            dest[:n] = Q[part].T
            run(Q[part], *term_views(dest[n:], n), space[:, : part.stop - part.start])

        written = n + self.written()
        run_chunks(block, chunk, fill, workers, [*range(n), *written])
        block[np.intersect1d(n + self.zeros, written)] = 0.0  # the others were never written
        return ExplicitForm(block[:n].T, M, B, C, G, gravity.copy(), self.name)
