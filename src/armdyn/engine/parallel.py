"""Chunks of a batch on several processes: the closed-form batch on all available cores.

Chunks have a fixed size, whatever the number of workers, and each is computed by the
same code with a workspace of its worker's own: the results are bit-for-bit those of
``workers=1``, whichever worker computed a chunk.

Workers are processes: the generated code is thousands of small ufunc calls whose
dispatch holds the GIL, so threads did not scale (2-core VM, N = 10⁶: 3-link arm 0.220 →
0.208 µs, erd:ur5 1.64 → 3.07 µs). Where ``os.fork`` exists the caller is worker 0 and
forked children the others (elsewhere, or for one worker or chunk, the caller computes
all). The caller hands out chunks one by one, so a worker slowed by other programs takes
fewer; a child computes a chunk into one of its two slots of shared anonymous memory
(``mmap``, reused) and the caller copies it into its result (:func:`zeros`). The result
is not shared: shared memory gets no transparent huge pages, and on that VM a serial
batch into shared memory took 0.53 (3-link) and 3.40 µs (UR5) against 0.22 and 1.32 µs
into private memory (5–6 µs to map each 4 KiB page), more than two cores can win back.

Children ignore SIGINT (Ctrl-C reaches the process group; the caller gets the
KeyboardInterrupt and kills them), exit when told to or when the caller dies, never run
Python clean-up (``os._exit``), and are all reaped before :func:`run_chunks` returns or
raises (:class:`~armdyn.errors.WorkerError` for a child that failed). Forking beside
other threads is safe for this code: a child runs only the chunk function (numpy on its
own arrays and slots) and pipe I/O, and closes the pipes of other threads' batches.

A parallel batch costs 10–20 ms beyond its share of the work (a fork about 5 ms, a
child's exit about 8 ms), so :data:`PARALLEL_N` is 250,000: on that VM two workers were
slower than one below about 200,000 configurations of the 3-link arm and 1.2× faster at
300,000; erd:ur5 (7× the work a configuration) was 1.3× faster at 100,000.
"""

from __future__ import annotations

import contextlib
import gc
import mmap
import os
import select
import signal
import struct
import warnings
from collections.abc import Callable

import numpy as np

from armdyn.errors import ArmdynError, WorkerError

PARALLEL_N = 250_000  # configurations from which a batch is shared among the workers
FORKS = hasattr(os, "fork")  # whether workers beyond the first can run
SLOTS = 2  # chunks a child may have in hand: one being computed, one waiting
NOTE_BYTES = 256  # [B], a child's one-line account of its exception
MESSAGE = struct.Struct("=qq")  # (chunk, slot), in both directions; chunk −1: stop
PIPES: set[int] = set()  # the open pipe ends of every batch of this process

Fill = Callable[[slice, int, np.ndarray], None]

# Python 3.12+ warns that fork() in a multi-threaded process may deadlock the child; a
# child here runs only numpy on its own arrays and pipe I/O (module docstring). The filter
# matches only this module's fork calls and, unlike warnings.catch_warnings, is thread-safe.
FORK_WARNING = {
    "message": r".*fork\(\) may lead to deadlocks",
    "category": DeprecationWarning,
    "module": __name__,
}
warnings.filterwarnings("ignore", **FORK_WARNING)


