"""The command line of the core: main job, `armdyn urdf`, `armdyn explicit`, bad input."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

import armdyn
from armdyn.check.planar3 import SeedParameters, seed_explicit
from armdyn.cli import COMMANDS, available_commands, main
from armdyn.robot.urdf import urdf_string
from tests.helpers import REPO, run_armdyn

GOOD = "[[links]]\nL = 1.0\nr = 0.5\nm = 2.0\nIzz = 0.2\n"


def one_line_error(result, case):
    assert result.returncode == 2, f"{case}: exit {result.returncode}, stderr {result.stderr!r}"
    lines = result.stderr.splitlines()
    assert len(lines) == 1, f"{case}: one stderr line, got {result.stderr!r}"
    assert lines[0].startswith("armdyn: error: "), f"{case}: {lines[0]!r}"
    assert "Traceback" not in result.stderr, f"{case}: no traceback"
    return lines[0]


def test_every_command_is_registered():
    assert available_commands() == list(COMMANDS), "all subcommands of DESIGN.md exist"


def test_explicit_json_equals_the_seed():
    q = [0.4, -1.2, 2.2]
    result = run_armdyn("explicit", "urdf/three_link.toml", "--q", ",".join(map(str, q)), "--json")
    assert result.returncode == 0, result.stderr
    out = json.loads(result.stdout)
    keys = {"robot", "joints", "q", "gravity", "engine", "engine_reason", "pairs", "M", "B", "C"}
    assert set(out) == keys | {"G", "nq", "nv", "base"}, "JSON keys"
    assert (out["nq"], out["nv"], out["base"]) == (3, 3, "fixed"), "a fixed base, nq = nv"
    assert out["joints"] == ["joint1", "joint2", "joint3"], "joints in q's order"
    assert out["engine"] == "closed-form", "one configuration, a C compiler: the closed form"
    assert out["engine_reason"] == "the robot's closed form, compiled to C", "why, stated"
    assert out["pairs"] == [[1, 2], [1, 3], [2, 3]], "1-based pairs"
    assert out["gravity"] == [0.0, -9.81, 0.0] and out["q"] == q, "gravity and q stated"
    p = SeedParameters.from_arm(armdyn.read_params(REPO / "urdf" / "three_link.toml"))
    for name, expected in zip("MBCG", seed_explicit(p, np.array(q))):
        got = np.array(out[name])
        err = np.abs(got - expected).max()
        assert err <= 1e-12 * np.abs(expected).max(), f"--json {name}: error {err:.2e}"


def test_explicit_text_labels_entries(capsys):
    assert main(["explicit", "--q", "0.1,0.2,0.3"]) == 0, "exit 0"
    out = capsys.readouterr().out
    form = armdyn.explicit_form(None, [0.1, 0.2, 0.3])
    assert "gravity = (0, -9.81, 0) m/s²" in out, "states the gravity"
    assert f"m12 = {form.M[0, 1]: .10g}" in out, "entry m12 with its value"
    assert f"2b_123 = {form.B[0, 2]: .10g}" in out, "entry 2b_123 (B[1, (2,3)])"
    assert f"b_211 = {form.C[1, 0]: .10g}" in out, "entry b_211 (C[2, 1])"
    assert f"G3 = {form.G[2]: .10g}" in out, "entry G3"
    for label in ("q̇1q̇2", "q̇1q̇3", "q̇2q̇3", "q̇3²", "q̈2"):
        assert label in out, f"column label {label}"


def test_explicit_gravity_option(capsys):
    assert (
        main(
            [
                "explicit",
                "erd:double_pendulum",
                "--q",
                "0.3,0.1",
                "--json",
                "--gravity",
                "0,0,-1.62",
            ]
        )
        == 0
    ), "--gravity 0,0,-1.62: exit 0"
    out = json.loads(capsys.readouterr().out)
    moon = armdyn.explicit_form(
        armdyn.load("erd:double_pendulum", gravity=(0, 0, -1.62)), [0.3, 0.1]
    )
    assert out["gravity"] == [0.0, 0.0, -1.62], "--gravity is stated"
    assert np.allclose(out["G"], moon.G, rtol=1e-15), "--gravity is used"


def test_urdf_command_writes_the_generated_urdf(tmp_path):
    params = tmp_path / "arm.yaml"
    params.write_text("links:\n  - {L: 0.7, r: 0.3, m: 1.5, Izz: 0.05}\n")
    out = tmp_path / "arm.urdf"
    result = run_armdyn("urdf", str(params), "-o", str(out))
    assert result.returncode == 0, result.stderr
    assert out.read_text() == urdf_string(armdyn.read_params(params)), "file is the generator's"
    assert f"wrote {out}" in result.stdout, "says where"


def test_main_job(tmp_path):
    result = run_armdyn("--out-dir", str(tmp_path / "out"))
    assert result.returncode == 0, result.stderr
    urdf = tmp_path / "out" / "three_link.urdf"
    assert urdf.read_text() == (REPO / "urdf" / "three_link.urdf").read_text(), "URDF written"
    assert f"URDF: wrote {urdf}" in result.stdout, "says where the URDF went"
    for needle in (
        "M(q): kinetic energy matrix",
        "B(q): Coriolis matrix",
        "C(q): centrifugal matrix",
        "G(q): gravity vector",
        "gravity = (0, -9.81, 0)",
    ):
        assert needle in result.stdout, f"main job prints {needle!r}"


def test_help_has_examples(capsys):
    """``armdyn --help`` (run_armdyn), then every command's (main, SystemExit)."""
    result = run_armdyn("--help")
    assert result.returncode == 0 and "examples:" in result.stdout, "top-level help"
    for command in COMMANDS:
        with pytest.raises(SystemExit) as exit_:
            main([command, "--help"])
        assert exit_.value.code == 0, f"{command} --help"
        assert "examples:" in capsys.readouterr().out, f"{command} --help shows examples"


