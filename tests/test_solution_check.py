"""Solution files checked against Pinocchio: the seed passes, each mistake is named."""

from __future__ import annotations

import tomllib
from pathlib import Path

import pytest
import sympy as sp

import armdyn
from armdyn.check.solution import parse_expression
from armdyn.check.solution_check import check_solution, expanded_size, parameter_values
from armdyn.check.solutionfile import read_solution, solution_from_dict
from armdyn.errors import SolutionError
from armdyn.robot.params import random_arm

REPO = Path(__file__).resolve().parents[1]
SEED_FILE = REPO / "solutions" / "three_link.toml"


def seed_data() -> dict:
    return tomllib.loads(SEED_FILE.read_text(encoding="utf-8"))


def test_seed_solution_passes():
    robot = armdyn.load(REPO / "urdf" / "three_link.toml")
    result = check_solution(robot, read_solution(SEED_FILE, 3), samples=20)
    assert result.ok, f"seed solution: wrong {[e.entry for e in result.wrong]}"
    assert len(result.entries) == 30, f"seed solution: {len(result.entries)} entries"


@pytest.mark.parametrize(
    ("term", "pos", "text"),
    [
        ("M", (3, 3), "m3*r3*(r3^2)^0.5 + Izz3"),  # sympy: m3*r3*Abs(r3)**1.0 + Izz3
        # cos(i q2)² + sin(i q2)² = cosh² q2 − sinh² q2 = 1
        ("G", (3,), "-m3*r3*c123*g*(cos(q2*(-1)^(1/2))^2 + sin(q2*(-1)^(1/2))^2)"),
    ],
    ids=["root of a square", "cosine of an imaginary angle"],
)
def test_right_entries_in_forms_sympy_rewrites_pass(term, pos, text):
    """Entries that sympy turns into Abs or cosh while parsing still evaluate and agree."""
    data = seed_data()
    _set(data, term, pos, text)
    robot = armdyn.load(REPO / "urdf" / "three_link.toml")
    result = check_solution(robot, solution_from_dict(data, 3), samples=10)
    assert result.ok, f"{text!r}: wrong {[e.entry for e in result.wrong]}"


def _set(data, term, pos, text):
    if term == "G":
        data["G"][pos[0] - 1] = text
    else:
        data[term][pos[0] - 1][pos[1] - 1] = text


MUTATIONS = {
    "lost factor 2 in m11": ([("M", (1, 1), lambda t: t.replace("2*(L1*L2", "(L1*L2"))], ["m11"]),
    "missing term in m12": (
        [
            ("M", (1, 2), lambda t: t.replace(" + 2*L2*r3*c3", "")),
            ("M", (2, 1), lambda t: t.replace(" + 2*L2*r3*c3", "")),
        ],
        ["m12", "m21"],
    ),
    "flipped sign in G3": ([("G", (3,), lambda t: t.lstrip("-"))], ["G3"]),
    "B entry in the wrong column": (
        [("B", (3, 1), lambda t: "0"), ("B", (3, 2), lambda t: "2*m3*L2*r3*s3")],
        ["2b_312", "2b_313"],
    ),
    "missing C entry": ([("C", (2, 3), lambda t: "0")], ["b_233"]),
}


@pytest.mark.parametrize("case", MUTATIONS)
def test_solution_mistakes_are_named(case):
    changes, wrong = MUTATIONS[case]
    data = seed_data()
    original = {}
    for term, pos, change in changes:
        text = data[term][pos[0] - 1] if term == "G" else data[term][pos[0] - 1][pos[1] - 1]
        assert change(text) != text, f"{case}: the mutation changes nothing"
        original[(term, pos)] = (text, change(text))
        _set(data, term, pos, change(text))
    robot = armdyn.load(None)
    result = check_solution(robot, solution_from_dict(data, 3), samples=20)
    assert [e.entry for e in result.wrong] == wrong, f"{case}: wrong entries"
    assert len(result.entries) - len(result.wrong) == 30 - len(wrong), f"{case}: right ones"
    for e in result.wrong:
        mine, theirs = (parse_expression(t, 3) for t in reversed(original[(e.term, e.position)]))
        assert e.difference is not None, f"{case}: {e.entry} has no symbolic difference"
        diff = parse_expression(e.difference, 3)
        assert sp.simplify(diff - (mine - theirs)) == 0, (
            f"{case}: {e.entry}: difference {e.difference} is not yours − seed"
        )
        assert abs(e.yours - e.expected) > 1e-6, f"{case}: {e.entry}: values at worst q"


