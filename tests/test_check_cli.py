"""``armdyn check``: the table, --json, --solution, exit statuses and bad input."""

from __future__ import annotations

import json
import tomllib
from pathlib import Path

import pytest
import sympy as sp

from armdyn.check import crosscheck
from armdyn.check.solution import parse_expression
from armdyn.cli import main
from armdyn.robot.params import random_arm
from tests.helpers import run_armdyn, toml_text

REPO = Path(__file__).resolve().parents[1]
SEED_FILE = REPO / "solutions" / "three_link.toml"
DEFAULT = str(REPO / "urdf" / "three_link.toml")


def arm_toml(arm, path: Path) -> Path:
    lines = [f'name = "{arm.name}"', f"gravity = {list(arm.gravity)}"]
    for link in arm.links:
        lines += [
            "[[links]]",
            f"L = {link.L!r}",
            f"r = {link.r!r}",
            f"m = {link.m!r}",
            f"Izz = {link.Izz!r}",
        ]
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def seed_data() -> dict:
    return tomllib.loads(SEED_FILE.read_text(encoding="utf-8"))


def test_check_default_arm_table(capsys):
    assert main(["check", "--samples", "20", "--seed", "4"]) == 0, "default arm: exit"
    out = capsys.readouterr().out
    for text in (
        "robot: three_link",
        "samples: 20 random (seed 4)",
        "gravity = (0, -9.81, 0)",
        "solver",
        "term",
        "max abs error",
        "max rel error",
        "tolerance",
        "verdict",
        "planar3 ",
        "symbolic ",
        "finite-diff ",
        "identities ",
        "verdict: ok",
    ):
        assert text in out, f"armdyn check: {text!r} missing from\n{out}"


@pytest.mark.parametrize("n", [1, 3, 5])
def test_check_random_arm_file(tmp_path, capsys, n):
    path = arm_toml(random_arm(n, 90 + n), tmp_path / f"arm{n}.toml")
    code = main(["check", str(path), "--samples", "10"])
    out = capsys.readouterr().out
    assert code == 0, f"random arm n={n}: exit {code}\n{out}"
    assert f"n = {n}" in out, f"random arm n={n}: n not printed"


def test_check_json(capsys):
    assert main(["check", "erd:double_pendulum", "--json"]) == 0, "json"
    data = json.loads(capsys.readouterr().out)
    assert data["ok"] is True and data["robot"] == "2dof_planar", f"json: {data['robot']}"
    assert data["gravity"] == [0.0, 0.0, -9.81], "json: gravity"
    assert data["samples"] == {"random": crosscheck.DEFAULT_SAMPLES, "special": 7, "seed": 0}, (
        f"json: default samples {data['samples']}"
    )
    assert set(data["solvers"]) >= {"finite-diff", "identities"}, "json: solvers"
    assert all(c["ok"] for c in data["checks"]), "json: checks"


def test_check_exits_1_on_a_wrong_solver(monkeypatch, capsys):
    real = crosscheck._symbolic_terms

    def wrong(robot, q):
        M, B, C, G = real(robot, q)
        return M, B, C, G * 1.001

    monkeypatch.setattr(crosscheck, "_symbolic_terms", wrong)
    assert main(["check", "--samples", "5"]) == 1, "wrong symbolic G: exit status"
    out = capsys.readouterr().out
    assert "verdict: MISMATCH: 1 of" in out and "symbolic G" in out, f"mismatch line:\n{out}"


def test_seed_solution_cli(capsys):
    assert main(["check", DEFAULT, "--solution", str(SEED_FILE), "--samples", "10"]) == 0, (
        "seed solution: exit 0"
    )
    out = capsys.readouterr().out
    assert "right (30): m11, m12" in out and "verdict: ok" in out, f"seed solution:\n{out}"
    assert main(["check", "--solution", "--samples", "5"]) == 0, "packaged seed solution"


