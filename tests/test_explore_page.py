"""``armdyn explore`` pages beyond their numbers: offline and small, the self-test banner,
the symbolic entries, the notebook iframe, the live server and the README screenshot."""

from __future__ import annotations

import json
import re
import socket
import subprocess
from pathlib import Path

import numpy as np
import pytest

import armdyn
from tests.helpers import explicit_json, listening_addresses, start_armdyn, stop_server
from tests.pages import (
    DEFAULT_GROUP,
    EXPLORE_PANDA,
    EXPLORE_ROBOTS,
    PANDA_GROUP,
    ExplorerPage,
    entries_by_name,
)

REL = 1e-9
DATA = re.compile(r'<script id="armdyn-data" type="application/json">(.*?)</script>', re.S)


@pytest.mark.parametrize(
    "name",
    [
        *EXPLORE_ROBOTS,
        pytest.param(EXPLORE_PANDA, id="panda", marks=[pytest.mark.slow, PANDA_GROUP]),
    ],
)
def test_page_holds_no_external_url_and_fits_its_size(explore_pages, name):
    path = explore_pages(name)
    text = path.read_text(encoding="utf-8")
    found = re.findall(r"""(?:src|href)\s*=\s*["']?\s*(?:https?:)?//[^"'\s>]*""", text, re.I)
    assert found == [], f"{name}: external URLs {found[:5]}"
    limit = {None: 3, EXPLORE_PANDA: 15}.get(name, 15)  # [MB]
    assert path.stat().st_size <= limit * 2**20, f"{name}: {path.stat().st_size} B > {limit} MB"


def test_self_test_shows_a_red_banner_when_values_disagree(browser, explore_pages, tmp_path):
    """A page whose data has a value changed by 1e-7 (relative) fails the self-test it runs
    as it loads and shows the banner; changed by 1e-12 instead, the self-test run again
    passes (within the tolerance)."""
    from armdyn.viz.explore import script_json

    text = explore_pages(None).read_text(encoding="utf-8")
    data = json.loads(DATA.search(text).group(1))
    value = data["selfTest"][1]["values"][0]
    data["selfTest"][1]["values"][0] = value * (1 + 1e-7)
    tampered = tmp_path / "tampered.html"
    tampered.write_text(
        DATA.sub(lambda m: m.group(0).replace(m.group(1), script_json(data)), text),
        encoding="utf-8",
    )
    page = ExplorerPage(browser, tampered.as_uri())
    status = "() => document.getElementById('selftest').dataset.status"
    banner = "() => !document.getElementById('banner').hidden"
    assert page.page.evaluate(status) == "fail", "m11 × (1 + 1e-7): the self-test fails at load"
    assert page.page.evaluate(banner) is True, "m11 × (1 + 1e-7): the banner shows"
    page.page.evaluate("v => { D.selfTest[1].values[0] = v; selfTest(); }", value * (1 + 1e-12))
    assert page.page.evaluate(status) == "pass", "m11 × (1 + 1e-12): the self-test passes"
    page.close("tampered self-test")


@DEFAULT_GROUP
def test_symbolic_entries_evaluate_to_the_cells(open_explorers):
    from armdyn.check.solution import parse_expression
    from armdyn.symbolic.derivation import derive

    robot = armdyn.load(None)
    values = {s.name: v for s, v in derive(robot).parameters.items()}
    page = open_explorers(None)
    q = [0.4, -0.9, 1.3]
    page.set("data-joint", q)
    page.page.click("#show-symbolic")
    page.page.wait_for_function("() => document.body.dataset.symbolicLoaded === '1'")
    visible = page.page.evaluate(
        "() => getComputedStyle(document.querySelector('[data-symbolic]')).display"
    )
    assert visible != "none", "default: the symbolic entries stay hidden when toggled on"
    texts = page.read("[data-symbolic]", "data-symbolic")
    cells = page.read("[data-entry]", "data-entry")
    assert set(texts) == set(cells), "default: a cell without its symbolic entry"
    subs = {**{f"q{k + 1}": x for k, x in enumerate(q)}, **values}
    for entry, (text, _) in texts.items():
        expr = parse_expression(text, robot.n, where=entry)
        got = float(expr.subs({s: subs[s.name] for s in expr.free_symbols}))
        assert got == pytest.approx(float(cells[entry][1]), rel=1e-12, abs=1e-12), (
            f"default: {entry} = {text} gives {got}, the cell {cells[entry][1]}"
        )
    assert "c23" in texts["m11"][0], f"default: m11 is {texts['m11'][0]}, no shorthand c23"
    assert "c123" in texts["G1"][0], f"default: G1 is {texts['G1'][0]}, no shorthand c123"
    page.page.click("#show-symbolic")
    hidden = page.page.evaluate(
        "() => getComputedStyle(document.querySelector('[data-symbolic]')).display"
    )
    assert hidden == "none", "default: the symbolic entries hide when toggled off"
    page.assert_clean("default symbolic")


def test_notebook_iframe_runs_the_page(browser):
    from armdyn.viz.explore import notebook_explore

    html = notebook_explore(None, height=500).data
    page = browser.new_page(viewport={"width": 1200, "height": 700})
    try:
        page.set_content(f"<html><body>{html}</body></html>")
        frame = page.frames[1]
        frame.wait_for_function("() => document.body.dataset.ready === '1'", timeout=60_000)
        status = frame.evaluate("() => document.getElementById('selftest').dataset.status")
        cells = frame.evaluate("() => document.querySelectorAll('[data-entry]').length")
    finally:
        page.close()
    assert status == "pass", f"notebook iframe: self-test {status}"
    assert cells == 3 * 3 + 3 * 3 + 3 * 3 + 3, f"notebook iframe: {cells} cells"


