"""The C compiler: found on PATH, run with a time and a memory limit, killed whole.

:func:`compile_library` compiles C sources into a shared library (several sources at
once, one compiler each, then linked); the compiler runs in a session of its own, under
:data:`COMPILE_SECONDS` of CPU time and :data:`COMPILE_BYTES` of address space (or the
caller's own lower limits), and is killed with its children if it runs over or the caller
is interrupted. No libc headers or start files are needed: libm's functions are declared
in the source and resolved when the library is loaded into Python.
"""

from __future__ import annotations

import contextlib
import ctypes
import functools
import os
import platform
import resource
import shutil
import signal
import subprocess
import tempfile
import threading

from armdyn.errors import NativeError

COMPILERS = ("cc", "gcc", "clang")  # looked up on PATH, in this order
# -Og compiles a long straight-line body fastest into code as fast; no fused multiply-adds
FLAGS = ("-Og", "-fPIC", "-shared", "-nostdlib", "-ffp-contract=off", "-fno-math-errno", "-w")
GCC_FLAGS = ("-fira-region=one",)  # one register-allocation region: a third less compile time
COMPILE_SECONDS = 300  # [s], the compiler's CPU-time limit
COMPILE_BYTES = 4 * 2**30  # [B], the compiler's address-space limit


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

    for kind, most in ((resource.RLIMIT_AS, COMPILE_BYTES), (resource.RLIMIT_CPU, COMPILE_SECONDS)):
        _, hard = resource.getrlimit(kind)
        limit = most if hard == resource.RLIM_INFINITY else min(most, hard)
        resource.setrlimit(kind, (limit, hard))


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
    except (OSError, subprocess.SubprocessError) as exc:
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
