"""Native kernels: the C translation of a closed form compiled and loaded.

:func:`build` compiles the source of :func:`armdyn.engine.ctranslate.translate` with the
C compiler found on PATH (:func:`compiler`) in a private temporary folder, loads the
shared library with :mod:`ctypes` and removes the folder; nothing compiled is kept on
disk or read back from a cache. The compiler runs with a time limit and a memory limit.
A :class:`NativeKernel` evaluates blocks of its own shape only; a ctypes call releases
the GIL, so threads share a batch (:meth:`NativeKernel.run`).
"""

from __future__ import annotations

import contextlib
import ctypes
import functools
import hashlib
import os
import platform
import shutil
import signal
import subprocess
import tempfile
import threading
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from armdyn.engine.ctranslate import SYMBOL, block_rows
from armdyn.errors import NativeError

COMPILERS = ("cc", "gcc", "clang")  # looked up on PATH, in this order
# no libc headers or start files are needed: libm's functions are declared in the source
# and resolved when the library is loaded into Python (which has libm loaded)
# -Og: gcc compiles a long straight-line loop body 1.5-3x faster than with -O1 (register
# allocation dominates) into code as fast; the same IEEE operations either way
FLAGS = ("-Og", "-fPIC", "-shared", "-nostdlib", "-ffp-contract=off", "-fno-math-errno", "-w")
# gcc only (clang has no such option): one register-allocation region for the whole
# function, about a third less compile time on 6-9 joints; on x86-64 the same
# instructions' results (batches bit for bit the same) and as fast
GCC_FLAGS = ("-fira-region=one",)
COMPILE_SECONDS = 300  # [s], the compiler's time limit
COMPILE_BYTES = 4 * 2**30  # [B], the compiler's address-space limit
KEPT = 32  # kernels kept in memory, by source (:func:`build`)
MOST_CHUNK = 2**18  # columns of a batch chunk at most: 2 MiB (a huge page) of each row


_BUILT: dict[tuple[str, int, str, int], NativeKernel] = {}
_BUILT_LOCK = threading.Lock()


