"""The rigid regressor of a batch, compiled: the graph of :mod:`armdyn.identify.graph` as C.

:func:`kernel_for` makes a robot's regressor kernel once per process (kept by model
digest): read from the kernel cache (:mod:`armdyn.codegen.cache`, under a key of its own,
tagged :data:`TAG`, so it never meets the robot's M, B, C, G kernel; of the kinematics
and gravity alone, :func:`~armdyn.identify.graph.kinematic_digest`) or printed with the
closed form's C printer (:func:`armdyn.codegen.c.kernel_sources`) and compiled; with no
C compiler the same graph is evaluated with numpy. Before it is used (and kept in the
cache) it is checked against ``pinocchio.computeJointTorqueRegressor`` at
:data:`CHECK_SAMPLES` fresh random samples (:data:`CHECK_RTOL` relative to each sample's
largest entry); a cached kernel that fails is compiled again, a new one that fails is
not used (the regressor stays on Pinocchio, with a warning). :func:`why_not` says why a
robot has no kernel at all.

A batch is filled in chunks of :data:`CHUNK` samples, each computed into a small block
(inputs and outputs one sample a column, as the kernel writes) and copied into Y's
sample-major rows while the block is in the cache; from :data:`THREADS_FROM` samples
the chunks are shared by threads (ctypes calls release the GIL).
"""

from __future__ import annotations

import dataclasses
import threading
import warnings
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from armdyn.codegen import cache
from armdyn.codegen.c import kernel_sources
from armdyn.codegen.compiler import compile_flags, compile_library, compiler, vector_lanes
from armdyn.codegen.evaluate import evaluate
from armdyn.codegen.graph import Graph
from armdyn.codegen.runtime import load_library, run_spans
from armdyn.dynamics.base import available_workers
from armdyn.errors import NativeError
from armdyn.identify.graph import kinematic_digest, regressor_graph, row_spans, why_not
from armdyn.memo import Memo
from armdyn.robot.model import Robot

__all__ = ["MIN_BATCH", "RegressorKernel", "kernel_for", "numpy_kernel", "why_not"]

TAG = "regressor kernel 2"  # in the cache key: never the key of a closed-form kernel
MIN_BATCH = 4096  # samples from which regressor() uses the kernel (fewer: Pinocchio)
THREADS_FROM = 8192  # samples from which a batch is shared by every core
CHUNK = 128  # samples a kernel call fills (a multiple of every lanes)
NUMPY_CHUNK = 2048  # samples the numpy evaluation takes at a time
CHECK_SAMPLES = 5  # random samples a kernel is checked at (full lanes and a tail)
CHECK_RTOL = 1e-10  # relative to the largest entry of each sample's Y
_KERNELS = Memo(4)


