"""Diagnoses on a DH arm (the SCARA, RRPR): a derived solution broken twice, through the CLI."""

from __future__ import annotations

import json

from tests.helpers import REPO, run_armdyn

SCARA = str(REPO / "urdf" / "scara.toml")


def test_scara_solution_with_half_b_and_negated_g(tmp_path):
    derived = run_armdyn("derive", SCARA, "--format", "json", "--quiet")
    assert derived.returncode == 0, f"derive scara: {derived.stderr}"
    data = json.loads(derived.stdout)
    good = tmp_path / "good.json"
    good.write_text(json.dumps(data))
    ok = run_armdyn("check", SCARA, "--solution", str(good), "--samples", "8", "--json")
    assert ok.returncode == 0, f"scara derived solution: {ok.stdout[-400:]} {ok.stderr}"
    assert json.loads(ok.stdout)["diagnoses"] == [], "scara: no diagnosis on the right one"
    data["B"] = [[f"({e})/2" for e in row] for row in data["B"]]
    data["G"] = [f"-({e})" for e in data["G"]]
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(data))
    out = run_armdyn("check", SCARA, "--solution", str(bad), "--samples", "8", "--json")
    assert out.returncode == 1, f"scara broken: exit {out.returncode}: {out.stderr}"
    found = {d["term"]: d for d in json.loads(out.stdout)["diagnoses"]}
    assert sorted(found) == ["B", "G"], f"scara broken: {found}"
    assert found["B"]["kind"] == "factor" and "2 b_ijk" in found["B"]["message"], (
        f"scara B halved: {found['B']}"
    )
    assert found["G"]["kind"] == "sign", f"scara G negated: {found['G']}"
