"""The closed form's runtime: a robot's kernel, compiled C or numpy, filling blocks.

A :class:`Kernel` fills a block (rows, count): q in the first n rows, then M (row-major),
B, C, G flat, one configuration a column, every row written. A compiled kernel is
:func:`armdyn.codegen.c.kernel_sources` of the robot's graph built by
:mod:`armdyn.codegen.compiler` (:func:`kernel_for_graph`), or a library from the kernel
cache (:mod:`armdyn.codegen.cache`) whose ``armdyn_shape`` and ``armdyn_key`` match what
was asked (:func:`load_library`); without a compiler the same graph is evaluated with
numpy operations (:func:`numpy_kernel`, :mod:`armdyn.codegen.evaluate`).

A batch is shared by threads (a ctypes call releases the GIL): they take the columns left
to right in guided chunks, each column computed by the same code whoever takes it, so
``workers=1`` and ``workers=k`` give the same bits.
"""

from __future__ import annotations

import ctypes
import threading
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from armdyn.codegen import compiler
from armdyn.codegen.c import SYMBOL, kernel_sources
from armdyn.codegen.evaluate import evaluate
from armdyn.codegen.graph import Graph
from armdyn.errors import NativeError

MOST_CHUNK = 2**18  # columns of a threaded chunk at most
NUMPY_CHUNK = 4096  # columns the numpy kernel evaluates at a time


