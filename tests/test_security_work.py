"""Bounded work through the command line: check, solutions and derive refuse up front.

Each attack runs through the command line with a timeout; accepted
inputs must finish within the bound, refused ones say the limit and why.
"""

from __future__ import annotations

import time

import pytest

from armdyn.limits import DERIVE_MAX_DOF, MAX_CHECK_WORK, MAX_SAMPLES, check_cost
from armdyn.robot.params import random_arm
from tests.helpers import assert_refused, run_armdyn, toml_text


def _params(tmp_path, n: int, seed: int = 1):
    arm = random_arm(n, seed)
    target = tmp_path / f"arm{n}.toml"
    target.write_text(
        f'name = "arm{n}"\n'
        + "".join(
            f"[[links]]\nL = {lk.L!r}\nr = {lk.r!r}\nm = {lk.m!r}\nIzz = {lk.Izz!r}\n"
            for lk in arm.links
        )
    )
    return target


def _timed(*args: str, budget: float):
    start = time.monotonic()
    result = run_armdyn(*args, timeout=90)
    elapsed = time.monotonic() - start
    assert elapsed < budget, f"{args}: took {elapsed:.1f} s (budget {budget} s)"
    return result


def test_check_of_64_links_with_1000_samples_is_refused_up_front(tmp_path):
    result = _timed("check", str(_params(tmp_path, 64)), "--samples", "1000", budget=15)
    assert_refused(result, "64 joints", f"MAX_CHECK_WORK = {MAX_CHECK_WORK:,}", case="64×1000")


def test_a_million_samples_are_refused_up_front():
    result = _timed("check", "--samples", "1000000", budget=15)
    assert_refused(result, "--samples 1000000", f"MAX_SAMPLES = {MAX_SAMPLES}", case="1e6 samples")


def test_the_refusal_names_the_largest_samples_that_fit():
    n, samples = 6, MAX_SAMPLES
    room = MAX_CHECK_WORK // check_cost(n) - (3 + 2 * n)
    result = _timed("check", "erd:ur5", "--samples", str(samples), budget=20)
    assert_refused(result, f"--samples {room} or fewer fits", case="ur5 at MAX_SAMPLES")


def test_a_check_just_inside_the_budget_finishes_in_time(tmp_path):
    n = 24
    room = MAX_CHECK_WORK // check_cost(n) - (3 + 2 * n)
    result = _timed("check", str(_params(tmp_path, n)), "--samples", str(room), budget=60)
    assert result.returncode == 0, f"{n} links, {room} samples: {result.stderr[-500:]}"


def _solution(tmp_path, entry: str, n: int = 3, name: str = "sol.toml"):
    from armdyn.dynamics.form import pairs

    target = tmp_path / name
    target.write_text(
        toml_text(
            {
                "M": [[entry] * n] * n,
                "B": [[entry] * len(pairs(n))] * n,
                "C": [[entry] * n] * n,
                "G": [entry] * n,
            }
        )
    )
    return target


def test_a_1kb_solution_of_seventh_powers_finishes_fast(tmp_path):
    target = _solution(tmp_path, "(q1+q2+q3+L1+L2+L3+r1+r2)**7")
    assert target.stat().st_size < 1100, "case **7: the file is meant to be about 1 KB"
    result = _timed("check", "--solution", str(target), budget=45)
    assert result.returncode == 1, f"**7: exit {result.returncode}: {result.stderr[-500:]}"
    assert "difference too large to print" in result.stdout, f"**7: {result.stdout[-800:]}"
    assert "Traceback" not in result.stderr, "**7: traceback"


@pytest.mark.parametrize("entry", ["(-1)**(1/3)", "2*(-8)**(1/3)*q1"])
def test_a_complex_constant_in_a_solution_is_one_error_line(tmp_path, entry):
    result = _timed("check", "--solution", str(_solution(tmp_path, entry)), budget=30)
    assert_refused(result, "complex", case=entry)


def test_an_entry_that_is_nan_at_the_samples_is_a_wrong_entry(tmp_path):
    entry = "(q1-5)**(1/3)"  # NaN in floating point for every q1 < 5
    result = _timed("check", "--solution", str(_solution(tmp_path, entry)), budget=30)
    assert result.returncode == 1, f"{entry}: exit {result.returncode}: {result.stderr}"
    assert "m11 (M[1,1])" in result.stdout, f"{entry}: m11 not named: {result.stdout}"
    assert "Traceback" not in result.stderr, f"{entry}: traceback"


def test_an_entry_infinite_everywhere_is_one_error_line(tmp_path):
    result = _timed("check", "--solution", str(_solution(tmp_path, "1/(q1-q1)")), budget=30)
    assert_refused(result, "infinite or undefined", case="1/(q1-q1)")


def test_derive_above_its_supported_size_says_so_before_starting(tmp_path):
    n = DERIVE_MAX_DOF + 2
    result = _timed("derive", str(_params(tmp_path, n)), budget=15)
    assert_refused(
        result,
        f"derive of {n} joints would take about",
        "--force",
        f"DERIVE_MAX_DOF = {DERIVE_MAX_DOF}",
        case=f"derive {n}",
    )


def test_derive_of_twelve_links_is_refused_as_well(tmp_path):
    result = _timed("derive", str(_params(tmp_path, 12)), "--format", "json", budget=15)
    assert_refused(result, "derive of 12 joints would take about", case="derive 12")
