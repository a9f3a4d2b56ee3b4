"""The closed-form engine (engine.closed): built, checked and run on one configuration or a
batch; its gravity, its block, its threads, its memory and its build notes."""

from __future__ import annotations

import copy
import dataclasses
import gc
import pickle
import re
import threading
import tracemalloc
import weakref

import numpy as np
import pytest

import armdyn
from armdyn.codegen import engine as closed
from armdyn.codegen.engine import ClosedFormEngine
from armdyn.dynamics import base
from armdyn.errors import ModelError
from armdyn.robot.dh import random_dh_arm
from armdyn.robot.params import random_arm

GRAVITIES = [None, (0.0, 9.81, 0.0), (3.0, -7.0, 2.0), (0.0, 0.0, -9.81)]


def terms(form):
    return form.M, form.B, form.C, form.G


@pytest.mark.parametrize("gravity", GRAVITIES, ids=str)
def test_the_default_arm_equals_pinocchio_under_any_gravity(gravity, random_q, assert_pinocchio):
    engine = closed.build(armdyn.load(gravity=gravity))
    Q, case = random_q(engine.robot, 13, 4), f"default arm, gravity {gravity}"
    batch = engine.batch(Q)
    assert batch.engine == "closed-form", f"{case}: engine named"
    assert_pinocchio(engine.robot, Q, terms(batch), f"{case}, batch")
    singles = [engine.single(q) for q in Q]
    assert_pinocchio(engine.robot, Q, [[getattr(s, t) for s in singles] for t in "MBCG"], case)
    assert np.array_equal(singles[0].gravity, engine.robot.gravity), f"{case}: gravity reported"


def test_a_robot_whose_gravity_terms_are_all_round_off_is_built(random_q, assert_pinocchio):
    """G ≡ 0 (gravity along every joint axis): Pinocchio's G is round-off (1e-15), the
    closed form's exactly 0.0; the build's check must not refuse it for that."""
    robot = armdyn.load(random_dh_arm(3, 1, "dh"))
    engine = closed.build(robot)
    Q = random_q(robot, 5, 1)
    assert_pinocchio(robot, Q, terms(engine.batch(Q)), "random_dh_arm(3, 1), G of round-off")


def test_a_changed_model_gravity_is_refused():
    robot = armdyn.load(random_arm(3, seed=12))
    engine = closed.build(robot)
    robot.model.gravity.linear = np.array([1.0, -3.0, 0.5])
    for call in (lambda: engine.batch(np.zeros((2, 3))), lambda: engine.single(np.zeros(3))):
        with pytest.raises(ModelError, match=r"was built for gravity .*; build it again"):
            call()


def test_a_kernel_of_another_joint_count_is_refused():
    kernel = closed.build(armdyn.load(random_arm(2, seed=1))).kernel
    with pytest.raises(ModelError, match=r"a kernel of 2 joints given for random_3_1 \(3 joints\)"):
        ClosedFormEngine(armdyn.load(random_arm(3, seed=1)), kernel)


def test_a_batch_is_views_of_one_block_batch_axis_last_and_ordinary_arrays():
    engine = closed.build(armdyn.load(None))
    form = engine.batch(np.random.default_rng(0).uniform(-3, 3, (5, 3)))
    shapes = [getattr(form, t).shape for t in "qMBCG"]
    assert shapes == [(5, 3), (5, 3, 3), (5, 3, 3), (5, 3, 3), (5, 3)], f"shapes {shapes}"
    block = form.M.base
    while block.base is not None:
        block = block.base
    for term in "qMBCG":
        array = getattr(form, term)
        assert array.strides[0] == 8, f"{term}: the batch axis last in memory"
        assert np.shares_memory(array, block), f"{term}: a view of the one block"
        assert np.array_equal(pickle.loads(pickle.dumps(array)), array), f"{term}: pickles"
        assert np.array_equal(copy.deepcopy(array), array), f"{term}: copies"
    form.M[...] = 7.0
    assert np.all(form.M == 7.0), "M: writable"
    alive = weakref.ref(block)
    del form, array, block
    gc.collect()
    assert alive() is None, "the block is freed with its views"