def test_wrong_solution_cli_text_and_json(tmp_path, capsys):
    data = seed_data()
    data["M"][0][1] = data["M"][0][1].replace(" + 2*L2*r3*c3", " + L2*r3*c3")
    path = tmp_path / "mine.toml"
    path.write_text(toml_text(data), encoding="utf-8")
    assert main(["check", "--solution", str(path), "--samples", "10"]) == 1, "exit 1"
    out = capsys.readouterr().out
    assert "wrong (1):" in out and "m12 (M[1,2]): at q = (" in out, f"wrong entry:\n{out}"
    lines = [x for x in out.splitlines() if "m12: yours − expected = " in x]
    assert len(lines) == 1, f"symbolic difference line:\n{out}"
    diff = parse_expression(lines[0].split(" = ", 1)[1], 3)
    assert sp.expand(diff - parse_expression("-m3*L2*r3*c3", 3)) == 0, f"difference: {diff}"
    assert "verdict: MISMATCH: 1 of 30 entries wrong: m12" in out, f"verdict:\n{out}"
    assert main(["check", "--solution", str(path), "--samples", "10", "--json"]) == 1, (
        "m12 wrong, --json: exit 1"
    )
    result = json.loads(capsys.readouterr().out)
    assert result["ok"] is False, "json: overall verdict"
    wrong = [e for e in result["entries"] if not e["ok"]]
    assert [(e["entry"], e["position"], e["term"]) for e in wrong] == [("m12", [1, 2], "M")], (
        f"json: the wrong entries {wrong}"
    )
    assert set(wrong[0]) >= {"yours", "expected", "difference"}, "json: entry fields"
    assert abs(wrong[0]["yours"] - wrong[0]["expected"]) > 1e-3, "json: values differ"


BAD = {
    "wrong shape": (lambda d: d.update(M=[r[:3] for r in d["M"][:2]]), "M must be 3×3"),
    "no term": (lambda d: [d.pop(k) for k in "MBCG"], "none of the keys M, B, C, G, J, Lambda, p"),
    "unknown symbol": (lambda d: d["G"].__setitem__(0, "m1*gg"), "G[1] (G1): unknown symbol"),
    "syntax error": (lambda d: d["C"][1].__setitem__(2, "m3*(L2"), "C[2][3] (b_233): syntax"),
    "attribute": (lambda d: d["M"][0].__setitem__(1, "m1.evalf()"), "M[1][2] (m12)"),
    "lambda": (lambda d: d["B"][0].__setitem__(0, "(lambda: 0)()"), "B[1][1] (2b_112)"),
    "unknown key": (lambda d: d.update(tau=["0"]), "unknown key 'tau'"),
}


@pytest.mark.parametrize("case", BAD)
def test_bad_solution_exit_2(tmp_path, capsys, case):
    change, fragment = BAD[case]
    data = seed_data()
    change(data)
    path = tmp_path / "bad.toml"
    path.write_text(toml_text(data), encoding="utf-8")
    assert main(["check", "--solution", str(path), "--samples", "2"]) == 2, f"{case}: exit"
    captured = capsys.readouterr()
    err = captured.err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("armdyn: error: "), f"{case}: stderr {err}"
    assert fragment in err[0], f"{case}: {fragment!r} not in {err[0]}"
    assert captured.out == "", f"{case}: printed a result"


def test_payload_exit_2_and_nothing_runs(tmp_path):
    victim = tmp_path / "pwned"
    data = seed_data()
    data["G"][1] = f"__import__('os').system('touch {victim}')"
    path = tmp_path / "evil.toml"
    path.write_text(toml_text(data), encoding="utf-8")
    proc = run_armdyn("check", "--solution", str(path), "--samples", "2")
    assert proc.returncode == 2, f"payload: exit {proc.returncode}: {proc.stderr}"
    err = proc.stderr.strip().splitlines()
    assert len(err) == 1 and "G[2] (G2)" in err[0] and "__import__" in err[0], f"{err}"
    assert "Traceback" not in proc.stderr, "payload: traceback"
    assert not victim.exists(), "payload: the command ran"