BAD_PARAMS = {
    "malformed TOML": ("a.toml", "[[links]\nL = 1", "a.toml: malformed TOML"),
    "malformed YAML": ("a.yaml", "links: [", "a.yaml: malformed YAML"),
    "malformed JSON": ("a.json", '{"links": [}', "a.json: malformed JSON"),
    "missing field": (
        "a.toml",
        "[[links]]\nL = 1.0\nr = 0.5\nm = 1.0\n",
        "link 1: field 'Izz': missing",
    ),
    "unknown field": ("a.toml", GOOD + "mass = 3\n", "unknown field 'mass'"),
    "near name": ("a.toml", GOOD.replace("Izz", "izz"), "did you mean 'Izz'?"),
    "negative mass": (
        "a.toml",
        GOOD.replace("m = 2.0", "m = -2.0"),
        "field 'm': -2 is not allowed; it must be >= 1e-12 kg",
    ),
    "zero length": ("a.toml", GOOD.replace("L = 1.0", "L = 0.0"), "field 'L': 0 is not allowed"),
    "NaN inertia": (
        "a.toml",
        GOOD.replace("Izz = 0.2", "Izz = nan"),
        "field 'Izz': nan is not finite",
    ),
    "inf mass": ("a.toml", GOOD.replace("m = 2.0", "m = inf"), "field 'm': inf is not finite"),
    "string number": (
        "a.toml",
        GOOD.replace("m = 2.0", 'm = "two"'),
        "field 'm': 'two' is not a number",
    ),
    "zero links": ("a.toml", "links = []\n", "0 links given; 1 to 64 links are allowed"),
    "no links": ("a.json", "{}", "field 'links': missing"),
}


@pytest.mark.parametrize("case", list(BAD_PARAMS))
@pytest.mark.parametrize("command", ["explicit", "urdf"])
def test_bad_parameter_files(tmp_path, case, command):
    name, text, needle = BAD_PARAMS[case]
    path = tmp_path / name
    path.write_text(text)
    out = tmp_path / "out.urdf"
    args = ["--q", "0"] if command == "explicit" else ["-o", str(out)]
    line = one_line_error(run_armdyn(command, str(path), *args), f"{command}: {case}")
    assert needle in line, f"{command}: {case}: {line}"
    assert str(path) in line, f"{command}: {case}: names the file"
    assert sorted(p.name for p in tmp_path.iterdir()) == [name], f"{case}: no file left"


