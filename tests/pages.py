"""Web pages in headless Chromium: the browser's settings, explorer pages and their robots.

conftest.py's ``browser`` fixture starts Chromium and wraps it in :class:`Pages`; its
``open_explorers`` fixture keeps the pages of :data:`SHARED_EXPLORERS` open while a robot's
tests run (test_browser.py, test_explore_browser.py, test_explore_page.py).
"""

from __future__ import annotations

import io

import numpy as np
import pytest

# Headless Chromium for the browser tests (test_browser.py, test_explore_browser.py).
CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = [
    "--no-sandbox",
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
]


class Pages:
    """New pages of one headless Chromium, all in one browser context.

    A blank page stays open for the session, so the context's renderer process lives on
    and each later page reuses the scripts it has compiled (meshcat's 850 kB): a page
    loads with about half the CPU a page of its own context takes. Each page is still a
    new document with its own JavaScript state, and the pages that route requests (every
    test's offline handler) bypass the shared HTTP cache: Playwright's routing disables it.
    """

    def __init__(self, chromium) -> None:  # noqa: D107
        self.context = chromium.new_context()
        self.anchor = self.context.new_page()

    def new_page(self, viewport: dict[str, int]):
        """Return a new page of ``viewport`` ({"width": …, "height": …} [px])."""
        page = self.context.new_page()
        page.set_viewport_size(viewport)
        return page


# Explorer pages in Chromium (test_explore_browser.py, test_explore_page.py).
# The default arm, a URDF robot and a DH arm; the Panda (7 joints) for the timing and size
# tests, whose page takes a minute to build. A robot's tests share one xdist worker
# (loadgroup), where open_explorers loads its page once.
DEFAULT_GROUP = pytest.mark.xdist_group("explore-default")
EXPLORE_ROBOTS = [
    pytest.param(None, id="default", marks=DEFAULT_GROUP),
    pytest.param("erd:ur5", id="ur5", marks=pytest.mark.xdist_group("explore-ur5")),
    pytest.param(
        "urdf/stanford.toml", id="dh-stanford", marks=pytest.mark.xdist_group("explore-stanford")
    ),
]
EXPLORE_PANDA = "erd:panda"
PANDA_GROUP = pytest.mark.xdist_group("explore-panda")


class ExplorerPage:
    """An explorer page open in Chromium, offline, its console errors collected."""

    def __init__(self, browser, url: str, viewport=(1280, 800)) -> None:
        self.page = browser.new_page(viewport={"width": viewport[0], "height": viewport[1]})
        self.errors, self.remote = [], []
        self.page.on("console", lambda m: m.type == "error" and self.errors.append(m.text))
        self.page.on("pageerror", lambda e: self.errors.append(str(e)))
        self.page.route("**/*", self._offline)
        self.page.goto(url)
        self.page.wait_for_function("() => document.body.dataset.ready === '1'", timeout=120_000)

    def _offline(self, route):
        if route.request.url.startswith(("file:", "data:", "http://127.0.0.1", "ws://127.")):
            return route.continue_()
        self.remote.append(route.request.url)
        return route.abort()

    def set(self, attr: str, values) -> None:
        """Set the sliders ``[attr=K]`` to ``values`` (value, then an input event)."""
        self.page.evaluate(
            "([attr, values]) => values.forEach((v, k) => { const s = "
            'document.querySelector(`input[type=range][${attr}="${k + 1}"]`);'
            " s.value = String(v); s.dispatchEvent(new Event('input')); })",
            [attr, [float(v) for v in values]],
        )

    def values(self, attr: str):
        """Return the values of the sliders ``[attr]`` (clamped to their ranges), an array."""
        return np.array(
            self.page.evaluate(
                f"() => [...document.querySelectorAll('input[{attr}]')].map(s => s.valueAsNumber)"
            )
        )

    def read(self, selector: str, key: str) -> dict:
        return self.page.evaluate(
            "([sel, key]) => Object.fromEntries([...document."
            "querySelectorAll(sel)].map(e => [e.getAttribute(key), "
            "[e.textContent, e.dataset.value]]))",
            [selector, key],
        )

    def canvas(self):
        """Return the scene's canvas as an RGB array in [0, 1]."""

        from PIL import Image

        self.page.evaluate(
            "() => new Promise(r => requestAnimationFrame(() => requestAnimationFrame(r)))"
        )
        png = self.page.locator("#meshcat-pane canvas").screenshot()
        return np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), dtype=float) / 255.0

    def assert_clean(self, case: str) -> None:
        """Assert that the page has logged no console error and asked the network nothing."""
        assert self.errors == [], f"{case}: console errors {self.errors[:5]}"
        assert self.remote == [], f"{case}: the page asked the network for {self.remote}"

    def close(self, case: str) -> None:
        self.page.close()
        self.assert_clean(case)


SHARED_EXPLORERS: dict = {}  # robot -> its ExplorerPage, open while its group's tests run


def close_shared_explorers() -> None:
    """Close every page of SHARED_EXPLORERS, each checked clean (ExplorerPage.close)."""
    while SHARED_EXPLORERS:
        robot, explorer = SHARED_EXPLORERS.popitem()
        explorer.close(robot or "default")


def entries_by_name(robot, ref: dict) -> dict:
    """Return {entry name: (term, value, scale of its term)} of ``explicit --json``."""
    from armdyn.dynamics.form import entry_name

    n, out = robot.n, {}
    for term in "MBCG":
        values = np.array(ref[term], dtype=float).reshape(n, -1)
        scale = max(np.max(np.abs(values), initial=0.0), 1e-300)
        for i in range(n):
            for c in range(values.shape[1]):
                out[entry_name(term, i, c, n)] = (term, float(values[i, c]), scale)
    return out