@pytest.mark.parametrize("name", [None, "erd:ur5"])
def test_every_block_row_is_written(name):
    """A block made with np.empty, in memory that held NaN: every row is written, the
    exactly-zero entries too."""
    engine = closed.build(armdyn.load(name))
    Q = np.random.default_rng(3).uniform(-3, 3, (20_000, engine.n))
    for attempt in range(3):
        junk = np.full((engine.kernel.rows, len(Q)), np.nan)
        del junk
        form = engine.batch(Q)
        for term in "MBCG":
            assert np.isfinite(getattr(form, term)).all(), f"{name}, {attempt}: {term} written"


def test_threads_share_an_engine():
    """Singles on several threads at once (each its own block) and a batch on a thread of
    its own equal the main thread's."""
    engine = closed.build(armdyn.load(None))
    Q = np.random.default_rng(2).uniform(-3, 3, (40_000, 3))
    want, got = engine.batch(Q, 1), {}

    def singles(k: int) -> None:
        got[k] = np.array([engine.single(q).M for q in Q[k::4][:500]])

    threads = [threading.Thread(target=singles, args=(k,)) for k in range(4)]
    threads.append(threading.Thread(target=lambda: got.update(batch=engine.batch(Q, 2))))
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join(timeout=120)
    for k in range(4):
        assert np.array_equal(got[k], want.M[k::4][:500]), f"thread {k}: singles' M"
    for term in "MBCG":
        assert np.array_equal(getattr(got["batch"], term), getattr(want, term)), f"batch {term}"


def test_workers_for():
    many, cores = base.PARALLEL_N, base.available_workers()
    assert base.workers_for(many - 1, None) == 1, "a small batch: one thread"
    assert base.workers_for(many, None) == cores, "a big batch: every core"
    assert base.workers_for(10, 3) == 3, "workers=3: three threads"
    with pytest.raises(armdyn.ArmdynError, match=r"workers=0 is not allowed; a positive integer"):
        base.workers_for(10, 0)


def test_batch_memory_is_its_result_plus_little():
    engine = closed.build(armdyn.load("erd:ur5"))
    Q = np.random.default_rng(9).uniform(-np.pi, np.pi, (60_000, 6))
    tracemalloc.start()
    try:
        form = engine.batch(Q, workers=1)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    result = sum(getattr(form, t).nbytes for t in "qMBCG")
    assert result <= peak <= result + 2**20, f"ur5, 60,000 rows: peak {peak} B, result {result} B"


def test_a_freshly_built_kernel_that_disagrees_is_refused(monkeypatch, private_cache):
    """(In a cache of its own: the wrong kernel is stored before it is checked.)"""
    real = closed.closed_form_graph

    def wrong(robot, progress=None):  # m11 := m12
        graph = real(robot, progress)
        return dataclasses.replace(graph, outputs=(graph.outputs[1], *graph.outputs[1:]))

    monkeypatch.setattr(closed, "closed_form_graph", wrong)
    with pytest.raises(ModelError, match="closed form of 'random_3_53' disagrees with Pinocchio"):
        closed.build(armdyn.load(random_arm(3, seed=53)))


def test_a_long_build_shows_its_steps_on_stderr(capsys, private_cache, monkeypatch):
    monkeypatch.setattr(closed, "BUILD_NOTE_SECONDS", 0.0)  # every build counts as long
    closed.build(armdyn.load(random_arm(2, seed=31)))
    lines = capsys.readouterr().err.splitlines()
    for line in lines:
        assert re.fullmatch(
            r"armdyn: building the closed form of 'random_2_31' \(\d+\.\d s\): .+", line
        ), f"one step a line: {line!r}"
    steps = " | ".join(lines)
    for step in ("compiling the C kernel (", "checking it against Pinocchio at 3 configurations"):
        assert step in steps, f"the build names the step {step!r}: {steps}"
    monkeypatch.setattr(closed, "BUILD_NOTE_SECONDS", 3600.0)
    closed.build(armdyn.load(random_arm(2, seed=32)))
    assert capsys.readouterr().err == "", "a short build prints nothing"