BASE = (REPO / "urdf" / "three_link.urdf").read_text()
BAD_ROBOTS = {
    "missing file": (None, "absent.toml", "absent.toml: no such file"),
    "missing urdf": (None, "absent.urdf", "absent.urdf: no such file"),
    "unknown extension": ("", "arm.txt", "unknown kind of robot '.txt'"),
    "unknown erd": (None, "erd:nope", "erd:nope: no such example-robot-data robot; arms: "),
    "floating base": (
        BASE.replace('type="revolute"', 'type="floating"', 1),
        "f.urdf",
        "joint 'joint1' (JointModelFreeFlyer)",
    ),
    "malformed urdf": (BASE[:400], "m.urdf", "malformed URDF"),
    "entity": (
        '<!DOCTYPE r [<!ENTITY x "y">]><robot name="&x;"/>',
        "e.urdf",
        "declares a DOCTYPE or XML entities",
    ),
}


@pytest.mark.parametrize("case", list(BAD_ROBOTS))
def test_bad_robots(tmp_path, case):
    text, name, needle = BAD_ROBOTS[case]
    if text is not None:
        (tmp_path / name).write_text(text)
    robot = name if name.startswith("erd:") else str(tmp_path / name)
    line = one_line_error(run_armdyn("explicit", robot, "--q", "0,0,0"), case)
    assert needle in line, f"{case}: {line}"
    if case == "unknown erd":
        assert "ur5" in line and "panda" in line, "lists the known robots"


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["explicit", "--q", "0.1,0.2"], "--q '0.1,0.2' has 2 values; 3 are required"),
        (["explicit", "--q", "0.1,x,0.2"], "'x' is not a number"),
        (["explicit", "--q", "0.1,nan,0.2"], "'nan' is not finite"),
        (["explicit"], "the following arguments are required: --q"),
        (["explicit", "--q", "0,0,0", "--gravity", "0,-9.81"], "--gravity '0,-9.81' has 2 values"),
        (["explicit", "--q", "0,0,0", "--gravity", "a,b,c"], "'a' is not a number"),
        (["frobnicate"], "invalid choice: 'frobnicate'"),
    ],
)
def test_bad_options(args, needle):
    line = one_line_error(run_armdyn(*args), " ".join(args))
    assert needle in line, f"{args}: {line}"


def test_urdf_unwritable_output(tmp_path):
    line = one_line_error(
        run_armdyn(
            "urdf", "urdf/three_link.toml", "-o", str(tmp_path / "no" / "such" / "dir" / "a.urdf")
        ),
        "unwritable -o",
    )
    assert "does not exist" in line, line
    assert not (tmp_path / "no").exists(), "nothing created"


def test_urdf_command_refuses_urdf_input(tmp_path):
    line = one_line_error(
        run_armdyn("urdf", "urdf/three_link.urdf", "-o", str(tmp_path / "x.urdf")), "urdf of a urdf"
    )
    assert "takes a parameters file" in line, line
    assert not (tmp_path / "x.urdf").exists(), "no file"


def test_version():
    result = run_armdyn("--version")
    assert result.stdout.strip() == f"armdyn {armdyn.__version__}", result.stdout


@pytest.mark.parametrize("value", [math.pi / 2])
def test_explicit_text_of_one_joint(tmp_path, value, capsys):
    path = tmp_path / "one.toml"
    path.write_text(GOOD)
    assert main(["explicit", str(path), "--q", str(value)]) == 0, f"one joint at {value}: exit 0"
    out = capsys.readouterr().out
    assert "B(q): Coriolis matrix: empty" in out, "n = 1 has no pairs"
    g = 2.0 * 0.5 * 9.81 * math.cos(value)
    form = armdyn.explicit_form(armdyn.load(path), [value])
    assert abs(form.G[0] - g) <= 1e-12 * 9.81, "one link: G = m r g cos q"
    assert Path(path).exists(), "explicit leaves its parameters file in place"


@pytest.mark.parametrize(
    "args", [["derive", "erd:ur5", "-o"], ["view", "--animate", "free-fall", "--html"]]
)
def test_unwritable_output_fails_before_the_work(tmp_path, args):
    target = str(tmp_path / "missing" / "out.txt")
    line = one_line_error(run_armdyn(*args, target), " ".join(args))
    assert "folder" in line and "does not exist" in line, line
    assert "converting" not in line, "refused before deriving"


def test_negative_values_need_no_equals_sign(capsys):
    assert main(["explicit", "--q", "-1,0.5,-0.25", "--gravity", "-9.81,0,0", "--json"]) == 0, (
        "negative values: exit 0"
    )
    out = json.loads(capsys.readouterr().out)
    assert out["q"] == [-1.0, 0.5, -0.25] and out["gravity"] == [-9.81, 0.0, 0.0], (
        "--q -1,… and --gravity -9.81,… are values, not options"
    )


