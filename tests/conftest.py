"""Shared test set-up: a private derivation cache for the whole run, and common helpers."""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
from pathlib import Path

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


def run_bounded(*args: str, cwd: str | os.PathLike[str] | None = None, timeout: float = 60,
                memory: int = 1 << 30) -> subprocess.CompletedProcess[str]:
    """Run ``armdyn ARGS`` with its address space capped (RLIMIT_AS) and a timeout.

    For hostile-input tests: a regression then fails (MemoryError, timeout) instead of
    exhausting the machine.
    """
    import resource

    def limit() -> None:
        resource.setrlimit(resource.RLIMIT_AS, (memory, memory))

    return subprocess.run([sys.executable, "-m", "armdyn", *args], capture_output=True,
                          text=True, cwd=cwd or REPO, timeout=timeout, preexec_fn=limit)


def assert_refused(result: subprocess.CompletedProcess[str], *needles: str, case: str) -> None:
    """Assert exit 2 with one line ``armdyn: error: …`` holding every needle, no traceback."""
    lines = result.stderr.splitlines()
    assert result.returncode == 2, f"{case}: exit {result.returncode}, stderr {result.stderr!r}"
    assert len(lines) == 1 and lines[0].startswith("armdyn: error: "), (
        f"{case}: not one error line: {result.stderr[:2000]!r}")
    assert "Traceback" not in result.stderr, f"{case}: traceback"
    for needle in needles:
        assert needle in lines[0], f"{case}: {needle!r} not in {lines[0]!r}"
