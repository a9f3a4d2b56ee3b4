"""Renderings of a derivation: solution-syntax round trip, markdown, LaTeX, python, TOML."""

import importlib.util
import shutil
import subprocess
import tomllib

import numpy as np
import pytest
import sympy as sp
from sympy.parsing.sympy_parser import parse_expr

import armdyn
from armdyn.codegen.numpy_ import derivation_module
from armdyn.robot.params import random_arm
from armdyn.symbolic import formats
from armdyn.symbolic.derivation import derive
from armdyn.symbolic.notation import allowed_names, known_symbol, symbol
from tests.helpers import run_armdyn


def parse_back(text, n):
    """Parse our own output (tests only) with every name looked up in armdyn.symbolic.notation."""
    import re

    names = set(re.findall(r"(?<![0-9.])[A-Za-z_][A-Za-z_0-9]*", text)) - {"sin", "cos"}
    local = {"sin": sp.sin, "cos": sp.cos}
    for name in names:
        value = known_symbol(name, n)
        assert value is not None, f"'{name}' is not a solution-file name ({allowed_names(n)})"
        local[name] = value
    return parse_expr(
        text,
        local_dict=local,
        global_dict={"Integer": sp.Integer, "Float": sp.Float, "Rational": sp.Rational},
    )


@pytest.fixture(scope="module")
def three_link():
    return derive("urdf/three_link.toml")


@pytest.fixture(scope="module")
def ur5():
    return derive("erd:ur5")


def test_solution_syntax_round_trip_symbolic(three_link):
    d = three_link
    for name in "MBCG":
        for expr in getattr(d, name):
            text = formats.to_solution_syntax(expr, d.n)
            assert sp.simplify(parse_back(text, d.n) - expr) == 0, f"3-link {name}: {text}"


def test_solution_syntax_round_trip_numbers(ur5):
    d = ur5
    q = np.random.default_rng(2).uniform(-3, 3, d.n)
    at = dict(zip(d.q, q))
    for name in "MG":
        for expr in getattr(d, name):
            text = formats.to_solution_syntax(expr, d.n)
            back = parse_back(text, d.n)
            a, b = float(back.evalf(subs=at)), float(expr.evalf(subs=at))
            assert abs(a - b) <= 1e-12 * max(1.0, abs(b)), f"ur5 {name}: {a} != {b}"


@pytest.mark.parametrize(
    "expr,text",
    [
        (sp.cos(symbol("q1") + symbol("q2")), "c12"),
        (sp.sin(symbol("q2") + symbol("q3") + symbol("q1")), "s123"),
        (sp.cos(2 * symbol("q1")), "cos(2*q1)"),
        (symbol("L1") ** sp.Rational(1, 2), "L1**(1/2)"),
        (sp.Float(0.1) * symbol("q2"), "0.1*q2"),
        (symbol("r3") * symbol("L2") * symbol("m3") * sp.sin(symbol("q3")), "m3*L2*r3*s3"),
        (
            -symbol("g") * symbol("r3") * symbol("m3") * sp.cos(symbol("q1") + symbol("q2")),
            "-m3*r3*c12*g",
        ),
    ],
)
def test_solution_syntax_shorthands(expr, text):
    assert formats.to_solution_syntax(expr, 3) == text, f"{expr}: printed wrongly"


L1, L2, m1, r3, g = (symbol(x) for x in ("L1", "L2", "m1", "r3", "g"))


@pytest.mark.parametrize(
    "expr",
    [
        L2 * m1 / (2 * r3),
        -sp.Rational(3, 4) * L1 * sp.cos(symbol("q2")),
        g / (m1 * L1**2),
        sp.Float(-2.5) * L1 * (L2 + r3) ** 3 / (L1 + m1),
        -(L1 + L2) * (r3 - m1) ** -2 * sp.sin(symbol("q1") + symbol("q3")),
        sp.Rational(1, 3) * m1,
    ],
)
def test_products_print_in_the_seed_order_and_read_back(expr):
    text = formats.to_solution_syntax(expr, 3)
    back = parse_back(text, 3)
    assert sp.simplify(back - expr) == 0, f"{expr}: printed as {text!r}, read back as {back}"


def test_markdown_reads_like_the_solution_set(three_link):
    text = formats.to_markdown(three_link)
    headings = [line for line in text.splitlines() if line.startswith("## ")]
    assert headings == [
        "## M(q): kinetic energy matrix, entries m_ij [kg·m²]",
        "## B(q): Coriolis matrix, entries 2b_ijk (j < k) [kg·m²]",
        "## C(q): centrifugal matrix, entries b_ijj [kg·m²]",
        "## G(q): gravity vector, entries G_i [N·m]",
    ], f"markdown: headings {headings}"
    for piece in (
        "m21 = m12",
        "2b_112 = ",
        "b_122 = ",
        "G1 = ",
        "c23",
        "s23",
        "c123",
        "gravity: (0, -9.81, 0) m/s²",
        "three_link",
    ):
        assert piece in text, f"markdown: {piece!r} missing"
    body = text.split("## M(q)", 1)[1]
    assert "cos(" not in body and "sin(" not in body, "markdown: shorthands expected"


