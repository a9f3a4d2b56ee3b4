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


def _rx(a: float):
    import numpy as np

    c, s = np.cos(a), np.sin(a)
    return np.array([[1, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1.0]])


def _rz(a: float):
    import numpy as np

    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])


def _tr(x: float, z: float):
    import numpy as np

    t = np.eye(4)
    t[0, 3], t[2, 3] = x, z
    return t


def dh_frames(arm, q):
    """Return frames 1…n of a DH arm at q (4 × 4, base frame), straight from the table."""
    frames = []
    t = _eye4()
    for link, qi in zip(arm.links, q):
        theta = link.theta + (0.0 if link.joint == "prismatic" else qi)
        d = link.d + (qi if link.joint == "prismatic" else 0.0)
        if arm.convention == "dh":
            t = t @ _rz(theta) @ _tr(0.0, d) @ _tr(link.a, 0.0) @ _rx(link.alpha)
        else:
            t = t @ _rx(link.alpha) @ _tr(link.a, 0.0) @ _rz(theta) @ _tr(0.0, d)
        frames.append(t)
    return frames


def dh_potential(arm, q, gravity):
    """Return the potential energy −Σ m gᵀ p_c of a DH arm at q [J]."""
    import numpy as np

    total = 0.0
    for f, link in zip(dh_frames(arm, q), arm.links):
        total -= link.m * float(np.dot(gravity, f[:3, :3] @ np.array(link.com) + f[:3, 3]))
    return total


def _eye4():
    import numpy as np

    return np.eye(4)


def dh_reference(arm, q, gravity):
    """Return (M, B, C, G) of a DH arm by its own numpy kinematics, independent of Pinocchio.

    The frames come straight from the table's fields; M = Σ m Jvᵀ Jv + Jωᵀ R I Rᵀ Jω plus the
    armature on the diagonal, G = −Σ m Jvᵀ g, and the velocity terms h(q, q̇) =
    Σ m Jvᵀ J̇v q̇ + Jωᵀ (I α + ω × I ω) evaluated at q̇ = e_j and e_j + e_k give
    C[:, j] = h(e_j) and B[:, (j,k)] = h(e_j + e_k) − h(e_j) − h(e_k).
    """
    import numpy as np

    n = arm.n
    q = np.asarray(q, dtype=float)
    frames, axes, points = [], [], []
    t = np.eye(4)
    for link, qi in zip(arm.links, q):
        theta = link.theta + (0.0 if link.joint == "prismatic" else qi)
        d = link.d + (qi if link.joint == "prismatic" else 0.0)
        if arm.convention == "dh":
            axes.append(t[:3, 2].copy())
            points.append(t[:3, 3].copy())
            t = t @ _rz(theta) @ _tr(0.0, d) @ _tr(link.a, 0.0) @ _rx(link.alpha)
        else:
            t = t @ _rx(link.alpha) @ _tr(link.a, 0.0) @ _rz(theta) @ _tr(0.0, d)
            axes.append(t[:3, 2].copy())
            points.append(t[:3, 3].copy())
        frames.append(t)
    revolute = [link.joint == "revolute" for link in arm.links]
    coms = [f[:3, :3] @ np.array(link.com) + f[:3, 3] for f, link in zip(frames, arm.links)]
    inertias = [f[:3, :3] @ link.inertia @ f[:3, :3].T for f, link in zip(frames, arm.links)]

    def jv(point, upto):
        cols = np.zeros((3, n))
        for j in range(upto + 1):
            cols[:, j] = np.cross(axes[j], point - points[j]) if revolute[j] else axes[j]
        return cols

    def jw(upto):
        cols = np.zeros((3, n))
        for j in range(upto + 1):
            if revolute[j]:
                cols[:, j] = axes[j]
        return cols

    jvs = [jv(c, k) for k, c in enumerate(coms)]
    jws = [jw(k) for k in range(n)]
    M = np.diag([link.Jm * link.gear ** 2 for link in arm.links])
    G = np.zeros(n)
    for link, jvk, jwk, ik in zip(arm.links, jvs, jws, inertias):
        M = M + link.m * jvk.T @ jvk + jwk.T @ ik @ jwk
        G -= link.m * jvk.T @ np.asarray(gravity, dtype=float)

    def h(qd):
        out = np.zeros(n)
        for k, (link, c) in enumerate(zip(arm.links, coms)):
            omega = jws[k] @ qd
            cdot = jvs[k] @ qd
            acc = np.zeros(3)
            alpha = np.zeros(3)
            for j in range(k + 1):
                udot = jws[j - 1] @ qd if j > 0 else np.zeros(3)
                udot = np.cross(udot, axes[j])  # the axis turns with the links before it
                if revolute[j]:
                    pdot = jv(points[j], j - 1) @ qd if j > 0 else np.zeros(3)
                    acc += (np.cross(udot, c - points[j]) + np.cross(axes[j], cdot - pdot)) * qd[j]
                    alpha += udot * qd[j]
                else:
                    acc += udot * qd[j]
            out += link.m * jvs[k].T @ acc
            out += jws[k].T @ (inertias[k] @ alpha + np.cross(omega, inertias[k] @ omega))
        return out

    eye = np.eye(n)
    C = np.column_stack([h(eye[j]) for j in range(n)])
    pairs = [(j, k) for j in range(n) for k in range(j + 1, n)]
    B = np.zeros((n, len(pairs)))
    for p, (j, k) in enumerate(pairs):
        B[:, p] = h(eye[j] + eye[k]) - C[:, j] - C[:, k]
    return M, B, C, G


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