def test_parameter_symbol_on_urdf_robot_refused():
    sol = solution_from_dict(
        {
            "M": [["L1", "0"], ["0", "1"]],
            "B": [["0"], ["0"]],
            "C": [["0", "0"], ["0", "0"]],
            "G": ["0", "0"],
        },
        2,
        source="u.toml",
    )
    pendulum = armdyn.load("erd:double_pendulum")
    with pytest.raises(SolutionError) as info:
        check_solution(pendulum, sol, samples=2)
    assert "u.toml: M[1][1] (m11): symbol 'L1' has no value" in str(info.value), (
        f"URDF robot with L1: {info.value}"
    )
    sol = solution_from_dict(
        {
            "M": [["1", "0"], ["0", "1"]],
            "B": [["0"], ["0"]],
            "C": [["0", "0"], ["0", "0"]],
            "G": ["0", "0"],
        },
        2,
    )
    result = check_solution(pendulum, sol, samples=2)
    assert not result.ok and all(e.difference is None for e in result.wrong), "URDF: wrong"
    assert "only for arms from parameters" in result.notes[0], f"URDF: notes {result.notes}"


@pytest.mark.parametrize(
    "robot", [random_arm(1, 5), random_arm(2, 6), random_arm(4, 7), "erd:double_pendulum"]
)
def test_derivation_round_trip_passes(robot):
    """The symbolic derivation written in solution syntax passes the check."""
    from armdyn.symbolic.derivation import derive
    from armdyn.symbolic.formats import to_solution_syntax

    robot = armdyn.load(robot)
    d = derive(robot)
    n = robot.n
    data = {
        t: [[to_solution_syntax(x, n) for x in getattr(d, t).row(i)] for i in range(n)]
        for t in "MBC"
    }
    data["G"] = [to_solution_syntax(x, n) for x in d.G]
    result = check_solution(robot, solution_from_dict(data, n), samples=10)
    assert result.ok, f"{robot.name}: derivation round trip wrong {result.wrong}"


@pytest.mark.parametrize(
    "text",
    [
        "(q1 + q2 + L1)**3 * (c1 + s1)",
        "m1*(r1 + L2)**2 + 3",
        "(q1 + 1)**4 - sin(q1 + q2) * (L1 - L2)",
    ],
)
def test_expanded_size_bounds_expand(text):
    expr = parse_expression(text, 3)
    actual = len(sp.Add.make_args(sp.expand(expr)))
    assert expanded_size(expr) >= actual, f"{text}: bound {expanded_size(expr)} < {actual}"
    names = [f"{k}{i}" for k in ("q", "L", "r", "m", "Izz") for i in (1, 2, 3)]
    big = parse_expression("(" + " + ".join(names) + ")**16", 3)
    assert expanded_size(big) > 10**6, "a huge expansion is recognised as huge"


def test_parameter_values_are_the_arms():
    arm = random_arm(3, 11)
    values = {str(k): v for k, v in parameter_values(armdyn.load(arm)).items()}
    assert values["g"] == arm.gravity[1], "g is gravity's y-component"
    for i, link in enumerate(arm.links, start=1):
        for kind in ("L", "r", "m", "Izz"):
            assert values[f"{kind}{i}"] == getattr(link, kind), f"{kind}{i}"
    assert parameter_values(armdyn.load("erd:ur5")) == {}, "URDF robots: no parameters"
