"""Building closed forms: the trig the code is generated with, the check, the build notes."""

from __future__ import annotations

import ast
import re
from dataclasses import replace

import pytest
import sympy as sp

import armdyn
from armdyn.apps import closedbuild
from armdyn.engine import native
from armdyn.engine.closed import ClosedFormEngine
from armdyn.engine.loader import load_closed_form
from armdyn.errors import ModelError
from armdyn.params import random_arm
from armdyn.symbolic.codegen import module_source
from armdyn.symbolic.derivation import derive


def batch_calls(engine) -> list[str]:
    """Return the numpy functions the engine's generated ``batch`` calls."""
    fn = next(s for s in engine.module.tree.body if getattr(s, "name", "") == "batch")
    return sorted(
        {
            node.func.attr
            for node in ast.walk(fn)
            if isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute)
        }
    )


def test_with_a_compiler_the_code_takes_cos_and_sin_and_is_compiled():
    if native.compiler() is None:
        pytest.skip("no C compiler on PATH")
    engine = closedbuild.build(armdyn.load(random_arm(2, seed=51)))
    assert engine.native, "compiled"
    calls = batch_calls(engine)
    assert "cos" in calls and "sin" in calls and "tan" not in calls, f"cos and sin: {calls}"


def test_without_a_compiler_the_code_takes_one_tangent_per_joint(tmp_path, monkeypatch):
    monkeypatch.setenv("PATH", str(tmp_path))
    engine = closedbuild.build(armdyn.load(random_arm(2, seed=52)))
    assert not engine.native, "not compiled"
    calls = batch_calls(engine)
    assert "tan" in calls and "cos" not in calls and "sin" not in calls, f"tangents: {calls}"


def test_a_closed_form_that_disagrees_with_pinocchio_is_refused():
    robot = armdyn.load(random_arm(3, seed=53))
    d = derive(robot)
    wrong = replace(d, G=d.G * sp.Rational(101, 100))  # G 1 % too large
    engine = ClosedFormEngine(robot, load_closed_form(module_source(wrong, numbers=True)))
    with pytest.raises(ModelError, match=r"disagrees with Pinocchio \(batch G: error .* > "):
        closedbuild.checked(robot, engine)
    honest = ClosedFormEngine(robot, load_closed_form(module_source(d, numbers=True)))
    assert closedbuild.checked(robot, honest) is honest, "the honest one passes"


def test_a_long_build_shows_its_steps_on_stderr(capsys, private_cache, monkeypatch):
    robot = armdyn.load(random_arm(2, seed=31))
    monkeypatch.setattr(closedbuild, "BUILD_NOTE_SECONDS", 0.0)  # every build counts as long
    armdyn.compile(robot)
    lines = capsys.readouterr().err.splitlines()
    assert lines, "a long build says what it does"
    for line in lines:
        assert re.fullmatch(
            r"armdyn: building the closed form of 'random_2_31' \(\d+\.\d s\): .+", line
        ), f"one step a line: {line!r}"
    steps = " | ".join(lines)
    for step in (
        "deriving the closed form of 'random_2_31' (n = 2)",
        "checking it against Pinocchio",
    ):
        assert step in steps, f"the build names the step {step!r}: {steps}"


def test_a_short_build_prints_nothing(capsys, monkeypatch):
    monkeypatch.setattr(closedbuild, "BUILD_NOTE_SECONDS", 3600.0)
    armdyn.compile(armdyn.load(random_arm(2, seed=32)))
    assert capsys.readouterr().err == "", "quiet under the time"