def block_rows(n: int) -> int:
    """Return the rows of a block of ``n`` joints: q, M, B, C, G."""
    return n + 2 * n * n + n * (n * (n - 1) // 2) + n


@dataclass(frozen=True, eq=False)
class Kernel:
    """A robot's compiled (or numpy) closed form, filling blocks (module docstring).

    Attributes:
        graph: The closed-form graph, or None for a kernel loaded from the cache.
        n: Number of joints.
        lanes: Configurations one step of the kernel computes (a chunk is a multiple).
        function: The compiled ``armdyn_kernel``, or None (numpy).
        library: The loaded library kept alive with the function.
    """

    graph: Graph | None
    n: int
    lanes: int
    function: object = None
    library: object = None

    @property
    def native(self) -> bool:
        """Whether compiled code evaluates it."""
        return self.function is not None

    @property
    def rows(self) -> int:
        """Rows of the blocks it fills."""
        return block_rows(self.n)

    def _numpy(self, block: np.ndarray, q: np.ndarray, start: int, stop: int) -> None:
        n = self.n
        for a in range(start, stop, NUMPY_CHUNK):
            b = min(stop, a + NUMPY_CHUNK)
            part = q[a:b]
            block[:n, a:b] = part.T
            block[n:, a:b] = evaluate(self.graph, list(part.T), (b - a,))

    def _span(self, block: np.ndarray, q: np.ndarray, start: int, stop: int) -> None:
        """Fill the columns start…stop (a multiple of lanes long, or the numpy kernel)."""
        if self.function is None:
            self._numpy(block, q, start, stop)
        elif stop > start:
            self.function(block.ctypes.data, q.ctypes.data, block.shape[1], start, stop)

    def run(self, block: np.ndarray, q: np.ndarray, workers: int = 1, chunk: int = 8192) -> None:
        """Fill ``block`` (rows, count; C order) from ``q`` (count, n), on ``workers`` threads.

        A tail shorter than the lanes is computed in a padded block of its own and copied.
        An exception in a thread or the caller (Ctrl-C) stops the threads after the chunk
        in hand and is raised once every thread has left the kernel.
        """
        count, lanes = q.shape[0] if q.ndim == 2 else -1, self.lanes
        if not (
            block.shape == (self.rows, count)
            and q.shape == (count, self.n)
            and block.dtype == q.dtype == np.float64
            and block.flags.c_contiguous
            and q.flags.c_contiguous
            and block.flags.writeable
            and block.flags.aligned
            and q.flags.aligned
        ):
            raise NativeError(
                f"a kernel fills ({self.rows}, count) from (count, {self.n}), not {block.shape} "
                f"from {q.shape}; writable, aligned, C-ordered float64 arrays are allowed "
                f"(given {block.dtype} and {q.dtype})",
                value=(block.shape, q.shape),
                allowed=((self.rows, "count"), ("count", self.n)),
            )
        body = count - count % lanes if self.native else count
        if body < count:
            pad_q = np.zeros((lanes, self.n))
            pad_q[: count - body] = q[body:]
            pad = np.zeros((self.rows, lanes))
            self._span(pad, pad_q, 0, lanes)
            block[:, body:] = pad[:, : count - body]
        chunk = max(lanes, chunk - chunk % lanes)
        if workers <= 1 or body <= chunk:
            self._span(block, q, 0, body)
            return
        taken, lock = [0], threading.Lock()

        def take() -> tuple[int, int] | None:
            with lock:
                start = taken[0]
                if start >= body:
                    return None
                size = min(MOST_CHUNK, max(chunk, -(-(body - start) // (2 * workers))))
                taken[0] = end = min(body, start + size - size % lanes)
                return start, end

        run_spans(take, lambda start, end: self._span(block, q, start, end), workers)


def run_spans(
    take: Callable[[], tuple[int, int] | None],
    work: Callable[[int, int], None],
    workers: int,
) -> None:
    """Call ``work(start, end)`` for every span ``take`` hands out, on ``workers`` threads.

    ``take`` must be thread-safe and return None when no span is left. An exception in a
    thread or in the caller (Ctrl-C) stops the threads after the span in hand and is raised
    once every thread has finished.
    """
    stop = threading.Event()
    failures: list[BaseException] = []

    def loop() -> None:
        try:
            while not stop.is_set() and (span := take()) is not None:
                work(*span)
        except BaseException as exc:  # noqa: BLE001 - handed to the caller below
            failures.append(exc)
            stop.set()

    threads: list[threading.Thread] = []
    try:
        for _ in range(workers - 1):
            threads.append(threading.Thread(target=loop, daemon=True))
            threads[-1].start()
        loop()
    except BaseException as exc:  # noqa: BLE001 - Ctrl-C or a thread that did not start
        failures.append(exc)
    finally:
        stop.set()
        for thread in threads:
            while thread.is_alive():
                try:
                    thread.join()
                except BaseException as exc:  # noqa: BLE001 - Ctrl-C: wait all the same
                    failures.insert(0, exc)
    if failures:
        raise failures[0]


def load_library(
    path: str, key: str, n: int, lanes: int, *, shape: tuple[int, int, int] | None = None
) -> tuple[object, object]:
    """Return (function, library) of the kernel in the shared library ``path``.

    The library must be the kernel of ``key`` for ``n`` joints and ``lanes``: its
    ``armdyn_key`` and ``armdyn_shape`` (inputs, rows, lanes; ``shape``, by default the
    closed form's (n, rows of M, B, C, G, lanes)) are read before the kernel can be called.

    Raises:
        NativeError: It does not load, holds no kernel, or one of another key or shape.
    """
    try:
        library = ctypes.CDLL(path)
        function = getattr(library, SYMBOL)
        found = tuple((ctypes.c_long * 3).in_dll(library, "armdyn_shape"))
        own = (ctypes.c_char * 65).in_dll(library, "armdyn_key").value.decode("ascii", "replace")
    except (OSError, AttributeError, ValueError) as exc:
        raise NativeError(f"the compiled kernel does not load: {exc}", value=path) from None
    if found != (shape or (n, block_rows(n), lanes)) or own != key:
        raise NativeError(
            f"the library {path} is the kernel of another robot or layout", value=path
        )
    function.restype = None
    function.argtypes = (ctypes.c_void_p,) * 2 + (ctypes.c_long,) * 3
    return function, library


def numpy_kernel(graph: Graph) -> Kernel:
    """Return the kernel that evaluates ``graph`` with numpy."""
    return Kernel(graph, len(graph.inputs), 1)


def kernel_for_graph(
    graph: Graph, library: str, cc: str, lanes: int, key: str = ""
) -> tuple[Kernel, str]:
    """Compile ``graph``'s kernel of ``lanes`` for ``key`` into ``library`` with ``cc``.

    Returns (the kernel, loaded; its C source).

    Raises:
        NativeError: The compiler failed.
    """
    sources = kernel_sources(graph, lanes, key)
    compiler.compile_library(sources, cc, compiler.compile_flags(cc, lanes), library)
    n = len(graph.inputs)
    function, loaded = load_library(library, key, n, lanes)
    return Kernel(graph, n, lanes, function, loaded), "\n".join(sources)
