"""ClosedFormEngine against the Pinocchio reference; chunks, zeros, gravity, layout."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import close, configurations

import armdyn
from armdyn.engine import closed
from armdyn.engine.closed import ClosedFormEngine
from armdyn.engine.loader import ClosedFormModule, load_closed_form
from armdyn.engine.reference import pinocchio_terms
from armdyn.engine.structure import zero_masks
from armdyn.errors import ModelError
from armdyn.params import random_arm

GRAVITIES = [None, (0.0, 9.81, 0.0), (3.0, -7.0, 2.0), (0.0, 0.0, -9.81)]
RTOL = 1e-12


def assert_agrees(engine, Q, case):
    """Single and batch agree with Pinocchio (1e-12 of each term's largest magnitude)."""
    robot = engine.robot
    batch = engine.batch(Q)
    assert batch.engine == "closed-form", f"{case}: engine named"
    ref = pinocchio_terms(robot, Q)
    for name, exp in zip("MBCG", ref):
        close(getattr(batch, name), exp, f"{case}, batch {name}", RTOL)
    for s, q in enumerate(Q[:4]):
        one = engine.single(q)
        for name, exp in zip("MBCG", ref):
            close(
                getattr(one, name),
                exp[s],
                f"{case}, single {s}, {name}",
                RTOL,
                scale=max(np.abs(exp).max(initial=0.0), 1e-300),
            )
        assert np.array_equal(one.gravity, robot.gravity), f"{case}: gravity reported"


@pytest.mark.parametrize("gravity", GRAVITIES, ids=str)
def test_default_arm_equals_pinocchio(gravity):
    engine = armdyn.compile(armdyn.load(gravity=gravity))
    assert_agrees(engine, configurations(engine.robot, 40, 4), f"default arm, g {gravity}")


@pytest.mark.parametrize("n", [*range(1, 6), pytest.param(6, marks=pytest.mark.slow)])
def test_random_arms_equal_pinocchio(n):
    gravity = tuple(float(x) for x in np.random.default_rng(n).uniform(-12, 12, 3))
    engine = armdyn.compile(armdyn.load(random_arm(n, seed=300 + n), gravity=gravity))
    assert_agrees(engine, configurations(engine.robot, 12, n + 9), f"random{n}")


def test_structural_zeros_are_zero_whatever_the_code_computes():
    robot = armdyn.load(random_arm(3, seed=21))
    module = load_closed_form(armdyn.apps.closedbuild.closed_form_source(robot))
    honest = module.single

    def noisy(*q):
        return tuple(x + 0.5 for x in honest(*q))  # every entry, structural zeros included

    engine = ClosedFormEngine(robot, module)
    engine.values = noisy
    zero_b, zero_c = zero_masks(3)
    one = engine.single(np.array([0.1, 0.2, 0.3]))
    assert np.all(one.B[zero_b] == 0.0) and np.all(one.C[zero_c] == 0.0), "single: zeros"
    assert np.all(one.C[~zero_c] != 0.0), "the other entries are the code's"
    honest_batch = module.batch

    def noisy_batch(q, M, B, C, G, W=None):
        honest_batch(q, M, B, C, G, W)
        for term in (M, B, C, G):
            term += 0.5

    engine.module = ClosedFormModule(
        3, module.rows, module.gravity, noisy, noisy_batch, module.namespace, module.tree
    )
    many = engine.batch(np.zeros((4, 3)))
    assert np.all(many.B[:, zero_b] == 0.0) and np.all(many.C[:, zero_c] == 0.0), "batch"
    assert np.all(many.C[:, ~zero_c] != 0.0), "batch: the other entries are the code's"


def test_batch_in_several_chunks(monkeypatch):
    monkeypatch.setattr(closed, "TEMP_BYTES", 1)  # the smallest chunk: MIN_CHUNK rows
    engine = armdyn.compile(armdyn.load(random_arm(3, seed=5)))
    assert engine.chunk() == closed.MIN_CHUNK, "chunk size"
    Q = configurations(engine.robot, 600, 3)
    form = engine.batch(Q)
    pick = [0, 255, 256, 511, 512, 599]
    for name, exp in zip("MBCG", pinocchio_terms(engine.robot, Q[pick])):
        close(getattr(form, name)[pick], exp, f"chunk edges, {name}", RTOL)


def test_changed_model_gravity_is_refused():
    robot = armdyn.load(random_arm(3, seed=12))
    engine = armdyn.compile(robot)
    robot.model.gravity.linear = np.array([1.0, -3.0, 0.5])
    with pytest.raises(ModelError, match="generated for gravity"):
        engine.batch(np.zeros((2, 3)))
    with pytest.raises(ModelError, match="compile it again"):
        engine.single(np.zeros(3))


def test_a_module_for_another_arm_size_is_refused():
    module = armdyn.compile(armdyn.load(random_arm(2, seed=1))).module
    with pytest.raises(ModelError, match="closed form for 2 joints"):
        ClosedFormEngine(armdyn.load(random_arm(3, seed=1)), module)


def test_batch_layout_is_one_block_with_the_batch_axis_last():
    q, M, B, C, G = closed.batch_arrays(5, 3)
    assert M.shape == (5, 3, 3) and B.shape == (5, 3, 3) and G.shape == (5, 3), "shapes"

    def root(a):
        while a.base is not None:
            a = a.base
        return a

    assert M.strides[0] == 8 and G.strides[0] == 8, "batch axis last in memory"
    assert all(root(x) is root(q) for x in (M, B, C, G)), "views of one block"
