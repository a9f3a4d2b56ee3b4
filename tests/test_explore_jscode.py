"""The JavaScript closed form (armdyn.symbolic.jscode), run with Node against Pinocchio."""

from __future__ import annotations

import json
import os
import shutil
import subprocess

import numpy as np
import pinocchio as pin
import pytest
import sympy as sp

import armdyn
from armdyn.form import pairs
from armdyn.params import random_arm
from armdyn.symbolic.derivation import derive
from armdyn.symbolic.jscode import JsCode, closed_form_js, function_source, output_index
from armdyn.symbolic.notation import q_symbols

NODE = shutil.which("node")


def run_js(code: JsCode, qs: np.ndarray) -> np.ndarray:
    """Evaluate the generated function with Node at each row of ``qs``."""
    if NODE is None:
        if os.environ.get("ARMDYN_CI") == "1":
            pytest.fail("jscode tests need Node under ARMDYN_CI=1")
        pytest.skip("node is not installed")
    script = (
        f"const f = ({code.source});\n"
        f"const w = new Float64Array({code.rows}), out = new Float64Array({code.size});\n"
        f"const qs = {json.dumps(qs.tolist())};\n"
        "console.log(JSON.stringify(qs.map(q => { out.fill(0); f(q, w, out); "
        "return Array.from(out); })));\n"
    )
    res = subprocess.run([NODE, "-e", script], capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, f"node: {res.stderr[:2000]}"
    return np.array(json.loads(res.stdout))


def pinocchio_terms(robot, q):
    """M, B, C, G straight from Pinocchio (CRBA, Coriolis with unit rates, gravity)."""
    model, data = robot.model, robot.model.createData()
    n = robot.n
    M = pin.crba(model, data, q)
    M = np.triu(M) + np.triu(M, 1).T
    b = np.zeros((n, n, n))  # b[i, j, k] = C(q, e_k)[i, j]
    for k in range(n):
        b[:, :, k] = pin.computeCoriolisMatrix(model, data, q, np.eye(n)[k])
    B = np.array([[2 * b[i, j, k] for j, k in pairs(n)] for i in range(n)]).reshape(n, -1)
    C = np.array([[b[i, j, j] for j in range(n)] for i in range(n)])
    G = pin.computeGeneralizedGravity(model, data, q)
    return M, B, C, G


def assert_terms_equal(case, got, robot, qs, rel=1e-10):
    n, p = robot.n, len(pairs(robot.n))
    bounds = np.cumsum([0, n * n, n * p, n * n, n])
    for row, q in zip(got, qs):
        for term, want, a, b in zip("MBCG", pinocchio_terms(robot, q), bounds, bounds[1:]):
            want = np.ravel(want)
            scale = max(np.max(np.abs(want), initial=0.0), 1.0)
            err = np.max(np.abs(row[a:b] - want), initial=0.0)
            assert err <= rel * scale, f"{case}: {term} at q={q.tolist()} off by {err:.3e}"


@pytest.mark.parametrize("n", range(1, 7))
def test_random_arms_equal_pinocchio(n):
    robot = armdyn.load(random_arm(n, seed=40 + n))
    code = closed_form_js(derive(robot))
    qs = np.random.default_rng(n).uniform(-np.pi, np.pi, (5, n))
    assert_terms_equal(f"random_arm({n}, seed={40 + n})", run_js(code, qs), robot, qs)


@pytest.mark.parametrize("name", ["erd:ur5", "erd:double_pendulum"])
def test_erd_robots_equal_pinocchio(name):
    robot = armdyn.load(name)
    code = closed_form_js(derive(robot))
    qs = np.random.default_rng(7).uniform(-np.pi, np.pi, (5, robot.n))
    assert_terms_equal(name, run_js(code, qs), robot, qs)


def test_source_holds_only_workspace_numbers_and_math():
    code = closed_form_js(derive(armdyn.load(random_arm(4, seed=3))))
    body = code.source.split("{", 1)[1].rsplit("}", 1)[0]
    words = set(__import__("re").findall(r"[A-Za-z_][A-Za-z_0-9.]*", body))
    allowed = {"w", "q", "out", "Math.cos", "Math.sin", "Math.tan", "Math.sqrt", "Math.pow", "e"}
    assert words <= allowed, f"random_arm(4): unexpected names {sorted(words - allowed)}"
    assert code.source.startswith("function (q, w, out) {"), "random_arm(4): header"


def test_floats_keep_all_digits_and_powers_become_products():
    q1, q2 = q_symbols(2)
    x = sp.Symbol("x0")
    value = 0.1234567890123456789
    defs = [
        (
            x,
            sp.Float(value) * sp.cos(q1) ** 3
            + sp.sqrt(q2**2 + 1)
            + q2 ** sp.Rational(3, 2)
            + 1 / q2,
        )
    ]
    code = function_source((q1, q2), defs, [("G[:, 1]", x), ("M[:, 0, 1]", -q1 / 3)])
    assert repr(value) in code.source, f"float printed as {code.source}"
    assert (
        "w[2]*w[2]*w[2]" in code.source.replace("Math.cos(w[0])", "w[2]")
        or "Math.cos(w[0])*Math.cos(w[0])*Math.cos(w[0])" in code.source
    ), code.source
    q = np.array([[0.3, 1.7]])
    got = run_js(code, q)[0]
    want = value * np.cos(0.3) ** 3 + np.sqrt(1.7**2 + 1) + 1.7**1.5 + 1 / 1.7
    assert got[output_index("G[:, 1]", 2)] == pytest.approx(want, rel=1e-15), "G2"
    assert got[1] == pytest.approx(-0.1, rel=1e-15), "m12 = -q1/3"
    assert np.count_nonzero(got) == 2, f"entries not written must stay 0: {got}"


def test_output_index_matches_the_layout_of_single():
    n, p = 3, 3
    assert output_index("M[:, 1, 2]", n) == 5, "m23"
    assert output_index("B[:, 2, 0]", n) == n * n + 2 * p, "2b_312"
    assert output_index("C[:, 0, 1]", n) == n * n + n * p + 1, "b_122"
    assert output_index("G[:, 2]", n) == 2 * n * n + n * p + 2, "G3"
    for bad in ("M[:, 3, 0]", "G[:, 0, 1]", "X[:, 0]", "B[:, 0, 3]"):
        with pytest.raises(ValueError, match="target"):
            output_index(bad, n)


def test_undefined_symbols_functions_and_non_finite_numbers_are_refused():
    (q1,) = q_symbols(1)
    with pytest.raises(ValueError, match="'secret' is used before it is defined"):
        function_source((q1,), [], [("G[:, 0]", sp.Symbol("secret") * q1)])
    with pytest.raises(ValueError, match="function exp is not one of"):
        function_source((q1,), [], [("G[:, 0]", sp.exp(q1))])
    with pytest.raises(ValueError, match="not finite"):
        function_source((q1,), [], [("G[:, 0]", sp.Float("inf") + q1)])


def test_jscode_checks_its_sizes():
    with pytest.raises(ValueError, match="size 5 does not fit n = 2"):
        JsCode(n=2, rows=3, size=5, source="")
