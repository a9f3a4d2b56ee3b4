"""``armdyn explore`` pages in real headless Chromium: cells, torques, frames, scene, speed.

Every number read from a page is compared with ``armdyn explicit --json`` (a separate
process, Pinocchio) or with Pinocchio's placements, relative to the largest magnitude of
each term (DESIGN.md, "Engines").
"""

from __future__ import annotations

import re
import sys
import warnings

import numpy as np
import pytest

import armdyn
from armdyn.check.report import ROUND_OFF
from armdyn.cli import main
from armdyn.dynamics.form import pairs
from armdyn.dynamics.simulate import joint_ranges
from tests.helpers import explicit_json
from tests.pages import EXPLORE_PANDA, EXPLORE_ROBOTS, PANDA_GROUP, ExplorerPage, entries_by_name

REL = 1e-9
FRAME_BUDGET = 16.0  # [ms]


def round_off_limits(page, cells: dict, want: dict) -> dict:
    """Return {term: the largest |value| whose cell may read 0} (report.ROUND_OFF of its scale)."""
    largest = {t: 0.0 for t in "MBCG"}
    for entry, (_, value) in cells.items():
        term = want[entry][0]
        largest[term] = max(largest[term], abs(float(value)))
    mbc = max(largest["M"], largest["B"], largest["C"])
    g = max(largest["G"], page.page.evaluate("() => D.gravityScale"))
    return {"M": ROUND_OFF * mbc, "B": ROUND_OFF * mbc, "C": ROUND_OFF * mbc, "G": ROUND_OFF * g}


def configuration(robot, seed: int) -> np.ndarray:
    lo, hi = joint_ranges(robot)
    return lo + (hi - lo) * np.random.default_rng(seed).uniform(0.05, 0.95, robot.n)


@pytest.mark.slow
@pytest.mark.parametrize("name", EXPLORE_ROBOTS)
def test_cells_and_torques_equal_explicit_json(open_explorers, name):
    robot = armdyn.load(name)
    case = name or "default"
    page = open_explorers(name)
    status = page.page.evaluate("() => document.getElementById('selftest').dataset.status")
    assert status == "pass", f"{case}: the page's self-test says {status}"
    ranges = page.page.evaluate(
        "() => [...document.querySelectorAll('input[type=range]"
        "[data-joint]')].map(s => [+s.min, +s.max, s.step])"
    )
    lo, hi = joint_ranges(robot)
    assert ranges == [[a, b, "any"] for a, b in zip(lo.tolist(), hi.tolist())], (
        f"{case}: joint sliders {ranges}"
    )
    for seed in (1, 2):
        q = configuration(robot, seed)
        page.set("data-joint", q)
        shown = page.values("data-joint")
        # A range input keeps its value to about 15 digits: the page computes at that q.
        assert np.allclose(shown, q, rtol=1e-13, atol=0), f"{case}: sliders hold {shown}"
        q = shown
        ref = explicit_json(name, q)
        cells, want = page.read("[data-entry]", "data-entry"), entries_by_name(robot, ref)
        assert set(cells) == set(want), f"{case}: cells {sorted(set(cells) ^ set(want))[:6]}"
        round_off = round_off_limits(page, cells, want)
        for entry, (text, value) in cells.items():
            term, expected, scale = want[entry]
            assert abs(float(value) - expected) <= REL * scale, (
                f"{case} seed {seed}: {entry} = {value}, explicit --json {expected}"
            )
            assert re.fullmatch(r"-?\d+\.\d+", text), f"{case}: {entry} text {text!r}"
            digits = len(text.lstrip("-").replace(".", "").lstrip("0"))
            assert digits >= 6 or float(text) == 0.0, f"{case}: {entry} text {text!r}"
            if float(text) == 0.0 and abs(float(value)) <= round_off[want[entry][0]]:
                continue  # round-off prints as 0 (as in armdyn explicit)
            assert abs(float(text) - float(value)) <= 1e-5 * abs(float(value)) + 1e-300, (
                f"{case}: {entry} text {text!r} is not data-value {value}"
            )
        qd, qdd = np.linspace(-1.0, 0.8, robot.n), np.linspace(2.0, -3.3, robot.n)
        page.set("data-rate", qd)
        page.set("data-accel", qdd)
        qd, qdd = page.values("data-rate"), page.values("data-accel")  # within their ranges
        assert np.all(qd != 0) and np.all(qdd != 0), f"{case}: q̇ {qd}, q̈ {qdd}"
        M, B, C = (np.array(ref[t], dtype=float).reshape(robot.n, -1) for t in "MBC")
        prods = np.array([qd[j] * qd[k] for j, k in pairs(robot.n)])
        parts = {
            "M": M @ qdd,
            "B": B @ prods if len(prods) else np.zeros(robot.n),
            "C": C @ qd**2,
            "G": np.array(ref["G"], dtype=float),
        }
        scale = max(np.max(np.abs(v)) for v in parts.values())
        for part, values in parts.items():
            bars = page.read(f'[data-part="{part}"]', "data-torque")
            for k in range(robot.n):
                got = float(bars[str(k + 1)][1])
                assert abs(got - values[k]) <= REL * scale, (
                    f"{case} seed {seed}: torque {part} of joint {k + 1} {got} != {values[k]}"
                )
        page.set("data-rate", np.zeros(robot.n))
        page.set("data-accel", np.zeros(robot.n))
    page.assert_clean(case)


