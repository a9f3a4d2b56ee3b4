"""``armdyn explore`` pages in real headless Chromium: cells, torques, frames, scene, speed.

Every number read from a page is compared with ``armdyn explicit --json`` (a separate
process, Pinocchio) or with Pinocchio's placements, relative to the largest magnitude of
each term (DESIGN.md, "Engines").
"""

from __future__ import annotations

import io
import json
import re
import socket
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import listening_addresses, run_armdyn, stop_server

import armdyn
from armdyn.apps.simulate import joint_ranges
from armdyn.form import pairs

REL = 1e-9
# The DH arm: replace "erd:panda" by a DH parameters file (e.g. "urdf/stanford.toml") once
# the DH arms are merged; the Panda then stays in PANDA for the timing test.
DH_ARM = pytest.param("erd:panda", marks=pytest.mark.slow, id="dh-placeholder-panda")
ROBOTS = [pytest.param(None, id="default"), pytest.param("erd:ur5", id="ur5"), DH_ARM]
PANDA = "erd:panda"
FRAME_BUDGET = 16.0  # [ms]
DATA = re.compile(r'<script id="armdyn-data" type="application/json">(.*?)</script>', re.S)


@pytest.fixture(scope="module")
def pages(tmp_path_factory):
    """Build each robot's page once (``armdyn explore ROBOT --html``); return a getter."""
    folder, made = tmp_path_factory.mktemp("explore"), {}

    def page(robot: str | None) -> Path:
        if robot not in made:
            path = folder / f"{(robot or 'default').replace(':', '_')}.html"
            res = run_armdyn("explore", *([robot] if robot else []), "--html", str(path),
                             timeout=1500)
            assert res.returncode == 0, f"explore {robot}: {res.stderr[-2000:]}"
            made[robot] = path
        return made[robot]

    return page


class Page:
    """An explorer page open in Chromium, offline, its console errors collected."""

    def __init__(self, browser, url: str, viewport=(1280, 800)) -> None:
        self.page = browser.new_page(viewport={"width": viewport[0], "height": viewport[1]})
        self.errors, self.remote = [], []
        self.page.on("console", lambda m: m.type == "error" and self.errors.append(m.text))
        self.page.on("pageerror", lambda e: self.errors.append(str(e)))
        self.page.route("**/*", self._offline)
        self.page.goto(url)
        self.page.wait_for_function("() => document.body.dataset.ready === '1'",
                                    timeout=120_000)

    def _offline(self, route):
        if route.request.url.startswith(("file:", "data:", "http://127.0.0.1", "ws://127.")):
            return route.continue_()
        self.remote.append(route.request.url)
        return route.abort()

    def set(self, attr: str, values) -> None:
        """Set the sliders ``[attr=K]`` to ``values`` (value, then an input event)."""
        self.page.evaluate("([attr, values]) => values.forEach((v, k) => { const s = "
                           "document.querySelector(`input[type=range][${attr}=\"${k + 1}\"]`);"
                           " s.value = String(v); s.dispatchEvent(new Event('input')); })",
                           [attr, [float(v) for v in values]])

    def values(self, attr: str) -> np.ndarray:
        """Return the values of the sliders ``[attr]`` (clamped to their ranges)."""
        return np.array(self.page.evaluate(f"() => [...document.querySelectorAll("
                                           f"'input[{attr}]')].map(s => s.valueAsNumber)"))

    def read(self, selector: str, key: str) -> dict:
        return self.page.evaluate("([sel, key]) => Object.fromEntries([...document."
                                  "querySelectorAll(sel)].map(e => [e.getAttribute(key), "
                                  "[e.textContent, e.dataset.value]]))", [selector, key])

    def canvas(self) -> np.ndarray:
        from PIL import Image

        self.page.evaluate("() => new Promise(r => requestAnimationFrame(() => "
                           "requestAnimationFrame(r)))")
        png = self.page.locator("#meshcat-pane canvas").screenshot()
        return np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), dtype=float) / 255.0

    def close(self, case: str) -> None:
        self.page.close()
        assert self.errors == [], f"{case}: console errors {self.errors[:5]}"
        assert self.remote == [], f"{case}: the page asked the network for {self.remote}"


