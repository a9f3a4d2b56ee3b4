"""Chunks of a batch on several threads: the closed-form batch on all available cores.

A batch is cut into chunks of fixed size, the same whatever the number of workers; worker
k evaluates chunks k, k + w, k + 2w, … with a workspace of its own. Every configuration is
therefore computed by the same operations on the same chunk position as with one worker,
so the results are bit-for-bit those of ``workers=1``. Threads suffice: the generated code
is a sequence of numpy ufunc calls on rows of a chunk (1,000–4,000 values), and numpy
releases the GIL inside each such loop. Measured on this 2-core machine (UR5, 10⁶
configurations): see README. Below :data:`PARALLEL_N` configurations a batch runs on the
calling thread (starting threads costs more than it saves).
"""

from __future__ import annotations

import os
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor

from armdyn.errors import ArmdynError

PARALLEL_N = 100_000  # configurations from which a batch is shared among the workers


def available_workers() -> int:
    """Return the number of cores this process may run on (``os.sched_getaffinity``)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return max(1, os.cpu_count() or 1)


def workers_for(count: int, chunk: int, workers: int | None) -> int:
    """Return the workers a batch of ``count`` configurations in chunks of ``chunk`` uses.

    Args:
        count: Configurations in the batch.
        chunk: Configurations per chunk.
        workers: Requested threads (``None``: :func:`available_workers` from
            :data:`PARALLEL_N` configurations on, 1 below).

    Raises:
        ArmdynError: ``workers`` is not a positive integer.
    """
    if workers is None:
        workers = available_workers() if count >= PARALLEL_N else 1
    elif isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ArmdynError(
            f"workers={workers!r} is not allowed; a positive integer or None "
            "(all available cores) is",
            value=workers,
            allowed="a positive integer or None",
        )
    chunks = -(-count // chunk) if count else 0
    return max(1, min(workers, chunks))


def run_chunks(
    count: int, chunk: int, fill: Callable[[slice, int], None], workers: int = 1
) -> None:
    """Call ``fill(part, worker)`` for every chunk ``part`` of range(count).

    Chunk c is ``slice(c·chunk, min(count, (c + 1)·chunk))``; ``worker`` (0 … workers − 1)
    names the workspace to use, never shared by two threads at once. The first exception
    of any worker is raised here, after all workers have stopped.
    """
    parts = [slice(s, min(count, s + chunk)) for s in range(0, count, chunk)]
    if workers <= 1 or len(parts) <= 1:
        for part in parts:
            fill(part, 0)
        return

    def serve(worker: int) -> None:
        for part in parts[worker::workers]:
            fill(part, worker)

    with ThreadPoolExecutor(max_workers=workers, thread_name_prefix="armdyn-batch") as pool:
        futures = [pool.submit(serve, k) for k in range(workers)]
    for future in futures:
        future.result()
