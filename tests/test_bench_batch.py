"""Cases of armdyn.bench.batch: the peers compute the same information; the figures' shape."""

from __future__ import annotations

import importlib.util

import numpy as np
import pytest

import armdyn
from armdyn.bench import batch as bench_batch


def test_lambdify_peer_computes_the_explicit_form() -> None:
    robot = armdyn.load("erd:double_pendulum")
    Q = np.random.default_rng(0).uniform(-np.pi, np.pi, (50, robot.n))
    values = bench_batch._lambdified(robot)(Q)
    form = armdyn.explicit_form(robot, Q, workers=1)
    n = robot.n
    flat = np.hstack(
        [form.M.reshape(50, -1), form.B.reshape(50, -1), form.C.reshape(50, -1), form.G]
    )
    got = np.column_stack([np.broadcast_to(v, 50) for v in values])
    assert got.shape == flat.shape == (50, 2 * n * n + n * (n * (n - 1) // 2) + n), "every entry"
    scale = np.abs(flat).max()
    assert np.abs(got - flat).max() <= 1e-10 * scale, "lambdify of the derivation = explicit_form"


def test_write_bound_fills_arrays_of_the_output_sizes(monkeypatch) -> None:
    shapes = []
    real = np.empty
    monkeypatch.setattr(np, "empty", lambda shape: shapes.append(shape) or real(shape))
    bench_batch._write_bound(7, 4)()
    assert shapes == [(7, 4, 4), (7, 4, 6), (7, 4, 4), (7, 4)], "M, B, C, G of n = 4"


def test_robot_cases_name_their_baselines() -> None:
    results = bench_batch.robot_cases("erd:double_pendulum", 500, 1)
    want = ["dpend-closed", "dpend-lambdify", "dpend-write", "dpend-single"]
    if importlib.util.find_spec("symengine") is not None:
        want.insert(2, "dpend-symengine")
    assert [r.case for r in results] == want, "the cases of one robot"
    assert "direct" in results[-1].baseline, "one configuration against direct calls"
    for r in results:
        assert r.n == 2 and r.armdyn_us > 0 and r.baseline_us > 0, f"{r.case}: positive times"
        assert r.ratio == pytest.approx(r.armdyn_us / r.baseline_us, rel=1e-12), f"{r.case}"


def test_workers_and_build_cases() -> None:
    w = bench_batch.workers_case("dpend", armdyn.load("erd:double_pendulum"), 3000, 1)
    assert w.case == "dpend-workers" and "workers=1" in w.baseline, "workers against 1"
    b = bench_batch.build_case("erd:double_pendulum", 1)
    assert b.case == "build-dpend" and b.armdyn_us > 0 and b.baseline_us > 0, "cold and warm"
    assert "warm" in b.baseline, "the cold build against a warm cache"