def available_workers() -> int:
    """Return the number of cores this process may run on (``os.sched_getaffinity``)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return max(1, os.cpu_count() or 1)


def workers_for(count: int, chunk: int, workers: int | None, threshold: int = PARALLEL_N) -> int:
    """Return the workers a batch of ``count`` configurations in chunks of ``chunk`` uses.

    Args:
        count: Configurations in the batch.
        chunk: Configurations per chunk.
        workers: Requested workers (``None``: :func:`available_workers` from
            ``threshold`` configurations on, 1 below).
        threshold: Configurations from which ``None`` means all cores (default
            :data:`PARALLEL_N`, for processes).

    Raises:
        ArmdynError: ``workers`` is not a positive integer.
    """
    if workers is None:
        workers = available_workers() if count >= threshold else 1
    elif isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ArmdynError(
            f"workers={workers!r} is not allowed; a positive integer or None "
            "(all available cores) is",
            value=workers,
            allowed="a positive integer or None",
        )
    chunks = -(-count // chunk) if count else 0
    return max(1, min(workers, chunks))


def zeros(shape: tuple[int, ...], workers: int) -> np.ndarray:
    """Return zero-filled float64 of ``shape`` for a batch of ``workers``.

    One worker: ``np.zeros``. Several: a private ``mmap`` (huge pages where allowed), not
    heap pages touched before the fork: a first write to one of those after it is a
    copy-on-write fault (writing 26 MB took ten times longer on that VM).
    """
    size = 8 * int(np.prod(shape))
    if workers <= 1 or not FORKS or size == 0:
        return np.zeros(shape)
    memory = mmap.mmap(-1, size, flags=mmap.MAP_PRIVATE)
    if hasattr(mmap, "MADV_HUGEPAGE"):
        memory.madvise(mmap.MADV_HUGEPAGE)
    return np.frombuffer(memory, dtype=np.float64).reshape(shape)


def run_chunks(
    out: np.ndarray, chunk: int, fill: Fill, workers: int = 1, rows: object = None
) -> None:
    """Fill the columns of ``out`` (rows, count) chunk by chunk with ``fill(part, k, dest)``.

    Chunk c is ``part = slice(c·chunk, min(count, (c + 1)·chunk))``; ``fill`` writes its
    columns into ``dest`` (rows, part length): ``out[:, part]`` in worker 0, a reused
    slot of shared memory in a forked worker (then copied into ``out[:, part]``). It must
    write the same entries at every call, in ``rows`` only (indices of rows of ``out``;
    None: all; no other row is copied), and have no other effect the caller needs.
    ``k`` (0 … workers − 1) names the worker and so the workspace to use.

    Raises:
        WorkerError: A forked worker raised or was killed (the others are stopped).
        BaseException: What ``fill`` raised in worker 0, once the others are stopped.
    """
    count = out.shape[1]
    parts = [slice(s, min(count, s + chunk)) for s in range(0, count, chunk)]
    if min(workers, len(parts)) <= 1 or not FORKS:
        for part in parts:
            fill(part, 0, out[:, part])
        return
    _Team(out, chunk, fill, min(workers, len(parts)), rows).run()


class _Team:
    """The caller and its forked workers on the chunks of one batch."""

    def __init__(self, out: np.ndarray, chunk: int, fill: Fill, workers: int, rows: object) -> None:
        """Prepare the slots and the notes of ``workers − 1`` children (nothing forked)."""
        self.out, self.fill, self.workers = out, fill, workers
        self.parts = [slice(s, min(out.shape[1], s + chunk)) for s in range(0, out.shape[1], chunk)]
        rows = np.unique(np.arange(len(out)) if rows is None else np.asarray(rows, dtype=int))
        runs = np.split(rows, np.flatnonzero(np.diff(rows) != 1) + 1)  # consecutive rows
        self.runs = [slice(int(r[0]), int(r[-1]) + 1) for r in runs if len(r)]
        # slot rows padded by 64 B so that they do not all start at one offset modulo 4 KiB
        shape = (workers - 1, SLOTS, out.shape[0], chunk + 8)
        memory = mmap.mmap(-1, 8 * int(np.prod(shape)))
        self.slots = np.frombuffer(memory, dtype=np.float64).reshape(shape)[..., :chunk]
        self.notes = mmap.mmap(-1, NOTE_BYTES * workers)
        self.pids: dict[int, int] = {}  # worker: pid, until reaped
        self.tasks: dict[int, int] = {}  # worker: write end of its task pipe, until told
        self.done: dict[int, int] = {}  # read end of a worker's done pipe: worker
        self.busy = dict.fromkeys(range(1, workers), 0)  # worker: chunks in hand
        self.next = 0  # the first chunk nobody has

    def run(self) -> None:
        """Fork the children, share out every chunk, copy theirs; stop them all at the end."""
        try:
            for k in range(1, self.workers):
                self._fork(k)
            for k in range(1, self.workers):
                for slot in range(SLOTS):
                    self._hand(k, slot)
            while self.next < len(self.parts):
                part, self.next = self.parts[self.next], self.next + 1
                self.fill(part, 0, self.out[:, part])
                self._collect(wait=False)
            while any(self.busy.values()):
                self._collect(wait=True)
            for k in list(self.pids):
                self._reap(k)
        finally:
            self._stop()

    def _fork(self, k: int) -> None:
        """Start worker ``k`` with a task pipe from the caller and a done pipe back."""
        task_r, self.tasks[k] = os.pipe()
        done_r, done_w = os.pipe()
        PIPES.update((task_r, self.tasks[k], done_r, done_w))
        self.done[done_r] = k
        try:
            pid = os.fork()
            if pid:
                self.pids[k] = pid
            if pid == 0:
                status = 1
                try:
                    for fd in PIPES - {task_r, done_w}:  # other batches' too (threads)
                        with contextlib.suppress(OSError):
                            os.close(fd)
                    status = self._serve(k, task_r, done_w)
                finally:
                    os._exit(status)
        finally:
            _close(task_r)
            _close(done_w)

    def _serve(self, k: int, tasks: int, done: int) -> int:
        """Compute the chunks the caller hands worker ``k``; return the exit status."""
        try:
            signal.signal(signal.SIGINT, signal.SIG_IGN)
            gc.disable()  # no finalizer of the caller's garbage runs in a child
            while message := _read(tasks):
                c, slot = MESSAGE.unpack(message)
                if c < 0:
                    break
                part = self.parts[c]
                self.fill(part, k, self.slots[k - 1, slot, :, : part.stop - part.start])
                os.write(done, MESSAGE.pack(c, slot))
            return 0
        except BaseException as error:  # reported through the note
            text = " ".join(f"{type(error).__name__}: {error}".split()).encode()[:NOTE_BYTES]
            self.notes[k * NOTE_BYTES : (k + 1) * NOTE_BYTES] = text.ljust(NOTE_BYTES, b"\0")
            return 1

    def _hand(self, k: int, slot: int) -> None:
        """Give worker ``k`` the next chunk for ``slot``, or tell it to stop when it is idle."""
        c = self.next if self.next < len(self.parts) else -1
        if k not in self.tasks or (c < 0 and self.busy[k]):
            return
        try:
            os.write(self.tasks[k], MESSAGE.pack(c, slot))
        except BrokenPipeError:  # it has exited; its done pipe says how
            return
        if c < 0:
            _close(self.tasks.pop(k))
        else:
            self.next, self.busy[k] = c + 1, self.busy[k] + 1

    def _collect(self, wait: bool) -> None:
        """Copy the chunks the workers have finished and hand each its next one."""
        ready, _, _ = select.select(list(self.done), [], [], None if wait else 0)
        for fd in ready:
            k = self.done[fd]
            messages = _read(fd, SLOTS)
            if not messages:  # the worker has exited
                _close(fd)
                del self.done[fd]
                self._reap(k, early=self.busy[k] > 0)
            for c, slot in MESSAGE.iter_unpack(messages):
                part, values = self.parts[c], self.slots[k - 1, slot]
                for rows in self.runs:
                    self.out[rows, part] = values[rows, : part.stop - part.start]
                self.busy[k] -= 1
                self._hand(k, slot)

    def _reap(self, k: int, early: bool = False) -> None:
        """Wait for worker ``k``; raise WorkerError unless it exited with status 0 in time."""
        _, status = os.waitpid(self.pids[k], 0)
        del self.pids[k]
        code = os.waitstatus_to_exitcode(status)
        if code == 0 and not early:
            return
        if code == 0:
            how = "exit 0 before its chunks were done"
        elif code < 0:
            how = f"killed by {signal.Signals(-code).name}"
        else:
            note = self.notes[k * NOTE_BYTES : (k + 1) * NOTE_BYTES].split(b"\0")[0]
            how = f"exit {code}" + (f": {note.decode(errors='replace')}" if note else "")
        raise WorkerError(
            f"a batch worker failed ({how}); run with workers=1 to see the error",
            value=code,
            allowed=0,
        )

    def _stop(self) -> None:
        """Close every pipe, kill and reap every child left, even across a Ctrl-C."""
        for fd in [*self.tasks.values(), *self.done]:
            _close(fd)
        for pid in self.pids.values():
            with contextlib.suppress(ProcessLookupError):
                os.kill(pid, signal.SIGKILL)
        interrupted = False
        while self.pids:
            k, pid = next(iter(self.pids.items()))
            try:
                os.waitpid(pid, 0)
            except ChildProcessError:
                pass
            except KeyboardInterrupt:
                interrupted = True
                continue
            del self.pids[k]
        if interrupted:
            raise KeyboardInterrupt


def _close(fd: int) -> None:
    """Close the pipe end ``fd`` and forget it."""
    PIPES.discard(fd)
    os.close(fd)


def _read(fd: int, most: int = 1) -> bytes:
    """Return the next 1 … ``most`` messages on the pipe ``fd``, or b"" at its end."""
    data = os.read(fd, MESSAGE.size * most)
    while data and len(data) % MESSAGE.size:
        more = os.read(fd, MESSAGE.size - len(data) % MESSAGE.size)
        data = data + more if more else b""
    return data
