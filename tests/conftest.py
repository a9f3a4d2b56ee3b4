"""Shared test set-up: a private derivation cache for the whole run, and common helpers."""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest

# Every test process (and the CLI subprocesses it starts) uses a fresh cache, never ~/.cache.
os.environ.setdefault("ARMDYN_CACHE_DIR", tempfile.mkdtemp(prefix="armdyn-test-cache-"))

REPO = Path(__file__).resolve().parents[1]


def run_armdyn(*args: str, cwd: str | os.PathLike[str] | None = None,
               timeout: float = 300) -> subprocess.CompletedProcess[str]:
    """Run ``armdyn ARGS`` in a subprocess (the installed entry point's module)."""
    return subprocess.run([sys.executable, "-m", "armdyn", *args], capture_output=True,
                          text=True, cwd=cwd or REPO, timeout=timeout)


def toml_text(data: dict) -> str:
    """Write a dict of (nested lists of) strings as TOML, for solution files in tests."""
    def arr(v):
        if isinstance(v, list):
            return "[" + ", ".join(arr(x) for x in v) + "]"
        return '"' + str(v).replace("\\", "\\\\").replace('"', '\\"') + '"'
    return "".join(f"{k} = {arr(v)}\n" for k, v in data.items())


# Headless Chromium for the browser tests (test_browser.py, test_explore_browser.py).
CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = ["--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
                 "--disable-background-networking", "--disable-component-update",
                 "--disable-sync", "--no-first-run"]


@pytest.fixture(scope="module")
def browser():
    """Headless Chromium; missing: fail under ARMDYN_CI=1, else skip."""
    why = None
    try:
        from playwright.sync_api import sync_playwright
    except ImportError as exc:
        why = f"playwright is not installed ({exc})"
    if why is None and not os.path.exists(CHROMIUM):
        why = f"{CHROMIUM} is missing (apt-get install -y chromium)"
    if why is None:
        pw = sync_playwright().start()
        try:
            chromium = pw.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        except Exception as exc:  # noqa: BLE001 - any launch failure means no browser
            pw.stop()
            why = f"chromium does not start: {str(exc).splitlines()[0]}"
    if why is not None:
        if os.environ.get("ARMDYN_CI") == "1":
            pytest.fail(f"browser tests need Chromium under ARMDYN_CI=1: {why}")
        pytest.skip(why)
    yield chromium
    chromium.close()
    pw.stop()


def tree_of(pid: int) -> list:
    """Return the process ``pid`` and its descendants (psutil), [] once it is gone."""
    import psutil

    try:
        root = psutil.Process(pid)
        return [root, *root.children(recursive=True)]
    except psutil.NoSuchProcess:
        return []


def listening_addresses(pid: int) -> list:
    """Return the addresses the process tree of ``pid`` listens on."""
    import psutil

    return [c.laddr for p in tree_of(pid) for c in p.net_connections("inet")
            if c.status == psutil.CONN_LISTEN]


def stop_server(proc: subprocess.Popen, what: str) -> None:
    """Send SIGTERM; assert exit status 0 and that no process of its tree is left."""
    import signal
    import time

    import psutil

    pids = [p.pid for p in tree_of(proc.pid)]
    proc.send_signal(signal.SIGTERM)
    proc.wait(timeout=20)
    assert proc.returncode == 0, f"{what} after SIGTERM: exit {proc.returncode}"
    deadline = time.monotonic() + 5
    while any(psutil.pid_exists(p) for p in pids) and time.monotonic() < deadline:
        time.sleep(0.05)
    left = [p for p in pids if psutil.pid_exists(p)]
    assert left == [], f"{what} left processes {left} after SIGTERM"
