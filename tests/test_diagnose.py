"""Diagnoses of wrong solutions: each usual mistake, made on a copy of the seed solution,
is named with one explanation per term; the right solution and unexplained mistakes get
none."""

from __future__ import annotations

import json
import tomllib
from pathlib import Path

import pytest
import sympy as sp

import armdyn
from armdyn.check.diagnose import Diagnosis
from armdyn.check.solution import parse_expression
from armdyn.check.solution_check import check_solution
from armdyn.check.solutionfile import solution_from_dict
from armdyn.robot.params import random_arm
from tests.helpers import run_armdyn

SEED = Path(armdyn.__file__).parent / "data" / "three_link_solution.toml"
B_NONZERO = ["2b_112", "2b_113", "2b_123", "2b_213", "2b_223", "2b_312"]


def seed_data() -> dict:
    return tomllib.loads(SEED.read_text(encoding="utf-8"))


def check(data: dict, robot=None, samples: int = 12):
    robot = armdyn.load(robot)
    return check_solution(robot, solution_from_dict(data, robot.n), samples=samples)


def only(result, case: str) -> Diagnosis:
    assert len(result.diagnoses) == 1, f"{case}: diagnoses {result.diagnoses}"
    return result.diagnoses[0]


def test_right_solution_has_no_diagnosis():
    result = check(seed_data())
    assert result.ok and result.diagnoses == (), f"seed: {result.diagnoses}"


def test_b_with_b_ijk_is_factor_one_half():
    data = seed_data()
    data["B"] = [[f"({t})/2" for t in row] for row in data["B"]]
    d = only(check(data), "B halved")
    assert (d.kind, d.term, list(d.entries)) == ("factor", "B", B_NONZERO), f"B halved: {d}"
    assert d.message == "your B is b_ijk; the explicit form's B holds 2 b_ijk", (
        f"B halved: {d.message}"
    )


def test_other_factor_is_named():
    data = seed_data()
    data["M"][2] = [f"3*({t})" for t in data["M"][2]]
    d = only(check(data), "M row 3 tripled")
    assert (d.kind, d.term, list(d.entries)) == ("factor", "M", ["m31", "m32", "m33"]), (
        f"M row 3 tripled: {d}"
    )
    assert "is 3 × the expected one" in d.message, f"M row 3 tripled: {d.message}"


def test_g_with_plus_gravity_is_sign_not_factor():
    data = seed_data()
    data["G"] = [f"-({t})" for t in data["G"]]
    d = only(check(data), "G negated")
    assert (d.kind, d.term, list(d.entries)) == ("sign", "G", ["G1", "G2", "G3"]), f"G negated: {d}"
    assert d.message == (
        "your G has the opposite sign: with g = [0 g 0]ᵀ and g = −9.81, G = −Σ m Jᵀ g"
    ), f"G negated: {d.message}"


def test_one_negated_entry_is_sign():
    data = seed_data()
    data["G"][2] = data["G"][2].lstrip("-")
    d = only(check(data), "G3 negated")
    assert (d.kind, d.term, list(d.entries)) == ("sign", "G", ["G3"]), f"G3 negated: {d}"
    assert d.message == "G3 has the opposite sign", f"G3 negated: {d.message}"


def test_b_transposed():
    data = seed_data()
    data["B"] = [list(col) for col in zip(*data["B"])]
    result = check(data)
    d = only(result, "B transposed")
    assert (d.kind, d.term) == ("transposed", "B"), f"B transposed: {d}"
    assert list(d.entries) == [e.entry for e in result.wrong], f"B transposed: {d.entries}"
    assert d.message.startswith("your B is transposed"), f"B transposed: {d.message}"


