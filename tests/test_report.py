"""Text renderings: at most 100 columns for every robot (matrices in column blocks), every
entry printed once with its value, round-off printed as 0 in text but kept in JSON."""

from __future__ import annotations

import re

import numpy as np
import pytest

import armdyn
from armdyn.check.report import WIDTH, explicit_json, explicit_text, solution_text, wrap
from armdyn.check.solution_check import check_solution
from armdyn.check.solutionfile import solution_from_dict
from armdyn.dynamics.form import ExplicitForm, entry_name
from armdyn.robot.params import planar_arm, random_arm

ROBOTS = [
    "erd:panda",
    "erd:ur5",
    "erd:double_pendulum",
    random_arm(1, 2),
    random_arm(3, 4),
    random_arm(6, 5),
    planar_arm(12),
]
CELL = re.compile(r"(\S+) = +(-?[0-9.e+-]+|0)(?=\s|$)")


def _text(robot):
    robot = armdyn.load(robot)
    q = np.random.default_rng(7).uniform(-1, 1, robot.n)
    form = armdyn.explicit_form(robot, q)
    return (
        robot,
        form,
        explicit_text(form, robot=robot.name, source=robot.source, joints=robot.joint_names),
    )


@pytest.mark.parametrize("robot", ROBOTS, ids=lambda r: getattr(r, "name", str(r)))
def test_explicit_text_fits_and_keeps_every_entry(robot):
    robot, form, text = _text(robot)
    long = [line for line in text.splitlines() if len(line) > WIDTH]
    assert not long, f"{robot.name}: {len(long)} lines over {WIDTH} columns: {long[:1]}"
    cells = {}
    for name, value in CELL.findall(text):
        assert name not in cells, f"{robot.name}: {name} printed twice"
        cells[name] = float(value)
    n = robot.n
    for term, mat in (("M", form.M), ("B", form.B), ("C", form.C), ("G", form.G[:, None])):
        scale = float(np.abs(mat).max()) if mat.size else 0.0
        for i in range(n):
            for c in range(mat.shape[1]):
                name = entry_name(term, i, c, n)
                assert name in cells, f"{robot.name}: {name} missing from the text"
                assert abs(cells[name] - mat[i, c]) <= 1e-9 * max(scale, 1e-300), (
                    f"{robot.name}: {name} printed {cells[name]} for {mat[i, c]}"
                )
    assert ", ".join(robot.joint_names)[:40] in text.replace("\n  ", " "), (
        f"{robot.name}: joints named in q's order"
    )


def test_round_off_prints_as_zero_in_text_and_stays_in_json():
    robot = armdyn.load(None)
    form = armdyn.explicit_form(robot, [0.5, -0.4, 0.8])
    B = form.B.copy()
    B[1, 0] = 2.685752138e-17 * np.abs(B).max()
    tiny = ExplicitForm(form.q, form.M, B, form.C, form.G, form.gravity, form.engine)
    text = explicit_text(tiny, robot="three_link", source="x")
    assert re.search(r"2b_212 = +0(\s|$)", text), f"round-off shown as data:\n{text}"
    scale = max(np.abs(form.M).max(), np.abs(form.B).max(), np.abs(form.C).max())
    for factor, shown in ((0.9e-12, False), (1.1e-12, True)):  # M, B and C share one scale
        above = B.copy()
        above[1, 0] = factor * scale
        text = explicit_text(
            ExplicitForm(form.q, form.M, above, form.C, form.G, form.gravity, form.engine),
            robot="three_link",
            source="x",
        )
        assert (f"2b_212 = {above[1, 0]: .10g}" in text) == shown, (
            f"{factor:g} of the largest |entry| of M, B, C: {'printed' if shown else '0'}"
        )
    assert explicit_json(tiny, robot="three_link")["B"][1][0] == B[1, 0], "JSON keeps it"


def test_one_joint_says_q_without_a_tuple():
    robot = armdyn.load(random_arm(1, 3))
    form = armdyn.explicit_form(robot, [0.3])
    text = explicit_text(form, robot=robot.name, source="x", joints=robot.joint_names)
    assert "\nq = 0.3\n" in text and "joint: joint1" in text, f"one joint:\n{text}"


def test_solution_report_of_the_panda_fits():
    robot = armdyn.load("erd:panda")
    n = robot.n
    data = {t: [["0"] * cols for _ in range(n)] for t, cols in (("M", n), ("B", 36), ("C", n))}
    data["G"] = ["0"] * n
    result = check_solution(robot, solution_from_dict(data, n), samples=2)
    text = solution_text(result)
    long = [line for line in text.splitlines() if len(line) > WIDTH]
    assert not long, f"panda solution report: {long[:1]}"
    assert "verdict: MISMATCH" in text and "at q = (" in text, "panda: wrong entries listed"


def test_wrap_keeps_words_and_indents():
    line = "right (30): " + ", ".join(f"m{i}" for i in range(60))
    lines = wrap(line)
    assert len(lines) > 1 and all(len(x) <= WIDTH for x in lines), "wrapped to the width"
    assert " ".join(x.strip() for x in lines) == line, "nothing lost"
    assert all(x.startswith("  ") for x in lines[1:]), "continuations indented"