@dataclass(frozen=True, eq=False)
class NativeKernel:
    """A compiled ``armdyn_batch`` (see the module docstring).

    Attributes:
        function: The ctypes function (block address, q address, ld, start, stop).
        library: The loaded shared library (kept alive with the function).
        source_bytes: Size of the C source [B].
        rows: Rows of the blocks it writes (n + 2n² + n·n(n−1)/2 + n); a block of another
            size is refused before the kernel can touch it.
        n: Number of joints (columns of the configurations it reads).
    """

    function: ctypes._CFuncPtr
    library: ctypes.CDLL
    source_bytes: int
    rows: int
    n: int

    def _refuse_other(self, block: np.ndarray, q: np.ndarray) -> None:
        """Raise NativeError unless ``block`` and ``q`` are arrays this kernel can fill."""
        count = block.shape[-1] if block.ndim == 2 else 1
        if not (
            block.ndim in (1, 2)
            and block.shape[0] == self.rows
            and block.flags.c_contiguous
            and block.flags.writeable
            and block.dtype == np.float64
        ):
            raise NativeError(
                f"a kernel block must be a writable C-ordered float64 array of {self.rows} "
                f"rows, not {block.dtype} {block.shape}",
                value=block.shape,
                allowed=self.rows,
            )
        if not (
            q.shape == ((count, self.n) if block.ndim == 2 else (self.n,))
            and q.flags.c_contiguous
            and q.dtype == np.float64
        ):
            raise NativeError(
                f"kernel configurations must be C-ordered float64 of shape ({count}, "
                f"{self.n}), not {q.dtype} {q.shape}",
                value=q.shape,
                allowed=(count, self.n),
            )

    def single_call(self, block: np.ndarray, q: np.ndarray) -> Callable[[], None]:
        """Return a call of the kernel from ``q`` (n,) into ``block`` (rows,), both kept alive.

        Its arguments are made once as ctypes objects (the cheapest call ctypes has; each
        pointer holds its array): write a configuration into ``q``, call, read the block.
        """
        if block.shape != (self.rows,) or q.shape != (self.n,):
            raise NativeError(
                f"a single configuration needs a block ({self.rows},) and q ({self.n},), not "
                f"{block.shape} and {q.shape}",
                value=(block.shape, q.shape),
                allowed=((self.rows,), (self.n,)),
            )
        self._refuse_other(block, q)
        function = self.library[SYMBOL]  # a function object of its own: no argtypes
        function.restype = None
        one, zero = ctypes.c_long(1), ctypes.c_long(0)
        to, of = block.ctypes.data_as(ctypes.c_void_p), q.ctypes.data_as(ctypes.c_void_p)
        return functools.partial(function, to, of, one, zero, one)

    def run(self, block: np.ndarray, q: np.ndarray, workers: int = 1, chunk: int = 8192) -> None:
        """Fill ``block`` (rows, count; C order) from ``q`` (count, n), on ``workers`` threads.

        The threads (the caller is one) take the columns left to right in guided chunks:
        a share of what is left (:func:`guided_chunk`), so that early chunks are long and
        two threads seldom write into one huge page of a row, and the last ones short, so
        that they finish together. Each column is computed by the same code whoever takes
        it, so the numbers do not depend on ``workers``. An exception in a thread or the
        caller (Ctrl-C, even while it waits for the others) stops the threads after the
        chunk in hand, and is raised once every thread has left the kernel: no thread
        ever writes into a block its caller has stopped waiting for.
        """
        if block.ndim != 2:
            raise NativeError("a batch block has 2 dimensions", value=block.shape)
        self._refuse_other(block, q)
        count = block.shape[1]
        if workers <= 1 or count <= chunk:
            self.function(block.ctypes.data, q.ctypes.data, count, 0, count)
            return
        taken, lock = [0], threading.Lock()
        stop = threading.Event()
        failures: list[BaseException] = []

        def take() -> tuple[int, int] | None:
            with lock:
                start = taken[0]
                if start >= count or stop.is_set():
                    return None
                taken[0] = end = start + guided_chunk(count - start, workers, chunk)
                return start, end

        def work() -> None:
            try:
                while (span := take()) is not None:  # the arrays are held by this closure
                    self.function(block.ctypes.data, q.ctypes.data, count, *span)
            except BaseException as exc:  # noqa: BLE001 - handed to the caller below
                failures.append(exc)
                stop.set()

        threads: list[threading.Thread] = []
        try:
            for _ in range(workers - 1):
                threads.append(threading.Thread(target=work, daemon=True))
                threads[-1].start()
            work()
        except BaseException as exc:  # noqa: BLE001 - a thread that could not start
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


