"""The closed form's runtime (codegen.runtime): compiled kernels against Pinocchio and the
numpy kernel, batches of any count, threads bit for bit, the compiler and what is refused."""

from __future__ import annotations

import os
import re
import stat
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

import armdyn
from armdyn.codegen import c, compiler, runtime
from armdyn.codegen import engine as closed
from armdyn.codegen.closed import closed_form_graph
from armdyn.codegen.engine import term_views
from armdyn.errors import NativeError
from armdyn.robot.digest import model_digest
from armdyn.robot.params import random_arm


@pytest.fixture(scope="module", autouse=True)
def need_a_compiler():
    """The kernels need a C compiler; CI (ARMDYN_CI=1) installs one, so there it must exist."""
    if compiler.compiler() is None:
        if os.environ.get("ARMDYN_CI"):
            pytest.fail("no C compiler on PATH (CI installs gcc)")
        pytest.skip("no C compiler on PATH")


@pytest.fixture(scope="module")
def kernels(tmp_path_factory):
    """Return robot → (compiled kernel, numpy kernel) of its graph, made once a module."""
    folder, made = tmp_path_factory.mktemp("kernels"), {}

    def get(robot):
        key = model_digest(robot)
        if key not in made:
            graph = closed_form_graph(robot)
            library, cc = str(folder / f"{key}.so"), compiler.compiler()
            kernel, _ = runtime.kernel_for_graph(graph, library, cc, compiler.vector_lanes())
            made[key] = (kernel, runtime.numpy_kernel(graph))
        return made[key]

    return get


def filled(kernel, Q, workers=1):
    """Return the block ``kernel`` fills from Q, from a block of NaN (rows left unwritten)."""
    block = np.full((kernel.rows, len(Q)), np.nan)
    kernel.run(block, np.ascontiguousarray(Q, dtype=float), workers)
    return block


def test_the_compiled_kernel_equals_pinocchio(sample_robot, kernels, random_q, assert_pinocchio):
    kernel, n = kernels(sample_robot)[0], sample_robot.n
    assert kernel.native, f"{sample_robot.name}: compiled"
    Q = random_q(sample_robot, 2 * kernel.lanes + 3, n + 20)
    for count in sorted({0, 1, kernel.lanes - 1, kernel.lanes + 1, len(Q)}):
        case = f"{sample_robot.name}, {count} rows, {kernel.lanes} lanes"
        block = filled(kernel, Q[:count])
        assert np.array_equal(block[:n], Q[:count].T), f"{case}: q as given"
        assert np.isfinite(block).all(), f"{case}: every row written, exact zeros too"
        assert_pinocchio(sample_robot, Q[:count], term_views(block[n:], n), case)


def test_the_numpy_kernel_equals_the_compiled_one(sample_robot, kernels, random_q):
    (fast, plain), n = kernels(sample_robot), sample_robot.n
    Q = random_q(sample_robot, 40, 2)
    a, b = filled(fast, Q), filled(plain, Q)
    assert np.array_equal(np.isnan(a), np.isnan(b)), f"{sample_robot.name}: the same rows written"
    a[np.isnan(a)] = b[np.isnan(b)] = 0.0
    for term, x, y in zip("MBCG", term_views(a[n:], n), term_views(b[n:], n)):
        # the same operations; libmvec's cos/sin and numpy's may differ in the last bits
        err = float(np.abs(x - y).max(initial=0.0)) / max(float(np.abs(y).max(initial=0.0)), 1e-300)
        assert err <= 1e-14, f"{sample_robot.name}: {term} differs by {err:.1e} relative"


def test_threads_fill_a_batch_bit_for_bit(kernels, random_q):
    robot = armdyn.load(None)
    Q = random_q(robot, 100_000, 5)
    one, two = (filled(kernels(robot)[0], Q, workers) for workers in (1, 2))
    assert np.array_equal(one, two, equal_nan=True), "3-link, 100,000 rows: workers=2 is workers=1"


SHAPES = [((32, 8), (8, 3)), ((34, 8), (8, 3)), ((33, 7), (8, 3)), ((33, 8), (8, 4))]
SHAPES += [((264,), (8, 3)), ((33, 8), (24,)), ((33, 0), (0, 2))]


@pytest.mark.parametrize(("block", "q"), SHAPES, ids=str)
def test_a_block_or_q_of_another_shape_is_refused(kernels, block, q):
    for kernel in kernels(armdyn.load(None)):  # blocks of 3 + 18 + 9 + 3 rows
        with pytest.raises(
            NativeError, match=re.escape(f"(33, count) from (count, 3), not {block} from {q}")
        ):
            kernel.run(np.zeros(block), np.zeros(q))


