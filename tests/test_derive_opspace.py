"""``armdyn derive --opspace``: J, Lambda, p of the tip equal Pinocchio's; formats; refusals."""

from __future__ import annotations

import importlib.util
import json

import numpy as np
import pinocchio as pin
import pytest
import sympy as sp

import armdyn
from armdyn.symbolic.opspace import derive_opspace
from tests.helpers import REPO, assert_refused, run_armdyn

THREE = REPO / "urdf" / "three_link.toml"


def pinocchio_opspace(robot, q, rows):
    """J, Λ = (J M⁻¹ Jᵀ)⁻¹ and p = Λ J M⁻¹ G of the frame `tip`, from Pinocchio directly."""
    model = robot.model
    data = model.createData()
    M = pin.crba(model, data, q)
    M = np.triu(M) + np.triu(M, 1).T
    G = pin.rnea(model, data, q, np.zeros(model.nv), np.zeros(model.nv))
    fid = model.getFrameId("tip")
    J = pin.computeFrameJacobian(model, data, q, fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
    J = J[rows]
    Lambda = np.linalg.inv(J @ np.linalg.solve(M, J.T))
    return J, Lambda, Lambda @ J @ np.linalg.solve(M, G)


def evaluated(expr_matrix, values):
    """The matrix at ``values`` (every symbol), through sympy's lambdify (tests may exec)."""
    symbols = list(values)
    mat = sp.Matrix(expr_matrix)
    f = sp.lambdify(symbols, mat.tolist(), modules="math")
    return np.array(f(*(float(values[s]) for s in symbols)), dtype=float).reshape(mat.shape)


CASES = {
    "2-link xy (m = n, closed form)": ("two", "xy", [0, 1]),
    "3-link xy (m = 2 < n = 3)": ("three", "xy", [0, 1]),
    "3-link xyphi (m = n = 3)": ("three", "xyphi", [0, 1, 5]),
}


@pytest.mark.parametrize("case", CASES)
def test_symbolic_equals_pinocchio(case, two_link):
    which, task, rows = CASES[case]
    path = two_link if which == "two" else THREE
    robot = armdyn.load(path)
    od = derive_opspace(robot, task)
    assert od.closed == (len(rows) == robot.n), f"{case}: closed form flag"
    rng = np.random.default_rng(7)
    for _ in range(3):
        q = rng.uniform(-np.pi, np.pi, robot.n)
        values = {
            **od.parameters,
            **{sp.Symbol(f"q{i + 1}", real=True): q[i] for i in range(robot.n)},
        }
        J, Lambda, p = pinocchio_opspace(robot, q, rows)
        for name, got, expected in (
            ("J", evaluated(od.J, values), J),
            ("Lambda", evaluated(od.Lambda, values), Lambda),
            ("p", evaluated(od.p, values).ravel(), p),
        ):
            err = np.max(np.abs(got - expected)) / np.max(np.abs(expected))
            assert err <= 1e-10, f"{case}: {name} at q = {q}: relative error {err:.3g}"


def test_two_link_lambda_is_short(two_link):
    """The 2-link Λ fits on a few lines: each entry under 400 characters."""
    result = run_armdyn("derive", two_link, "--opspace", "--format", "json", "--quiet")
    assert result.returncode == 0, f"2-link json: {result.stderr}"
    data = json.loads(result.stdout)
    sizes = [len(x) for row in data["Lambda"] for x in row]
    assert max(sizes) < 400, f"2-link Lambda entries of {sizes} characters"
    assert data["J"] == [["-L1*s1 - L2*s12", "-L2*s12"], ["L1*c1 + L2*c12", "L2*c12"]], (
        f"2-link J in the course's notation: {data['J']}"
    )
    assert data["task"] == "xy" and set(data) >= {"robot", "gravity", "parameters", "p"}, (
        f"2-link json keys {sorted(data)}"
    )


def test_formats(two_link, tmp_path):
    robot = armdyn.load(two_link)
    md = run_armdyn("derive", two_link, "--opspace", "--quiet")
    assert (
        md.returncode == 0 and "Lambda11 = " in md.stdout and "Lambda21 = Lambda12" in md.stdout
    ), f"markdown: {md.stdout[:500]} {md.stderr}"
    assert "J12 = -L2*s12" in md.stdout and "p2 = " in md.stdout, "markdown: J12 and p2"
    tex = run_armdyn("derive", two_link, "--opspace", "--format", "latex", "--quiet")
    assert tex.returncode == 0 and r"\Lambda_{12} &= " in tex.stdout, f"latex: {tex.stdout[:300]}"
    assert r"\begin{align*}" in tex.stdout and "s_{12}" in tex.stdout, "latex: notation"
    out = tmp_path / "two_link_opspace.py"
    py = run_armdyn("derive", two_link, "--opspace", "--format", "python", "-o", out, "--quiet")
    assert py.returncode == 0 and out.exists(), f"python: {py.stderr}"
    spec = importlib.util.spec_from_file_location("two_link_opspace", out)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    q = np.array([0.4, -1.1])
    got = module.operational_space(list(q))
    J, Lambda, p = pinocchio_opspace(robot, q, [0, 1])
    for name, expected in (("J", J), ("Lambda", Lambda), ("p", p)):
        err = np.max(np.abs(np.array(got[name]) - expected)) / np.max(np.abs(expected))
        assert err <= 1e-10, f"python module: {name} relative error {err:.3g}"
    toml = run_armdyn("derive", two_link, "--opspace", "--format", "toml", "--quiet")
    assert toml.returncode == 0 and 'task = "xy"' in toml.stdout, f"toml: {toml.stdout[:300]}"


@pytest.mark.parametrize(
    ("args", "needles"),
    [
        (["urdf/three_link.urdf", "--opspace"], ["planar parameter files", "allowed"]),
        (["--opspace", "--task", "pose"], ["task 'pose'", "allowed: xy, xyphi"]),
        (["--opspace", "--task", "xyz"], ["task 'xyz'", "allowed: xy, xyphi"]),
        (["--task", "xy"], ["--task is for --opspace only"]),
        (["ONE", "--opspace"], ["task xy has 2 rows", "allowed: "]),
        (["ONE", "--opspace", "--task", "xyphi"], ["task xyphi has 3 rows"]),
    ],
    ids=["urdf robot", "pose", "unknown task", "task without opspace", "1-link xy", "1-link xyphi"],
)
def test_refused(args, needles, tmp_path):
    one = tmp_path / "one.toml"
    one.write_text("[[links]]\nL = 1.0\nr = 0.5\nm = 1.0\nIzz = 0.1\n", encoding="utf-8")
    argv = [str(one) if a == "ONE" else a for a in args]
    result = run_armdyn("derive", *argv)
    assert_refused(result, *needles, case=" ".join(args))
    assert result.stdout == "", f"{args}: printed {result.stdout[:200]!r}"


@pytest.mark.parametrize(
    ("which", "task"), [("two", None), ("three", None), ("three", "xyphi")], ids=str
)
def test_json_feeds_back_into_check(which, task, two_link, tmp_path):
    path = two_link if which == "two" else THREE
    out = tmp_path / "opspace.json"
    extra = ["--task", task] if task else []
    derived = run_armdyn("derive", path, "--opspace", *extra, "--format", "json", "-o", out)
    assert derived.returncode == 0, f"{which} {task}: derive {derived.stderr}"
    checked = run_armdyn("check", path, "--solution", out, *extra, "--samples", "8", "--json")
    assert checked.returncode == 0, (
        f"{which} {task}: check {checked.stdout[-2000:]} {checked.stderr}"
    )
    result = json.loads(checked.stdout)
    names = {e["entry"] for e in result["entries"]}
    m = 3 if task == "xyphi" else 2
    n = armdyn.load(path).n
    assert len(names) == m * n + m * m + m, f"{which} {task}: entries {sorted(names)}"
    assert {"J11", "Lambda12", "p1"} <= names and result["ok"], f"{which} {task}: {sorted(names)}"
