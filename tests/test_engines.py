"""Choosing engines (apps.engines): the engines of explicit_form agree, the "auto" rule and its
reasons, what is refused, and the check's independence of the closed form."""

from __future__ import annotations

import dataclasses
import json
import os
from pathlib import Path

import numpy as np
import pytest
import sympy as sp

import armdyn
from armdyn.check import crosscheck
from armdyn.check.solution_check import check_solution
from armdyn.check.solutionfile import read_solution
from armdyn.cli import main
from armdyn.codegen import compiler, runtime
from armdyn.codegen.closed import closed_form_graph
from armdyn.codegen.engine import ClosedFormEngine
from armdyn.dynamics import engines
from armdyn.errors import ArmdynError
from armdyn.robot.params import planar_arm, random_arm
from armdyn.symbolic.notation import symbol
from tests.helpers import run_armdyn_process

SEED_FILE = Path(__file__).resolve().parents[1] / "solutions" / "three_link.toml"
N = engines.AUTO_BATCH_N


@pytest.fixture(autouse=True)
def need_a_compiler():
    """With a compiler on PATH "auto" builds closed forms (tests without one set PATH)."""
    if compiler.compiler() is None:
        (pytest.fail if os.environ.get("ARMDYN_CI") else pytest.skip)("no C compiler on PATH")


def terms(form):
    return form.M, form.B, form.C, form.G


@pytest.mark.parametrize("name", ["random4", "erd:ur5"])
@pytest.mark.parametrize("engine", ["pinocchio", "closed-form"])
def test_the_engines_of_explicit_form_agree(name, engine, random_q, assert_pinocchio):
    robot = armdyn.load(random_arm(4, seed=31) if name == "random4" else name)
    Q = random_q(robot, 6, 2)
    batch, one = (armdyn.explicit_form(robot, q, engine=engine) for q in (Q, Q[0]))
    assert (batch.engine, one.engine) == (engine, engine), f"{name}: engine named"
    assert_pinocchio(robot, Q, terms(batch), f"{name}, {engine}, a batch")
    assert_pinocchio(robot, Q[0], terms(one), f"{name}, {engine}, one configuration")


CLOSED = "the robot's closed form, compiled to C"


@pytest.mark.parametrize("name", [None, "erd:ur5", "urdf/stanford.toml"])
def test_auto_gives_eligible_robots_the_closed_form(name, random_q):
    robot, case = armdyn.load(name), name or "default"
    for shape, q in (("one", np.zeros(robot.n)), (f"{N}", random_q(robot, N, 1))):
        assert engines.auto_reason(robot, q.shape) == ("closed-form", CLOSED), f"{case}, {shape}"
        assert armdyn.explicit_form(robot, q).engine == "closed-form", f"{case}, {shape}: used"


XARM7 = (
    "6 joint frames are turned off the coordinate axes ('joint2', …), more than 2: its closed "
    "form would take minutes to build (armdyn.build_closed_form builds it on request)"
)
REFUSED = {
    "erd:baxter": "19 joints, 15 revolute; closed forms are generated for at most 9 joints, 7 "
    "of them revolute",
    "erd:xarm7": XARM7,
    "planar7": "7 links; closed forms are generated for at most 6",
}


@pytest.mark.parametrize("name", list(REFUSED))
def test_auto_keeps_robots_the_closed_form_refuses_or_is_slow_for_on_pinocchio(name):
    robot = armdyn.load(planar_arm(7) if name == "planar7" else name)
    for q in (np.zeros(robot.n), np.zeros((N, robot.n))):
        why = engines.auto_reason(robot, q.shape)
        assert why == ("pinocchio", REFUSED[name]), f"{name}, q of shape {q.shape}: {why}"
        assert armdyn.explicit_form(robot, q).engine == "pinocchio", f"{name}, {q.shape}: used"


def test_without_a_compiler_auto_takes_numpy_for_big_batches_only(
    tmp_path, monkeypatch, random_q, assert_pinocchio
):
    monkeypatch.setenv("PATH", str(tmp_path))
    robot = armdyn.load(random_arm(3, seed=77))
    reasons = {
        (3,): ("pinocchio", "no C compiler on PATH, and fewer than 1,000 configurations"),
        (N - 1, 3): ("pinocchio", "no C compiler on PATH, and fewer than 1,000 configurations"),
        (N, 3): (
            "closed-form",
            "a batch of 1,000 or more; no C compiler, so the closed form runs on numpy",
        ),
    }
    for shape, want in reasons.items():
        assert engines.auto_reason(robot, shape) == want, f"no compiler, q of shape {shape}"
        q = random_q(robot, shape[0], 4) if len(shape) == 2 else np.zeros(3)
        form = armdyn.explicit_form(robot, q)
        assert form.engine == want[0], f"no compiler, q of shape {shape}: {form.engine}"
    assert not engines.build_closed_form(robot).native, "no compiler: the numpy kernel"
    assert_pinocchio(robot, q, terms(form), f"no compiler, {N} rows on numpy")