@pytest.mark.parametrize("robot", ["urdf/three_link.toml", "erd:double_pendulum"])
def test_derive_json_fed_back_to_check(tmp_path, capsys, robot):
    """DESIGN.md: `derive --format json` can be fed back to `check --solution`."""
    path = tmp_path / "derived.json"
    assert main(["derive", robot, "--format", "json", "--quiet", "-o", str(path)]) == 0, robot
    capsys.readouterr()
    assert main(["check", robot, "--solution", str(path), "--samples", "10"]) == 0, (
        f"{robot}: its own derivation, as JSON, passes the check"
    )
    assert "agree with Pinocchio" in capsys.readouterr().out, robot
    data = json.loads(path.read_text())
    data["G"][0] = data["G"][0] + " + 1"
    path.write_text(json.dumps(data))
    assert main(["check", robot, "--solution", str(path), "--samples", "10"]) == 1, (
        f"{robot}: a changed G1 in the JSON is caught"
    )
    assert "wrong (1):\n  G1" in capsys.readouterr().out, robot


@pytest.mark.parametrize(
    ("name", "content", "fragment"),
    [
        ("s.toml", None, "no such file"),
        ("s.toml", "M = [[", "malformed TOML"),
        ("s.json", '{"M": [', "malformed JSON"),
        ("s.yaml", "M: []", "unknown kind of solution file '.yaml'; allowed: .toml, .json"),
    ],
)
def test_solution_file_errors(tmp_path, capsys, name, content, fragment):
    path = tmp_path / name
    if content is not None:
        path.write_text(content, encoding="utf-8")
    assert main(["check", "--solution", str(path)]) == 2, f"{fragment}: exit"
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and fragment in err[0] and str(path) in err[0], f"{fragment}: {err}"


@pytest.mark.parametrize("args", [["--samples", "x"], ["--samples", "-1"], ["--seed", "1.5"]])
def test_bad_options_exit_2(capsys, args):
    with pytest.raises(SystemExit) as info:
        main(["check", *args])
    assert info.value.code == 2, f"{args}: exit"
    assert "armdyn: error: " in capsys.readouterr().err, f"{args}: message"


def test_main_job_runs_the_cross_check(tmp_path, capsys, monkeypatch):
    assert main(["--out-dir", str(tmp_path)]) == 0, "main job: exit"
    out = capsys.readouterr().out
    assert "cross-check (armdyn check):" in out, f"main job: no cross-check\n{out}"
    assert out.count("verdict: ok: 4 solvers (planar3, symbolic, finite-diff, identities)") == 1, (
        f"main job: verdict line\n{out}"
    )
    real = crosscheck._seed_terms

    def wrong(robot, q):
        M, B, C, G = real(robot, q)
        return M, B * 1.01, C, G

    monkeypatch.setattr(crosscheck, "_seed_terms", wrong)
    assert main(["--out-dir", str(tmp_path)]) == 1, "main job with a wrong solver: exit"
    assert "verdict: MISMATCH: 1 of 17 checks: planar3 B" in capsys.readouterr().out, "verdict"


def test_rows_name_what_they_compare(capsys):
    assert main(["check", "--samples", "2", "--json"]) == 0, "check --json: exit 0"
    checks = json.loads(capsys.readouterr().out)["checks"]
    assert {c["solver"] for c in checks} == {"planar3", "symbolic", "finite-diff", "identities"}, (
        "solvers are named for what they are (planar3: the 3-link arm's closed form by hand)"
    )
    skew = [c for c in checks if c["term"].startswith("Mdot")]
    assert [c["term"] for c in skew] == ["Mdot - 2 C(q,qd) skew, Pinocchio's C"], skew
    assert main(["check", "--samples", "2"]) == 0, "check: exit 0"
    out = capsys.readouterr().out
    assert (
        "note: identities Mdot - 2 C(q,qd) skew, Pinocchio's C: C(q,qd) is Pinocchio's Coriolis "
        "matrix\n  (C(q,qd) qd = B[qdqd] + C[qd^2]), not the explicit form's C; Mdot by central "
        "differences\n"
    ) in out, f"the skew row says whose C it is:\n{out}"
    assert max(len(line) for line in out.splitlines()) <= 100, f"lines over 100 columns:\n{out}"
    assert main(["check", "erd:double_pendulum", "--samples", "1"]) == 0, "double pendulum: exit 0"
    out = capsys.readouterr().out
    assert (
        "note: planar3: not applicable (only for a 3-link planar arm from parameters with gravity "
        "in the y direction)"
    ) in out.replace("\n  ", " "), f"double pendulum:\n{out}"
    assert "seed:" not in out and "seed " not in out.split("\n", 2)[2], f"no 'seed' solver:\n{out}"