def test_serve_binds_localhost_shows_the_page_and_stops_on_sigterm(browser):
    busy = socket.socket()
    busy.bind(("127.0.0.1", 0))
    busy.listen()
    port = busy.getsockname()[1]
    proc, line, match = start_armdyn(
        "explore", "--serve", "--port", str(port), path="explore", stderr=subprocess.DEVNULL
    )
    try:
        assert match, f"explore --serve printed {line!r}"
        assert int(match.group(1)) != port, f"explore --serve: busy port {port} not skipped"
        listening = listening_addresses(proc.pid)
        assert listening and all(a.ip == "127.0.0.1" for a in listening), (
            f"explore --serve listens on {listening}"
        )
        page = ExplorerPage(browser, match.group(0))
        page.page.wait_for_function(
            "() => { let n = 0; viewer.scene.traverse(o => "
            "{ if (o.isMesh) n++; }); return n >= 4; }",
            timeout=30_000,
        )
        page.set("data-joint", [0.3, 0.2, -0.4])
        cells = page.read("[data-entry]", "data-entry")
        want = entries_by_name(armdyn.load(None), explicit_json(None, [0.3, 0.2, -0.4]))
        for entry, (_, value) in cells.items():
            assert abs(float(value) - want[entry][1]) <= REL * want[entry][2], (
                f"--serve: {entry} = {value}, explicit --json {want[entry][1]}"
            )
        page.close("explore --serve")
        stop_server(proc, "explore --serve")
    finally:
        busy.close()
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        proc.stdout.close()


@DEFAULT_GROUP
def test_screenshot_for_the_readme(open_explorers, tmp_path):
    """Screenshot the default page; ARMDYN_DOCS_SCREENSHOT=PATH also writes it there."""
    import os

    page = open_explorers(None)
    size = page.page.viewport_size
    page.page.set_viewport_size({"width": 1280, "height": 720})
    page.set("data-joint", [0.5, -0.9, 1.2])
    page.set("data-rate", [0.8, -0.5, 1.0])
    page.set("data-accel", [0.0, 0.0, 0.0])
    before = page.canvas()
    target = Path(os.environ.get("ARMDYN_DOCS_SCREENSHOT", tmp_path / "explore.png"))
    page.page.screenshot(path=str(target))
    assert target.stat().st_size > 10_000, f"screenshot {target}: {target.stat().st_size} B"
    assert np.mean(before.max(axis=2) - before.min(axis=2) > 0.35) > 0.001, (
        "screenshot: no coloured link in the view"
    )
    page.set("data-rate", [0.0, 0.0, 0.0])
    page.page.set_viewport_size(size)
    page.assert_clean("default screenshot")


@DEFAULT_GROUP
def test_planar_page_shows_the_tips_lambda_live(open_explorers):
    """The default (planar) page's Λ cells and ellipse against armdyn.operational_space."""
    from armdyn.opspace.space import operational_space

    robot = armdyn.load(None)
    page = open_explorers(None)
    status = page.page.evaluate("() => document.getElementById('lambda-panel').dataset.selfTest")
    assert status == "pass", f"default: the page's Λ self-test {status}"
    for q in ([0.4, -0.9, 1.3], [1.1, 0.7, -1.6], [-2.0, 2.4, 0.3]):
        page.set("data-joint", q)
        want = operational_space(robot, np.array(q)).Lambda
        cells = page.read("[data-lambda]", "data-lambda")
        assert sorted(cells) == ["Lambda11", "Lambda12", "Lambda21", "Lambda22"], sorted(cells)
        for i in range(2):
            for j in range(2):
                text, value = cells[f"Lambda{i + 1}{j + 1}"]
                case = f"default q = {q}: Lambda{i + 1}{j + 1}"
                assert abs(float(value) - want[i, j]) <= REL * np.abs(want).max(), (
                    f"{case} = {value}, armdyn.operational_space {want[i, j]}"
                )
                assert abs(float(text) - want[i, j]) <= 1e-5 * np.abs(want).max(), case
        masses = page.page.evaluate(
            "() => document.querySelector('[data-ellipse]').dataset.masses.split(',').map(Number)"
        )
        low, high = np.linalg.eigvalsh(want)
        assert masses == pytest.approx([low, high], rel=1e-9), f"default q = {q}: ellipse axes"
        angle = float(
            page.page.evaluate("() => document.querySelector('[data-ellipse]').dataset.angle")
        )
        u = np.array([np.cos(angle), np.sin(angle)])  # the major axis: the largest effective mass
        assert 1.0 / (u @ np.linalg.solve(want, u)) == pytest.approx(high, rel=1e-9), (
            f"default q = {q}: the ellipse's major axis is along the largest effective mass"
        )
    page.set("data-joint", [0.0, 0.0, 0.0])  # stretched out: J M⁻¹ Jᵀ is singular
    singular = page.page.evaluate("() => document.getElementById('lambda-panel').dataset.singular")
    assert singular == "1", "default q = 0: Λ is shown as singular"
    page.assert_clean("default Λ")


def test_only_planar_pages_carry_the_lambda_panel():
    from armdyn.viz.explore_data import opspace_data

    data = opspace_data(armdyn.load(None))
    assert (data["frame"], data["task"], data["rows"]) == ("tip", "xy", [0, 1]), data
    assert len(data["selfTest"]) >= 2, "the page's Λ self-test has configurations"
    assert opspace_data(armdyn.load("erd:ur5")) is None, "erd:ur5 is not planar: no Λ panel"
