"""Solution files with J, Lambda, p: a hand-written 2-link Λ passes, mistakes are named."""

from __future__ import annotations

import json

import numpy as np
import pytest

import armdyn
from armdyn.check.solution_check import check_solution
from armdyn.check.solutionfile import solution_from_dict
from armdyn.errors import SolutionError
from tests.helpers import assert_refused, run_armdyn, toml_text


def textbook() -> dict:
    """The 2-link arm's J, Λ = J⁻ᵀ M J⁻¹ and p = J⁻ᵀ G, typed from the textbook formulas.

    M and G of the planar 2-link arm (link frames along the links, g the y-component of
    gravity), J of the tip, J⁻¹ = [[a, b], [c, d]] / (L1 L2 s2) written out by hand.
    """
    m11 = "(m1*r1**2 + Izz1 + m2*(L1**2 + r2**2 + 2*L1*r2*c2) + Izz2)"
    m12 = "(m2*(r2**2 + L1*r2*c2) + Izz2)"
    m22 = "(m2*r2**2 + Izz2)"
    G1 = "(-g*(m1*r1*c1 + m2*(L1*c1 + r2*c12)))"
    G2 = "(-g*m2*r2*c12)"
    a, b = "(L2*c12)", "(L2*s12)"
    c, d = "(-(L1*c1 + L2*c12))", "(-(L1*s1 + L2*s12))"
    det = "(L1*L2*s2)"
    L11 = f"({a}**2*{m11} + 2*{a}*{c}*{m12} + {c}**2*{m22})/{det}**2"
    L12 = f"({a}*{b}*{m11} + ({a}*{d} + {b}*{c})*{m12} + {c}*{d}*{m22})/{det}**2"
    L22 = f"({b}**2*{m11} + 2*{b}*{d}*{m12} + {d}**2*{m22})/{det}**2"
    return {
        "J": [["-L1*s1 - L2*s12", "-L2*s12"], ["L1*c1 + L2*c12", "L2*c12"]],
        "Lambda": [[L11, L12], [L12, L22]],
        "p": [f"({a}*{G1} + {c}*{G2})/{det}", f"({b}*{G1} + {d}*{G2})/{det}"],
    }


def write(tmp_path, data, name="solution.toml"):
    path = tmp_path / name
    path.write_text(toml_text(data), encoding="utf-8")
    return path


def check_json(robot, path, *extra):
    result = run_armdyn("check", robot, "--solution", path, "--samples", "12", "--json", *extra)
    assert result.returncode in (0, 1), f"{path.name}: exit {result.returncode}: {result.stderr}"
    return result.returncode, json.loads(result.stdout)


def test_textbook_solution_passes(two_link, tmp_path):
    code, out = check_json(two_link, write(tmp_path, textbook()))
    names = [e["entry"] for e in out["entries"]]
    assert code == 0 and out["ok"], f"textbook: wrong {[e for e in out['entries'] if not e['ok']]}"
    expected = ["J11", "J12", "J21", "J22", "Lambda11", "Lambda12", "Lambda21", "Lambda22"]
    assert names == expected + ["p1", "p2"], f"textbook: entries {names}"
    assert out["diagnoses"] == [], f"textbook: diagnoses {out['diagnoses']}"


def test_flipped_j12_is_named_with_sign(two_link, tmp_path):
    data = textbook()
    data["J"][0][1] = "L2*s12"
    code, out = check_json(two_link, write(tmp_path, data))
    wrong = [e["entry"] for e in out["entries"] if not e["ok"]]
    assert code == 1 and wrong == ["J12"], f"J12 flipped: wrong {wrong}"
    kinds = [(d["kind"], d["term"], d["entries"]) for d in out["diagnoses"]]
    assert kinds == [("sign", "J", ["J12"])], f"J12 flipped: diagnoses {out['diagnoses']}"
    text = run_armdyn("check", two_link, "--solution", write(tmp_path, data), "--samples", "4")
    assert "J12 has the opposite sign" in text.stdout, f"J12 flipped: text {text.stdout}"


def test_doubled_lambda_is_a_factor(two_link, tmp_path):
    data = textbook()
    data["Lambda"][0][0] = f"2*({data['Lambda'][0][0]})"
    code, out = check_json(two_link, write(tmp_path, data))
    wrong = [e["entry"] for e in out["entries"] if not e["ok"]]
    assert code == 1 and wrong == ["Lambda11"], f"Lambda11 doubled: wrong {wrong}"
    kinds = [(d["kind"], d["term"]) for d in out["diagnoses"]]
    assert kinds == [("factor", "Lambda")], f"Lambda11 doubled: diagnoses {out['diagnoses']}"


def test_j_and_lambda_alone_are_accepted(two_link, tmp_path):
    data = textbook()
    del data["p"]
    code, out = check_json(two_link, write(tmp_path, data))
    names = {e["entry"] for e in out["entries"]}
    assert code == 0 and names == {"J11", "J12", "J21", "J22"} | {
        f"Lambda{i}{j}" for i in (1, 2) for j in (1, 2)
    }, f"J and Lambda alone: exit {code}, entries {sorted(names)}"