LAYOUTS = {
    "a read-only block": lambda b, q: (np.frombuffer(b.tobytes()).reshape(b.shape), q),
    "a strided block": lambda b, q: (np.zeros((33, 16))[:, ::2], q),
    "q in Fortran order": lambda b, q: (b, np.asfortranarray(q)),
    "q of int64": lambda b, q: (b, q.astype(np.int64)),
}


@pytest.mark.parametrize("case", list(LAYOUTS))
def test_arrays_the_kernel_cannot_fill_in_place_are_refused(kernels, case):
    """Only writable, C-ordered float64 arrays reach the compiled code (it writes and reads
    them as such: anything else would be memory of another layout, or another size)."""
    block, q = LAYOUTS[case](np.zeros((33, 8)), np.zeros((8, 3)))
    with pytest.raises(NativeError):
        kernels(armdyn.load(None))[0].run(block, q)


def fake_compiler(folder, script: str, name: str = "cc") -> str:
    """Write an executable shell script ``folder/name``; return its path."""
    path = folder / name
    path.write_text("#!/bin/sh\n" + script + "\n")
    path.chmod(path.stat().st_mode | stat.S_IXUSR)
    return str(path)


GCC_MACROS = "#define __GNUC__ 12\\n#define __x86_64__ 1"
CLANG_MACROS = "#define __GNUC__ 4\\n#define __clang__ 1"


@pytest.mark.parametrize(
    ("name", "macros", "own"),
    [("cc", GCC_MACROS, True), ("gcc", CLANG_MACROS, False), ("ccache", "", False)],
    ids=["a gcc named cc", "a clang named gcc", "no macros"],
)
def test_gcc_alone_gets_its_own_flags(tmp_path, name, macros, own):
    """FLAGS always, GCC_FLAGS only for a compiler whose macros say gcc, whatever its name."""
    args = tmp_path / "args"
    script = (
        f'if [ "$1" = -dM ]; then printf "{macros}\\n" > "$7"; exit 0; fi\n'
        f'printf "%s\\n" "$@" > {args}\nexit 1'
    )
    cc = fake_compiler(tmp_path, script, name)
    assert compiler.is_gcc(cc) == own, f"{name}: is_gcc"
    with pytest.raises(NativeError, match=r"failed \(exit 1\)"):
        compiler.compile_library(["int x;"], cc, compiler.compile_flags(cc, 4), str(tmp_path / "k"))
    argv = args.read_text().splitlines()
    assert argv[: len(compiler.FLAGS)] == list(compiler.FLAGS), f"{name}: FLAGS first, {argv}"
    assert all(f in argv for f in compiler.GCC_FLAGS) == own, f"{name}: gcc's flags, {argv}"
    assert "-mavx2" in argv, f"{name}: 4 lanes take AVX2, {argv}"


def test_this_machines_compiler_is_told_right():
    cc = compiler.compiler()
    macros = subprocess.run(
        [cc, "-dM", "-E", "-x", "c", os.devnull], capture_output=True, text=True, check=True
    ).stdout
    want = "__GNUC__" in macros and "__clang__" not in macros
    assert compiler.is_gcc(cc) == want, f"{cc}: is_gcc {compiler.is_gcc(cc)}, its macros {want}"


def test_a_failing_compiler_leaves_the_numpy_closed_form(
    tmp_path, monkeypatch, private_cache, random_q, assert_pinocchio
):
    fake_compiler(tmp_path, "echo 'kernel.c: broken toolchain' >&2; exit 3")
    monkeypatch.setenv("PATH", str(tmp_path))
    robot = armdyn.load(random_arm(2, seed=8))
    with pytest.warns(RuntimeWarning, match=r"failed \(exit 3\): kernel.c: broken toolchain"):
        engine = closed.build(robot)
    assert not engine.native, "a failed compile: the numpy closed form"
    Q = random_q(robot, 20, 2)
    form = engine.batch(Q)
    assert_pinocchio(robot, Q, (form.M, form.B, form.C, form.G), "numpy closed form")
    assert not list(private_cache.rglob("*.so")), "a failed compile caches nothing"


def test_no_compiler_on_path_makes_the_numpy_kernel(tmp_path, monkeypatch):
    monkeypatch.setenv("PATH", str(tmp_path))
    assert compiler.compiler() is None, "an empty PATH has no compiler"
    kernel, _ = closed.make_kernel(armdyn.load(random_arm(2, seed=9)), lambda step: None)
    assert not kernel.native and kernel.graph is not None, "no compiler: the numpy kernel"