def test_bad_engine_names_and_impossible_closed_forms_are_refused():
    with pytest.raises(engines.EngineError) as info:
        armdyn.explicit_form(None, [0, 0, 0], engine="fast")
    want = "engine 'fast' does not exist; allowed: auto, pinocchio, closed-form"
    assert str(info.value) == want, f"engine 'fast': {info.value}"
    for name, robot in (("planar7", planar_arm(7)), ("erd:baxter", "erd:baxter")):
        q = np.zeros(armdyn.load(robot).n)
        with pytest.raises(engines.EngineError) as info:
            armdyn.explicit_form(robot, q, engine="closed-form")
        want = f"closed form: {REFUSED[name]}; use engine='pinocchio' (--engine pinocchio)"
        assert str(info.value).endswith(want), f"{name}: {info.value}"


@pytest.mark.parametrize("bad", [0, -1, 1.5, True, "2"], ids=repr)
@pytest.mark.parametrize("engine", ["closed-form", "pinocchio"])
def test_bad_workers_are_refused(engine, bad):
    robot = armdyn.load(random_arm(2, seed=1))
    with pytest.raises(ArmdynError) as info:
        armdyn.explicit_form(robot, np.zeros((3, 2)), engine=engine, workers=bad)
    want = f"workers={bad!r} is not allowed; a positive integer or None (all available cores) is"
    assert str(info.value) == want, f"{engine}, workers={bad!r}: {info.value}"


def test_bad_workers_are_refused_for_one_configuration_too():
    with pytest.raises(ArmdynError, match=r"workers=0 is not allowed; a positive integer"):
        armdyn.explicit_form(armdyn.load(random_arm(2, seed=1)), np.zeros(2), workers=0)


def _explicit_outputs(capsys):
    outputs = []
    for extra in ([], ["--json"]):
        assert main(["explicit", "--q", "0.5,-0.4,0.8", *extra]) == 0, "explicit runs"
        outputs.append(capsys.readouterr().out)
    return outputs


def test_same_input_same_output_whatever_ran_before(capsys, private_cache, random_q):
    before = _explicit_outputs(capsys)
    robot = armdyn.load(None)
    armdyn.build_closed_form(robot)
    armdyn.explicit_form(robot, random_q(robot, 50, 1), engine="pinocchio")
    for q in random_q(robot, 100, 2):
        armdyn.explicit_form(robot, q)
    after = _explicit_outputs(capsys)
    assert after == before, "explicit prints the same text and JSON whatever ran before"
    data = json.loads(before[1])
    assert data["engine"] == "closed-form", f"the JSON names the engine: {data['engine']}"
    assert data["B"][1][0] == 0.0 and data["C"][0][0] == 0.0, "2b_212 and b_111 exactly 0"
    # a new process, which has only the cache folder (the kernel is in it now)
    fresh = run_armdyn_process("explicit", "--q", "0.5,-0.4,0.8", "--json")
    assert fresh.returncode == 0, f"another process: exit {fresh.returncode}: {fresh.stderr}"
    assert fresh.stdout == before[1], "another process: the same JSON"


def test_a_wrong_closed_form_does_not_change_the_check():
    """A closed form whose m11 is m12 (installed without the build's check)."""
    robot = armdyn.load(armdyn.load(None).arm)  # a Robot of its own: load(None)'s is shared
    assert robot is not armdyn.load(None), "the wrong closed form goes to a Robot of its own"
    honest = crosscheck.cross_check(robot, samples=10)
    graph = closed_form_graph(robot)
    wrong = dataclasses.replace(graph, outputs=(graph.outputs[1], *graph.outputs[1:]))
    engines.install_closed_form(robot, ClosedFormEngine(robot, runtime.numpy_kernel(wrong)))
    M = armdyn.explicit_form(robot, np.full((2, 3), 0.3), engine="closed-form").M
    assert M[0, 0, 0] == M[0, 0, 1], "installed: the wrong m11"
    again = crosscheck.cross_check(robot, samples=10)
    assert again.ok and honest.ok, "check's verdict unchanged by a wrong closed form"
    assert [r.max_abs for r in again.rows] == [r.max_abs for r in honest.rows], "same figures"
    solution = read_solution(SEED_FILE, 3)
    assert check_solution(robot, solution, samples=10).ok, "check --solution unchanged"


def test_check_catches_a_wrong_derivation_the_closed_form_does_not_share(monkeypatch):
    from armdyn.symbolic.derivation import derive

    robot = armdyn.load(None)
    d = derive(robot)
    wrong = dataclasses.replace(
        d, C=d.C + sp.Matrix(3, 3, lambda i, j: symbol("m1") if i == j == 0 else 0)
    )  # b_111 = m1: a wrong structural zero
    monkeypatch.setattr("armdyn.symbolic.derivation.derive", lambda *a, **k: wrong)
    verdicts = crosscheck.cross_check(robot, samples=10).solver_verdicts()
    assert verdicts["symbolic"] is False, f"the wrong b_111 of the derivation is caught: {verdicts}"
    assert verdicts["planar3"] and verdicts["identities"], f"the other solvers agree: {verdicts}"
    form = armdyn.explicit_form(robot, np.zeros((2, 3)), engine="closed-form")
    assert np.all(form.C[:, 0, 0] == 0.0), "the closed form's b_111 stays 0.0"
