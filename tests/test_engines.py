"""Engine choice (armdyn.apps.engines): the "auto" rule, determinism, independence of check."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import sympy as sp
from conftest import close, configurations, run_armdyn

import armdyn
from armdyn.apps import crosscheck, engines
from armdyn.apps.solution_check import check_solution
from armdyn.apps.solutionfile import read_solution
from armdyn.cli import main
from armdyn.engine import eligibility
from armdyn.engine.closed import ClosedFormEngine
from armdyn.engine.loader import load_closed_form
from armdyn.engine.structure import zero_masks
from armdyn.params import planar_arm, random_arm
from armdyn.symbolic.codegen import module_source
from armdyn.symbolic.derivation import derive
from armdyn.symbolic.notation import symbol

REPO = Path(__file__).resolve().parents[1]
SEED_FILE = REPO / "solutions" / "seed_three_link.toml"


def test_auto_rule_reads_only_robot_shape_and_what_is_installed(monkeypatch):
    arm, urdf = armdyn.load(None), armdyn.load("erd:ur5")
    big = armdyn.load(planar_arm(eligibility.MAX_LINKS + 1))
    N = engines.AUTO_BATCH_N
    assert engines.auto_engine(arm, (3,)) == "pinocchio", "one configuration"
    assert engines.auto_engine(arm, (N - 1, 3)) == "pinocchio", "a batch below N"
    assert engines.auto_engine(arm, (N, 3)) == "closed-form", "a batch of N"
    assert engines.auto_engine(urdf, (N, 6)) == "pinocchio", "a URDF robot"
    assert engines.auto_engine(big, (N, big.n)) == "pinocchio", "more than the max links"
    monkeypatch.setattr(engines.importlib.util, "find_spec", lambda name: None)
    assert engines.auto_engine(arm, (N, 3)) == "pinocchio", "without sympy"


def test_explicit_form_names_its_engine_and_engines_agree():
    robot = armdyn.load(random_arm(4, seed=31))
    Q = configurations(robot, 6, 2)
    pin_form = armdyn.explicit_form(robot, Q, engine="pinocchio")
    closed_form = armdyn.explicit_form(robot, Q, engine="closed-form")
    assert (pin_form.engine, closed_form.engine) == ("pinocchio", "closed-form"), "names"
    assert armdyn.explicit_form(robot, Q).engine == "pinocchio", "auto, small batch"
    assert armdyn.explicit_form(robot, Q[0]).engine == "pinocchio", "auto, one q"
    zero_b, zero_c = zero_masks(4)
    for name in "MBCG":
        close(getattr(closed_form, name), getattr(pin_form, name), f"closed vs pin {name}", 1e-12)
    for form in (pin_form, closed_form):
        assert np.all(form.B[:, zero_b] == 0.0) and np.all(form.C[:, zero_c] == 0.0), (
            f"{form.engine}: structural zeros exactly 0.0"
        )
    one = armdyn.explicit_form(robot, Q[0], engine="closed-form")
    for name in "MBCG":
        close(getattr(one, name), getattr(closed_form, name)[0], f"closed single {name}", 1e-14)


def test_a_big_batch_under_auto_uses_the_closed_form(monkeypatch):
    monkeypatch.setattr(engines, "AUTO_BATCH_N", 30)
    robot = armdyn.load(random_arm(2, seed=6))
    Q = configurations(robot, 30, 4)
    form = armdyn.explicit_form(robot, Q)
    assert form.engine == "closed-form", "N ≥ AUTO_BATCH_N"
    ref = armdyn.explicit_form(robot, Q, engine="pinocchio")
    for name in "MBCG":
        close(getattr(form, name), getattr(ref, name), f"auto batch {name}", 1e-12)


def test_bad_engine_names_and_impossible_closed_forms_are_refused():
    with pytest.raises(
        engines.EngineError,
        match="engine 'fast' does not exist; allowed: auto, pinocchio, closed-form",
    ):
        armdyn.explicit_form(None, [0, 0, 0], engine="fast")
    with pytest.raises(engines.EngineError, match="cannot have a closed form: 7 links"):
        armdyn.explicit_form(planar_arm(7), np.zeros(7), engine="closed-form")
    with pytest.raises(engines.EngineError, match="cannot have a closed form: 19 joints"):
        armdyn.explicit_form("erd:baxter", np.zeros(19), engine="closed-form")


def _explicit_outputs(capsys):
    outputs = []
    for extra in ([], ["--json"]):
        assert main(["explicit", "--q", "0.5,-0.4,0.8", *extra]) == 0, "explicit runs"
        outputs.append(capsys.readouterr().out)
    return outputs


def test_same_input_same_output_whatever_ran_before(capsys, private_cache):
    before = _explicit_outputs(capsys)
    robot = armdyn.load(None)
    armdyn.compile(robot)  # the closed form, built and cached
    armdyn.explicit_form(robot, configurations(robot, 50, 1), engine="closed-form")
    for q in configurations(robot, 100, 2):
        armdyn.explicit_form(robot, q)
    after = _explicit_outputs(capsys)
    assert after == before, "explicit prints the same text and JSON after a closed-form build"
    assert "engine: pinocchio" in before[0], "the text names the engine"
    data = json.loads(before[1])
    assert data["engine"] == "pinocchio", "the JSON names the engine"
    assert data["B"][1][0] == 0.0 and data["C"][0][0] == 0.0, "2b_212 and b_111 exactly 0"
    fresh = run_armdyn("explicit", "--q", "0.5,-0.4,0.8", "--json")  # a warm disk cache now
    assert fresh.returncode == 0 and fresh.stdout == before[1], "another process: same JSON"


def _wrong_closed_form(robot):
    """A closed form whose M is 10 % too large (installed without the build check)."""
    d = derive(robot)
    wrong = replace(d, M=d.M * sp.Rational(11, 10))
    return ClosedFormEngine(robot, load_closed_form(module_source(wrong, numbers=True)))


def test_a_wrong_closed_form_does_not_change_the_check():
    robot = armdyn.load(None)
    honest = crosscheck.cross_check(robot, samples=10)
    engines.install_closed_form(robot, _wrong_closed_form(robot))
    assert armdyn.explicit_form(robot, np.zeros((2, 3)), engine="closed-form").M[0, 0, 0] != (
        pytest.approx(armdyn.explicit_form(robot, np.zeros(3)).M[0, 0])
    ), "installed, wrong"
    again = crosscheck.cross_check(robot, samples=10)
    assert again.ok and honest.ok, "check's verdict unchanged by a wrong closed form"
    assert [r.max_abs for r in again.rows] == [r.max_abs for r in honest.rows], "same figures"
    solution = read_solution(SEED_FILE, 3)
    assert check_solution(robot, solution, samples=10).ok, "check --solution unchanged"


def test_check_catches_a_wrong_derivation_even_with_its_closed_form(monkeypatch):
    robot = armdyn.load(None)
    d = derive(robot)
    wrong = replace(
        d, C=d.C + sp.Matrix(3, 3, lambda i, j: symbol("L1") if i == j == 0 else 0)
    )  # b_111 = L1: a wrong structural zero
    monkeypatch.setattr("armdyn.symbolic.derivation.derive", lambda *a, **k: wrong)
    engines.install_closed_form(
        robot, ClosedFormEngine(robot, load_closed_form(module_source(wrong, numbers=True)))
    )
    result = crosscheck.cross_check(robot, samples=10)
    verdicts = result.solver_verdicts()
    assert verdicts["symbolic"] is False, "the wrong b_111 of the derivation is caught"
    assert verdicts["seed"] and verdicts["identities"], "the other solvers still agree"
    row = next(r for r in result.rows if r.solver == "symbolic" and r.term == "C")
    assert not row.ok, f"the C row names the mismatch: {row}"
    form = armdyn.explicit_form(robot, np.zeros((2, 3)), engine="closed-form")
    assert np.all(form.C[:, 0, 0] == 0.0), "the closed form's b_111 stays 0.0"
