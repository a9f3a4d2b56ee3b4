"""The explorer's JavaScript closed form (armdyn.codegen.js), run with Node against Pinocchio.

Every robot kind the explorer takes (planar parameter files, DH tables, URDF files, erd:
robots) is printed from :func:`armdyn.codegen.closed.closed_form_graph` and evaluated by
Node; M, B, C, G are compared with Pinocchio's CRBA, Coriolis matrix and gravity called
here, relative to the largest magnitude of each term.
"""

from __future__ import annotations

import json
import math
import os
import re
import shutil
import subprocess

import numpy as np
import pinocchio as pin
import pytest

import armdyn
from armdyn.codegen.closed import closed_form_graph
from armdyn.codegen.evaluate import evaluate
from armdyn.codegen.graph import ZERO, GraphBuilder, GraphError
from armdyn.codegen.js import JsCode, closed_form_js, function_source
from armdyn.dynamics.form import pairs
from armdyn.robot.params import random_arm
from tests.helpers import REPO

NODE = shutil.which("node")
REL = 1e-10
ALLOWED = {"w", "q", "out", "e", "Math.pow"} | {
    f"Math.{f}" for f in ("cos", "sin", "sqrt", "abs", "cosh", "sinh")
}


def run_js(code: JsCode, qs: np.ndarray, fill: float = 0.0) -> np.ndarray:
    """Evaluate the generated function with Node at each row of ``qs`` (``out`` prefilled)."""
    if NODE is None:
        if os.environ.get("ARMDYN_CI") == "1":
            pytest.fail("the JavaScript closed form's tests need Node under ARMDYN_CI=1")
        pytest.skip("node is not installed")
    script = (
        f"const f = ({code.source});\n"
        f"const w = new Float64Array({code.rows}), out = new Float64Array({code.size});\n"
        f"const qs = {json.dumps(np.asarray(qs, float).tolist())};\n"
        f"console.log(JSON.stringify(qs.map(q => {{ out.fill({fill!r}); f(q, w, out); "
        "return Array.from(out); })));\n"
    )
    res = subprocess.run([NODE, "-"], input=script, capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, f"node: {res.stderr[:2000]}"
    return np.array(json.loads(res.stdout), dtype=float)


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


def assert_terms_equal(case: str, got: np.ndarray, robot, qs: np.ndarray) -> None:
    """Assert each row of ``got`` is Pinocchio's M, B, C, G at that row of ``qs``."""
    n, p = robot.n, len(pairs(robot.n))
    bounds = np.cumsum([0, n * n, n * p, n * n, n])
    assert got.shape == (len(qs), bounds[-1]), f"{case}: out has shape {got.shape}"
    for row, q in zip(got, qs):
        for term, want, a, b in zip("MBCG", pinocchio_terms(robot, q), bounds, bounds[1:]):
            want = np.ravel(want)
            scale = max(np.max(np.abs(want), initial=0.0), 1.0)
            err = np.max(np.abs(row[a:b] - want), initial=0.0)
            assert err <= REL * scale, f"{case}: {term} at q={q.tolist()} off by {err:.3e}"
        assert np.max(np.abs(row[: n * n])) > 0.0, f"{case}: M is all zero at q={q.tolist()}"


def check_robot(case: str, robot, seed: int) -> JsCode:
    code = closed_form_js(robot)
    assert code.n == robot.n, f"{case}: n = {code.n}"
    qs = np.random.default_rng(seed).uniform(-np.pi, np.pi, (5, robot.n))
    assert_terms_equal(case, run_js(code, qs), robot, qs)
    return code


@pytest.mark.parametrize("n", range(1, 7))
def test_planar_parameter_files_equal_pinocchio(n):
    robot = armdyn.load(random_arm(n, seed=40 + n))
    check_robot(f"random_arm({n}, seed={40 + n})", robot, n)


def test_planar_arm_with_tilted_gravity_equals_pinocchio():
    robot = armdyn.load(None, gravity=(1.5, -9.81, 0.25))
    check_robot("default arm, gravity (1.5, -9.81, 0.25)", robot, 11)


@pytest.mark.parametrize("name", ["stanford.toml", "puma560.toml", "puma560_mdh.toml"])
def test_dh_tables_equal_pinocchio(name):
    check_robot(f"urdf/{name}", armdyn.load(str(REPO / "urdf" / name)), 21)


@pytest.mark.parametrize("name", ["urdf/three_link.urdf", "erd:ur5", "erd:double_pendulum"])
def test_urdf_and_erd_robots_equal_pinocchio(name):
    robot = armdyn.load(str(REPO / name) if name.startswith("urdf/") else name)
    check_robot(name, robot, 7)


def test_source_holds_only_slots_numbers_and_math():
    graph = closed_form_graph(armdyn.load("erd:ur5"))
    code = function_source(graph)
    assert code.source.startswith("function (q, w, out) {\n"), "erd:ur5: header"
    assert code.source.endswith("\n}"), "erd:ur5: the function's end"
    body = code.source.split("{", 1)[1].rsplit("}", 1)[0]
    words = set(re.findall(r"[A-Za-z_][A-Za-z_0-9.]*", body))
    assert words <= ALLOWED, f"erd:ur5: unexpected names {sorted(words - ALLOWED)}"
    for line in body.strip().splitlines():
        assert re.fullmatch(r"(w|out)\[\d+\] = [^;]+;", line), f"erd:ur5: statement {line!r}"
    numbers = [op[1] for op in graph.ops if op[0] == "num"]
    assert numbers, "erd:ur5: the graph holds no numbers"
    for x in numbers:
        text = repr(x) if x >= 0 else f"({x!r})"
        assert text in code.source, f"erd:ur5: the number {x!r} is not printed as {text}"
    bound = sum(op[0] not in ("in", "num") for op in graph.ops)
    assert 0 < code.rows <= bound // 4, f"erd:ur5: {code.rows} slots for {bound} operations"


def test_input_names_never_reach_the_text():
    hostile = "</script><script>alert(1)</script>"
    g = GraphBuilder([hostile, "q2'); alert(2); ('"])
    node = g.mul(g.unary("cos", g.input(0)), g.input(1))
    code = function_source(g.graph([node] * 12))
    for word in ("script", "alert", "q2"):
        assert word not in code.source, f"hostile inputs: {word!r} reached {code.source!r}"


def test_every_operation_and_number_runs_as_the_evaluator_does():
    g = GraphBuilder(["q1", "q2"])
    q1, q2 = g.input(0), g.input(1)
    value = 0.1234567890123456789
    nodes = [
        g.scale(value, g.mul(g.unary("cos", q1), g.mul(g.unary("cos", q1), g.unary("cos", q1)))),
        g.unary("sqrt", g.add(g.mul(q2, q2), g.num(1.0))),
        g.pow(g.unary("abs", q2), g.num(1.5)),
        g.div(g.num(1.0), q2),
        g.sub(g.unary("cosh", q1), g.unary("sinh", q2)),
        g.unary("neg", g.mul(g.num(-2.5e-300), q1)),
        g.scale(1.5e300, g.unary("sin", q2)),
        g.num(-0.75),
        q1,
    ]
    outputs = nodes + [ZERO] * (12 - len(nodes))
    graph = g.graph(outputs)
    code = function_source(graph)
    assert repr(value) in code.source, f"{value!r} not printed in full: {code.source}"
    assert "Math.pow(" in code.source and "Math.abs(" in code.source, code.source
    qs = np.array([[0.3, 1.7], [-2.9, -0.4], [1.1, 3.0]])
    got = run_js(code, qs, fill=7.0)
    want = evaluate(graph, [qs[:, 0], qs[:, 1]], (len(qs),)).T
    for row, (g_row, w_row) in enumerate(zip(got, want)):
        for k in range(len(nodes)):
            assert g_row[k] == pytest.approx(w_row[k], rel=1e-15, abs=0.0), (
                f"operation {k} at q={qs[row].tolist()}: node {g_row[k]!r}, numpy {w_row[k]!r}"
            )
        assert np.all(g_row[len(nodes) :] == 7.0), f"ZERO outputs were written: {g_row}"
    assert got[0, 0] == pytest.approx(value * math.cos(0.3) ** 3, rel=1e-15), "k cos(q1)^3"
    assert got[0, 3] == pytest.approx(1 / 1.7, rel=1e-15), "1/q2"


def test_non_finite_numbers_are_refused():
    for bad in (math.inf, -math.inf, math.nan):
        g = GraphBuilder(["q1"])
        node = g.add(g.num(bad), g.input(0))
        with pytest.raises(GraphError, match="cannot be printed"):
            function_source(g.graph([node] * 3))


def test_sizes_are_checked():
    g = GraphBuilder(["q1", "q2"])
    with pytest.raises(ValueError, match="size 5 does not fit n = 2"):
        function_source(g.graph([g.unary("cos", g.input(0))] * 5))
    with pytest.raises(ValueError, match="size 5 does not fit n = 2"):
        JsCode(n=2, rows=3, size=5, source="")
    with pytest.raises(ValueError, match="-1 workspace rows"):
        JsCode(n=1, rows=-1, size=3, source="")


def test_explorer_page_embeds_the_printed_graph():
    from armdyn.viz.explore import Explorer

    robot = armdyn.load(str(REPO / "urdf" / "stanford.toml"))
    explorer = Explorer(robot)
    code = closed_form_js(robot)
    assert explorer.code == code, "urdf/stanford.toml: the explorer's code is not js.py's"
    html = explorer.html()
    assert f"const closedForm = ({code.source});" in html, "stanford: closed form not embedded"
    assert f'"rows":{code.rows},"size":{code.size}' in html, "stanford: rows/size not in data"
