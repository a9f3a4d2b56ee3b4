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


# -- engines and arrays (shared by the engine, codegen and check tests) -------------------
import numpy as np  # noqa: E402
import pytest  # noqa: E402


@pytest.fixture
def private_cache(tmp_path, monkeypatch):
    """A fresh derivation cache folder for one test; returns its path."""
    monkeypatch.setenv("ARMDYN_CACHE_DIR", str(tmp_path / "cache"))
    return tmp_path / "cache"


def configurations(robot, count, seed):
    """Return ``count`` reproducible configurations within the joint limits (and ±π)."""
    rng = np.random.default_rng(seed)
    lo = np.maximum(robot.model.lowerPositionLimit, -np.pi)
    hi = np.minimum(robot.model.upperPositionLimit, np.pi)
    return rng.uniform(lo, hi, (count, robot.n))


def close(got, expected, case, rtol=1e-10, scale=None):
    """Assert max|got − expected| ≤ rtol · scale, naming the case.

    ``scale`` defaults to max|expected| (the term's largest magnitude).
    """
    got, expected = np.asarray(got), np.asarray(expected)
    assert got.shape == expected.shape, f"{case}: shape {got.shape} != {expected.shape}"
    if scale is None:
        scale = max(np.abs(expected).max(initial=0.0), 1e-300)
    err = np.abs(got - expected).max(initial=0.0)
    assert err <= rtol * scale, f"{case}: error {err:.3e} > {rtol:g} × scale {scale:.3e}"


def assert_form_close(form, expected, case, rtol=1e-10):
    """Assert an ExplicitForm's M, B, C, G match ``expected`` (M, B, C, G) term by term."""
    for name, exp in zip("MBCG", expected):
        close(getattr(form, name), exp, f"{case}, {name}", rtol)


def finite_difference_terms(robot, q, step=1e-6):
    """Return M (CRBA), B, C (Christoffel symbols of central differences of M) and G (RNEA).

    Independent of armdyn's engines: only ``pin.crba`` and ``pin.rnea`` at zero velocity.
    """
    import pinocchio as pin

    model, data, n = robot.model, robot.model.createData(), robot.n

    def mass(x):
        m = pin.crba(model, data, x)
        return np.triu(m) + np.triu(m, 1).T

    dM = np.empty((n, n, n))
    for k in range(n):
        e = np.zeros(n)
        e[k] = step
        dM[:, :, k] = (mass(q + e) - mass(q - e)) / (2 * step)
    b = 0.5 * (dM + dM.transpose(0, 2, 1) - dM.transpose(2, 1, 0))
    pairs = [(j, k) for j in range(n) for k in range(j + 1, n)]
    B = np.array([[2 * b[i, j, k] for j, k in pairs] for i in range(n)]).reshape(n, len(pairs))
    C = np.array([[b[i, j, j] for j in range(n)] for i in range(n)])
    return mass(q), B, C, pin.rnea(model, data, q, np.zeros(n), np.zeros(n))
