"""Generated source (armdyn.symbolic.codegen): printing, CSE and layout, vs direct evaluation."""

from __future__ import annotations

import ast
import math
import re
from dataclasses import dataclass

import numpy as np
import pytest
import sympy as sp
from conftest import entry_data, seal_entry

from armdyn.engine.loader import load_closed_form
from armdyn.errors import ModelError
from armdyn.symbolic.codegen import batch_lines, module_source
from armdyn.symbolic.notation import q_symbols

A_VALUE, G_VALUE = 0.1234567890123456789, -9.81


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
    gravity: tuple = (0.0, G_VALUE, 0.0)


def toy(name="toy"):
    q1, q2 = q_symbols(2)
    a, g = sp.Symbol("a"), sp.Symbol("g")
    M = sp.Matrix([[a + sp.cos(q2) ** 2, sp.sin(q1 + q2) / 3], [sp.sin(q1 + q2) / 3, a]])
    B = sp.Matrix([[-2 * sp.sin(q2) * sp.cos(q2)], [sp.Rational(1, 7)]])
    C = sp.Matrix([[0, sp.sin(q2) ** 3], [sp.cos(q1) * sp.sin(q2), 0]])
    G = sp.Matrix([g * sp.cos(q1), g * sp.cos(q1 + q2) ** 4])
    return Toy(2, (q1, q2), M, B, C, G, {a: A_VALUE, g: G_VALUE}, name)


def expected(q1, q2, a=A_VALUE, g=G_VALUE):
    s12 = math.sin(q1 + q2) / 3
    return (
        [a + math.cos(q2) ** 2, s12, s12, a],
        [-2 * math.sin(q2) * math.cos(q2), 1 / 7],
        [0.0, math.sin(q2) ** 3, math.cos(q1) * math.sin(q2), 0.0],
        [g * math.cos(q1), g * math.cos(q1 + q2) ** 4],
    )


@pytest.mark.parametrize("trig", ["tangent", "sincos"])
@pytest.mark.parametrize("numbers", [True, False], ids=["numbers", "names"])
def test_single_batch_and_explicit_form_equal_direct_evaluation(numbers, trig):
    mod = load_closed_form(module_source(toy(), numbers=numbers, trig=trig))
    Q = np.vstack(
        [
            np.random.default_rng(1).uniform(-3, 3, (7, 2)),  # and tan(q/2) → ±∞:
            [[np.pi, -np.pi], [3 * np.pi, 0.5], [1e6, -2e5], [np.pi / 2, 7.0]],
        ]
    )
    m = len(Q)
    M, B, C, G = np.zeros((m, 2, 2)), np.zeros((m, 2, 1)), np.zeros((m, 2, 2)), np.zeros((m, 2))
    mod.batch(Q, M, B, C, G)
    whole = mod.namespace["explicit_form"](Q)
    for s, (q1, q2) in enumerate(Q):
        want = np.concatenate([np.ravel(x) for x in expected(q1, q2)])
        flat = np.array(mod.single(q1, q2))
        assert np.allclose(flat, want, rtol=1e-14, atol=1e-15), f"{numbers=}: single, sample {s}"
        got = np.concatenate([M[s].ravel(), B[s].ravel(), C[s].ravel(), G[s]])
        assert np.allclose(got, want, rtol=1e-13, atol=1e-14), f"{numbers=}: batch, sample {s}"
        assert M[s, 1, 0] == M[s, 0, 1], f"{numbers=}, sample {s}: M symmetric exactly"
        one = mod.namespace["explicit_form"](Q[s])
        for k, (x, y) in enumerate(zip(one, whole)):
            assert np.array_equal(x, y[s]), f"{numbers=}, sample {s}: explicit_form term {k}"


def test_names_mode_takes_overrides():
    ns = load_closed_form(module_source(toy(), numbers=False)).namespace
    assert ns["PARAMETERS"] == {"a": A_VALUE, "g": G_VALUE}, "PARAMETERS by name"
    q = np.array([0.3, -1.2])
    M, B, C, G = ns["explicit_form"](q, a=2.0, g=-1.62)
    want = expected(*q, a=2.0, g=-1.62)
    assert np.allclose(M.ravel(), want[0], rtol=1e-14), "override of a"
    assert np.allclose(G, want[3], rtol=1e-14), "override of g"
    with pytest.raises(TypeError, match="unknown parameters \\['b'\\]"):
        ns["explicit_form"](q, b=1.0)
    with pytest.raises(ValueError, match="q has shape"):
        ns["explicit_form"](np.zeros(3))


def test_source_is_plain_python_with_exact_numbers():
    source = module_source(toy())
    tree = ast.parse(source)
    imports = [node for node in ast.walk(tree) if isinstance(node, (ast.Import, ast.ImportFrom))]
    names = sorted(getattr(node, "module", None) or node.names[0].name for node in imports)
    assert names == ["math", "numpy"], f"imports only math and numpy: {names}"
    assert "0.12345678901234568" in source, "parameter printed with 17 significant digits"
    mod = load_closed_form(source)
    assert mod.n == 2 and mod.rows >= 1, "module constants"
    assert mod.gravity == (0.0, G_VALUE, 0.0), "GRAVITY"
    assert mod.namespace["ROBOT"] == "toy", "a name of the name rule is kept as a literal"
    body = source.split("def batch", 1)[1].split("def explicit_form", 1)[0]
    rows = {int(k) for k in re.findall(r"\bw(\d+)\b", body)}
    assert rows == set(range(mod.rows)), f"N_ROWS counts the workspace rows: {sorted(rows)}"