def test_a_compiler_over_its_time_is_stopped_with_its_children(tmp_path, monkeypatch):
    child = tmp_path / "child.pid"
    cc = fake_compiler(tmp_path, f"sleep 60 & echo $! > {child}; wait")
    monkeypatch.setattr(compiler, "COMPILE_SECONDS", 1)
    start = time.monotonic()
    with pytest.raises(NativeError, match="timed out after 1 seconds"):
        compiler.compile_library(["int x;"], cc, (), str(tmp_path / "k.so"))
    assert time.monotonic() - start < 10, "stopped at its time limit"
    pid = int(child.read_text())
    time.sleep(0.2)
    try:
        state = open(f"/proc/{pid}/stat").read().split()[2]
    except FileNotFoundError:
        state = "gone"
    assert state in ("Z", "gone"), f"the compiler's child {pid} is {state}, not killed"


def test_a_process_under_a_memory_cap_still_compiles(tmp_path):
    """The compiler's own limit (COMPILE_BYTES) stays within the caller's RLIMIT_AS (the
    command line's tests cap armdyn at 1 GB): no limit above the hard one is asked for."""
    library = str(tmp_path / "k.so")
    script = (
        "import resource\n"
        "resource.setrlimit(resource.RLIMIT_AS, (2**31, 2**31))\n"
        "from armdyn.codegen import compiler\n"
        "cc = compiler.compiler()\n"
        f"compiler.compile_library(['int x;'], cc, compiler.compile_flags(cc, 1), {library!r})\n"
        "print('compiled')\n"
    )
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True)
    assert done.stdout.split() == ["compiled"], f"under a 2 GiB cap: {done.stderr[-300:]}"


def test_a_library_without_the_kernel_is_refused(tmp_path):
    library = str(tmp_path / "other.so")
    cc = compiler.compiler()
    compiler.compile_library(["void other(void) {}"], cc, compiler.compile_flags(cc, 1), library)
    with pytest.raises(NativeError, match="the compiled kernel does not load"):
        runtime.load_library(library, "", 3, 1)


def test_a_kernel_of_another_key_or_shape_is_refused(tmp_path):
    """A library's own armdyn_key and armdyn_shape are read before its kernel is called."""
    graph, cc = closed_form_graph(armdyn.load(None)), compiler.compiler()
    lanes = compiler.vector_lanes()
    library = str(tmp_path / "k.so")
    runtime.kernel_for_graph(graph, library, cc, lanes, "ab" * 32)
    runtime.load_library(library, "ab" * 32, 3, lanes)  # its own: loads
    for key, n, case in (("cd" * 32, 3, "another key"), ("ab" * 32, 4, "another n")):
        with pytest.raises(NativeError, match="the kernel of another robot or layout"):
            runtime.load_library(library, key, n, lanes)


def test_a_kernel_in_two_parts_is_the_one_part_kernel(tmp_path, monkeypatch, kernels, random_q):
    """A graph of SPLIT_OPS operations or more is compiled as two units at once, linked:
    the same numbers, bit for bit; only the library is left on disk."""
    robot = armdyn.load(None)
    monkeypatch.setattr(c, "SPLIT_OPS", 10)
    graph = closed_form_graph(robot)
    assert len(c.kernel_sources(graph, 4)) == 2, "3-link arm, SPLIT_OPS = 10: two sources"
    library, cc = str(tmp_path / "two.so"), compiler.compiler()
    two, _ = runtime.kernel_for_graph(graph, library, cc, compiler.vector_lanes())
    assert os.listdir(tmp_path) == ["two.so"], f"left on disk: {os.listdir(tmp_path)}"
    Q = random_q(robot, 41, 3)
    one = kernels(robot)[0]
    assert np.array_equal(filled(two, Q), filled(one, Q), equal_nan=True), "two parts: same bits"


def test_vector_lanes_are_the_machines():
    lanes = compiler.vector_lanes()
    assert lanes in (1, 2, 4), f"lanes of libmvec's cos/sin: {lanes}"
    if os.uname().machine in ("x86_64", "amd64") and os.path.exists(
        "/lib/x86_64-linux-gnu/libmvec.so.1"
    ):
        with open("/proc/cpuinfo", encoding="ascii", errors="replace") as handle:
            avx2 = "avx2" in next(line for line in handle if line.startswith("flags")).split()
        assert lanes == (4 if avx2 else 2), (
            f"x86-64 with libmvec: 4 lanes with AVX2, else 2 ({lanes})"
        )


