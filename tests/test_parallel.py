"""The chunk scheduler (armdyn.engine.parallel) and parallel closed-form batches."""

from __future__ import annotations

import threading

import numpy as np
import pytest

import armdyn
from armdyn.engine import parallel
from armdyn.errors import ArmdynError
from armdyn.params import random_arm


@pytest.mark.parametrize(
    "count,chunk,workers", [(0, 4, 2), (1, 4, 2), (10, 3, 2), (17, 4, 3), (16, 4, 4), (5, 10, 2)]
)
def test_every_row_once_and_no_workspace_shared(count: int, chunk: int, workers: int) -> None:
    seen = np.zeros(count, dtype=int)
    busy: dict[int, bool] = {}
    lock = threading.Lock()
    case = f"count={count}, chunk={chunk}, workers={workers}"

    def fill(part: slice, k: int) -> None:
        with lock:
            assert not busy.get(k), f"{case}: workspace {k} used by two threads at once"
            busy[k] = True
        assert 0 <= k < workers, f"{case}: worker {k}"
        assert part.stop - part.start <= chunk, f"{case}: chunk {part}"
        assert part.start % chunk == 0, f"{case}: chunks start at multiples of the chunk size"
        seen[part] += 1
        with lock:
            busy[k] = False

    parallel.run_chunks(count, chunk, fill, workers)
    assert np.all(seen == 1), f"{case}: every row exactly once"


def test_a_worker_error_is_raised() -> None:
    def fill(part: slice, k: int) -> None:
        if part.start == 8:
            raise ValueError("chunk 8")

    with pytest.raises(ValueError, match="chunk 8"):
        parallel.run_chunks(20, 4, fill, 2)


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


@pytest.mark.parametrize("n", [2, 3])
def test_parallel_batch_is_bit_for_bit_serial(n: int) -> None:
    robot = armdyn.load(random_arm(n, seed=10 + n))
    Q = np.random.default_rng(n).uniform(-np.pi, np.pi, (25_003, n))  # several chunks
    one = armdyn.explicit_form(robot, Q, engine="closed-form", workers=1)
    assert one.engine == "closed-form", f"n={n}: closed form in use"
    for workers in (2, 3, None):
        other = armdyn.explicit_form(robot, Q, engine="closed-form", workers=workers)
        for term in "MBCG":
            assert np.array_equal(getattr(one, term), getattr(other, term)), (
                f"n={n}, workers={workers}: {term} equals workers=1 bit for bit"
            )


def test_explicit_form_refuses_bad_workers() -> None:
    robot = armdyn.load(random_arm(2, seed=1))
    with pytest.raises(ArmdynError, match="workers=0 is not allowed"):
        armdyn.explicit_form(robot, np.zeros((3, 2)), workers=0)