def test_batch_builds_angle_sums_from_one_tangent_per_joint():
    lines, _ = batch_lines(toy())
    calls = re.findall(r"_np\.(cos|sin|tan)\(", "\n".join(lines))
    assert calls == ["tan", "tan"], f"one tangent per joint (n = 2), got {calls}"


def test_batch_for_compiled_code_takes_each_joints_cos_and_sin():
    lines, _ = batch_lines(toy(), trig="sincos")
    calls = re.findall(r"_np\.(cos|sin|tan)\(", "\n".join(lines))
    assert sorted(calls) == ["cos", "cos", "sin", "sin"], f"cos and sin per joint, got {calls}"
    with pytest.raises(ValueError, match="trig='sine'; allowed: tangent, sincos"):
        module_source(toy(), trig="sine")


def test_batch_allocates_nothing_per_operation():
    lines, _ = batch_lines(toy())
    body = [line.strip() for line in lines[6:]]
    for line in body:
        ok = (
            re.fullmatch(r"_np\.\w+\(.*, out=(w\d+|[MBCG]\[.*\])\)", line)
            or re.fullmatch(r"_np\.copyto\((w\d+|[MBCG]\[.*\]), w\d+\)", line)
            or re.fullmatch(r"[MBCG]\[[^]]*\] = (w\d+|-?[\d.e-]+)", line)
        )
        assert ok, f"every statement writes into the workspace or an output: {line!r}"


def test_batch_skips_zero_entries_and_writes_the_rest_in_place():
    batch = "\n".join(batch_lines(toy())[0])
    assert "C[:, 0, 0]" not in batch and "C[:, 1, 1]" not in batch, "zero entries skipped"
    assert "out=M[:, 0, 0]" in batch, "an Add entry is written by its last ufunc"
    assert "B[:, 1, 0] = 0.14285714285714285" in batch, "a constant entry is assigned"


def test_a_name_outside_the_name_rule_is_not_written():
    source = module_source(toy('x"""; __import__("os").system("touch PWNED"); """#'))
    assert "PWNED" not in source and "__import__" not in source, "the name is left out"
    assert load_closed_form(source).namespace["ROBOT"] is None, "ROBOT = None instead"


@pytest.mark.parametrize("bad", ["__import__", "os.system", "a b", "x_1"])
def test_symbols_that_are_not_armdyns_names_are_refused(bad):
    d = toy()
    d.parameters = {sp.Symbol(bad): 1.0}
    d.G = sp.Matrix([sp.Symbol(bad), 0])
    with pytest.raises(ModelError, match="not one of armdyn's symbol names"):
        module_source(d, numbers=False)
    with pytest.raises(ModelError, match="unknown symbol"):
        module_source(
            Toy(2, d.q, d.M.subs(sp.Symbol("a"), sp.Symbol(bad)), d.B, d.C, sp.Matrix([0, 0]), {})
        )


HOSTILE_NAME = 'x"""; __import__("os").system("touch PWNED"); """#'
TRICKS = ["'''", '"""', "\\\\", "\n", "#", "\x00", "\u2028"]


@pytest.mark.parametrize("trick", TRICKS, ids=[repr(t) for t in TRICKS])
def test_generated_source_has_only_the_expected_nodes(trick):
    source = module_source(toy(f"arm{trick}{HOSTILE_NAME}"), numbers=False)
    tree = ast.parse(source)
    strings = [
        n.value for n in ast.walk(tree) if isinstance(n, ast.Constant) and isinstance(n.value, str)
    ]
    assert not any("PWNED" in s or trick in s for s in strings if trick not in "#\n"), (
        f"{trick!r}: no user text in any string literal"
    )
    assert "PWNED" not in source, f"{trick!r}: the name is not in the source"
    calls = {
        n.func.id
        for n in ast.walk(tree)
        if isinstance(n, ast.Call) and isinstance(n.func, ast.Name)
    }
    assert calls <= {
        "cos",
        "sin",
        "tan",
        "sqrt",
        "len",
        "sorted",
        "set",
        "dict",
        "batch",
        "TypeError",
        "ValueError",
        "tuple",
        "float",
    }, f"{trick!r}: calls {calls}"
    load_closed_form(source)  # the loader's own check of every node


