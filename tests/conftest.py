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