@pytest.mark.slow
@pytest.mark.parametrize("name", [p for p in EXPLORE_ROBOTS if p.id == "ur5"])
def test_round_off_cells_read_zero_and_keep_their_value(open_explorers, name, capsys):
    robot = armdyn.load(name)
    page = open_explorers(name)
    page.set("data-joint", np.zeros(robot.n))
    cells = page.read("[data-entry]", "data-entry")
    text, value = cells["2b_512"]
    assert text == "0.000000" and 0 < abs(float(value)) < 1e-11, (
        f"ur5 at q = 0: 2b_512 (round-off of the URDF's π/2, {value}) reads {text!r}, not 0"
    )
    assert main(["explicit", name, "--q", ",".join(["0"] * robot.n), "--engine", "pinocchio"]) == 0
    explicit_zeros = set(re.findall(r"(\S+) = +0(?=\s|$)", capsys.readouterr().out))
    page_zeros = {entry for entry, (text, _) in cells.items() if float(text) == 0.0}
    assert page_zeros == explicit_zeros, (
        f"ur5 at q = 0: zeros only on the page {sorted(page_zeros - explicit_zeros)}, only in "
        f"armdyn explicit {sorted(explicit_zeros - page_zeros)}"
    )
    page.set("data-joint", configuration(robot, 1))


@pytest.mark.parametrize("name", EXPLORE_ROBOTS)
def test_link_frames_equal_pinocchio(open_explorers, name):
    from armdyn.viz.view import Scene

    robot = armdyn.load(name)
    scene = Scene(robot)
    page = open_explorers(name)
    for seed in (3, 4):
        q = configuration(robot, seed)
        got = page.page.evaluate("q => armdyn.kinematics(q)", q.tolist())
        want = scene.placements(q)
        assert set(got) == set(want), f"{name}: nodes {sorted(set(got) ^ set(want))}"
        for node, T in want.items():
            err = np.max(np.abs(np.array(got[node]).reshape(4, 4, order="F") - T))
            assert err <= 1e-12, f"{name} seed {seed}: {node} placed {err:.2e} off Pinocchio"
    page.assert_clean(name or "default")


def test_canvas_changes_when_a_slider_moves(browser, explore_pages):
    page = ExplorerPage(browser, explore_pages(None).as_uri(), viewport=(1000, 700))
    before, again = page.canvas(), page.canvas()
    page.set("data-joint", [0.9, -1.1, 0.6])
    after = page.canvas()
    still = np.mean(np.abs(before - again).max(axis=2) > 0.1)
    moved = np.mean(np.abs(before - after).max(axis=2) > 0.1)
    assert still < 1e-4, f"default: the canvas changes with no slider moved ({still:.4%} px)"
    assert moved > 0.002, f"default: moving the sliders changed only {moved:.4%} px"
    page.close("default")


@pytest.mark.slow
@PANDA_GROUP
def test_update_after_a_slider_event_is_timed_in_the_page_for_the_panda(browser, explore_pages):
    """The page times every update with performance.now(); the test reports the figures
    against one animation frame (FRAME_BUDGET) instead of asserting a time (a loaded
    machine must not fail the suite: speed belongs to the benchmark)."""
    page = ExplorerPage(browser, explore_pages(EXPLORE_PANDA).as_uri())
    robot = armdyn.load(EXPLORE_PANDA)
    for seed in range(40):
        q = configuration(robot, 100 + seed)
        k = seed % robot.n
        page.page.evaluate(
            "([k, v]) => { const s = document.querySelector("
            '`input[data-joint="${k + 1}"]`); s.value = String(v); '
            "s.dispatchEvent(new Event('input')); }",
            [k, float(q[k])],
        )
    times = np.array(page.page.evaluate("() => armdyn.timings"))[10:]  # after warm-up
    median, worst = float(np.median(times)), float(np.max(times))
    print(
        f"\nexplore erd:panda (n = {robot.n}): update after a slider event: median "
        f"{median:.2f} ms, max {worst:.2f} ms over {len(times)} events",
        file=sys.__stdout__,
    )
    assert len(times) == 30 and np.all(np.isfinite(times)) and np.all(times >= 0), (
        f"panda: one timing per slider event after the warm-up, got {times}"
    )
    if median >= FRAME_BUDGET:
        warnings.warn(f"panda: median update {median:.2f} ms ≥ {FRAME_BUDGET} ms", stacklevel=1)
    page.close("panda")