class Flaky:
    """A stand-in kernel function recording its calls, failing at its ``bad``-th."""

    def __init__(self, bad: int, error: BaseException) -> None:
        self.bad, self.error, self.calls, self.lock = bad, error, [], threading.Lock()

    def __call__(self, block, q, ld, start, stop):
        with self.lock:
            self.calls.append((block, start, stop))
            failing = len(self.calls) == self.bad
        if failing:
            raise self.error
        time.sleep(0.001)


@pytest.mark.parametrize("lanes", [1, 4])
def test_threads_take_every_chunk_once_long_chunks_first(lanes):
    flaky, block, count = Flaky(0, RuntimeError("never")), np.zeros((33, 50_003)), 50_003
    runtime.Kernel(None, 3, lanes, flaky).run(block, np.zeros((count, 3)), 3, chunk=1000)
    body, case = count - count % lanes, f"{lanes} lanes"
    spans = sorted((a, b) for where, a, b in flaky.calls if where == block.ctypes.data)
    tails = [(a, b) for where, a, b in flaky.calls if where != block.ctypes.data]
    assert tails == ([(0, lanes)] if body < count else []), f"{case}: the tail padded: {tails}"
    assert spans[0][0] == 0 and spans[-1][1] == body, f"{case}: columns 0 to {body}: {spans}"
    assert all(a[1] == b[0] for a, b in zip(spans, spans[1:])), f"{case}: no gap, no overlap"
    sizes = [b - a for a, b in spans]
    assert all(size % lanes == 0 for size in sizes), f"{case}: whole vectors: {sizes}"
    assert sizes == sorted(sizes, reverse=True), f"{case}: long chunks first: {sizes}"
    assert max(sizes) <= runtime.MOST_CHUNK and len(sizes) > 3, f"{case}: chunks {sizes}"


@pytest.mark.parametrize("error", [RuntimeError("chunk failed"), KeyboardInterrupt()])
def test_a_failing_chunk_fails_the_batch_after_every_thread_stops(error):
    flaky = Flaky(4, error)
    kernel = runtime.Kernel(None, 3, 1, flaky)
    with pytest.raises(type(error)):
        kernel.run(np.zeros((33, 10_000)), np.zeros((10_000, 3)), workers=3, chunk=100)
    taken = len(flaky.calls)
    time.sleep(0.05)
    assert len(flaky.calls) == taken, f"{error!r}: no thread takes a chunk after the failure"
    assert taken <= 4 + 2, f"{error!r}: the threads stopped after the failure ({taken} chunks)"


@pytest.mark.slow
def test_ctrl_c_while_waiting_for_the_threads_waits_for_them(tmp_path):
    """SIGINTs every 3 ms reach the caller, also while it joins: the threads leave first.

    A batch of 105 MB (memory the OS unmaps when the block is freed) in a loop that
    survives Ctrl-C, until 250 batches were interrupted; a thread still in the kernel
    after its caller gave up would write into unmapped memory.
    """
    script = tmp_path / "interrupt.py"
    script.write_text(
        "import signal, threading, time\n"
        "import numpy as np\n"
        "import armdyn\n"
        "engine = armdyn.build_closed_form(armdyn.load(None))\n"
        "Q = np.random.default_rng(1).uniform(-3, 3, (400_000, 3))\n"
        "armed = False  # Ctrl-C raises only inside the batch call, not in this script's lines\n"
        "def interrupt(signum, frame):\n"
        "    if armed:\n"
        "        raise KeyboardInterrupt\n"
        "signal.signal(signal.SIGINT, interrupt)\n"
        "main, stop = threading.main_thread().ident, threading.Event()\n"
        "def pester():\n"
        "    while not stop.is_set():\n"
        "        time.sleep(0.003)\n"
        "        signal.pthread_kill(main, signal.SIGINT)\n"
        "pesterer = threading.Thread(target=pester, daemon=True)\n"
        "pesterer.start()\n"
        "caught, deadline = 0, time.monotonic() + 60\n"
        "while caught < 250 and time.monotonic() < deadline:\n"
        "    try:\n"
        "        armed = True\n"
        "        engine.batch(Q, workers=2)\n"
        "    except KeyboardInterrupt:\n"
        "        caught += 1\n"
        "    finally:\n"
        "        armed = False\n"
        "stop.set()\n"
        "pesterer.join()\n"
        "print('survived', caught)\n"
    )
    done = subprocess.run(
        [sys.executable, str(script)], capture_output=True, text=True, timeout=300
    )
    assert done.returncode == 0 and "survived" in done.stdout, (
        f"interrupted batches never crash the process: exit {done.returncode}, {done.stderr[-300:]}"
    )
    assert int(done.stdout.split()[-1]) == 250, "250 batches were interrupted within 60 s"