@dataclass(frozen=True, eq=False)
class RegressorKernel:
    """A robot's rigid regressor, compiled (or numpy), filling Y's rigid columns.

    Attributes:
        n: Joints (velocities) of the robot.
        rigid: Rigid columns, 10 per body.
        spans: (row, first column, end column) of the outputs, in order
            (:func:`armdyn.identify.graph.row_spans`).
        lanes: Samples one step of the compiled kernel computes.
        graph: The regressor graph (None for a kernel read from the cache).
        function: The compiled ``armdyn_kernel``, or None (numpy).
        library: The loaded library, kept alive with the function.
    """

    n: int
    rigid: int
    spans: tuple[tuple[int, int, int], ...]
    lanes: int
    graph: Graph | None
    function: object = None
    library: object = None

    @property
    def native(self) -> bool:
        """Whether compiled code evaluates it."""
        return self.function is not None

    @property
    def outputs(self) -> int:
        """Entries of Y one sample's outputs hold (its rows' spans)."""
        return sum(hi - lo for _, lo, hi in self.spans)

    def _copy(self, Y: np.ndarray, a: int, b: int, values: np.ndarray) -> None:
        """Copy one chunk's outputs (outputs, b − a) into the spans of Y's samples a…b."""
        at = 0
        for row, lo, hi in self.spans:
            Y[a:b, row, lo:hi] = values[at : at + hi - lo].T
            at += hi - lo

    def _chunk(self, Y: np.ndarray, X: np.ndarray, a: int, b: int, block: np.ndarray) -> None:
        m, width = b - a, 3 * self.n
        if self.function is None:
            self._copy(Y, a, b, evaluate(self.graph, list(X[a:b].T), (m,)))
            return
        steps = -(-m // self.lanes) * self.lanes
        source = X[a:b]
        if steps > m:  # a tail shorter than the lanes: padded with zeros
            source = np.zeros((steps, width))
            source[:m] = X[a:b]
        self.function(block.ctypes.data, source.ctypes.data, block.shape[1], 0, steps)
        self._copy(Y, a, b, block[width:, :m])

    def fill(self, Y: np.ndarray, X: np.ndarray, workers: int | None = None) -> None:
        """Write the rigid block of every sample: ``Y[k, :, :rigid]`` from ``X[k]``.

        Only the rows' spans are written: the other entries are zero and must be so in Y.

        Args:
            Y: (count, n, p) float64, p ≥ rigid; the other columns are left as they are.
            X: (count, 3n) C-ordered float64: q, q̇, q̈ of each sample side by side.
            workers: Threads (None: every core from :data:`THREADS_FROM` samples).
        """
        count, width = X.shape
        if not (
            Y.shape[:2] == (count, self.n)
            and Y.shape[2] >= self.rigid
            and width == 3 * self.n
            and X.dtype == Y.dtype == np.float64
            and X.flags.c_contiguous
        ):
            raise NativeError(
                f"a regressor kernel of {self.n} joints fills (count, {self.n}, ≥{self.rigid}) "
                f"from (count, {3 * self.n}), not {Y.shape} from {X.shape}",
                value=(Y.shape, X.shape),
            )
        size = CHUNK if self.native else NUMPY_CHUNK
        if workers is None:
            workers = available_workers() if count >= THREADS_FROM and self.native else 1
        taken, lock = [0], threading.Lock()

        def take() -> tuple[int, int] | None:
            with lock:
                a = taken[0]
                if a >= count:
                    return None
                taken[0] = b = min(count, a + size)
                return a, b

        def work(a: int, b: int) -> None:
            block = np.empty((width + self.outputs, size)) if self.native else None
            self._chunk(Y, X, a, b, block)

        run_spans(take, work, workers)


def _load_library(path: str, key: str, n: int, outputs: int, lanes: int) -> tuple[object, object]:
    """Return (function, library) of the regressor kernel of ``key`` in ``path``.

    Its ``armdyn_key`` and ``armdyn_shape`` (3n inputs, 3n + outputs rows, lanes) are read
    before the kernel can be called (:func:`armdyn.codegen.runtime.load_library`).

    Raises:
        NativeError: It does not load, or is the kernel of another key or shape.
    """
    return load_library(path, key, n, lanes, shape=(3 * n, 3 * n + outputs, lanes))


def _empty(robot: Robot, lanes: int, graph: Graph | None = None) -> RegressorKernel:
    """Return the kernel of ``robot`` without a function yet (numpy with ``graph``)."""
    spans = tuple(sorted(row_spans(robot.model)))
    return RegressorKernel(robot.n, 10 * (robot.model.njoints - 1), spans, lanes, graph)


def _cached(robot: Robot, key: str, lanes: int) -> RegressorKernel | None:
    """Return the cached kernel of ``key``, or None (the checks of :func:`cache.load`)."""
    library = cache.verified_library(key, robot.n, lanes)
    if library is None:
        return None
    empty = _empty(robot, lanes)
    try:
        function, loaded = _load_library(str(library), key, robot.n, empty.outputs, lanes)
    except NativeError:
        return None
    return dataclasses.replace(empty, function=function, library=loaded)


def numpy_kernel(robot: Robot) -> RegressorKernel:
    """Return the kernel that evaluates ``robot``'s regressor graph with numpy.

    Raises:
        ValueError: A robot :func:`why_not` refuses.
    """
    return _empty(robot, 1, regressor_graph(robot))


def agrees(robot: Robot, kernel: RegressorKernel) -> bool:
    """Return whether ``kernel`` gives Pinocchio's regressor at fresh random samples."""
    rng = np.random.default_rng()
    n, model = robot.n, robot.model
    X = np.hstack(
        [rng.uniform(-4.0, 4.0, (CHECK_SAMPLES, n)), rng.normal(size=(CHECK_SAMPLES, 2 * n))]
    )
    Y = np.zeros((CHECK_SAMPLES, n, kernel.rigid))
    kernel.fill(Y, X, 1)
    data = model.createData()
    for k, x in enumerate(X):
        want = pin.computeJointTorqueRegressor(model, data, x[:n], x[n : 2 * n], x[2 * n :])
        tol = CHECK_RTOL * max(float(np.abs(want).max()), 1e-300)
        if not float(np.abs(Y[k] - want).max()) <= tol:
            return False
    return True


def _make(robot: Robot) -> RegressorKernel | None:
    cc = compiler()
    if cc is None:
        kernel = numpy_kernel(robot)
        return kernel if agrees(robot, kernel) else None
    lanes = vector_lanes()
    key = kinematic_digest(robot, TAG, f"lanes {lanes}", cc, *compile_flags(cc, lanes))
    found = _cached(robot, key, lanes)
    if found is not None and agrees(robot, found):
        return found
    graph = regressor_graph(robot)
    library = cache.temporary_library(key)
    try:
        sources = kernel_sources(graph, lanes, key)
        compile_library(sources, cc, compile_flags(cc, lanes), library)
        function, loaded = _load_library(library, key, robot.n, len(graph.outputs), lanes)
    except NativeError as exc:
        cache.discard(library)
        warnings.warn(f"{exc}; the regressor runs on numpy", RuntimeWarning, stacklevel=4)
        kernel = _empty(robot, 1, graph)
        return kernel if agrees(robot, kernel) else None
    kernel = dataclasses.replace(_empty(robot, lanes, graph), function=function, library=loaded)
    passed = agrees(robot, kernel)
    if passed:
        cache.store(key, kernel, "\n".join(sources), library, robot.name)
    cache.discard(library)
    if not passed:
        warnings.warn(
            f"the compiled regressor of {robot.name} disagrees with Pinocchio; "
            "computeJointTorqueRegressor is used",
            RuntimeWarning,
            stacklevel=4,
        )
        return None
    return kernel


def kernel_for(robot: Robot) -> RegressorKernel | None:
    """Return ``robot``'s checked regressor kernel, or None (module docstring).

    None where :func:`why_not` refuses the robot or the kernel disagreed with Pinocchio.
    """
    if why_not(robot) is not None:
        return None
    return _KERNELS.get(kinematic_digest(robot, TAG), lambda: _make(robot))


def forget() -> None:
    """Drop the kernels kept in memory (for timing a cold build)."""
    _KERNELS.clear()
