"""The safe solution-file parser: the seed's file, shorthands, shapes and refusals."""

from __future__ import annotations

import math
import tomllib
from pathlib import Path

import numpy as np
import pytest
import sympy as sp

import armdyn
from armdyn.check.planar3 import SeedParameters, seed_explicit
from armdyn.check.solution import MAX_ENTRY_CHARS, parse_expression
from armdyn.check.solutionfile import read_solution, solution_from_dict
from armdyn.errors import InputFileError, SolutionError
from armdyn.symbolic.notation import q_symbols, symbol
from tests.helpers import toml_text

REPO = Path(__file__).resolve().parents[1]
SEED_FILE = REPO / "solutions" / "three_link.toml"
PACKAGED = REPO / "src" / "armdyn" / "data" / "three_link_solution.toml"


def seed_data() -> dict:
    return tomllib.loads(SEED_FILE.read_text(encoding="utf-8"))


def test_packaged_copy_is_identical():
    assert PACKAGED.read_bytes() == SEED_FILE.read_bytes(), (
        "packaged solution: differs from solutions/three_link.toml"
    )


def test_seed_solution_equals_seed_closed_form():
    """Each parsed entry, evaluated numerically, equals armdyn.check.planar3's hand-written form."""
    arm = armdyn.load(None).arm
    p = SeedParameters.from_arm(arm)
    sol = read_solution(SEED_FILE, 3)
    assert len(sol.entries) == 9 + 9 + 9 + 3, f"seed file: {len(sol.entries)} entries"
    values = {symbol("g"): p.g}
    for i, link in enumerate(arm.links, start=1):
        values.update(
            {
                symbol(f"L{i}"): link.L,
                symbol(f"r{i}"): link.r,
                symbol(f"m{i}"): link.m,
                symbol(f"Izz{i}"): link.Izz,
            }
        )
    q = np.random.default_rng(5).uniform(-math.pi, math.pi, (20, 3))
    M, B, C, G = seed_explicit(p, q)
    expected = {"M": M, "B": B, "C": C, "G": G[:, :, None]}
    qs = q_symbols(3)
    for e in sol.entries:
        f = sp.lambdify(qs, e.expr.subs(values), "numpy")
        got = np.broadcast_to(np.asarray(f(*q.T), float), (20,))
        want = expected[e.term][:, e.row, e.col]
        err = np.max(np.abs(got - want))
        assert err <= 1e-12 * max(1.0, np.max(np.abs(want))), f"seed {e.name}: error {err}"


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("c12", sp.cos(symbol("q1") + symbol("q2"))),
        ("s123", sp.sin(symbol("q1") + symbol("q2") + symbol("q3"))),
        ("r3^2", symbol("r3") ** 2),
        ("2^3^2", sp.Integer(512)),
        ("-m1*g/2", -symbol("m1") * symbol("g") / 2),
        ("+Izz2 - -L1", symbol("Izz2") + symbol("L1")),
        ("cos(q1) * sin(pi/2)", sp.cos(symbol("q1"))),
        ("1.5e-3", sp.Float(1.5e-3)),
        (2, sp.Integer(2)),
        (
            "a/b/c".replace("a", "L1").replace("b", "L2").replace("c", "L3"),
            symbol("L1") / symbol("L2") / symbol("L3"),
        ),
    ],
)
def test_parse_expression_builds_the_expression(text, expected):
    got = parse_expression(text, 3)
    assert sp.simplify(got - expected) == 0, f"{text!r}: parsed as {got}, not {expected}"