def explicit_json(robot: str | None, q) -> dict:
    res = run_armdyn("explicit", *([robot] if robot else []), "--q",
                     ",".join(repr(float(x)) for x in q), "--json")
    assert res.returncode == 0, f"explicit {robot}: {res.stderr}"
    return json.loads(res.stdout)


def configuration(robot, seed: int) -> np.ndarray:
    lo, hi = joint_ranges(robot)
    return lo + (hi - lo) * np.random.default_rng(seed).uniform(0.05, 0.95, robot.n)


def named(robot, ref: dict) -> dict[str, tuple[str, float, float]]:
    """Return {entry name: (term, value, scale of its term)} of ``explicit --json``."""
    from armdyn.form import entry_name

    n, out = robot.n, {}
    for term in "MBCG":
        values = np.array(ref[term], dtype=float).reshape(n, -1)
        scale = max(np.max(np.abs(values), initial=0.0), 1e-300)
        for i in range(n):
            for c in range(values.shape[1]):
                out[entry_name(term, i, c, n)] = (term, float(values[i, c]), scale)
    return out


@pytest.mark.parametrize("name", ROBOTS)
def test_cells_and_torques_equal_explicit_json(browser, pages, name):
    robot = armdyn.load(name)
    case = name or "default"
    page = Page(browser, pages(name).as_uri())
    status = page.page.evaluate("() => document.getElementById('selftest').dataset.status")
    assert status == "pass", f"{case}: the page's self-test says {status}"
    ranges = page.page.evaluate("() => [...document.querySelectorAll('input[type=range]"
                                "[data-joint]')].map(s => [+s.min, +s.max, s.step])")
    lo, hi = joint_ranges(robot)
    assert ranges == [[a, b, "any"] for a, b in zip(lo.tolist(), hi.tolist())], \
        f"{case}: joint sliders {ranges}"
    for seed in (1, 2):
        q = configuration(robot, seed)
        page.set("data-joint", q)
        shown = page.values("data-joint")
        # A range input keeps its value to about 15 digits: the page computes at that q.
        assert np.allclose(shown, q, rtol=1e-13, atol=0), f"{case}: sliders hold {shown}"
        q = shown
        ref = explicit_json(name, q)
        cells, want = page.read("[data-entry]", "data-entry"), named(robot, ref)
        assert set(cells) == set(want), f"{case}: cells {sorted(set(cells) ^ set(want))[:6]}"
        for entry, (text, value) in cells.items():
            term, expected, scale = want[entry]
            assert abs(float(value) - expected) <= REL * scale, \
                f"{case} seed {seed}: {entry} = {value}, explicit --json {expected}"
            assert re.fullmatch(r"-?\d+\.\d+", text), f"{case}: {entry} text {text!r}"
            digits = len(text.lstrip("-").replace(".", "").lstrip("0"))
            assert digits >= 6 or float(text) == 0.0, f"{case}: {entry} text {text!r}"
            assert abs(float(text) - float(value)) <= 1e-5 * abs(float(value)) + 1e-300, \
                f"{case}: {entry} text {text!r} is not data-value {value}"
        qd, qdd = np.linspace(-1.0, 0.8, robot.n), np.linspace(2.0, -3.3, robot.n)
        page.set("data-rate", qd)
        page.set("data-accel", qdd)
        qd, qdd = page.values("data-rate"), page.values("data-accel")  # within their ranges
        assert np.all(qd != 0) and np.all(qdd != 0), f"{case}: q̇ {qd}, q̈ {qdd}"
        M, B, C = (np.array(ref[t], dtype=float).reshape(robot.n, -1) for t in "MBC")
        prods = np.array([qd[j] * qd[k] for j, k in pairs(robot.n)])
        parts = {"M": M @ qdd, "B": B @ prods if len(prods) else np.zeros(robot.n),
                 "C": C @ qd ** 2, "G": np.array(ref["G"], dtype=float)}
        scale = max(np.max(np.abs(v)) for v in parts.values())
        for part, values in parts.items():
            bars = page.read(f'[data-part="{part}"]', "data-torque")
            for k in range(robot.n):
                got = float(bars[str(k + 1)][1])
                assert abs(got - values[k]) <= REL * scale, \
                    f"{case} seed {seed}: torque {part} of joint {k + 1} {got} != {values[k]}"
        page.set("data-rate", np.zeros(robot.n))
        page.set("data-accel", np.zeros(robot.n))
    page.close(case)


