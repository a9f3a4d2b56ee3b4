"""Native kernels: the C translation of the generated batch (ctranslate), its build and results."""

from __future__ import annotations

import gc
import os
import re
import stat
import subprocess
import sys
import tempfile
import threading
import time
import weakref

import numpy as np
import pytest
from conftest import configurations

import armdyn
from armdyn.engine import closed, native
from armdyn.engine.closed import ClosedFormEngine, zero_rows
from armdyn.engine.ctranslate import translate
from armdyn.engine.reference import pinocchio_terms
from armdyn.engine.structure import zero_masks
from armdyn.errors import NativeError
from armdyn.params import random_arm


@pytest.fixture(scope="module", autouse=True)
def need_a_compiler():
    """The kernels need a C compiler; CI (ARMDYN_CI=1) installs one, so there it must exist."""
    if native.compiler() is None:
        if os.environ.get("ARMDYN_CI"):
            pytest.fail("no C compiler on PATH (CI installs gcc)")
        pytest.skip("no C compiler on PATH")


def both_engines(robot):
    """Return the compiled (native) engine of ``robot`` and a numpy one of the same module."""
    compiled = armdyn.compile(robot)
    assert compiled.native, f"{robot.name}: compiled to a native kernel"
    return compiled, ClosedFormEngine(robot, compiled.module)


ARMS = {
    "3-link": lambda: armdyn.load(None),
    **{f"random{n}": (lambda n=n: armdyn.load(random_arm(n, seed=40 + n))) for n in (1, 2, 4)},
    "ur5": lambda: armdyn.load("erd:ur5"),
    "puma560": lambda: armdyn.load("urdf/puma560.toml"),
}
SLOW_ARMS = ("ur5", "puma560")


@pytest.fixture(scope="module")
def compiled_arms():
    """Return a getter of (robot, compiled engine, numpy engine) by ARMS name, each arm
    compiled once a module (its tests differ in the lanes of a kernel built on top)."""
    built: dict = {}

    def get(name: str) -> tuple:
        if name not in built:
            robot = ARMS[name]()
            built[name] = (robot, *both_engines(robot))
        return built[name]

    return get


LANES = sorted({1, 2, native.vector_lanes()} if native.vector_lanes() > 1 else {1})


@pytest.mark.parametrize("lanes", LANES, ids=lambda k: f"{k}-lanes")
@pytest.mark.parametrize(
    "arm", [pytest.param(k, marks=[pytest.mark.slow] if k in SLOW_ARMS else []) for k in ARMS]
)
def test_the_kernel_gives_the_numpy_programs_numbers(compiled_arms, arm, lanes):
    robot, compiled, plain = compiled_arms(arm)
    source = translate(compiled.module.tree, robot.n, zero_rows(robot.n), lanes)
    fast = ClosedFormEngine(robot, compiled.module, native.build(source, robot.n, lanes=lanes))
    Q = np.vstack([np.zeros(robot.n), configurations(robot, 300, robot.n + 1)])
    got, want = fast.batch(Q, 1), plain.batch(Q, 1)
    assert np.array_equal(got.q, want.q), f"{robot.name}: q as given"
    for term in "MBCG":
        a, b = getattr(got, term), getattr(want, term)
        assert np.array_equal(a == 0.0, b == 0.0), f"{robot.name}: {term}'s zeros are numpy's"
        # the same operations; numpy's cos/sin may differ from libm's in the last bit
        scale = max(float(np.abs(b).max(initial=0.0)), 1e-300)
        err = float(np.abs(a - b).max(initial=0.0)) / scale
        assert err <= 1e-14, f"{robot.name}, {lanes} lanes: batch {term} ({err:.2g})"
    for s in (0, 1, 299):
        one = fast.single(Q[s])
        for term in "MBCG":
            assert np.array_equal(getattr(one, term), getattr(got, term)[s]), (
                f"{robot.name}: single {s} {term} equals the batch row"
            )
    for term, ref in zip("MBCG", pinocchio_terms(robot, Q)):
        scale = max(float(np.abs(ref).max(initial=0.0)), 1e-300)
        err = float(np.abs(getattr(got, term) - ref).max(initial=0.0)) / scale
        assert err <= 1e-12, f"{robot.name}: {term} equals Pinocchio's (relative {err:.2g})"