def test_long_chain_is_flat_and_fast():
    text = " + ".join(f"{k}*c1" for k in range(1, 1500))
    got = parse_expression(text, 1)
    assert sp.expand(got - 1499 * 1500 // 2 * sp.cos(symbol("q1"))) == 0, "long chain: sum"


@pytest.mark.parametrize(
    ("text", "fragment"),
    [
        ("__import__('os').system('echo hi')", "is not allowed"),
        ("(lambda: 1)()", "Lambda"),
        ("lambda x: x", "Lambda"),
        ("q1.real", "attribute access '.real'"),
        ("m1.__class__", "attribute access"),
        ("exp(q1)", "call of 'exp'"),
        ("sin(q1, q2)", "exactly one argument"),
        ("cos(x=q1)", "exactly one argument"),
        ("c1[0]", "Subscript"),
        ("'text'", "constant 'text'"),
        ("True", "constant True"),
        ("1j", "constant 1j"),
        ("[x for x in q1]", "ListComp"),
        ("q1 if q2 else q3", "IfExp"),
        ("q1 < q2", "Compare"),
        ("q1 // q2", "FloorDiv"),
        ("x5", "unknown symbol 'x5'"),
        ("q4", "unknown symbol 'q4'"),
        ("c21", "unknown symbol 'c21'"),
        ("sin", "unknown symbol 'sin'"),
        ("q1 +", "syntax error"),
        ("", "empty entry"),
        ("1/0", "division by zero"),
        ("(-2)**0.5", "complex"),
        ("q1**q2", "not a number"),
        ("9**9**9**9", "larger than 16"),
        ("2**100000", "larger than 16"),
        ("((2**16)**16)**16", "bits"),
        ("1e999", "not finite"),
        ("-" * 500 + "1", "nesting deeper"),
        ("x" * (MAX_ENTRY_CHARS + 1), "longer than"),
        ("+".join(["q1"] * 7000), "longer than"),
        ("+".join(["q1"] * 4000), "too deeply or too long"),
        ("1e308*1e308", "beyond the floating-point range"),
        ("((((L1**16)**16)**16)**16)**16", "has an exponent larger than 16"),
        ("*".join(["L1**16"] * 5), "has an exponent above 64"),
    ],
)
def test_refused(text, fragment):
    with pytest.raises(SolutionError) as info:
        parse_expression(text, 3, where="f.toml: M[1][2] (m12)")
    message = str(info.value)
    assert message.startswith("f.toml: M[1][2] (m12): "), f"{text[:30]!r}: {message}"
    assert fragment in message, f"{text[:30]!r}: {fragment!r} not in {message}"
    assert "\n" not in message, f"{text[:30]!r}: message is not one line"


def test_unknown_symbol_lists_allowed_names():
    with pytest.raises(SolutionError) as info:
        parse_expression("m1*Lx", 2, where="M[1][1] (m11)")
    assert "allowed: q1…q2, L1…L2" in str(info.value), f"unknown symbol: {info.value}"
    assert "'m1*Lx'" in str(info.value), f"unknown symbol: the text is named: {info.value}"


@pytest.mark.parametrize(
    "payload",
    [
        "__import__('os').system('touch {p}')",
        "open('{p}', 'w')",
        "exec(\"open('{p}', 'w')\")",
        "eval(\"__import__('pathlib').Path('{p}').touch()\")",
        "[__import__('pathlib').Path('{p}').touch() for _ in (1,)]",
        "(lambda: __import__('pathlib').Path('{p}').touch())()",
    ],
)
def test_payload_in_a_file_executes_nothing(tmp_path, payload):
    victim = tmp_path / "pwned"
    data = seed_data()
    data["M"][0][1] = payload.format(p=victim)
    path = tmp_path / "evil.toml"
    path.write_text(toml_text(data), encoding="utf-8")
    with pytest.raises(SolutionError) as info:
        read_solution(path, 3)
    assert "M[1][2] (m12)" in str(info.value), f"{payload}: entry not named: {info.value}"
    assert not victim.exists(), f"{payload}: the payload ran"


@pytest.mark.parametrize(
    ("change", "fragment"),
    [
        (lambda d: d.update(M=[row for row in d["M"][:2]]), "M must be 3×3 (3 rows of 3"),
        (lambda d: d.update(M=[r[:2] for r in d["M"]]), "row M[1] has 2 entries"),
        (lambda d: [d.pop(k) for k in "MBCG"], "none of the keys M, B, C, G, J, Lambda, p"),
        (lambda d: d.update(G=[[x] for x in d["G"]]), "G must be a flat array of 3"),
        (lambda d: d.update(G=d["G"][:2]), "it has 2 items"),
        (lambda d: d.update(B="0"), "B must be 3×3"),
        (lambda d: d.update(D=[]), "unknown key 'D'"),
        (lambda d: d.update(C=[[1, 2, True]] * 3), "bool value is not an expression"),
    ],
)
def test_bad_shape_or_keys(change, fragment):
    data = seed_data()
    change(data)
    with pytest.raises(SolutionError) as info:
        solution_from_dict(data, 3, source="s.toml")
    assert fragment in str(info.value), f"{fragment!r} not in {info.value}"
    assert str(info.value).startswith("s.toml: "), f"file not named: {info.value}"


@pytest.mark.parametrize("B", [[[]], []])
def test_one_joint_has_empty_b(B):
    sol = solution_from_dict(
        {"M": [["m1*r1^2 + Izz1"]], "B": B, "C": [["0"]], "G": ["-m1*r1*c1*g"]}, 1
    )
    assert [e.name for e in sol.entries] == ["m11", "b_111", "G1"], f"n=1 B={B}: entries"
    g = [e for e in sol.entries if e.term == "G"]
    assert [e.position for e in g] == [(1,)], "n=1: G1 position"


def test_read_solution_file_errors(tmp_path):
    with pytest.raises(InputFileError, match="no such file"):
        read_solution(tmp_path / "none.toml", 3)
    bad = tmp_path / "bad.toml"
    bad.write_text("M = [[\n", encoding="utf-8")
    with pytest.raises(InputFileError, match="malformed TOML"):
        read_solution(bad, 3)
    with pytest.raises(InputFileError, match="is a folder; only a regular file"):
        read_solution(tmp_path, 3)


def test_multi_line_entries_are_read():
    text = "m1*r1^2\n    + Izz1"  # a TOML multi-line string keeps its newlines
    expected = symbol("m1") * symbol("r1") ** 2 + symbol("Izz1")
    assert parse_expression(text, 1) == expected, "newlines inside an entry are spaces"
