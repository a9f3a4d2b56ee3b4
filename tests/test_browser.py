"""The scene in real headless Chromium: static HTML from file:// and the live server.

Link colours are found in screenshots by hue: a pixel counts for link i when it is
saturated and bright enough and its hue is within HUE_TOL of link_color(i)'s, so the
lighting's shading (which changes brightness and saturation, not hue) does not matter.
The scene's background and grid are grey and its axes are hidden, so the control, the
same page with the robot's node hidden (HIDE_ROBOT), has none of those hues.
"""

from __future__ import annotations

import colorsys
import io
import os
import signal
import socket
import subprocess
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

import armdyn
from armdyn.robot.params import random_arm
from armdyn.robot.urdf import link_color
from armdyn.viz.view import ROOT, make_scene, write_html
from tests.helpers import listening_addresses, run_armdyn, start_armdyn, stop_server

HUE_TOL = 8.0  # [degrees]
MIN_PIXELS = 20  # pixels of a link's hue for it to count as drawn (640×480 view)
MESHES = (
    "() => { let n = 0; if (!window.viewer) return -1; "
    "viewer.scene.traverse(o => { if (o.isMesh) n++; }); return n; }"
)
VISIBLE_MESHES = (
    "() => { let n = 0; viewer.scene.traverseVisible(o => { if (o.isMesh) n++; }); return n; }"
)
# A seek that hides the robot: the scene as it stands without the arm, the control.
HIDE_ROBOT = {
    "type": "set_property",
    "path": f"/meshcat/{ROOT}/robot",
    "property": "visible",
    "value": False,
}
HIDE_GRID = {"type": "set_property", "path": "/Grid", "property": "visible", "value": False}


def screenshots(
    browser,
    url: str,
    meshes: int,
    seeks: list,
    size: tuple[int, int] = (640, 480),
    on_load: Callable | None = None,
) -> list[np.ndarray]:
    """Open ``url`` offline, wait for ``meshes`` meshes; return an RGB screenshot per seek.

    A seek is a time of the animation [s] (paused there), None (the page as loaded) or a
    meshcat command (a dict) that the viewer handles first; after HIDE_ROBOT no mesh may
    remain drawn (a control that still shows the robot would pass a moving arm's test).
    ``on_load(page)``, when given, runs once the meshes are there (a test's own checks).
    """
    from PIL import Image

    page = browser.new_page(viewport={"width": size[0], "height": size[1]})
    remote = []

    def offline(route):
        if route.request.url.startswith(("file:", "data:", "http://127.0.0.1", "ws://127.")):
            return route.continue_()
        remote.append(route.request.url)
        return route.abort()

    page.route("**/*", offline)
    images = []
    try:
        page.goto(url)
        page.wait_for_function(f"() => ({MESHES})() >= {meshes}", timeout=30_000)
        if on_load is not None:
            on_load(page)
        for seek in seeks:
            if isinstance(seek, dict):
                page.evaluate("command => viewer.handle_command(command)", seek)
                drawn = page.evaluate(VISIBLE_MESHES) if seek is HIDE_ROBOT else 0
                assert drawn == 0, f"{url}: {drawn} meshes drawn with the robot hidden"
            elif seek is not None:
                page.evaluate(f"() => {{ viewer.animator.pause(); viewer.animator.seek({seek}); }}")
            page.evaluate(
                "() => new Promise(r => requestAnimationFrame(() => requestAnimationFrame(r)))"
            )
            png = page.screenshot()
            images.append(np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), dtype=float))
    finally:
        page.close()
    assert remote == [], f"{url}: the page asked the network for {remote}"
    return [img / 255.0 for img in images]


def screenshot(
    browser, url: str, meshes: int, seek: float | None = None, size: tuple[int, int] = (640, 480)
) -> np.ndarray:
    """Open ``url`` offline, wait for ``meshes`` meshes, return the RGB screenshot."""
    return screenshots(browser, url, meshes, [seek], size)[0]