@pytest.mark.parametrize("name", [None, "erd:ur5"])
def test_every_block_row_is_written_once_by_q_the_kernel_or_zero(name):
    robot = armdyn.load(name)
    engine = armdyn.compile(robot)
    n, rows = robot.n, robot.n + engine.cuts[-1]
    source = translate(engine.module.tree, n, zero_rows(n))
    stores = {int(k) for k in re.findall(r"b\[(\d+) \* ld \+ r\] =", source)}
    zeroed = set(engine._unwritten().tolist())
    assert not stores & zeroed, f"{robot.name}: no row both computed and zeroed"
    assert stores | zeroed | set(range(n)) == set(range(rows)), f"{robot.name}: every row"
    assert zero_rows(n) <= zeroed, f"{robot.name}: the structural zeros are zeroed"
    Q = configurations(robot, 20_000, 3)
    assert 8 * rows * len(Q) < closed.FRESH_BYTES, "a block the engine zeroes row by row"
    for attempt in range(3):  # freed NaN memory of the block's size, as np.empty may reuse
        junk = np.full((rows, len(Q)), np.nan)
        del junk
        form = engine.batch(Q)
        for term in "MBCG":
            assert np.isfinite(getattr(form, term)).all(), f"{robot.name}: {term} all written"
        zero_b, zero_c = zero_masks(n)
        assert np.all(form.B[:, zero_b] == 0.0), f"{robot.name}, {attempt}: B's zeros"
        assert np.all(form.C[:, zero_c] == 0.0), f"{robot.name}, {attempt}: C's zeros"


def _fake_compiler(folder, script: str, name: str = "cc") -> str:
    path = folder / name
    path.write_text("#!/bin/sh\n" + script + "\n")
    path.chmod(path.stat().st_mode | stat.S_IXUSR)
    return str(path)


GCC_MACROS = "#define __GNUC__ 12\n#define __x86_64__ 1"
CLANG_MACROS = "#define __GNUC__ 4\n#define __clang__ 1"


@pytest.mark.parametrize(
    ("name", "macros", "own"),
    [("cc", GCC_MACROS, True), ("gcc", CLANG_MACROS, False), ("ccache", "", False)],
    ids=["a gcc named cc", "a clang named gcc", "no macros"],
)
def test_gcc_alone_gets_its_own_flags(tmp_path, name, macros, own):
    """The compiler's command line: FLAGS always, GCC_FLAGS only for a compiler that says
    it is gcc (__GNUC__ without __clang__), whatever its file is called."""
    args = tmp_path / "args"
    script = (
        f'if [ "$1" = -dM ]; then printf "{macros}\\n" > "$7"; exit 0; fi\n'
        f'printf "%s\\n" "$@" > {args}\nexit 1'
    )
    cc = _fake_compiler(tmp_path, script, name)
    assert native.is_gcc(cc) == own, f"{name}: is_gcc"
    with pytest.raises(NativeError, match="failed"):
        native.build("void armdyn_batch(void) {}", 1, cc)
    argv = args.read_text().splitlines()
    assert argv[: len(native.FLAGS)] == list(native.FLAGS), f"{name}: FLAGS first, {argv}"
    assert all(f in argv for f in native.GCC_FLAGS) == own, f"{name}: gcc's flags {argv}"