def test_json_has_no_negative_zero(capsys):
    assert main(["explicit", "--q", "0,0,0", "--json"]) == 0, "q = 0: exit 0"
    text = capsys.readouterr().out
    assert "-0.0," not in text and "-0.0]" not in text, "zeros print as 0.0"


@pytest.mark.parametrize("value", ["1_0", "٣", "0x10", "1e", "--1"])
def test_q_takes_plain_decimal_numbers_only(value):
    line = one_line_error(run_armdyn("explicit", "--q", f"{value},0,0"), value)
    # "--1,0,0" is an option to argparse, so --q has no value; the others are no numbers
    want = "expected one argument" if value == "--1" else f"'{value}' is not a number"
    assert want in line, f"--q {value},0,0: {want!r} not in {line!r}"


def test_yaml_exponent_numbers_are_numbers(tmp_path):
    path = tmp_path / "arm.yaml"
    path.write_text("links:\n  - {L: 1, r: 5e-1, m: 2, Izz: 1e-3}\n")
    arm = armdyn.read_params(path)
    assert (arm.links[0].r, arm.links[0].Izz) == (0.5, 1e-3), "YAML 1.2 floats such as 1e-3"


def test_derive_output_file_is_reported(tmp_path):
    target = tmp_path / "seed.md"
    result = run_armdyn("derive", "--quiet", "-o", str(target))
    assert result.returncode == 0 and target.is_file(), result.stderr
    assert f"wrote {target} (markdown, three_link, n = 3)" in result.stdout, result.stdout


def test_unexpected_numeric_failure_is_one_line(monkeypatch, capsys):
    def boom(*_args, **_kwargs):
        raise OverflowError("math range error")

    monkeypatch.setattr("armdyn.cli.explicit_cmd.explicit_form", boom)
    assert main(["explicit", "--q", "0,0,0"]) == 2, "exit 2"
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and err[0].startswith(
        "armdyn: error: cannot compute this input (OverflowError: math range error)"
    ), err


@pytest.mark.parametrize("output", [[], ["-o", "-"]], ids=["no -o", "-o -"])
def test_urdf_without_a_file_goes_to_stdout(output, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["urdf", *output]) == 0, "urdf to stdout: exit 0"
    captured = capsys.readouterr()
    assert captured.out == (REPO / "urdf" / "three_link.urdf").read_text(), "the default arm"
    assert captured.err == "" and list(tmp_path.iterdir()) == [], "nothing else, no file"


def test_round_off_of_zero_terms_prints_as_zero(capsys):
    vertical = "1.5707963267948966,0,0"  # the arm straight up: B, C and G are 0 at this q
    assert main(["explicit", "--q", vertical, "--engine", "pinocchio"]) == 0
    text = capsys.readouterr().out
    assert (
        text.split("\nB(q)", 1)[1]
        .split("\n", 2)[2]
        .startswith(
            "  τ1   2b_112 =  0  2b_113 =  0  2b_123 =  0\n"
            "  τ2   2b_212 =  0  2b_213 =  0  2b_223 =  0\n"
            "  τ3   2b_312 =  0  2b_313 =  0  2b_323 =  0\n"
        )
    ), f"B's round-off (1e-32) printed as data:\n{text}"
    assert text.endswith(
        "  τ3   b_311 =  0  b_322 =  0  b_333 =  0\n\nG(q): gravity vector [N·m]\n"
        "  τ1    G1 =  0\n  τ2    G2 =  0\n  τ3    G3 =  0\n"
    ), f"C's and G's round-off (1e-15) printed as data:\n{text}"
    assert main(["explicit", "erd:ur5", "--q", "0,0,0,0,0,0", "--engine", "pinocchio"]) == 0
    text = capsys.readouterr().out
    assert "2b_512 =  0 " in text and "e-12" not in text, f"ur5: 2.5e-12 of B shown:\n{text}"
    assert main(["explicit", "erd:double_pendulum", "--q", "0,0", "--engine", "pinocchio"]) == 0
    text = capsys.readouterr().out
    assert "G1 =  5.69215897" in text and "2b_112 =  1.28770659" in text, (
        f"the double pendulum's small values are its model's, not round-off:\n{text}"
    )