def test_latex_fragments_balanced(three_link):
    text = formats.to_latex(three_link)
    depth = 0
    for ch in text:
        depth += {"{": 1, "}": -1}.get(ch, 0)
        assert depth >= 0, "latex: a } closes nothing"
    assert depth == 0, "latex: unbalanced braces"
    assert text.count(r"\begin{align*}") == text.count(r"\end{align*}") == 4, "latex: aligns"
    assert "c_{23}" in text and "I_{zz_{1}}" in text, "latex: seed notation expected"


def test_latex_compiles(three_link, tmp_path):
    tex = shutil.which("pdflatex") or shutil.which("latex")
    if tex is None:
        pytest.skip("neither pdflatex nor latex is installed")
    doc = tmp_path / "d.tex"
    doc.write_text(
        "\\documentclass{article}\\usepackage{amsmath}\\usepackage[utf8]{inputenc}"
        "\\begin{document}\n" + formats.to_latex(three_link) + "\\end{document}\n"
    )
    run = subprocess.run(
        [tex, "-interaction=nonstopmode", doc.name], cwd=tmp_path, capture_output=True, timeout=120
    )
    assert run.returncode == 0, f"latex did not compile: {run.stdout[-500:]}"


def test_latex_of_sines_without_a_shorthand(tmp_path):
    """A DH arm's entries hold cos(2*q2 + …), which has no c/s shorthand: sympy's \\cos
    prints it (it recursed into the shorthand printer, a RecursionError, for the
    Stanford arm and this 2-joint arm)."""
    from armdyn.robot.dh import random_dh_arm

    d = derive(armdyn.load(random_dh_arm(2, 0, "dh")))
    plain = [
        f
        for e in (*d.M, *d.C, *d.G)
        for f in sp.preorder_traversal(e)
        if isinstance(f, (sp.sin, sp.cos)) and formats.shorthand_name(f, d.n) is None
    ]
    assert plain, "random DH arm (2, 0): an entry with a sine or cosine of no shorthand"
    text = formats.to_latex(d)
    for kind in sorted({type(f).__name__ for f in plain}):  # cos, sin or both
        assert rf"\{kind}{{\left(" in text, f"latex: sympy's \\{kind} of the entries"
    assert text.count("{") == text.count("}"), "latex: balanced braces"
    run = run_armdyn(
        "derive", "urdf/stanford.toml", "--format", "latex", "-o", str(tmp_path / "s.tex")
    )
    assert run.returncode == 0 and "latex, stanford" in run.stdout, f"stanford: {run.stderr}"


def _import_module(source, path):
    path.write_text(source)
    spec = importlib.util.spec_from_file_location(path.stem, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize("robot", ["urdf/three_link.toml", "random5", "erd:ur5"])
def test_python_module_matches_pinocchio(robot, tmp_path):
    rob = armdyn.load(random_arm(5, seed=11) if robot == "random5" else robot)
    source = derivation_module(derive(rob))
    assert "import armdyn" not in source and "sympy" not in source, f"{robot}: imports"
    mod = _import_module(source, tmp_path / "generated_form.py")
    q = np.random.default_rng(4).uniform(-np.pi, np.pi, (20, rob.n))
    ref = armdyn.explicit_form(rob, q)
    got = mod.explicit_form(q)
    for name, a, b in zip("MBCG", got, (ref.M, ref.B, ref.C, ref.G)):
        err = np.abs(a - b).max(initial=0) / max(np.abs(b).max(initial=0), 1e-300)
        assert a.shape == b.shape and err < 1e-10, f"{robot}: {name} err {err:.2e}"
    single = mod.explicit_form(q[0])
    assert np.allclose(single[0], ref.M[0], rtol=1e-12, atol=0), f"{robot}: single q M"
    assert mod.N == rob.n and mod.GRAVITY == tuple(rob.gravity), f"{robot}: header"


def test_python_module_overrides(tmp_path):
    arm = random_arm(3, seed=8)
    mod = _import_module(derivation_module(derive(arm)), tmp_path / "arm3.py")
    assert set(mod.PARAMETERS) >= {"L1", "r2", "m3", "Izz1", "g"}, "PARAMETERS names"
    heavier = armdyn.robot.params.Arm(
        links=(
            arm.links[0].__class__(
                L=arm.links[0].L, r=arm.links[0].r, m=2 * arm.links[0].m, Izz=arm.links[0].Izz
            ),
            *arm.links[1:],
        ),
        gravity=arm.gravity,
    )
    q = np.random.default_rng(0).uniform(-1, 1, (5, 3))
    M = mod.explicit_form(q, m1=2 * arm.links[0].m)[0]
    ref = armdyn.explicit_form(heavier, q).M
    assert np.allclose(M, ref, rtol=1e-10, atol=0), "override m1: M differs from Pinocchio"
    with pytest.raises(TypeError, match="unknown parameters"):
        mod.explicit_form(q, mass=1.0)


def test_toml_and_json_solution(three_link):
    data = tomllib.loads(formats.to_toml(three_link))
    assert len(data["M"]) == 3 and len(data["B"][0]) == 3 and len(data["G"]) == 3, "toml"
    js = formats.to_json(three_link)
    assert js["M"] == data["M"] and js["G"] == data["G"], "toml and json disagree"
    assert js["robot"] == "three_link" and js["gravity"] == [0.0, -9.81, 0.0], "json header"