def test_this_machines_compiler_is_told_right():
    """The compiler found on PATH: gcc (Debian's cc, README's test command installs gcc) is
    gcc; the answer is what its own macros say."""
    cc = native.compiler()
    macros = subprocess.run(
        [cc, "-dM", "-E", "-x", "c", os.devnull], capture_output=True, text=True, check=True
    ).stdout
    want = "__GNUC__" in macros and "__clang__" not in macros
    assert native.is_gcc(cc) == want, f"{cc}: is_gcc {native.is_gcc(cc)}, macros say {want}"


def test_a_failing_compiler_leaves_the_numpy_closed_form(tmp_path, monkeypatch):
    _fake_compiler(tmp_path, "echo 'kernel.c: broken toolchain' >&2; exit 3")
    monkeypatch.setenv("PATH", str(tmp_path))
    robot = armdyn.load(random_arm(2, seed=8))
    with pytest.warns(RuntimeWarning, match=r"failed \(exit 3\): kernel.c: broken toolchain"):
        engine = armdyn.compile(robot)
    assert not engine.native, "a failed compile: the numpy closed form"
    Q = configurations(robot, 20, 2)
    for term, ref in zip("MBCG", pinocchio_terms(robot, Q)):
        err = float(np.abs(getattr(engine.batch(Q), term) - ref).max())
        assert err <= 1e-12 * max(float(np.abs(ref).max()), 1.0), f"numpy closed form {term}"


def test_no_compiler_on_path_leaves_the_numpy_closed_form(tmp_path, monkeypatch):
    monkeypatch.setenv("PATH", str(tmp_path))
    assert native.compiler() is None, "an empty PATH has no compiler"
    engine = armdyn.compile(armdyn.load(random_arm(2, seed=9)))
    assert not engine.native, "no compiler: the numpy closed form"
    with pytest.raises(NativeError, match="no C compiler on PATH; allowed: cc, gcc, clang"):
        native.build("void armdyn_batch(void) {}", 1)


def test_a_compiler_over_its_time_is_stopped(tmp_path, monkeypatch):
    cc = _fake_compiler(tmp_path, "exec sleep 30")
    monkeypatch.setattr(native, "COMPILE_SECONDS", 1)
    start = time.monotonic()
    with pytest.raises(NativeError, match="did not run: .*timed out after 1 seconds"):
        native.build("void armdyn_batch(void) {}", 1, cc)
    assert time.monotonic() - start < 10, "stopped at its time limit"


def test_a_library_without_the_kernel_is_refused():
    with pytest.raises(NativeError, match="does not load"):
        native.build("void something_else(void) {}", 1)


def test_nothing_compiled_stays_on_disk(tmp_path, monkeypatch):
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    folders = []
    real = tempfile.TemporaryDirectory

    def seen(*args, **kwargs):
        folder = real(*args, **kwargs)
        folders.append(folder.name)
        return folder

    monkeypatch.setattr(tempfile, "TemporaryDirectory", seen)
    source = translate(armdyn.compile(armdyn.load(None)).module.tree, 3)
    kernel = native.build(source + "/* a source of its own */\n", 3)
    assert kernel.source_bytes > 0 and folders, "compiled in a temporary folder"
    assert all(f.startswith(str(tmp_path)) for f in folders), "under the temporary folder"
    assert list(tmp_path.iterdir()) == [], "the compiler's folder is removed after loading"


def test_the_same_source_gives_the_kernel_built_before(monkeypatch):
    source = translate(armdyn.compile(armdyn.load(None)).module.tree, 3) + "/* memo */\n"
    first = native.build(source, 3)
    assert native.build(source, 3) is first, "the same source: the same kernel"
    assert native.build(source + "\n", 3) is not first, "another source: another kernel"
    monkeypatch.setattr(native, "KEPT", 2)
    for k in range(3):
        native.build(source + "\n" * (k + 2), 3)
    assert len(native._BUILT) <= 2, "at most KEPT kernels are kept"
    assert native.build(source, 3) is not first, "an evicted kernel is built again"