def test_singular_samples_are_skipped_and_counted(two_link):
    """Lambda and p are judged where s2 ≠ 0 only; the note counts the others (q2 = 0, π)."""
    robot = armdyn.load(two_link)
    solution = solution_from_dict(textbook(), 2, source="textbook")
    result = check_solution(robot, solution, samples=6)
    assert result.ok, f"skipped samples: wrong {[e.entry for e in result.wrong]}"
    q = result.samples.q
    singular = int(np.count_nonzero(np.abs(np.sin(q[:, 1])) < 1e-6))
    assert singular >= 1, f"the special samples hold q2 = 0: {q}"
    note = f"judged at {len(q) - singular} of {len(q)} samples; {singular} skipped"
    assert any(note in x for x in result.notes), f"note {note!r} not in {result.notes}"


def test_mixed_with_the_explicit_form(two_link, tmp_path):
    """J beside M and G of the same file: both judged."""
    data = {
        "M": [
            [
                "m1*r1**2 + Izz1 + m2*(L1**2 + r2**2 + 2*L1*r2*c2) + Izz2",
                "m2*(r2**2 + L1*r2*c2) + Izz2",
            ],
            ["m2*(r2**2 + L1*r2*c2) + Izz2", "m2*r2**2 + Izz2"],
        ],
        "G": ["-g*(m1*r1*c1 + m2*(L1*c1 + r2*c12))", "-g*m2*r2*c12"],
        "J": textbook()["J"],
    }
    code, out = check_json(two_link, write(tmp_path, data))
    assert code == 0 and len(out["entries"]) == 4 + 2 + 4, f"mixed: {out['entries']}"


def test_xyphi_task(tmp_path):
    """The default 3-link arm's xyphi J typed by hand passes with --task xyphi."""
    J = [
        ["-L1*s1 - L2*s12 - L3*s123", "-L2*s12 - L3*s123", "-L3*s123"],
        ["L1*c1 + L2*c12 + L3*c123", "L2*c12 + L3*c123", "L3*c123"],
        ["1", "1", "1"],
    ]
    path = write(tmp_path, {"J": J})
    code, out = check_json("urdf/three_link.toml", path, "--task", "xyphi")
    assert code == 0 and len(out["entries"]) == 9, f"xyphi J: {out['entries']}"
    refused = run_armdyn("check", "--solution", path, "--samples", "2")
    assert_refused(refused, "J must be 2×3", case="xyphi J checked as xy")


def test_no_known_key_refused(tmp_path):
    for data, needle in (
        ({"robot": "x"}, "none of the keys M, B, C, G, J, Lambda, p"),
        ({"Lamda": [["1"]]}, "allowed: M, B, C, G, J, Lambda, p"),
    ):
        result = run_armdyn("check", "--solution", write(tmp_path, data), "--samples", "2")
        assert_refused(result, needle, case=f"keys {sorted(data)}")
    with pytest.raises(SolutionError, match="did you mean 'Lambda'"):
        solution_from_dict({"Lamda": [["1"]]}, 2, source="s.toml")


def test_bad_task_input_refused(two_link, tmp_path):
    data = textbook()
    path = write(tmp_path, {**data, "task": "xy"})
    cases = {
        "file's task differs": (
            [two_link, "--solution", path, "--task", "xyphi"],
            ["the file is for task xy", "--task xy"],
        ),
        "unknown task": ([two_link, "--solution", path, "--task", "pose"], ["task 'pose'"]),
        "more task rows than joints": (
            [
                two_link,
                "--solution",
                write(tmp_path, {"p": ["0"] * 3}, "p3.toml"),
                "--task",
                "xyphi",
            ],
            ["task xyphi has 3 rows and the arm has 2 joints"],
        ),
        "task without solution": ([two_link, "--task", "xy"], ["--task is for --solution only"]),
        "J of a URDF robot": (
            [
                "urdf/three_link.urdf",
                "--solution",
                write(tmp_path, {"J": [["0"] * 3] * 2}, "urdf_j.toml"),
            ],
            ["planar parameter files only", "allowed here: M, B, C, G"],
        ),
    }
    for case, (args, needles) in cases.items():
        result = run_armdyn("check", *args, "--samples", "2")
        assert_refused(result, *needles, case=case)
        assert result.stdout == "", f"{case}: printed {result.stdout[:200]!r}"


def _transpose_j(data):
    data["J"] = [list(row) for row in zip(*data["J"])]


def _swap_p(data):
    data["p"] = data["p"][::-1]


def _drop_term(data):
    data["J"][0][0] = "-L1*s1"


DIAGNOSED = {
    "J transposed": (_transpose_j, "transposed", "J", {"J12", "J21"}),
    "p swapped": (_swap_p, "swapped", "p", {"p1", "p2"}),
    "J11 missing a term": (_drop_term, "missing-term", "J", {"J11"}),
}


@pytest.mark.parametrize("case", DIAGNOSED)
def test_diagnoses_of_task_terms(case, two_link, tmp_path):
    change, kind, term, entries = DIAGNOSED[case]
    data = textbook()
    change(data)
    code, out = check_json(two_link, write(tmp_path, data))
    wrong = {e["entry"] for e in out["entries"] if not e["ok"]}
    assert code == 1 and wrong == entries, f"{case}: wrong {sorted(wrong)}"
    found = [(d["kind"], d["term"], set(d["entries"])) for d in out["diagnoses"]]
    assert found == [(kind, term, entries)], f"{case}: diagnoses {out['diagnoses']}"
    if kind == "missing-term":
        assert "lacks -L2*s12" in out["diagnoses"][0]["message"], f"{case}: {out['diagnoses']}"
