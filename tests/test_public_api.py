"""The public shape of armdyn (DESIGN.md, Public API): facade, verb methods, repr, errors."""

from __future__ import annotations

import ast
import inspect
from pathlib import Path

import numpy as np
import pytest

import armdyn
from armdyn import errors
from armdyn.cli import main

FACADE = Path(armdyn.__file__)
ROBOTS = ["erd:ur5", "erd:panda", None]  # None: the default 3-link arm


def _fields(form):
    return [form.M, form.B, form.C, form.G, form.q, form.gravity]


def _same(a, b, case):
    for x, y in zip(a, b, strict=True):
        assert np.array_equal(np.asarray(x), np.asarray(y)), case


def test_the_facade_defines_nothing_but_the_version():
    tree = ast.parse(FACADE.read_text(encoding="utf-8"))
    for node in tree.body[1:]:  # after the docstring
        if isinstance(node, (ast.Import, ast.ImportFrom)):
            continue
        assert isinstance(node, ast.Assign), f"line {node.lineno}: only imports and names"
        names = [t.id for t in node.targets if isinstance(t, ast.Name)]
        assert names in (["__version__"], ["__all__"]), f"line {node.lineno}: {names}"


def test_all_is_sorted_and_holds_no_compile():
    assert armdyn.__all__ == sorted(armdyn.__all__), "__all__ is sorted"
    assert "compile" not in armdyn.__all__ and not hasattr(armdyn, "compile"), "renamed"
    assert "build_closed_form" in armdyn.__all__, "the closed form's builder"


@pytest.mark.parametrize("robot", ["erd:ur5", None])
@pytest.mark.parametrize("engine", ["auto", "pinocchio"])
def test_robot_explicit_equals_explicit_form(robot, engine):
    loaded = armdyn.load(robot)
    rng = np.random.default_rng(3)
    q = rng.uniform(-1, 1, loaded.n)
    Q = rng.uniform(-1, 1, (7, loaded.n))
    case = f"{robot} {engine}"
    _same(
        _fields(loaded.explicit(q, engine)),
        _fields(armdyn.explicit_form(loaded, q, engine)),
        case,
    )
    _same(
        _fields(loaded.explicit(Q, engine=engine, workers=1)),
        _fields(armdyn.explicit_form(loaded, Q, engine, workers=1)),
        f"{case} batch",
    )


def test_robot_torques_equals_torques():
    robot = armdyn.load("erd:ur5")
    rng = np.random.default_rng(5)
    q, qd, qdd = (rng.uniform(-1, 1, (4, robot.n)) for _ in range(3))
    got, expected = robot.torques(q, qd, qdd, workers=1), armdyn.torques(robot, q, qd, qdd)
    for name in ("tau", "inertial", "coriolis", "centrifugal", "gravity_torque", "q"):
        assert np.array_equal(getattr(got, name), getattr(expected, name)), name
    assert (got.engine, got.gravity) == (expected.engine, expected.gravity), "engine, gravity"


@pytest.mark.parametrize("verb", ["explicit", "torques", "export"])
def test_a_verb_method_has_the_function_signature_without_the_robot(verb):
    function = {"explicit": armdyn.explicit_form, "torques": armdyn.torques}.get(
        verb, armdyn.export
    )
    method = getattr(armdyn.Robot, verb)
    expected = list(inspect.signature(function).parameters)[1:]
    assert list(inspect.signature(method).parameters)[1:] == expected, verb
    assert f"armdyn.{function.__name__}(self" in method.__doc__, f"{verb}: says what it equals"


@pytest.mark.parametrize("name", ROBOTS, ids=str)
def test_repr_is_one_short_line(name):
    robot = armdyn.load(name)
    text = repr(robot)
    assert "\n" not in text and len(text) < 200, f"{name}: {len(text)} characters"
    assert text.startswith(f"Robot({robot.name!r}, n={robot.n}, joints=["), text
    assert repr(robot.joint_names[0]) in text, f"{name}: the first joint"
    gravity = ", ".join(f"{g:g}" for g in robot.gravity)
    assert text.endswith(f"], gravity=({gravity}))"), text
    shown = text.count("'") // 2 - 1  # quoted joint names, without the robot's name
    assert (shown == robot.n) == ("…" not in text), f"{name}: … marks joints left out"


def test_repr_of_long_names_is_cut():
    robot = armdyn.load("erd:panda")
    long = armdyn.robot.model.Robot(
        name="x" * 500,
        model=robot.model,
        source="test",
        urdf_text=None,
        joint_names=tuple("joint_" + "y" * 300 + str(i) for i in range(robot.n)),
    )
    text = repr(long)
    assert len(text) < 200 and "\n" not in text and "…" in text, text


def test_every_error_class_is_a_value_error():
    found = [
        cls
        for module in (errors, armdyn.codegen.export, armdyn.dynamics.engines)
        for cls in vars(module).values()
        if isinstance(cls, type) and issubclass(cls, errors.ArmdynError)
    ]
    assert len(found) >= 9, found
    for cls in found:
        assert issubclass(cls, ValueError), f"{cls.__name__} is a ValueError"


def test_except_value_error_catches_a_negative_mass_of_an_arm():
    with pytest.raises(ValueError, match=r"field 'm': -1(\.0)? is"):
        armdyn.load(armdyn.Arm(links=(armdyn.Link(L=1.0, r=0.5, m=-1.0, Izz=0.1),)))


def test_except_value_error_catches_a_negative_mass_of_a_file(tmp_path):
    path = tmp_path / "arm.toml"
    path.write_text("[[links]]\nL = 1.0\nr = 0.5\nm = -1.0\nIzz = 0.1\n")
    try:
        armdyn.load(str(path))
    except ValueError as exc:
        assert isinstance(exc, armdyn.ArmdynError), "the error is armdyn's"
        assert str(exc).startswith(f"{path}: link 1: field 'm'"), str(exc)
    else:
        raise AssertionError("a negative mass is refused")


def test_the_command_line_prints_an_armdyn_error_as_one_line(tmp_path, capsys):
    path = tmp_path / "arm.toml"
    path.write_text("[[links]]\nL = 1.0\nr = 0.5\nm = -1.0\nIzz = 0.1\n")
    assert main(["explicit", str(path), "--q", "0"]) == 2, "bad input: status 2"
    out, err = capsys.readouterr()
    assert out == "" and err.count("\n") == 1, f"one line: {err!r}"
    assert err.startswith(f"armdyn: error: {path}: link 1: field 'm'"), err
    assert "cannot compute this input" not in err, "caught as ArmdynError, not ValueError"


def test_the_regressor_method_is_the_function():
    robot = armdyn.load("erd:ur5")
    rng = np.random.default_rng(3)
    q, qd, qdd = (rng.uniform(-1, 1, (4, robot.n)) for _ in range(3))
    got = robot.regressor(q, qd, qdd, ("viscous", "coulomb"), True)
    want = armdyn.regressor(robot, q, qd, qdd, ("viscous", "coulomb"), True)
    assert np.array_equal(got.Y, want.Y), "ur5: robot.regressor equals armdyn.regressor"
    assert got.parameters == want.parameters, "ur5: the same parameter names"