def guided_chunk(left: int, workers: int, least: int) -> int:
    """Return the columns of the next chunk: a ``2·workers``-th of the ``left`` ones.

    At least ``least`` and at most :data:`MOST_CHUNK` (so that Ctrl-C waits for one
    chunk only), never more than ``left``.
    """
    return min(left, max(least, min(MOST_CHUNK, -(-left // (2 * workers)))))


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
    for name in COMPILERS:
        path = shutil.which(name)
        if path is not None:
            return path
    return None


@functools.lru_cache(maxsize=8)
def is_gcc(cc: str) -> bool:
    """Return whether the compiler ``cc`` is gcc: it defines __GNUC__ and not __clang__.

    Asked once per compiler path (its predefined macros, ``cc -dM -E``, run as a compile
    is), so a clang installed as ``gcc`` or a gcc behind ccache or a wrapper is told
    right; a compiler that fails to list them counts as not gcc.

    Raises:
        NativeError: The compiler could not start, or ran over :data:`COMPILE_SECONDS`.
    """
    with tempfile.TemporaryDirectory(prefix="armdyn-native-") as folder:
        macros = os.path.join(folder, "macros.h")
        argv = [cc, "-dM", "-E", "-x", "c", os.devnull, "-o", macros]
        returncode, _ = _run_compiler(argv, folder)
        if returncode != 0 or not os.path.isfile(macros):
            return False
        with open(macros, encoding="ascii", errors="replace") as handle:
            lines = [line.split() for line in handle]
    names = {words[1] for words in lines if len(words) >= 2 and words[0] == "#define"}
    return "__GNUC__" in names and "__clang__" not in names


def _limits() -> None:  # pragma: no cover - runs in the compiler's child process
    import resource

    resource.setrlimit(resource.RLIMIT_AS, (COMPILE_BYTES, COMPILE_BYTES))
    # inherited by the compiler's own children (cc1, as, ld): none outlives the limit
    resource.setrlimit(resource.RLIMIT_CPU, (COMPILE_SECONDS, COMPILE_SECONDS))


def build(source: str, n: int, cc: str | None = None, lanes: int = 1) -> NativeKernel:
    """Compile the C ``source`` of :func:`~armdyn.engine.ctranslate.translate`; return its kernel.

    The same source, joints and compiler give the kernel already built in this process
    (the last :data:`KEPT` are kept): compiling is a function of them alone.

    Args:
        source: The translated program.
        n: Number of joints it was translated for.
        cc: The compiler (default: :func:`compiler`).
        lanes: The lanes it was translated for (4: compiled for AVX2).

    Raises:
        NativeError: No compiler, or it failed, ran over :data:`COMPILE_SECONDS`, or
            wrote no library with the kernel.
    """
    cc = cc or compiler()
    if cc is None:
        raise NativeError(
            f"no C compiler on PATH; allowed: {', '.join(COMPILERS)}",
            value=None,
            allowed=COMPILERS,
        )
    key = (hashlib.sha256(source.encode("ascii")).hexdigest(), n, cc, lanes)
    with _BUILT_LOCK:
        kernel = _BUILT.pop(key, None)
        if kernel is None:
            kernel = _compile(source, n, cc, ("-mavx2",) if lanes == 4 else ())
        _BUILT[key] = kernel  # the newest last
        while len(_BUILT) > KEPT:
            _BUILT.pop(next(iter(_BUILT)))
    return kernel


def _compile(source: str, n: int, cc: str, extra: tuple[str, ...]) -> NativeKernel:
    with tempfile.TemporaryDirectory(prefix="armdyn-native-") as folder:
        c_file, library = os.path.join(folder, "kernel.c"), os.path.join(folder, "kernel.so")
        with open(c_file, "x", encoding="ascii") as handle:
            handle.write(source)
        own = GCC_FLAGS if is_gcc(cc) else ()
        argv = [cc, *FLAGS, *own, *extra, "-o", library, c_file]
        returncode, stderr = _run_compiler(argv, folder)
        if returncode != 0 or not os.path.isfile(library):
            tail = stderr.decode("utf-8", "replace").strip().splitlines()[-1:] or ["-"]
            raise NativeError(
                f"the C compiler {cc} failed (exit {returncode}): {tail[0][:200]}", value=cc
            )
        try:
            loaded = ctypes.CDLL(library)
            function = getattr(loaded, SYMBOL)
        except (OSError, AttributeError) as exc:
            raise NativeError(f"the compiled kernel does not load: {exc}", value=cc) from None
    function.restype = None
    function.argtypes = (ctypes.c_void_p,) * 2 + (ctypes.c_long,) * 3
    return NativeKernel(function, loaded, len(source), block_rows(n), n)


def _run_compiler(argv: list[str], folder: str) -> tuple[int, bytes]:
    """Run the compiler in a session of its own, killed whole if it runs over or is stopped.

    Its temporary files go into ``folder`` (TMPDIR). Returns (exit status, stderr).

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
        _kill_session(proc)  # not reaped yet, so its session is still its own
        if isinstance(exc, subprocess.TimeoutExpired):
            raise NativeError(
                f"the C compiler {argv[0]} did not run: timed out after {COMPILE_SECONDS} seconds",
                value=argv[0],
            ) from None
        raise
    return proc.returncode, stderr


def _kill_session(proc: subprocess.Popen) -> None:
    """Kill every process of the compiler's session (cc1 and the others too) and reap it."""
    if os.name == "posix":
        with contextlib.suppress(ProcessLookupError, PermissionError):
            os.killpg(proc.pid, signal.SIGKILL)
    else:  # pragma: no cover - not on Linux
        proc.kill()
    proc.wait()
