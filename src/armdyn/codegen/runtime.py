"""The closed form's runtime: the C kernel compiled once per robot and cached, or numpy.

:func:`kernel_for` returns a robot's :class:`Kernel`. With a C compiler on PATH
(:func:`compiler`) it is :func:`armdyn.codegen.c.kernel_source` of the robot's graph,
compiled with a time and a memory limit and kept in the cache (:mod:`armdyn.codegen.cache`),
keyed by a hash of the model's numbers, the kernel's lanes, the compiler and armdyn's
version: another process of the same robot loads it in milliseconds. Without a compiler
(or where it fails, with a RuntimeWarning) the same graph is evaluated with numpy
operations (:mod:`armdyn.codegen.evaluate`). Either way a kernel fills a block (rows,
count): q in the first n rows, then M (row-major), B, C, G flat, one configuration a
column; rows whose output is exactly 0.0 are never written.

A batch is shared by threads (a ctypes call releases the GIL): they take the columns left
to right in guided chunks, each column computed by the same code whoever takes it, so
``workers=1`` and ``workers=k`` give the same bits.
"""

from __future__ import annotations

import contextlib
import ctypes
import functools
import os
import platform
import shutil
import signal
import subprocess
import tempfile
import threading
import warnings
from dataclasses import dataclass

import numpy as np

from armdyn.codegen.c import SYMBOL
from armdyn.codegen.evaluate import evaluate
from armdyn.codegen.graph import ZERO, Graph
from armdyn.errors import NativeError

