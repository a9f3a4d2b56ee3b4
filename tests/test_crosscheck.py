"""The engine cross-check (solvers vs Pinocchio) and the solution comparison."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

import armdyn
from armdyn.check import crosscheck
from armdyn.robot.params import random_arm

REPO = Path(__file__).resolve().parents[1]
SEED_FILE = REPO / "solutions" / "three_link.toml"
ERD = ["erd:ur5", "erd:panda", "erd:double_pendulum"]


def failing(result) -> list[str]:
    return [
        f"{r.solver} {r.term}: rel {r.max_rel:.3g} > {r.tolerance:g} {r.note}"
        for r in result.rows
        if not r.ok
    ]


def test_default_arm_all_solvers_agree():
    result = crosscheck.cross_check(armdyn.load(None), samples=30, seed=3)
    assert result.ok, f"default arm: {failing(result)}"
    solvers = result.solver_verdicts()
    assert set(solvers) == {"planar3", "symbolic", "finite-diff", "identities"}, (
        f"default arm: solvers run: {sorted(solvers)}"
    )
    terms = {(r.solver, r.term) for r in result.rows}
    for solver in ("planar3", "symbolic"):
        for term in "MBCG":
            assert (solver, term) in terms, f"default arm: {solver} {term} not compared"


@pytest.mark.parametrize("n", range(1, 7))
def test_random_arms_agree(n):
    robot = armdyn.load(random_arm(n, 40 + n))
    result = crosscheck.cross_check(robot, samples=15, seed=n)
    case = f"random_arm({n}, {40 + n})"
    assert result.ok, f"{case}: {failing(result)}"
    solvers = set(result.solver_verdicts())
    expected = {"symbolic", "finite-diff", "identities"} | ({"planar3"} if n == 3 else set())
    assert solvers == expected, f"{case}: solvers {sorted(solvers)}"


@pytest.mark.parametrize("name", ERD)
def test_erd_robots_agree(name):
    robot = armdyn.load(name)
    result = crosscheck.cross_check(robot, samples=15, seed=1)
    assert result.ok, f"{name}: {failing(result)}"
    solvers = set(result.solver_verdicts())
    assert {"finite-diff", "identities"} <= solvers and "planar3" not in solvers, (
        f"{name}: solvers {sorted(solvers)}"
    )
    if robot.n > crosscheck.SYMBOLIC_MAX_DOF:
        assert "symbolic" not in solvers, f"{name}: symbolic should be skipped"
        assert any("symbolic: skipped" in note for note in result.notes), f"{name}: no note"
    else:
        assert "symbolic" in solvers, f"{name}: symbolic not run"


def test_symbolic_solver_skipped_above_the_limit():
    n = crosscheck.SYMBOLIC_MAX_DOF + 1
    result = crosscheck.cross_check(armdyn.load(random_arm(n, seed=3)), samples=3, seed=1)
    assert result.ok, f"random{n}: {failing(result)}"
    assert "symbolic" not in set(result.solver_verdicts()), f"random{n}: symbolic skipped"
    assert any(f"symbolic: skipped, {n} joints" in note for note in result.notes), (
        f"random{n}: the skip is stated"
    )


def test_samples_reproducible_within_limits_and_special():
    panda = armdyn.load("erd:panda")
    a = crosscheck.sample_configurations(panda, 50, seed=7)
    b = crosscheck.sample_configurations(panda, 50, seed=7)
    c = crosscheck.sample_configurations(panda, 50, seed=8)
    assert np.array_equal(a.q, b.q) and np.array_equal(a.qd, b.qd), "panda: same seed"
    assert not np.array_equal(a.q[a.special :], c.q[c.special :]), "panda: other seed"
    n = panda.n
    assert a.special == 3 + 2 * n and a.q.shape == (3 + 2 * n + 50, n), "panda: counts"
    lo, hi = panda.model.lowerPositionLimit, panda.model.upperPositionLimit
    assert np.all(a.q >= lo) and np.all(a.q <= hi), "panda: every q within limits"
    assert np.array_equal(a.q[0], np.clip(np.zeros(n), lo, hi)), "panda: zero, clipped, first"
    assert a.q[0][3] == hi[3] < 0, "panda: joint 4's range excludes 0: at its upper limit"
    assert np.allclose(a.q[1], np.clip(math.pi / 2, lo, hi)), "panda: π/2, clipped"
    three = crosscheck.sample_configurations(armdyn.load(), 5, seed=0)
    assert np.array_equal(three.q[0], np.zeros(3)), "default arm: zero"
    assert np.allclose(three.q[1], math.pi / 2) and np.allclose(three.q[2], -math.pi / 2), (
        "default arm: ±π/2 (within its limits)"
    )
    pend = armdyn.load("erd:double_pendulum")  # its URDF limits are 0..0: unusable
    rand = crosscheck.sample_configurations(pend, 200, seed=0)
    r = rand.q[rand.special :]
    assert np.all(np.abs(r) <= math.pi) and np.ptp(r) > 5.0, "double_pendulum: [-π, π]"


def test_wrong_solver_is_caught(monkeypatch):
    real = crosscheck._seed_terms

    def wrong(robot, q):
        M, B, C, G = real(robot, q)
        M = M.copy()
        M[:, 0, 0] *= 1 + 1e-7
        return M, B, C, G

    monkeypatch.setattr(crosscheck, "_seed_terms", wrong)
    result = crosscheck.cross_check(armdyn.load(None), samples=10)
    bad = [(r.solver, r.term) for r in result.rows if not r.ok]
    assert bad == [("planar3", "M")], f"perturbed planar3 M: failing rows {bad}"
    assert not result.ok and result.solver_verdicts()["planar3"] is False, "verdict"


def test_wrong_engine_is_caught(monkeypatch):
    real = crosscheck.PinocchioEngine.batch

    def wrong(self, q):
        form = real(self, q)
        C = form.C.copy()
        C[..., 1, 0] += 1e-3
        return type(form)(
            q=form.q, M=form.M, B=form.B, C=C, G=form.G, gravity=form.gravity, engine=form.engine
        )

    monkeypatch.setattr(crosscheck.PinocchioEngine, "batch", wrong)
    result = crosscheck.cross_check(armdyn.load(random_arm(2, 3)), samples=10)
    bad = {(r.solver, r.term) for r in result.rows if not r.ok}
    for row in [
        ("symbolic", "C"),
        ("finite-diff", "C"),
        ("identities", "B[qdqd]+C[qd^2]+G = rnea(q,qd,0)"),
    ]:
        assert row in bad, f"engine with a wrong C: {row} not caught; failing {sorted(bad)}"
    assert ("identities", "M symmetric") not in bad, "engine C: M rows unaffected"