def hue_counts(img: np.ndarray, n: int) -> list[int]:
    """Return, for links 0…n-1, how many pixels have that link's hue."""
    mx, mn = img.max(axis=2), img.min(axis=2)
    sat = np.where(mx > 0, (mx - mn) / np.maximum(mx, 1e-9), 0.0)
    hsv = np.vectorize(lambda r, g, b: colorsys.rgb_to_hsv(r, g, b)[0], otypes=[float])
    strong = (sat > 0.35) & (mx > 0.2)
    hue = np.zeros(mx.shape)
    hue[strong] = 360.0 * hsv(img[strong][:, 0], img[strong][:, 1], img[strong][:, 2])
    counts = []
    for i in range(n):
        ref = 360.0 * colorsys.rgb_to_hsv(*link_color(i)[:3])[0]
        d = np.abs((hue - ref + 180.0) % 360.0 - 180.0)
        counts.append(int(np.sum(strong & (d <= HUE_TOL))))
    return counts


def file_url(path: Path) -> str:
    return path.resolve().as_uri()


@pytest.mark.parametrize("case", ["default", "random6"])
def test_static_html_draws_each_link_colour(browser, tmp_path, case):
    robot = armdyn.load(None if case == "default" else random_arm(6, seed=5))
    q = np.linspace(0.4, -0.3, robot.n)
    page = write_html(tmp_path / "arm.html", make_scene(robot, q))

    def controls_closed(page) -> None:
        closed = page.evaluate("() => viewer.gui.closed")
        assert closed is True, f"{case}: meshcat's controls start closed, not {closed}"

    images = screenshots(
        browser, file_url(page), robot.n + 1, [None, HIDE_ROBOT], on_load=controls_closed
    )
    shown, empty = (hue_counts(img, robot.n) for img in images)
    for i in range(robot.n):
        assert shown[i] >= MIN_PIXELS, f"{case}: link {i + 1} not drawn ({shown[i]} px)"
        assert empty[i] <= 2, f"{case}: control shows link {i + 1}'s hue ({empty[i]} px)"


def test_cli_animation_later_frame_changes_the_picture(browser, tmp_path):
    out = tmp_path / "fall.html"
    res = run_armdyn("view", "--html", str(out), "--animate", "free-fall", "--duration", "3")
    assert res.returncode == 0, f"view --animate: {res.stderr}"
    first, later = screenshots(browser, file_url(out), 4, [0.0, 1.0])
    for name, img in (("t=0", first), ("t=1", later)):
        counts = hue_counts(img, 3)
        assert min(counts) >= MIN_PIXELS, f"free-fall {name}: links drawn {counts}"
    changed = np.mean(np.abs(first - later).max(axis=2) > 0.1)
    assert changed > 0.002, f"free-fall: frame at 1 s differs from 0 s in {changed:.4%} px"


def test_live_server_binds_localhost_and_leaves_nothing(browser, tmp_path):
    busy = socket.socket()
    busy.bind(("127.0.0.1", 0))
    busy.listen()
    port = busy.getsockname()[1]
    proc, line, match = start_armdyn(
        "view",
        "--serve",
        "--port",
        str(port),
        "--animate",
        "hold",
        "--q",
        "0.3,0.3,0.3",
        path="static/",
    )
    try:
        assert match, f"--serve printed {line!r}; stderr {proc.stderr.read()[:500]}"
        used = int(match.group(1))
        assert used != port, f"--serve: busy port {port} was not skipped"
        listening = listening_addresses(proc.pid)
        assert listening and all(a.ip == "127.0.0.1" for a in listening), (
            f"--serve listens on {listening}"
        )
        assert used in [a.port for a in listening], f"--serve: {used} not listening"
        counts = hue_counts(screenshot(browser, match.group(0), 4), 3)
        assert min(counts) >= MIN_PIXELS, f"live server: links drawn {counts}"
        stop_server(proc, "--serve")
    finally:
        busy.close()
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
        proc.stdout.close()
        proc.stderr.close()


