"""The one-configuration closures of armdyn.engine.singles, and how a Work rebinds them."""

from __future__ import annotations

import numpy as np
import pytest
from test_fast import close, reference

import armdyn
from armdyn.engine import batch, callplan, fast
from armdyn.params import random_arm


@pytest.fixture(autouse=True)
def private_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("ARMDYN_CACHE_DIR", str(tmp_path / "cache"))


def check_single(robot, work, case, count=4):
    for s, q in enumerate(np.random.default_rng(9).uniform(-np.pi, np.pi, (count, robot.n))):
        got = work.single(q.copy(), q.tolist())
        for name, a, e in zip("MBCG", (got.M, got.B, got.C, got.G), reference(robot, q)):
            close(a, e, f"{case}, sample {s}, {name}")
        assert np.array_equal(got.q, q), f"{case}, sample {s}: q kept"


@pytest.mark.parametrize("n", [1, 2, 3, 4, 6])
def test_closed_single_equals_pinocchio(n):
    robot = armdyn.load(random_arm(n, seed=700 + n))
    work = batch.work_of(robot)
    work.closed = fast.closed_form(robot, build=True)
    assert work.closed is not None, f"{n} links: closed form built"
    check_single(robot, work, f"closed form, {n} links")


@pytest.mark.parametrize("mirror", [False, True], ids=["whole-M", "mirrored"])
@pytest.mark.parametrize("source", ["erd:ur5", "erd:panda"])
def test_pinocchio_single_with_and_without_plan(source, mirror):
    robot = armdyn.load(source)
    work = batch.work_of(robot)
    work.mirror = mirror
    work.use_plan(None)
    check_single(robot, work, f"{robot.name}, unit velocities, {mirror=}")
    work.use_plan(callplan.find_plan(robot.model))
    assert work.plan is not None, f"{robot.name}: a plan"
    check_single(robot, work, f"{robot.name}, call plan, {mirror=}")


def test_counting_until_the_plan_then_the_lean_function(monkeypatch):
    monkeypatch.setattr(batch, "PLAN_AFTER", 2)
    robot = armdyn.load("erd:ur5")
    work = batch.work_of(robot)
    assert work.single == work._counted, "counts while a plan may come"
    q = np.linspace(-1.0, 1.0, robot.n)
    armdyn.explicit_form(robot, q)
    assert work.plan is None and work.single == work._counted, "one call: still counting"
    second = armdyn.explicit_form(robot, q)
    assert work.plan is not None and work.single is work.lean, "two calls: plan, no counting"
    close(second.B, reference(robot, q)[1], "the call that built the plan, B")


@pytest.mark.parametrize("source", ["erd:ur5", "erd:double_pendulum", "default"])
def test_threads_sharing_a_robot_get_their_own_results(source, monkeypatch):
    import sys
    import threading

    monkeypatch.setattr(batch, "PLAN_AFTER", 1)  # ur5: its plan from the first call
    robot = armdyn.load(None if source == "default" else source)
    if source == "default":
        batch.work_of(robot).closed = fast.closed_form(robot, build=True)
    Q = np.random.default_rng(10).uniform(-np.pi, np.pi, (50, robot.n))
    want = [armdyn.explicit_form(robot, q) for q in Q]
    wrong = []

    def run(seed):
        for k in np.random.default_rng(seed).integers(0, len(Q), 3000):
            got = armdyn.explicit_form(robot, Q[k])
            if not all(np.array_equal(getattr(got, t), getattr(want[k], t)) for t in "MBCG"):
                wrong.append(int(k))

    interval = sys.getswitchinterval()
    sys.setswitchinterval(1e-6)  # switch threads as often as possible
    try:
        threads = [threading.Thread(target=run, args=(s,)) for s in range(2)]
        for t in threads:
            t.start()
        run(2)  # the thread that made the robot's function, meanwhile
        for t in threads:
            t.join()
    finally:
        sys.setswitchinterval(interval)
    assert not wrong, f"{robot.name}: {len(wrong)} of 9000 results mixed between threads"
