"""The chunk scheduler (armdyn.engine.parallel) and parallel closed-form batches."""

from __future__ import annotations

import copy
import gc
import os
import pickle
import signal
import subprocess
import sys
import textwrap
import threading
import time
import weakref

import numpy as np
import psutil
import pytest
from conftest import REPO

import armdyn
from armdyn.engine import parallel
from armdyn.errors import ArmdynError, WorkerError
from armdyn.params import random_arm

FORKS = pytest.mark.skipif(not parallel.FORKS, reason="no os.fork: batches run serially")
OTHERS: set[int] = set()  # child processes that existed before the test (other tests')


@pytest.fixture(autouse=True)
def _others() -> None:
    OTHERS.clear()
    OTHERS.update(p.pid for p in psutil.Process().children(recursive=True))


def no_children(case: str) -> None:
    left = [p for p in psutil.Process().children(recursive=True) if p.pid not in OTHERS]
    assert not left, f"{case}: child processes left behind: {left}"


def stamp(part: slice, k: int, dest: np.ndarray) -> None:
    """Write the row numbers + 1, the worker and its process id into the chunk's columns."""
    dest[0] = np.arange(part.start, part.stop) + 1
    dest[1] = k
    dest[2] = os.getpid()


@pytest.mark.parametrize(
    "count,chunk,workers",
    [(0, 4, 2), (1, 4, 2), (10, 3, 2), (17, 4, 3), (16, 4, 4), (5, 10, 2), (403, 7, 3)],
)
def test_every_row_once_in_its_chunk_and_one_process_per_worker(
    count: int, chunk: int, workers: int
) -> None:
    case = f"count={count}, chunk={chunk}, workers={workers}"
    out = np.zeros((3, count))
    parallel.run_chunks(out, chunk, stamp, workers)
    assert np.array_equal(out[0], np.arange(count) + 1), f"{case}: every row once, in place"
    for start in range(0, count, chunk):
        k = out[1, start : start + chunk]
        assert np.all(k == k[0]), f"{case}: chunk at {start} filled by one worker"
    pids = {}
    for k, pid in zip(out[1].astype(int), out[2].astype(int), strict=True):
        assert 0 <= k < workers, f"{case}: worker {k}"
        assert pids.setdefault(k, pid) == pid, f"{case}: worker {k} is one process"
    assert len(set(pids.values())) == len(pids), f"{case}: no process is two workers"
    if 0 in pids:
        assert pids[0] == os.getpid(), f"{case}: worker 0 is the caller"
    no_children(case)


def test_only_the_listed_rows_are_copied_from_the_workers() -> None:
    def fill(part: slice, k: int, dest: np.ndarray) -> None:
        dest[0] = np.arange(part.start, part.stop)
        dest[2] = k + 1

    for workers in (1, 2, 3):
        case = f"rows=[0, 2], workers={workers}"
        out = np.full((3, 50), -1.0)
        parallel.run_chunks(out, 4, fill, workers, rows=[2, 0])
        assert np.array_equal(out[0], np.arange(50)), f"{case}: row 0 filled"
        assert np.all(out[1] == -1.0), f"{case}: row 1 untouched"
        assert np.all((out[2] >= 1) & (out[2] <= workers)), f"{case}: row 2 filled"
        no_children(case)


def test_a_batch_from_another_thread_forks_too() -> None:
    engine = armdyn.compile(armdyn.load(None))
    Q = np.random.default_rng(4).uniform(-np.pi, np.pi, (4 * engine.chunk() + 9, 3))
    one = engine.batch(Q, workers=1)
    found = {}
    worker = threading.Thread(target=lambda: found.update(form=engine.batch(Q, workers=2)))
    worker.start()
    worker.join(timeout=120)
    assert "form" in found, "batch in a thread: finished"
    for term in "MBCG":
        assert np.array_equal(getattr(one, term), getattr(found["form"], term)), (
            f"batch in a thread, workers=2: {term} equals workers=1 bit for bit"
        )
    no_children("batch in a thread")


def test_a_caller_error_is_raised_as_it_is() -> None:
    def fill(part: slice, k: int, dest: np.ndarray) -> None:
        if k == 0:
            raise ValueError("chunk of worker 0")

    with pytest.raises(ValueError, match="chunk of worker 0"):
        parallel.run_chunks(np.zeros((1, 40)), 4, fill, 2)
    no_children("error in worker 0")