FRAME = (1000, 700)  # [px], the window the framing rule is stated for
FILL = 1 / 3  # the robot spans at least this much of the frame's width or height


def robot_pixels(img: np.ndarray, control: np.ndarray) -> np.ndarray:
    """Return where the picture differs from the control scene (the same without the arm)."""
    return np.abs(img - control).max(axis=2) > 0.08


def robot_extent(mask: np.ndarray) -> tuple[float, float]:
    """Return the extent of the robot's pixels: (fraction of the width, of the height)."""
    ys, xs = np.nonzero(mask)
    if xs.size == 0:
        return 0.0, 0.0
    return (xs.max() - xs.min() + 1) / mask.shape[1], (ys.max() - ys.min() + 1) / mask.shape[0]


def assert_framed(name: str, shown: list[np.ndarray], empty: np.ndarray) -> None:
    """Assert the framing rule: the robot covers over 0.5 % of the frame, and its pixels
    over all of ``shown`` span at least FILL of the width or height and not all of either."""
    covered = np.mean(robot_pixels(shown[0], empty))
    assert covered > 0.005, f"{name}: the robot covers only {covered:.3%} of the frame"
    union = np.zeros(empty.shape[:2], dtype=bool)
    for img in shown:
        union |= robot_pixels(img, empty)
    width, height = robot_extent(union)
    assert max(width, height) >= FILL, (
        f"{name}: the robot spans {width:.0%} of the width and {height:.0%} of the height"
    )
    assert width < 0.98 and height < 0.98, f"{name}: the robot is cut off ({width}, {height})"


@pytest.mark.parametrize(
    "name",
    ["three_link", "three_link free-fall", pytest.param("erd:panda", marks=pytest.mark.slow)],
)
def test_robot_fills_a_third_of_the_frame(browser, tmp_path, name):
    """The camera fits the robot (over its motion): once every visual is loaded (a URDF
    robot's meshes too), its pixels span at least a third of a 1000 × 700 frame's width or
    height and cover at least 0.5 % of it. (The UR5's framing is tested on its served
    page, which draws the same scene.)"""
    from armdyn.dynamics.simulate import simulate

    source, _, motion = name.partition(" ")
    robot = armdyn.load(None if source == "three_link" else source)
    traj = simulate(robot, motion, duration=4.0) if motion else None
    scene = make_scene(robot, trajectory=traj)
    page = write_html(tmp_path / "robot.html", scene)
    seeks = [0.0, 1.0, 2.0, 3.0, 4.0] if motion else [None]
    controls = [HIDE_ROBOT] + [HIDE_GRID] * (robot.arm is None)
    geoms = scene.gmodel.ngeoms  # each visual is at least one mesh in the page
    images = screenshots(browser, file_url(page), geoms, seeks + controls, size=FRAME)
    (empty, *bare), shown = images[len(seeks) :], images[: len(seeks)]
    assert_framed(name, shown, empty)
    if bare:
        assert np.mean(robot_pixels(empty, bare[0])) > 0.002, f"{name}: the grid is drawn"


@pytest.mark.slow
def test_served_scene_is_framed_like_the_file(browser, tmp_path):
    """--serve shows the same framing: the UR5, all its meshes loaded, is framed by the
    rule of the file pages, over its grid."""
    from armdyn.viz.view import visual_model

    geoms = visual_model(armdyn.load("erd:ur5")).ngeoms
    proc, line, match = start_armdyn("view", "erd:ur5", "--serve", "--port", "7460", path="static/")
    try:
        assert match, f"--serve printed {line!r}"
        seeks = [None, HIDE_ROBOT, HIDE_GRID]
        img, empty, bare = screenshots(browser, match.group(0), geoms, seeks, size=FRAME)
        assert_framed("--serve erd:ur5", [img], empty)
        assert np.mean(robot_pixels(empty, bare)) > 0.002, "--serve erd:ur5: the grid is drawn"
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGTERM)
            try:
                proc.wait(timeout=20)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait()
        proc.stdout.close()
        proc.stderr.close()
