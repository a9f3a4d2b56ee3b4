"""The symbolic derivation against Pinocchio (an independent engine), cache and errors."""

import numpy as np
import pytest
import sympy as sp

import armdyn
from armdyn.errors import ModelError
from armdyn.params import random_arm
from armdyn.symbolic import cache as derive_cache
from armdyn.symbolic import exprdata
from armdyn.symbolic.derivation import derive, numeric
from armdyn.symbolic.evaluate import evaluate_derivation
from armdyn.symbolic.notation import symbol


def _configurations(n, count=12, seed=7):
    return np.random.default_rng(seed).uniform(-np.pi, np.pi, (count, n))


def assert_matches_pinocchio(robot, d, case, q=None):
    """The derivation's entries (walked as trees) equal Pinocchio's to 1e-10 at q."""
    q = _configurations(robot.n) if q is None else q
    ref = armdyn.explicit_form(robot, q)
    got = evaluate_derivation(d, q)
    for name, a, b in zip("MBCG", got, (ref.M, ref.B, ref.C, ref.G)):
        assert a.shape == b.shape, f"{case}: {name} shape {a.shape} != {b.shape}"
        scale = max(np.abs(b).max(initial=0.0), 1e-300)
        err = np.abs(a - b).max(initial=0.0) / scale
        assert err < 1e-10, f"{case}: {name} differs from Pinocchio by {err:.2e} relative"


@pytest.mark.parametrize("n", range(1, 7))
def test_random_arm_matches_pinocchio(n):
    robot = armdyn.load(random_arm(n, seed=100 + n))
    d = derive(robot)
    assert d.symbolic and d.n == n and d.q == tuple(symbol(f"q{i}") for i in range(1, n + 1)), (
        f"random arm n={n}: symbolic derivation expected"
    )
    assert d.B.shape == (n, n * (n - 1) // 2), f"random arm n={n}: B shape {d.B.shape}"
    assert d.parameters[symbol("g")] == robot.gravity[1], f"random arm n={n}: g value"
    free = set().union(*[e.free_symbols for e in d.M]) - set(d.q)
    assert free <= set(d.parameters), f"random arm n={n}: unknown symbols {free}"
    assert_matches_pinocchio(robot, d, f"random arm n={n}")


@pytest.mark.parametrize("n", [2, 4])
def test_numeric_derivation_of_arm_matches_pinocchio(n):
    robot = armdyn.load(random_arm(n, seed=3))
    d = derive(robot, symbolic=False)
    assert not d.symbolic and d.parameters == {}, f"numeric arm n={n}: no parameters expected"
    assert_matches_pinocchio(robot, d, f"numeric arm n={n}")


@pytest.fixture(scope="module")
def panda():
    robot = armdyn.load("erd:panda")
    return robot, derive(robot)


@pytest.mark.parametrize("name", ["erd:ur5", "erd:double_pendulum", "erd:panda"])
def test_erd_robot_matches_pinocchio(name, request):
    if name == "erd:panda":
        robot, d = request.getfixturevalue("panda")
    else:
        robot = armdyn.load(name)
        d = derive(robot)
    assert not d.symbolic and d.parameters == {}, f"{name}: URDF numbers expected"
    free = set().union(*[e.free_symbols for e in list(d.M) + list(d.G)])
    assert free <= set(d.q), f"{name}: only joint symbols expected, got {free}"
    q = _configurations(robot.n)
    q[:, robot.n - 2 :] *= 0.01 if name == "erd:panda" else 1.0  # finger joints [m]
    assert_matches_pinocchio(robot, d, name, q)


def test_single_configuration_shapes():
    robot = armdyn.load(random_arm(3, seed=1))
    M, B, C, G = numeric(derive(robot))(np.zeros(3))
    shapes = (M.shape, B.shape, C.shape, G.shape)
    assert shapes == ((3, 3), (3, 3), (3, 3), (3,)), f"single q: shapes {shapes}"


def test_gravity_off_y_axis_is_numeric(tmp_path):
    robot = armdyn.load(random_arm(3, seed=5), gravity=(2.0, -9.0, 1.0))
    d = derive(robot)
    assert symbol("g") not in d.parameters and not d.g_symbolic, "gravity off y: no g symbol"
    assert d.gravity == (2.0, -9.0, 1.0), f"gravity off y: recorded {d.gravity}"
    assert_matches_pinocchio(robot, d, "gravity (2, -9, 1)")


def test_cache_round_trip_and_corrupt_file(private_cache):
    robot = armdyn.load(random_arm(2, seed=42))
    messages = []
    first = derive(robot, progress=messages.append)
    assert not any("cache" in m for m in messages), f"cold derive read a cache: {messages}"
    messages.clear()
    second = derive(robot, progress=messages.append)
    assert any("from the cache" in m for m in messages), f"warm derive: {messages}"
    for name in "MBCG":
        diff = (getattr(first, name) - getattr(second, name)).applyfunc(sp.simplify)
        assert diff == sp.zeros(*diff.shape), f"cache round trip: {name} changed"
    path = private_cache / f"{derive_cache.key(robot, True)}.json"
    assert path.is_file(), f"cache file {path} missing"
    path.write_text('["Add", ["__import__", "os"]]')
    messages.clear()
    third = derive(robot, progress=messages.append)
    assert not any("cache" in m for m in messages), f"corrupt cache was used: {messages}"
    assert (third.M - first.M).applyfunc(sp.simplify) == sp.zeros(2, 2), "corrupt cache: M"


def test_decode_refuses_unknown_nodes_and_round_trips():
    with pytest.raises(ValueError, match="unknown expression node 'eval'"):
        exprdata.decode({"nodes": [["S", "x"], ["eval", 0]], "roots": [1]})
    exprs = [
        sp.cos(symbol("q1") + symbol("q2")) * symbol("L1") ** 2 / 3 + sp.Float(0.1),
        sp.sin(symbol("q2")) ** 2 * sp.cos(symbol("q2") + symbol("q1")),
        sp.Rational(-7, 3) * symbol("m2") ** sp.Rational(1, 2) + sp.pi,
    ]
    table = exprdata.encode(exprs)
    assert exprdata.decode(table) == exprs, "encode/decode round trip"
    assert len(table["nodes"]) < sum(len(list(sp.preorder_traversal(e))) for e in exprs), (
        "a shared subexpression (cos(q1 + q2), q1 + q2) is written once"
    )


def test_symbolic_urdf_robot_is_refused():
    with pytest.raises(ModelError, match="symbolic parameters need an arm"):
        derive("erd:double_pendulum", symbolic=True)