@pytest.mark.parametrize("name", ROBOTS)
def test_link_frames_equal_pinocchio(browser, pages, name):
    from armdyn.apps.visualise import Scene

    robot = armdyn.load(name)
    scene = Scene(robot)
    page = Page(browser, pages(name).as_uri())
    for seed in (3, 4):
        q = configuration(robot, seed)
        got = page.page.evaluate("q => armdyn.kinematics(q)", q.tolist())
        want = scene.placements(q)
        assert set(got) == set(want), f"{name}: nodes {sorted(set(got) ^ set(want))}"
        for node, T in want.items():
            err = np.max(np.abs(np.array(got[node]).reshape(4, 4, order="F") - T))
            assert err <= 1e-12, f"{name} seed {seed}: {node} placed {err:.2e} off Pinocchio"
    page.close(name or "default")


def test_canvas_changes_when_a_slider_moves(browser, pages):
    page = Page(browser, pages(None).as_uri(), viewport=(1000, 700))
    before, again = page.canvas(), page.canvas()
    page.set("data-joint", [0.9, -1.1, 0.6])
    after = page.canvas()
    still = np.mean(np.abs(before - again).max(axis=2) > 0.1)
    moved = np.mean(np.abs(before - after).max(axis=2) > 0.1)
    assert still < 1e-4, f"default: the canvas changes with no slider moved ({still:.4%} px)"
    assert moved > 0.002, f"default: moving the sliders changed only {moved:.4%} px"
    page.close("default")


@pytest.mark.slow
def test_update_after_a_slider_event_fits_one_frame_for_the_panda(browser, pages):
    page = Page(browser, pages(PANDA).as_uri())
    robot = armdyn.load(PANDA)
    for seed in range(40):
        q = configuration(robot, 100 + seed)
        k = seed % robot.n
        page.page.evaluate("([k, v]) => { const s = document.querySelector("
                           "`input[data-joint=\"${k + 1}\"]`); s.value = String(v); "
                           "s.dispatchEvent(new Event('input')); }", [k, float(q[k])])
    times = np.array(page.page.evaluate("() => armdyn.timings"))[10:]  # after warm-up
    median, worst = float(np.median(times)), float(np.max(times))
    print(f"\nexplore erd:panda (n = {robot.n}): update after a slider event: median "
          f"{median:.2f} ms, max {worst:.2f} ms over {len(times)} events", file=sys.__stdout__)
    assert median < FRAME_BUDGET, f"panda: median update {median:.2f} ms"
    page.close("panda")


@pytest.mark.parametrize("name", ROBOTS)
def test_page_holds_no_external_url_and_fits_its_size(pages, name):
    path = pages(name)
    text = path.read_text(encoding="utf-8")
    found = re.findall(r"""(?:src|href)\s*=\s*["']?\s*(?:https?:)?//[^"'\s>]*""", text, re.I)
    assert found == [], f"{name}: external URLs {found[:5]}"
    limit = {None: 3, PANDA: 15}.get(name, 15)  # [MB]
    assert path.stat().st_size <= limit * 2**20, f"{name}: {path.stat().st_size} B > {limit} MB"


def test_self_test_shows_a_red_banner_when_values_disagree(browser, pages, tmp_path):
    from armdyn.apps.explore import script_json

    text = pages(None).read_text(encoding="utf-8")
    data = json.loads(DATA.search(text).group(1))
    banner = "() => !document.getElementById('banner').hidden"
    for change, fails in ((1 + 1e-12, False), (1 + 1e-7, True)):
        data["selfTest"][1]["values"][0] *= change
        tampered = tmp_path / f"tampered{fails}.html"
        tampered.write_text(DATA.sub(lambda m: m.group(0).replace(m.group(1), script_json(data)),
                                     text), encoding="utf-8")
        page = Page(browser, tampered.as_uri())
        status = page.page.evaluate("() => document.getElementById('selftest').dataset.status")
        assert status == ("fail" if fails else "pass"), f"m11 × {change}: status {status}"
        assert page.page.evaluate(banner) == fails, f"m11 × {change}: banner shown {not fails}"
        page.page.close()
        data["selfTest"][1]["values"][0] /= change


