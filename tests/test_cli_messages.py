"""Messages of the command line: "did you mean", singular/plural, ARMDYN_DEBUG tracebacks,
the erd: error listing the arms, and `armdyn robots`."""

from __future__ import annotations

import pytest

from armdyn.cli import main
from armdyn.robot.erd import erd_robots
from tests.helpers import run_armdyn


@pytest.mark.parametrize(
    "args, message",
    [
        (["explicti"], "invalid choice: 'explicti' (choose from 'urdf', 'explicit'"),
        (["explicti"], "(did you mean 'explicit'?)"),
        (["derive", "--format", "mardown"], "(did you mean 'markdown'?)"),
        (
            ["check", "--samles", "3"],
            "unrecognized arguments for 'armdyn check': --samles (did you mean '--samples'?)",
        ),
        (["explicit", "--q", "0,0,0", "--jsn"], "(did you mean '--json'?)"),
        (["explicit", "--q", "0"], "--q '0' has 1 value; 3 are required"),
        (["explicit", "erd:panda", "--q", "0,0"], "--q '0,0' has 2 values; 9 are required"),
        (
            ["explicit", "--q", "0,0,0", "--lock", "joint1", "--lock", "joint2"],
            "--q '0,0,0' has 3 values; 1 is required",
        ),
    ],
)
def test_messages(args, message, capsys):
    with pytest.raises(SystemExit) as info:
        status = main(args)
        raise SystemExit(status)
    assert info.value.code == 2, f"{args}: exit {info.value.code}"
    err = capsys.readouterr().err
    assert err.startswith("armdyn: error: ") and err.count("\n") == 1, f"{args}: {err}"
    assert message in err, f"{args}: {err}"


def test_q_of_the_wrong_size_names_the_joints_and_the_locks(capsys):
    assert main(["explicit", "erd:panda", "--q", "0,0,0,0,0,0,0"]) == 2, "panda, 7 values: exit 2"
    joints = ", ".join([f"panda_joint{k}" for k in range(1, 8)])
    assert capsys.readouterr().err == (
        "armdyn: error: --q '0,0,0,0,0,0,0' has 7 values; 9 are required, one per joint in "
        f"q's order: {joints}, panda_finger_joint1, panda_finger_joint2; or lock the 2 joints "
        "left over: --lock panda_finger_joint1 --lock panda_finger_joint2\n"
    ), "panda: the joints named, the fingers' --lock suggested"
    assert main(["explicit", "--q", "0,0,0,0"]) == 2, "too many values: exit 2"
    assert capsys.readouterr().err == (
        "armdyn: error: --q '0,0,0,0' has 4 values; 3 are required, one per joint in q's "
        "order: joint1, joint2, joint3\n"
    ), "too many values: the joints named, nothing to lock"
    assert main(["explicit", "--q", "0,0"]) == 2, "too few values: exit 2"
    assert capsys.readouterr().err.endswith(
        "one per joint in q's order: joint1, joint2, joint3; or lock the 1 joint left over: "
        "--lock joint3\n"
    ), "one joint left over: singular"


PLANAR_ALLOWED = "allowed: L, r, m, Izz, Ixx, Iyy, name, limits, visual"


@pytest.mark.parametrize(
    ("field", "message"),
    [
        ("mass", f"field 'mass': unknown field 'mass' (did you mean 'm'?); {PLANAR_ALLOWED}"),
        ("length", f"field 'length': unknown field 'length' (did you mean 'L'?); {PLANAR_ALLOWED}"),
        (
            "inertia",
            f"field 'inertia': unknown field 'inertia' (did you mean 'Izz'?); {PLANAR_ALLOWED}",
        ),
        (
            "com",
            'field \'com\': belongs to the DH conventions (convention = "dh" or "mdh"), not '
            f"to this file's convention (did you mean 'r'?); {PLANAR_ALLOWED}",
        ),
    ],
)
def test_long_field_names_get_did_you_mean(field, message, tmp_path, capsys):
    arm = tmp_path / "arm.toml"
    arm.write_text(f"[[links]]\nL = 1.0\nr = 0.5\nm = 1.0\nIzz = 0.1\n{field} = 1.0\n")
    assert main(["explicit", str(arm), "--q", "0"]) == 2, f"{field}: exit 2"
    assert capsys.readouterr().err == f"armdyn: error: {arm}: link 1: {message}\n", field


