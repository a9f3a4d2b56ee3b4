"""``armdyn bench``: structure of its output only (timings are never asserted)."""

from __future__ import annotations

import importlib.util
import json

import pytest

from armdyn.bench.cases import Result
from armdyn.bench.report import machine, markdown, table
from tests.helpers import assert_refused, built_once, run_armdyn

CASES = {
    "single-3link",
    "single-3link-pin",
    "batch-3link",
    "planar-6",
    "planar-12",
    "planar-24",
    "ur5-single-pin",
    "ur5-batch-pin",
    "panda-single-pin",
    "panda-batch-pin",
    "derive-3link",
    "derive-4link",  # derive-6link but with --quick
    "regressor-panda",
    "identify-panda-ols",  # and identify-panda-consistent without --quick
    "opspace-ur5",
    "opspace-ur5-single",
    "main-job",
    "dpend-closed",
    "dpend-lambdify",
    "dpend-write",
    "dpend-single",
    "3link-write",
    "dpend-workers",
    "build-dpend",
    "talos-batch",  # floating base, 20 configurations with --quick
    "talos-explicit-cli",
}
KEYS = {"case", "n", "armdyn_us", "baseline", "baseline_us", "ratio"}


@pytest.fixture(scope="module")
def quick_json(shared_dir):
    def make(path):
        result = run_armdyn("bench", "--quick", "--json")
        assert result.returncode == 0, f"armdyn bench --quick --json failed: {result.stderr}"
        path.write_text(result.stdout)

    return json.loads(built_once(shared_dir, "bench-quick.json", make).read_text())


@pytest.mark.slow  # the first of them runs bench --quick (about 5 s)
def test_every_case_is_present_with_its_baselines(quick_json):
    cases = [r["case"] for r in quick_json]
    want = set(CASES)
    if importlib.util.find_spec("roboticstoolbox") is not None:
        want.add("rtb-3link")
    if importlib.util.find_spec("symengine") is not None:
        want.add("dpend-symengine")
    assert set(cases) == want, f"cases: {sorted(set(cases) ^ want)} differ"
    batch3 = {r["baseline"] for r in quick_json if r["case"] == "batch-3link"}
    assert len(batch3) == 2 and any("planar3" in b for b in batch3), (
        f"batch-3link against the Pinocchio loop and the seed's numpy form: {batch3}"
    )
    sizes = {r["case"]: r["n"] for r in quick_json}
    assert (sizes["planar-6"], sizes["planar-12"], sizes["planar-24"]) == (6, 12, 24), "n"
    assert (sizes["ur5-single-pin"], sizes["panda-single-pin"], sizes["single-3link"]) == (
        6,
        9,
        3,
    ), "n"


@pytest.mark.slow  # the first of them runs bench --quick (about 5 s)
def test_each_object_has_the_fields_and_ratio_is_armdyn_over_baseline(quick_json):
    for r in quick_json:
        case = r.get("case")
        assert set(r) == KEYS, f"{case}: keys {sorted(r)}"
        assert r["armdyn_us"] > 0 and r["baseline_us"] > 0, f"{case}: positive times"
        assert isinstance(r["baseline"], str) and r["baseline"], f"{case}: baseline named"
        assert r["ratio"] == pytest.approx(r["armdyn_us"] / r["baseline_us"], rel=1e-12), (
            f"{case}: ratio = armdyn_us / baseline_us"
        )


@pytest.mark.slow  # the first of them runs bench --quick (about 5 s)
def test_table_lists_every_result_and_machine_names_the_versions(quick_json):
    results = [Result(**r) for r in quick_json]
    text = table(results)
    lines = text.splitlines()
    assert len(lines) == len(results) + 2, "header, rule, one line per result"
    for line, r in zip(lines[2:], results):
        assert line.split()[0] == r.case and f"{r.ratio:.3f}" in line, f"{r.case}: row"
    info = machine()
    for needle in ("nproc", "Python", "pin", "numpy", "closed forms compiled by"):
        assert needle in info, f"machine line names {needle}: {info}"


@pytest.mark.slow  # the first of them runs bench --quick (about 5 s)
def test_markdown_table_for_the_readme(quick_json):
    results = [Result(**r) for r in quick_json]
    lines = markdown(results).splitlines()
    assert lines[0].startswith("Measured with `armdyn bench` (armdyn ") and "nproc" in lines[0], (
        "the machine is named"
    )
    assert lines[2].startswith("| case | n | armdyn µs |"), "header row"
    assert len(lines) == len(results) + 4, "machine, blank, header, rule, one row per result"
    assert all(line.count("|") == 7 for line in lines[2:]), "six columns in every row"


def test_bench_takes_robots_and_runs_their_cases(tmp_path):
    result = run_armdyn("bench", "urdf/rp_arm.toml", "--quick", "--json")
    assert result.returncode == 0, f"bench urdf/rp_arm.toml: {result.stderr}"
    cases = [r["case"] for r in json.loads(result.stdout)]
    want = ["single-pin", "batch-pin", "closed", "lambdify", "write", "single"]
    if importlib.util.find_spec("symengine") is not None:
        want.insert(4, "symengine")
    assert cases == [f"rp_arm-{c}" for c in want], f"cases of one robot: {cases}"


def test_bench_refuses_a_robot_without_a_closed_form(tmp_path):
    links = "".join("[[links]]\nL = 0.5\nr = 0.25\nm = 1.0\nIzz = 0.02\n" for _ in range(8))
    arm = tmp_path / "eight.toml"
    arm.write_text(links)
    result = run_armdyn("bench", str(arm), "--quick")
    assert_refused(result, f"ROBOT {arm}: no closed form", "links", case="8-link arm")