COMPILERS = ("cc", "gcc", "clang")  # looked up on PATH, in this order
# no libc headers or start files: libm's functions are declared in the source and
# resolved when the library is loaded into Python (which has libm loaded); -Og compiles a
# long straight-line body fastest into code as fast; no fused multiply-adds
FLAGS = ("-Og", "-fPIC", "-shared", "-nostdlib", "-ffp-contract=off", "-fno-math-errno", "-w")
GCC_FLAGS = ("-fira-region=one",)  # one register-allocation region: a third less compile time
COMPILE_SECONDS = 300  # [s], the compiler's time limit
COMPILE_BYTES = 4 * 2**30  # [B], the compiler's address-space limit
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
        unwritten: Block rows the kernel never writes (exactly 0.0 outputs).
        function: The compiled ``armdyn_kernel``, or None (numpy).
        library: The loaded library kept alive with the function.
    """

    graph: Graph | None
    n: int
    lanes: int
    unwritten: tuple[int, ...]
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
            values = evaluate(self.graph, list(part.T), (b - a,))
            written = [k for k, o in enumerate(self.graph.outputs) if o != ZERO]
            block[[n + k for k in written], a:b] = values[written]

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
        count, lanes = q.shape[0], self.lanes
        if block.shape != (self.rows, count) or q.shape != (count, self.n):
            raise NativeError(
                f"a kernel fills ({self.rows}, count) from (count, {self.n}), not "
                f"{block.shape} from {q.shape}",
                value=block.shape,
                allowed=(self.rows, count),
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
        taken, lock, stop = [0], threading.Lock(), threading.Event()
        failures: list[BaseException] = []

        def take() -> tuple[int, int] | None:
            with lock:
                start = taken[0]
                if start >= body or stop.is_set():
                    return None
                size = min(MOST_CHUNK, max(chunk, -(-(body - start) // (2 * workers))))
                taken[0] = end = min(body, start + size - size % lanes)
                return start, end

        def work() -> None:
            try:
                while (span := take()) is not None:
                    self._span(block, q, *span)
            except BaseException as exc:  # noqa: BLE001 - handed to the caller below
                failures.append(exc)
                stop.set()

        threads: list[threading.Thread] = []
        try:
            for _ in range(workers - 1):
                threads.append(threading.Thread(target=work, daemon=True))
                threads[-1].start()
            work()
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


@functools.lru_cache(maxsize=1)
def vector_lanes() -> int:
    """Return the lanes of glibc's vector math library on this machine (1: none).

    4 on x86-64 with AVX2, 2 on other x86-64 (SSE2), where libmvec loads (it is then
    loaded for every kernel to use); 1 elsewhere. A property of the machine, read once.
    """
    if platform.machine().lower() not in ("x86_64", "amd64"):
        return 1
    try:
        ctypes.CDLL("libmvec.so.1", mode=ctypes.RTLD_GLOBAL)
    except OSError:
        return 1
    try:
        with open("/proc/cpuinfo", encoding="ascii", errors="replace") as handle:
            flags = next((line for line in handle if line.startswith("flags")), "").split()
    except OSError:
        flags = []
    return 4 if "avx2" in flags else 2


def compiler() -> str | None:
    """Return the path of the first C compiler of :data:`COMPILERS` on PATH, or None."""
    return _compiler_on(os.environ.get("PATH", os.defpath))


@functools.lru_cache(maxsize=8)
def _compiler_on(search: str) -> str | None:
    for name in COMPILERS:
        path = shutil.which(name, path=search)
        if path is not None:
            return path
    return None


@functools.lru_cache(maxsize=8)
def is_gcc(cc: str) -> bool:
    """Return whether ``cc`` is gcc: its predefined macros have __GNUC__, not __clang__."""
    with tempfile.TemporaryDirectory(prefix="armdyn-cc-") as folder:
        macros = os.path.join(folder, "macros.h")
        code, _ = run_compiler([cc, "-dM", "-E", "-x", "c", os.devnull, "-o", macros], folder)
        if code != 0 or not os.path.isfile(macros):
            return False
        with open(macros, encoding="ascii", errors="replace") as handle:
            names = {w[1] for w in map(str.split, handle) if len(w) >= 2 and w[0] == "#define"}
    return "__GNUC__" in names and "__clang__" not in names


def compile_flags(cc: str, lanes: int) -> tuple[str, ...]:
    """Return the flags the kernel of ``lanes`` is compiled with by ``cc``."""
    return (*FLAGS, *(GCC_FLAGS if is_gcc(cc) else ()), *(("-mavx2",) if lanes == 4 else ()))


def _limits() -> None:  # pragma: no cover - runs in the compiler's child process
    import resource

    resource.setrlimit(resource.RLIMIT_AS, (COMPILE_BYTES, COMPILE_BYTES))
    resource.setrlimit(resource.RLIMIT_CPU, (COMPILE_SECONDS, COMPILE_SECONDS))


def run_compiler(argv: list[str], folder: str) -> tuple[int, bytes]:
    """Run the compiler in a session of its own, killed whole if it runs over or is stopped.

    Returns (exit status, stderr).

    Raises:
        NativeError: It could not start, or ran over :data:`COMPILE_SECONDS`.
    """
    env = {**os.environ, "TMPDIR": folder}
    try:
        proc = subprocess.Popen(
            argv,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            env=env,
            start_new_session=True,
            preexec_fn=_limits if os.name == "posix" else None,  # noqa: PLW1509
        )
    except OSError as exc:
        raise NativeError(f"the C compiler {argv[0]} did not run: {exc}", value=argv[0]) from None
    try:
        _, stderr = proc.communicate(timeout=COMPILE_SECONDS)
    except BaseException as exc:
        with contextlib.suppress(ProcessLookupError, PermissionError):
            os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
        if isinstance(exc, subprocess.TimeoutExpired):
            raise NativeError(
                f"the C compiler {argv[0]} timed out after {COMPILE_SECONDS} seconds",
                value=argv[0],
            ) from None
        raise
    return proc.returncode, stderr


def compile_library(sources: list[str], cc: str, flags: tuple[str, ...], library: str) -> None:
    """Compile the C ``sources`` into the shared library ``library`` with ``cc`` and ``flags``.

    Several sources are compiled at once, one compiler each, then linked.

    Raises:
        NativeError: A compiler failed or wrote no library.
    """
    folder = os.path.dirname(library)
    files = [f"{library}.{k}.c" for k in range(len(sources))]
    objects = [f"{library}.{k}.o" for k in range(len(sources))]
    results: list = [None] * len(sources)

    def one(k: int) -> None:
        try:
            argv = [cc, *flags, "-c", "-o", objects[k], files[k]]
            results[k] = run_compiler(argv, folder)
        except BaseException as exc:  # noqa: BLE001 - raised by the caller
            results[k] = exc

    try:
        for path, source in zip(files, sources):
            with open(path, "x", encoding="ascii") as handle:
                handle.write(source)
        if len(sources) == 1:
            steps = [run_compiler([cc, *flags, "-o", library, files[0]], folder)]
        else:
            threads = [threading.Thread(target=one, args=(k,)) for k in range(1, len(sources))]
            for thread in threads:
                thread.start()
            one(0)
            for thread in threads:
                thread.join()
            for result in results:
                if isinstance(result, BaseException):
                    raise result
            steps = [*results, run_compiler([cc, *flags, "-o", library, *objects], folder)]
    finally:
        for path in files + objects:
            with contextlib.suppress(FileNotFoundError):
                os.unlink(path)
    for code, stderr in steps:
        if code != 0:
            tail = stderr.decode("utf-8", "replace").strip().splitlines()[-1:] or ["-"]
            raise NativeError(
                f"the C compiler {cc} failed (exit {code}): {tail[0][:200]}", value=cc
            )
    if not os.path.isfile(library):
        raise NativeError(f"the C compiler {cc} wrote no library", value=cc)


def load_library(path: str) -> tuple[object, object]:
    """Return (function, library) of the kernel in the shared library ``path``.

    Raises:
        NativeError: It does not load or holds no kernel.
    """
    try:
        library = ctypes.CDLL(path)
        function = getattr(library, SYMBOL)
    except (OSError, AttributeError) as exc:
        raise NativeError(f"the compiled kernel does not load: {exc}", value=path) from None
    function.restype = None
    function.argtypes = (ctypes.c_void_p,) * 2 + (ctypes.c_long,) * 3
    return function, library


def unwritten_rows(graph: Graph) -> tuple[int, ...]:
    """Return the block rows of the graph's exactly-zero outputs."""
    n = len(graph.inputs)
    return tuple(n + k for k, o in enumerate(graph.outputs) if o == ZERO)


def numpy_kernel(graph: Graph) -> Kernel:
    """Return the kernel that evaluates ``graph`` with numpy."""
    return Kernel(graph, len(graph.inputs), 1, unwritten_rows(graph))


def warn_numpy(reason: str) -> None:
    """Warn that the closed form runs on numpy because of ``reason``."""
    warnings.warn(f"{reason}; the closed form runs on numpy", RuntimeWarning, stacklevel=4)


def kernel_for_graph(graph: Graph, library: str, cc: str, lanes: int) -> tuple[Kernel, str]:
    """Compile ``graph``'s kernel of ``lanes`` into ``library`` with ``cc``.

    Returns (the kernel, loaded; its C source).

    Raises:
        NativeError: The compiler failed.
    """
    from armdyn.codegen.c import kernel_sources

    sources = kernel_sources(graph, lanes)
    compile_library(sources, cc, compile_flags(cc, lanes), library)
    source = "\n".join(sources)
    function, loaded = load_library(library)
    return Kernel(graph, len(graph.inputs), lanes, unwritten_rows(graph), function, loaded), source