def test_urdf_says_link_in_the_singular(tmp_path):
    arm = tmp_path / "one.toml"
    arm.write_text('name = "one"\n[[links]]\nL = 1.0\nr = 0.5\nm = 1.0\nIzz = 0.1\n')
    out = run_armdyn("urdf", str(arm), "-o", str(tmp_path / "one.urdf"))
    assert out.returncode == 0 and "(1 link, one)" in out.stdout, f"urdf: {out.stdout}"


def _debug_run(*args):
    return run_armdyn(*args, timeout=120, env={"ARMDYN_DEBUG": "1"})


@pytest.mark.parametrize(
    "args",
    [
        ["explicit", "--q", "1"],
        ["explicit", "erd:nosuch", "--q", "1"],
        ["check", "--solution", "missing.toml"],
    ],
)
def test_debug_adds_the_traceback_to_input_errors(args):
    out = _debug_run(*args)
    assert out.returncode == 2, f"{args}: exit {out.returncode}"
    assert "Traceback (most recent call last)" in out.stderr, f"{args}: {out.stderr}"
    assert out.stderr.rstrip().splitlines()[-1].startswith("armdyn: error: "), (
        f"{args}: the one-line error comes last: {out.stderr}"
    )
    plain = run_armdyn(*args)
    assert "Traceback" not in plain.stderr and plain.stderr.count("\n") == 1, (
        f"{args} without ARMDYN_DEBUG: {plain.stderr}"
    )


def test_erd_error_lists_the_arms_and_says_how_to_list_all(capsys):
    assert main(["explicit", "erd:pand", "--q", "0"]) == 2, "exit 2"
    err = capsys.readouterr().err
    arms = [r.name for r in erd_robots() if r.supported and 3 <= r.joints <= 9]
    assert "erd:pand: no such example-robot-data robot (did you mean 'panda'?)" in err, err
    assert f"arms: {', '.join(arms)};" in err, f"arms listed: {err}"
    assert "'armdyn robots' lists all" in err, f"how to list all: {err}"
    assert "talos_full" not in err and "double_pendulum" not in err, f"arms only: {err}"
    assert main(["explicit", "erd:talos", "--q", "0"]) == 2, "floating base: exit 2"
    assert "floating base" in capsys.readouterr().err, "floating base named"


def test_one_joint_messages_are_singular():
    import armdyn
    from armdyn.check.solutionfile import solution_from_dict
    from armdyn.errors import ConfigurationError, SolutionError
    from armdyn.robot.params import random_arm

    robot = armdyn.load(random_arm(1, 2))
    with pytest.raises(ConfigurationError) as info:
        armdyn.explicit_form(robot, [[0.0, 1.0]])
    assert f"{robot.name} has 1 joint, so" in str(info.value), f"q shape: {info.value}"
    with pytest.raises(SolutionError) as info:
        solution_from_dict({"M": [["1"], ["2"]], "B": [[]], "C": [["0"]], "G": ["0"]}, 1)
    assert "M must be 1×1 (1 row of 1 expression) for 1 joint; it has 2 rows" in str(info.value), (
        f"solution shape: {info.value}"
    )


@pytest.mark.slow
def test_derive_markdown_of_the_panda_fits_in_100_columns():
    import unicodedata

    out = run_armdyn("derive", "erd:panda", "--quiet")
    assert out.returncode == 0, out.stderr
    widths = [sum(not unicodedata.combining(c) for c in line) for line in out.stdout.split("\n")]
    assert max(widths) <= 100, f"derive markdown: a line of {max(widths)} columns"
    assert "m11 = " in out.stdout and "\n      " in out.stdout, "entries wrap, indented"