def test_c_transposed_of_the_seed_says_it_is_also_negated():
    """The seed's C is skew-symmetric, so its transpose is also −C: both are said."""
    data = seed_data()
    data["C"] = [list(col) for col in zip(*data["C"])]
    d = only(check(data), "C transposed")
    assert (d.kind, d.term) == ("transposed", "C"), f"C transposed: {d}"
    assert "Cᵀ = −C" in d.message, f"C transposed: {d.message}"


def test_b_columns_in_another_pair_order():
    data = seed_data()
    data["B"] = [[row[1], row[0], row[2]] for row in data["B"]]
    d = only(check(data), "B pair order")
    assert (d.kind, d.term) == ("pair-order", "B"), f"B pair order: {d}"
    assert list(d.entries) == ["2b_112", "2b_113", "2b_212", "2b_213", "2b_312", "2b_313"], (
        f"B pair order: {d.entries}"
    )
    assert d.message == (
        "B's columns are in the order (1,3),(1,2),(2,3); the explicit form uses (1,2),(1,3),(2,3)"
    ), f"B pair order: {d.message}"


def test_two_entries_swapped():
    data = seed_data()
    row = data["M"][0]
    row[1], row[2] = row[2], row[1]
    d = only(check(data), "m12/m13 swapped")
    assert (d.kind, d.term, list(d.entries)) == ("swapped", "M", ["m12", "m13"]), (
        f"m12/m13 swapped: {d}"
    )
    assert d.message == "m12 and m13 are swapped", f"m12/m13 swapped: {d.message}"


def test_missing_term_is_named_in_the_seed_notation():
    data = seed_data()
    for i, j in ((0, 1), (1, 0)):
        data["M"][i][j] = data["M"][i][j].replace("2*L2*r3*c3", "L2*r3*c3")
    d = only(check(data), "m12 missing term")
    assert (d.kind, d.term, list(d.entries)) == ("missing-term", "M", ["m12", "m21"]), (
        f"m12 missing term: {d}"
    )
    assert d.message == "m12 and m21 lack m3*L2*r3*c3", f"m12 missing term: {d.message}"


def test_dropped_entry_and_extra_term():
    data = seed_data()
    data["C"][1][2] = "0"
    data["G"][2] = data["G"][2] + " + m3*L1*g"
    result = check(data)
    kinds = {d.term: (d.kind, d.message) for d in result.diagnoses}
    assert kinds == {
        "C": ("missing-term", "b_233 lacks -m3*L2*r3*s3"),
        "G": ("missing-term", "G3 has the extra term m3*L1*g"),
    }, f"b_233 dropped, G3 extra: {result.diagnoses}"


def _flipped_bc_strings(data: dict, n: int) -> tuple[list, list]:
    """B and C of the Christoffel symbols with + on ∂m_jk/∂q_i, derived here with sympy."""
    M = sp.Matrix([[parse_expression(t, n) for t in row] for row in data["M"]])
    q = sp.symbols(f"q1:{n + 1}", real=True)

    def b(i, j, k):
        return (sp.diff(M[i, j], q[k]) + sp.diff(M[i, k], q[j]) + sp.diff(M[j, k], q[i])) / 2

    pairs = [(j, k) for j in range(n) for k in range(j + 1, n)]
    B = [[str(2 * b(i, j, k)) for j, k in pairs] for i in range(n)]
    C = [[str(b(i, j, j)) for j in range(n)] for i in range(n)]
    return B, C


def test_christoffel_with_flipped_third_term():
    data = seed_data()
    data["B"], data["C"] = _flipped_bc_strings(data, 3)
    result = check(data)
    by_term = {d.term: d for d in result.diagnoses}
    assert sorted(by_term) == ["B", "C"], f"flipped Christoffel: {result.diagnoses}"
    for term in "BC":
        d = by_term[term]
        assert d.kind == "christoffel-sign", f"flipped Christoffel {term}: {d}"
        assert list(d.entries) == [e.entry for e in result.wrong if e.term == term], (
            f"flipped Christoffel {term}: entries {d.entries}"
        )
        assert "+ ∂m_jk/∂q_i" in d.message, f"flipped Christoffel {term}: {d.message}"