def test_symbolic_entries_evaluate_to_the_cells(browser, pages):
    from armdyn.apps.solution import parse_expression
    from armdyn.symbolic.derivation import derive

    robot = armdyn.load(None)
    values = {s.name: v for s, v in derive(robot).parameters.items()}
    page = Page(browser, pages(None).as_uri())
    q = [0.4, -0.9, 1.3]
    page.set("data-joint", q)
    page.page.click("#show-symbolic")
    page.page.wait_for_function("() => document.body.dataset.symbolicLoaded === '1'")
    visible = page.page.evaluate("() => getComputedStyle(document.querySelector("
                                 "'[data-symbolic]')).display")
    assert visible != "none", "default: the symbolic entries stay hidden when toggled on"
    texts = page.read("[data-symbolic]", "data-symbolic")
    cells = page.read("[data-entry]", "data-entry")
    assert set(texts) == set(cells), "default: a cell without its symbolic entry"
    subs = {**{f"q{k + 1}": x for k, x in enumerate(q)}, **values}
    for entry, (text, _) in texts.items():
        expr = parse_expression(text, robot.n, where=entry)
        got = float(expr.subs({s: subs[s.name] for s in expr.free_symbols}))
        assert got == pytest.approx(float(cells[entry][1]), rel=1e-12, abs=1e-12), \
            f"default: {entry} = {text} gives {got}, the cell {cells[entry][1]}"
    assert "c23" in texts["m11"][0], f"default: m11 is {texts['m11'][0]}, no shorthand c23"
    assert "c123" in texts["G1"][0], f"default: G1 is {texts['G1'][0]}, no shorthand c123"
    page.close("default symbolic")


def test_notebook_iframe_runs_the_page(browser):
    from armdyn.apps.explore import notebook_explore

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
    proc = subprocess.Popen([sys.executable, "-m", "armdyn", "explore", "--serve", "--port",
                             str(port)], stdout=subprocess.PIPE, stderr=subprocess.DEVNULL,
                            text=True, start_new_session=True)
    try:
        line = proc.stdout.readline()
        match = re.search(r"http://127\.0\.0\.1:(\d+)/explore", line)
        assert match, f"explore --serve printed {line!r}"
        assert int(match.group(1)) != port, f"explore --serve: busy port {port} not skipped"
        listening = listening_addresses(proc.pid)
        assert listening and all(a.ip == "127.0.0.1" for a in listening), \
            f"explore --serve listens on {listening}"
        page = Page(browser, match.group(0))
        page.page.wait_for_function("() => { let n = 0; viewer.scene.traverse(o => "
                                    "{ if (o.isMesh) n++; }); return n >= 4; }",
                                    timeout=30_000)
        page.set("data-joint", [0.3, 0.2, -0.4])
        cells = page.read("[data-entry]", "data-entry")
        want = named(armdyn.load(None), explicit_json(None, [0.3, 0.2, -0.4]))
        for entry, (_, value) in cells.items():
            assert abs(float(value) - want[entry][1]) <= REL * want[entry][2], \
                f"--serve: {entry} = {value}, explicit --json {want[entry][1]}"
        page.close("explore --serve")
        stop_server(proc, "explore --serve")
    finally:
        busy.close()
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        proc.stdout.close()


def test_screenshot_for_the_readme(browser, pages, tmp_path):
    """Screenshot the default page; ARMDYN_DOCS_SCREENSHOT=PATH also writes it there."""
    import os

    page = Page(browser, pages(None).as_uri(), viewport=(1280, 720))
    page.set("data-joint", [0.5, -0.9, 1.2])
    page.set("data-rate", [0.8, -0.5, 1.0])
    before = page.canvas()
    target = Path(os.environ.get("ARMDYN_DOCS_SCREENSHOT", tmp_path / "explore.png"))
    page.page.screenshot(path=str(target))
    assert target.stat().st_size > 10_000, f"screenshot {target}: {target.stat().st_size} B"
    assert np.mean(before.max(axis=2) - before.min(axis=2) > 0.35) > 0.001, \
        "screenshot: no coloured link in the view"
    page.close("default screenshot")
