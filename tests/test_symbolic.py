"""The symbolic derivation against Pinocchio (an independent engine), memory and errors."""

import dataclasses

import numpy as np
import pytest
import sympy as sp

import armdyn
from armdyn.check.crosscheck import evaluate_derivation
from armdyn.errors import ModelError
from armdyn.robot.params import random_arm
from armdyn.symbolic.derivation import derive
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


def test_one_configuration_is_a_batch_row():
    robot = armdyn.load(random_arm(3, seed=1))
    q = _configurations(3, count=4)
    one, many = evaluate_derivation(derive(robot), q[2]), evaluate_derivation(derive(robot), q)
    shapes = [a.shape for a in one]
    assert shapes == [(3, 3), (3, 3), (3, 3), (3,)], f"one configuration: shapes {shapes}"
    for name, a, b in zip("MBCG", one, many):
        assert np.array_equal(a, b[2]), f"{name} of one configuration is the batch's row"


def test_gravity_off_y_axis_is_numeric(tmp_path):
    robot = armdyn.load(random_arm(3, seed=5), gravity=(2.0, -9.0, 1.0))
    d = derive(robot)
    assert symbol("g") not in d.parameters and not d.g_symbolic, "gravity off y: no g symbol"
    assert d.gravity == (2.0, -9.0, 1.0), f"gravity off y: recorded {d.gravity}"
    assert_matches_pinocchio(robot, d, "gravity (2, -9, 1)")


def test_a_derivation_is_kept_in_memory_in_containers_of_its_own():
    robot = armdyn.load(random_arm(2, seed=42))
    first, messages = derive(robot), []
    again = derive(robot, progress=messages.append)
    kept = "the same derivation was kept in memory from an earlier one"
    assert messages[1:] == [kept], f"the kept derivation, no step taken: {messages}"
    assert again.M == first.M and again.G == first.G, "the kept derivation: the same entries"
    again.M[0, 0] = sp.Integer(0)
    assert derive(robot).M == first.M != again.M, "each derivation has its own matrices"
    renamed = derive(armdyn.load(dataclasses.replace(random_arm(2, seed=42), name="other")))
    assert renamed.robot_name == "other" and renamed.M == first.M, "same numbers, own name"
    messages.clear()
    derive(robot, progress=messages.append, use_cache=False)
    assert any("deriving" in m for m in messages), f"use_cache=False derives: {messages}"


def test_symbolic_urdf_robot_is_refused():
    with pytest.raises(ModelError, match="symbolic parameters need an arm"):
        derive("erd:double_pendulum", symbolic=True)