def test_unexplained_mistake_has_no_diagnosis():
    data = seed_data()
    data["M"][0][0] = data["M"][0][0].replace("2*(L1*L2", "(L1*L2")
    data["G"][0] = data["G"][0].replace("m1*r1*c1", "m1*r1*s1")
    result = check(data)
    assert [e.entry for e in result.wrong] == ["m11", "G1"], "m11, G1 wrong"
    assert result.diagnoses == (), f"no single cause: {result.diagnoses}"


def _arm_toml(arm) -> str:
    lines = [f'name = "{arm.name}"']
    for link in arm.links:
        lines += [
            "[[links]]",
            f"L = {link.L!r}",
            f"r = {link.r!r}",
            f"m = {link.m!r}",
            f"Izz = {link.Izz!r}",
        ]
    return "\n".join(lines) + "\n"


def test_derived_solution_of_a_four_link_arm_broken(tmp_path):
    """A 4-link arm's `armdyn derive --format json`, with B's columns in the order (1,2),
    (1,3),(2,3),(1,4),(2,4),(3,4) and G negated: two diagnoses through the CLI."""
    arm_file = tmp_path / "arm4.toml"
    arm_file.write_text(_arm_toml(random_arm(4, 8)))
    derived = run_armdyn("derive", str(arm_file), "--format", "json", "--quiet")
    assert derived.returncode == 0, f"derive: {derived.stderr}"
    data = json.loads(derived.stdout)
    good = tmp_path / "good.json"
    good.write_text(json.dumps(data))
    ok = run_armdyn("check", str(arm_file), "--solution", str(good), "--samples", "10", "--json")
    assert ok.returncode == 0 and json.loads(ok.stdout)["diagnoses"] == [], (
        f"4-link derived solution: {ok.stdout[-500:]} {ok.stderr}"
    )
    # the explicit form's order is (1,2),(1,3),(1,4),(2,3),(2,4),(3,4)
    data["B"] = [[row[0], row[1], row[3], row[2], row[4], row[5]] for row in data["B"]]
    data["G"] = [f"-({t})" for t in data["G"]]
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(data))
    out = run_armdyn("check", str(arm_file), "--solution", str(bad), "--samples", "10", "--json")
    assert out.returncode == 1, f"4-link broken: exit {out.returncode}: {out.stderr}"
    found = {d["term"]: d for d in json.loads(out.stdout)["diagnoses"]}
    assert sorted(found) == ["B", "G"], f"4-link broken: {found}"
    assert found["B"]["kind"] == "pair-order" and found["B"]["message"] == (
        "B's columns are in the order (1,2),(1,3),(2,3),(1,4),(2,4),(3,4); the explicit "
        "form uses (1,2),(1,3),(1,4),(2,3),(2,4),(3,4)"
    ), f"4-link B: {found['B']}"
    assert found["G"]["kind"] == "sign" and found["G"]["entries"] == ["G1", "G2", "G3", "G4"], (
        f"4-link G: {found['G']}"
    )
    text = run_armdyn("check", str(arm_file), "--solution", str(bad), "--samples", "10")
    assert "likely cause" in text.stdout and "B's columns are in the order" in text.stdout, (
        f"4-link text:\n{text.stdout}"
    )


def test_diagnosis_validates_its_fields():
    with pytest.raises(ValueError, match="allowed: factor, sign"):
        Diagnosis("guess", "M", ("m11",), "")
    with pytest.raises(ValueError, match="allowed: M, B, C, G"):
        Diagnosis("sign", "X", ("m11",), "")
    assert Diagnosis("sign", "G", ("G1",), "G1 has the opposite sign").as_json() == {
        "kind": "sign",
        "term": "G",
        "entries": ["G1"],
        "message": "G1 has the opposite sign",
    }, "as_json"