def raises(part: slice, k: int, dest: np.ndarray) -> None:
    if k == 1:
        raise ValueError("bad\nchunk")


def kills(part: slice, k: int, dest: np.ndarray) -> None:
    if k == 1:
        os.kill(os.getpid(), signal.SIGKILL)


def leaves(part: slice, k: int, dest: np.ndarray) -> None:
    if k == 1:
        os._exit(0)


@FORKS
@pytest.mark.parametrize(
    "fill,message",
    [
        (raises, r"a batch worker failed \(exit 1: ValueError: bad chunk\); run with workers=1"),
        (kills, r"a batch worker failed \(killed by SIGKILL\)"),
        (leaves, r"a batch worker failed \(exit 0 before its chunks were done\)"),
    ],
)
def test_a_failing_worker_fails_the_batch(fill, message: str) -> None:
    case = fill.__name__
    for workers in (2, 3):
        with pytest.raises(WorkerError, match=message) as caught:
            parallel.run_chunks(np.zeros((1, 400)), 4, fill, workers)
        assert isinstance(caught.value, ArmdynError), f"{case}: an ArmdynError"
        assert "\n" not in str(caught.value), f"{case}: one line"
        no_children(f"{case}, workers={workers}")


@FORKS
def test_an_interrupt_of_the_caller_stops_every_worker() -> None:
    calls = []

    def fill(part: slice, k: int, dest: np.ndarray) -> None:
        if k == 0:
            calls.append(part)
            if len(calls) == 3:
                raise KeyboardInterrupt
        else:
            time.sleep(0.01)

    with pytest.raises(KeyboardInterrupt):
        parallel.run_chunks(np.zeros((1, 4000)), 4, fill, 3)
    no_children("KeyboardInterrupt in worker 0")


SLOW_BATCH = """
import os, sys, time
import numpy as np
import psutil
from armdyn.engine.parallel import run_chunks

def fill(part, k, dest):
    if part.start == 0:
        print("started", flush=True)
    time.sleep(0.05)

try:
    run_chunks(np.zeros((1, 10_000)), 1, fill, 3)
    print("finished", flush=True)
except KeyboardInterrupt:
    print("interrupted, children left:", len(psutil.Process().children()), flush=True)
"""


def slow_batch() -> tuple[subprocess.Popen, list[psutil.Process]]:
    """Start SLOW_BATCH in a session of its own; return it and its workers once running."""
    env = {**os.environ, "PYTHONPATH": str(REPO / "src")}
    proc = subprocess.Popen(
        [sys.executable, "-c", textwrap.dedent(SLOW_BATCH)],
        stdout=subprocess.PIPE,
        text=True,
        env=env,
        start_new_session=True,
    )
    assert proc.stdout.readline().strip() == "started", "the slow batch started"
    deadline = time.monotonic() + 30
    while len(workers := psutil.Process(proc.pid).children()) < 2:
        assert time.monotonic() < deadline, "the slow batch forked its workers"
        time.sleep(0.01)
    return proc, workers


def gone(process: psutil.Process) -> bool:
    try:
        return process.status() == psutil.STATUS_ZOMBIE
    except psutil.NoSuchProcess:
        return True


@FORKS
def test_ctrl_c_reaches_the_caller_and_no_worker_survives() -> None:
    proc, workers = slow_batch()
    os.killpg(proc.pid, signal.SIGINT)  # what Ctrl-C in a terminal does
    out, _ = proc.communicate(timeout=60)
    assert "interrupted, children left: 0" in out, f"Ctrl-C: the caller reaped all: {out!r}"
    assert all(gone(w) for w in workers), "Ctrl-C: every worker has exited"


@FORKS
def test_workers_leave_when_the_caller_is_killed() -> None:
    proc, workers = slow_batch()
    proc.kill()
    proc.wait(timeout=60)
    deadline = time.monotonic() + 30
    while not all(gone(w) for w in workers):
        assert time.monotonic() < deadline, "SIGKILL of the caller: its workers exit"
        time.sleep(0.05)


def test_workers_for() -> None:
    cores = parallel.available_workers()
    assert parallel.workers_for(parallel.PARALLEL_N - 1, 1000, None) == 1, "small batch"
    assert parallel.workers_for(parallel.PARALLEL_N, 1000, None) == cores, "all cores"
    assert parallel.workers_for(10, 4, 8) == 3, "no more workers than chunks"
    assert parallel.workers_for(10, 4, 1) == 1, "workers=1"