def test_hostile_urdf_robot_name_through_the_cli(tmp_path):
    from conftest import run_armdyn

    urdf = tmp_path / "arm.urdf"
    made = run_armdyn("urdf", "urdf/three_link.toml", "-o", str(urdf))
    assert made.returncode == 0, made.stderr
    text = urdf.read_text()
    name = "x&#10;&quot;&quot;&quot;; __import__(&quot;os&quot;).system(&quot;touch PWNED&quot;)#"
    urdf.write_text(text.replace('<robot name="three_link"', f'<robot name="{name}"', 1))
    out = tmp_path / "mod.py"
    derived = run_armdyn("derive", str(urdf), "--format", "python", "-o", str(out), cwd=tmp_path)
    assert derived.returncode == 0, derived.stderr
    ran = run_armdyn("check", str(urdf), "--samples", "3", cwd=tmp_path)
    assert ran.returncode in (0, 1), ran.stderr
    import subprocess
    import sys

    subprocess.run(
        [sys.executable, "-c", "import mod; mod.explicit_form([0.1, 0.2, 0.3])"],
        cwd=tmp_path,
        check=True,
        capture_output=True,
    )
    assert not (tmp_path / "PWNED").exists(), "nothing executed"
    assert "PWNED" not in out.read_text(), "the name is not in the module"


@pytest.mark.parametrize("name", ["random3", "erd:ur5"])
def test_eliminated_entries_are_cached_and_read_back_as_data(private_cache, monkeypatch, name):
    """An arm's entries (sympy.cse) and a URDF robot's (treecode's nested form, whose
    power products are named like _p2_1_1_0), keyed by the entries' fingerprint."""
    import armdyn
    from armdyn.params import random_arm
    from armdyn.symbolic import cache, codegen
    from armdyn.symbolic.derivation import derive

    robot = armdyn.load(random_arm(3, seed=9) if name == "random3" else name)
    d = derive(robot)
    first = codegen.reduced(d)
    files = list(private_cache.glob(f"{cache.fingerprint(d)}-code*.json"))
    assert len(files) == 1, f"{name}: cache files {files}"

    def no_elimination(*args, **kwargs):
        raise AssertionError(f"{name}: the cached entries were not used")

    monkeypatch.setattr(codegen, "_eliminated", no_elimination)
    again = codegen.reduced(d)
    assert again == first, f"{name}: cached entries differ"
    assert module_source(d) == module_source(derive(robot)), f"{name}: the same source"


def test_other_entries_never_read_the_cached_code(private_cache):
    """The key is the entries' fingerprint: a changed derivation gets its own code."""
    from dataclasses import replace

    import armdyn
    from armdyn.params import random_arm
    from armdyn.symbolic import cache, codegen
    from armdyn.symbolic.derivation import derive

    d = derive(armdyn.load(random_arm(2, seed=4)))
    codegen.reduced(d)
    wrong = replace(d, G=d.G * 2)
    assert cache.fingerprint(wrong) != cache.fingerprint(d), "a changed G, a new fingerprint"
    temps, exprs = codegen.reduced(wrong)
    value = dict(zip(d.q, (0.3, -0.2)))
    g_wrong = [sp.sympify(e).subs(dict(temps[::-1])).subs(value) for e in exprs[-2:]]
    temps, exprs = codegen.reduced(d)
    g_right = [sp.sympify(e).subs(dict(temps[::-1])).subs(value) for e in exprs[-2:]]
    for k in range(2):
        assert math.isclose(float(g_wrong[k]), 2 * float(g_right[k]), rel_tol=1e-12), (
            f"G{k + 1}: the changed derivation's own code"
        )


@pytest.mark.parametrize(
    "tamper", ["name", "keyword", "node", "order", "fewer", "twice", "trig", "garbage"]
)
def test_a_tampered_code_cache_is_ignored(private_cache, tamper):
    import json

    import armdyn
    from armdyn.params import random_arm
    from armdyn.symbolic import cache, codegen
    from armdyn.symbolic.derivation import derive

    d = derive(armdyn.load(random_arm(2, seed=4)))
    fresh = module_source(d)
    path = next(private_cache.glob(f"{cache.fingerprint(d)}-code*.json"))
    data = entry_data(path)
    if tamper == "name":
        data["names"][0] = "__import__('os').system('true')"
    elif tamper == "keyword":
        data["names"][0] = "def"
    elif tamper == "order":  # the first definition reads the last one: NameError if used
        data["names"][0], data["names"][-1] = data["names"][-1], data["names"][0]
    elif tamper == "fewer":  # one output fewer: single() would return too few values
        data["table"]["roots"].pop()
    elif tamper == "twice":  # a definition again, with another value
        data["names"].append(data["names"][0])
        data["table"]["roots"].insert(len(data["names"]) - 1, data["table"]["roots"][-1])
    elif tamper == "trig":  # treecode's name of cos(q1) for another value
        data["names"][0] = "_c1"
    elif tamper == "node":
        data["table"]["nodes"].append(["eval", 0])
        data["table"]["roots"][0] = len(data["table"]["nodes"]) - 1
    seal_entry(path, "{not json" if tamper == "garbage" else json.dumps(data))
    parts = cache.load_parts(path.stem, codegen.TEMP_NAME, {s.name: s for s in d.q})
    assert parts is None or not codegen._well_formed(*parts, d, d.q), f"{tamper}: refused"
    got = module_source(d)
    assert got == fresh, f"{tamper}: a tampered cache changed the code"
    assert "__import__" not in got and "eval" not in got, f"{tamper}: text leaked"