@pytest.mark.parametrize("fresh", [0, 2**62], ids=["zero-filled", "zeroed-by-rows"])
def test_threads_share_a_batch_bit_for_bit(fresh, monkeypatch):
    monkeypatch.setattr(closed, "FRESH_BYTES", fresh)  # either way of making the block
    engine = armdyn.compile(armdyn.load(random_arm(3, seed=11)))
    Q = configurations(engine.robot, 40_000, 5)
    one = engine.batch(Q, workers=1)
    plain = ClosedFormEngine(engine.robot, engine.module).batch(Q[:500])
    for term in "MBCG":
        err = float(np.abs(getattr(one, term)[:500] - getattr(plain, term)).max())
        assert err <= 1e-13, f"{fresh=}: {term} is the numpy program's ({err:.2g})"
    for workers in (2, 3):
        other = engine.batch(Q, workers=workers)
        for term in "MBCG":
            assert np.array_equal(getattr(other, term), getattr(one, term)), (
                f"workers={workers}: {term} equals workers=1 bit for bit"
            )


@pytest.mark.parametrize(
    ("block", "q", "message"),
    [
        (np.zeros((32, 10)), np.zeros((10, 3)), "a kernel block must be a writable"),  # short
        (np.zeros((34, 10)), np.zeros((10, 3)), "a kernel block must be a writable"),
        (np.zeros((33, 20))[:, ::2], np.zeros((10, 3)), "a kernel block must be a writable"),
        (np.zeros((33, 10), np.float32), np.zeros((10, 3)), "a kernel block must be a writable"),
        (np.zeros(330), np.zeros((10, 3)), "a batch block has 2 dimensions"),
        (np.zeros((33, 10)), np.zeros((9, 3)), "configurations must be C-ordered float64 of"),
        (np.zeros((33, 10)), np.zeros((10, 4)), r"of shape \(10, 3\)"),
        (np.zeros((33, 10)), np.zeros((3, 10)).T, "configurations must be C-ordered"),
        (np.zeros((33, 10)), np.zeros((10, 3), np.int64), "configurations must be C-ordered"),
    ],
    ids=["short", "long", "strided", "float32", "flat", "rows", "columns", "Fortran", "int"],
)
def test_arrays_of_another_shape_never_reach_the_kernel(block, q, message):
    kernel = armdyn.compile(armdyn.load(None)).kernel
    assert (kernel.rows, kernel.n) == (33, 3), "3 joints: 3 + 18 + 9 + 3 rows"
    with pytest.raises(NativeError, match=message):
        kernel.run(block, q)
    frozen = np.zeros((33, 4))
    frozen.flags.writeable = False
    with pytest.raises(NativeError, match="writable C-ordered float64 array of 33 rows"):
        kernel.run(frozen, np.zeros((4, 3)))
    for block, q in (
        (np.zeros(32), np.zeros(3)),
        (np.zeros(33), np.zeros(2)),
        (np.zeros((33, 0)), np.zeros((0, 3))),  # empty: C would write past both
        (np.zeros((33, 2)), np.zeros((2, 3))),
    ):
        with pytest.raises(NativeError, match=r"a single configuration needs a block \(33,\)"):
            kernel.single_call(block, q)


def test_a_single_call_holds_its_arrays():
    kernel = armdyn.compile(armdyn.load(None)).kernel
    block, q = np.zeros(33), np.array([0.3, -0.2, 0.5])
    alive = (weakref.ref(block), weakref.ref(q))
    call = kernel.single_call(block, q)
    del block, q
    gc.collect()
    assert all(ref() is not None for ref in alive), "the call keeps its block and q alive"
    call()
    assert alive[0]()[0] == 0.3, "it still writes (q first) into its own block"


class Flaky:
    """A stand-in kernel function that fails at its ``bad``-th call, in whichever thread."""

    def __init__(self, bad: int, error: BaseException) -> None:
        self.bad, self.error, self.calls = bad, error, []
        self.lock = threading.Lock()

    def __call__(self, address, source, ld, start, stop):
        with self.lock:
            self.calls.append((start, stop))
            failing = len(self.calls) == self.bad
        if failing:
            raise self.error
        time.sleep(0.001)