@pytest.mark.parametrize("bad", [0, -1, 1.5, True, "2"])
def test_bad_workers_are_refused(bad: object) -> None:
    with pytest.raises(ArmdynError, match=r"workers=.* is not allowed; a positive integer"):
        parallel.workers_for(10, 4, bad)


@pytest.mark.parametrize("name", ["3-link", "random-2", "random-4"])
def test_parallel_batch_is_bit_for_bit_serial(name: str) -> None:
    robot = armdyn.load(None if name == "3-link" else random_arm(int(name[-1]), seed=7))
    engine = armdyn.compile(robot)
    N = 5 * engine.chunk() + 123  # several chunks and a ragged last one
    Q = np.random.default_rng(robot.n).uniform(-np.pi, np.pi, (N, robot.n))
    one = engine.batch(Q, workers=1)
    assert one.engine == "closed-form", f"{name}: closed form in use"
    for workers in (2, 3, None):
        other = engine.batch(Q, workers=workers)
        for term in "qMBCG":
            assert np.array_equal(getattr(one, term), getattr(other, term)), (
                f"{name}, workers={workers}: {term} equals workers=1 bit for bit"
            )
        no_children(f"{name}, workers={workers}")


def test_explicit_form_batches_are_bit_for_bit_serial() -> None:
    robot = armdyn.load(random_arm(3, seed=13))
    Q = np.random.default_rng(3).uniform(-np.pi, np.pi, (25_003, 3))
    one = armdyn.explicit_form(robot, Q, engine="closed-form", workers=1)
    two = armdyn.explicit_form(robot, Q, engine="closed-form", workers=2)
    for term in "MBCG":
        assert np.array_equal(getattr(one, term), getattr(two, term)), (
            f"explicit_form, workers=2: {term} equals workers=1 bit for bit"
        )


def test_parallel_results_are_ordinary_arrays() -> None:
    engine = armdyn.compile(armdyn.load(None))
    Q = np.random.default_rng(0).uniform(-np.pi, np.pi, (3 * engine.chunk() + 5, 3))
    form = engine.batch(Q, workers=2)
    expected = engine.batch(Q, workers=1)
    for term in "MBCG":
        case = f"workers=2, {term}"
        array = getattr(form, term)
        assert np.array_equal(pickle.loads(pickle.dumps(array)), array), f"{case}: pickles"
        assert np.array_equal(copy.deepcopy(array), array), f"{case}: copies"
        assert np.array_equal(array, getattr(expected, term)), f"{case}: workers=1's values"
        array[...] = 7.0
        assert np.all(getattr(form, term) == 7.0), f"{case}: writable"
    memory = form.M
    while isinstance(memory, np.ndarray) and memory.base is not None:
        memory = memory.base
    alive = weakref.ref(memory.obj if isinstance(memory, memoryview) else memory)
    del form, array, memory
    gc.collect()
    assert alive() is None, "workers=2: the result block is freed when dropped"
    no_children("results")


def test_explicit_form_refuses_bad_workers() -> None:
    robot = armdyn.load(random_arm(2, seed=1))
    with pytest.raises(ArmdynError, match="workers=0 is not allowed"):
        armdyn.explicit_form(robot, np.zeros((3, 2)), workers=0)


def test_only_this_modules_fork_warning_is_silenced():
    """Python 3.12+ warns at fork() in a multi-threaded process: ignored for the workers'
    forks (attributed to armdyn.engine.parallel), kept for anybody else's."""
    import warnings

    from armdyn.engine import parallel

    text = "This process (pid=1) is multi-threaded, use of fork() may lead to deadlocks."
    probe = (
        "import warnings, armdyn.engine.parallel as p\n"
        "print(any(f[0] == 'ignore' and f[3] is not None and f[3].pattern == p.__name__ "
        "for f in warnings.filters))"
    )
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True)
    assert out.stdout.strip() == "True", f"the filter is installed on import: {out}"
    with warnings.catch_warnings():
        warnings.resetwarnings()  # without the test runner's own filters
        warnings.filterwarnings("ignore", **parallel.FORK_WARNING)
        warnings.filterwarnings("error", append=True)
        warnings.warn_explicit(text, DeprecationWarning, parallel.__file__, 1, parallel.__name__)
        with pytest.raises(DeprecationWarning, match="may lead to deadlocks"):
            warnings.warn_explicit(text, DeprecationWarning, "other.py", 1, "other")
