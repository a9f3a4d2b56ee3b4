"""Generated source (armdyn.symbolic.codegen): printing, CSE and layout, vs direct evaluation."""

from __future__ import annotations

import ast
import math
import re
import types
from dataclasses import dataclass

import numpy as np
import pytest
import sympy as sp

from armdyn.symbolic.codegen import batch_lines, generate, module_source, single_lines
from armdyn.symbolic.notation import q_symbols


@dataclass
class Toy:
    """A derivation-like object of a made-up 2-joint closed form (any expressions do)."""

    n: int
    q: tuple
    M: sp.Matrix
    B: sp.Matrix
    C: sp.Matrix
    G: sp.Matrix
    parameters: dict
    robot_name: str = "toy"


def toy():
    q1, q2 = q_symbols(2)
    a, g = sp.Symbol("a"), sp.Symbol("g")
    M = sp.Matrix([[a + sp.cos(q2) ** 2, sp.sin(q1 + q2) / 3], [sp.sin(q1 + q2) / 3, a]])
    B = sp.Matrix([[-2 * sp.sin(q2) * sp.cos(q2)], [sp.Rational(1, 7)]])
    C = sp.Matrix([[0, sp.sin(q2) ** 3], [sp.cos(q1) * sp.sin(q2), 0]])
    G = sp.Matrix([g * sp.cos(q1), g * sp.cos(q1 + q2) ** 4])
    return Toy(2, (q1, q2), M, B, C, G, {a: 0.1234567890123456789, g: -9.81})


def expected(q1, q2):
    a, g = 0.1234567890123456789, -9.81
    s12 = math.sin(q1 + q2) / 3
    return ([a + math.cos(q2) ** 2, s12, s12, a], [-2 * math.sin(q2) * math.cos(q2), 1 / 7],
            [0.0, math.sin(q2) ** 3, math.cos(q1) * math.sin(q2), 0.0],
            [g * math.cos(q1), g * math.cos(q1 + q2) ** 4])


def module_of(source):
    mod = types.ModuleType("generated_toy")
    exec(compile(source, "generated_toy", "exec"), mod.__dict__)  # our own generated code
    return mod


def test_single_and_batch_equal_direct_evaluation():
    mod = module_of(generate(toy()))
    Q = np.random.default_rng(1).uniform(-3, 3, (7, 2))
    M, B, C, G = np.zeros((7, 2, 2)), np.zeros((7, 2, 1)), np.zeros((7, 2, 2)), np.zeros((7, 2))
    mod.batch(Q, M, B, C, G)
    for s, (q1, q2) in enumerate(Q):
        em, eb, ec, eg = expected(q1, q2)
        flat = np.array(mod.single(q1, q2))
        want = np.array(em + eb + ec + eg)
        assert np.allclose(flat, want, rtol=1e-14, atol=1e-15), f"single, sample {s}"
        got = np.concatenate([M[s].ravel(), B[s].ravel(), C[s].ravel(), G[s]])
        assert np.allclose(got, want, rtol=1e-14, atol=1e-15), f"batch, sample {s}"
        assert M[s, 1, 0] == M[s, 0, 1], f"sample {s}: M symmetric exactly"


def test_source_is_plain_python_with_exact_numbers():
    source = generate(toy(), header="made-up 2-joint form")
    tree = ast.parse(source)
    imports = [node for node in ast.walk(tree) if isinstance(node, (ast.Import, ast.ImportFrom))]
    names = sorted(getattr(node, "module", None) or node.names[0].name for node in imports)
    assert names == ["math", "numpy"], f"imports only math and numpy: {names}"
    assert "0.12345678901234568" in source, "parameter printed with 17 significant digits"
    assert "made-up 2-joint form" in source, "header in the docstring"
    mod = module_of(source)
    assert mod.N_JOINTS == 2 and mod.N_ROWS >= 1, "module constants"
    body = source.split("def batch", 1)[1]
    rows = {int(k) for k in re.findall(r"\bw(\d+)\b", body)}
    assert rows == set(range(mod.N_ROWS)), f"N_ROWS counts the workspace rows: {sorted(rows)}"


@pytest.mark.parametrize("half_angle", [False, True], ids=["cos-sin", "half-angle"])
def test_batch_builds_angle_sums_from_per_joint_trig(half_angle):
    lines, _ = batch_lines(toy(), half_angle=half_angle)
    batch = "\n".join(lines)
    calls = re.findall(r"_np\.(cos|sin|tan)\(", batch)
    if half_angle:
        assert calls == ["tan", "tan"], f"one tangent per joint (n = 2), got {calls}"
    else:
        assert sorted(calls) == ["cos", "cos", "sin", "sin"], f"2n = 4 calls, got {calls}"
    source = module_source("toy", 2, single_lines(toy()), (lines, _))
    mod = module_of(source)
    Q = np.vstack([np.random.default_rng(4).uniform(-3, 3, (5, 2)),  # and tan(q/2) → ±∞:
                   [[np.pi, -np.pi], [3 * np.pi, 0.5], [1e6, -2e5], [np.pi / 2, 7.0]]])
    M, B, C, G = np.zeros((9, 2, 2)), np.zeros((9, 2, 1)), np.zeros((9, 2, 2)), np.zeros((9, 2))
    mod.batch(Q, M, B, C, G)
    for s, (q1, q2) in enumerate(Q):
        want = np.concatenate([np.ravel(x) for x in expected(q1, q2)])
        got = np.concatenate([M[s].ravel(), B[s].ravel(), C[s].ravel(), G[s]])
        assert np.allclose(got, want, rtol=1e-13, atol=1e-14), f"{half_angle=}, sample {s}"


def test_batch_allocates_nothing_per_operation():
    lines, _ = batch_lines(toy(), half_angle=True)
    body = [line.strip() for line in lines[6:]]
    for line in body:
        ok = (re.fullmatch(r"_np\.\w+\(.*, out=(w\d+|[MBCG]\[.*\])\)", line)
              or re.fullmatch(r"[MBCG]\[[^]]*\] = (w\d+|-?[\d.e-]+)", line))
        assert ok, f"every statement writes into the workspace or an output: {line!r}"


def test_batch_skips_zero_entries_and_writes_the_rest_in_place():
    batch = generate(toy()).split("def batch", 1)[1]
    assert "C[:, 0, 0]" not in batch and "C[:, 1, 1]" not in batch, "zero entries skipped"
    assert "out=M[:, 0, 0]" in batch, "an Add entry is written by its last ufunc"
    assert "B[:, 1, 0] = 0.14285714285714285" in batch, "a constant entry is assigned"


def test_form_returns_the_explicit_form_of_single():
    from armdyn.form import ExplicitForm

    mod = module_of(generate(toy()))
    gravity = np.array([0.0, -9.81, 0.0])
    mod.__dict__.update(_fromiter=np.fromiter, _new=object.__new__, _Form=ExplicitForm,
                        _setdict=object.__setattr__, _gravity=gravity)
    for s, q in enumerate(np.random.default_rng(5).uniform(-3, 3, (4, 2))):
        form = mod.form(q, q.tolist())
        flat = np.concatenate([form.M.ravel(), form.B.ravel(), form.C.ravel(), form.G])
        assert np.array_equal(flat, np.array(mod.single(*q))), f"sample {s}: form = single"
        assert form.M.shape == (2, 2) and form.B.shape == (2, 1), f"sample {s}: shapes"
        assert form.q is q and form.gravity is gravity, f"sample {s}: q and gravity kept"