def _guided(count, workers, least):
    spans, start = [], 0
    while start < count:
        spans.append((start, start + native.guided_chunk(count - start, workers, least)))
        start = spans[-1][1]
    return spans


@pytest.mark.parametrize("error", [RuntimeError("chunk failed"), KeyboardInterrupt()])
def test_a_failing_chunk_fails_the_batch_after_every_thread_stops(error):
    flaky = Flaky(4, error)
    kernel = native.NativeKernel(flaky, None, 0, 33, 3)
    with pytest.raises(type(error)):
        kernel.run(np.zeros((33, 10_000)), np.zeros((10_000, 3)), workers=3, chunk=100)
    taken = len(flaky.calls)
    time.sleep(0.05)
    assert len(flaky.calls) == taken, "no thread takes a chunk after the batch failed"
    total = len(_guided(10_000, 3, 100))
    assert taken <= 4 + 2, f"the threads stopped after the failure ({taken} of {total} chunks)"


@pytest.mark.parametrize("workers", [2, 3, 8])
@pytest.mark.parametrize("count", [8193, 32_768, 10**6, 10**7 + 3])
def test_guided_chunks_cover_the_batch_long_first(count, workers):
    least = 8192
    spans = _guided(count, workers, least)
    sizes = [b - a for a, b in spans]
    case = f"{count} columns, {workers} workers"
    assert spans[0][0] == 0 and spans[-1][1] == count, f"{case}: the whole batch"
    assert all(a[1] == b[0] for a, b in zip(spans, spans[1:])), f"{case}: no gap, no overlap"
    assert sizes == sorted(sizes, reverse=True), f"{case}: long chunks first"
    assert max(sizes) <= native.MOST_CHUNK, f"{case}: at most MOST_CHUNK columns"
    assert min(sizes[:-1], default=least) >= least, f"{case}: at least {least} but the last"


def test_threads_take_every_chunk_once():
    flaky = Flaky(0, RuntimeError("never"))
    kernel = native.NativeKernel(flaky, None, 0, 33, 3)
    kernel.run(np.zeros((33, 50_000)), np.zeros((50_000, 3)), workers=3, chunk=1000)
    assert sorted(flaky.calls) == _guided(50_000, 3, 1000), "each guided chunk, once"


def test_vector_lanes_is_the_machines():
    lanes = native.vector_lanes()
    assert lanes in (1, 2, 4), f"lanes of libmvec's cos/sin: {lanes}"
    x86 = os.uname().machine in ("x86_64", "amd64")
    if x86 and os.path.exists("/lib/x86_64-linux-gnu/libmvec.so.1"):
        assert lanes > 1, "x86-64 with glibc's libmvec: vector cos/sin"
        with open("/proc/cpuinfo", encoding="ascii", errors="replace") as handle:
            avx2 = "avx2" in next(line for line in handle if line.startswith("flags")).split()
        assert lanes == (4 if avx2 else 2), "4 lanes with AVX2, else 2"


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
        "engine = armdyn.compile(armdyn.load(None))\n"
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


def test_a_compiler_over_its_time_leaves_no_process_behind(tmp_path, monkeypatch):
    child = tmp_path / "child.pid"
    cc = _fake_compiler(tmp_path, f"sleep 60 & echo $! > {child}; wait")
    monkeypatch.setattr(native, "COMPILE_SECONDS", 1)
    with pytest.raises(NativeError, match="timed out after 1 seconds"):
        native.build("void armdyn_batch(void) {}", 1, cc)
    pid = int(child.read_text())
    time.sleep(0.2)
    gone = not os.path.exists(f"/proc/{pid}") or "Z" in open(f"/proc/{pid}/stat").read().split()[2]
    assert gone, "the compiler's own children are killed with it"
