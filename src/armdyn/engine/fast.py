"""Compiled closed forms: generated code for arms from parameters, cached on disk.

For a robot that :func:`armdyn.engine.eligibility.eligible` admits (arms from parameters of
at most 6 links; URDF robots of revolute and prismatic joints, at most 7 revolute and 9 in
all), the closed form of :func:`armdyn.symbolic.derivation.derive` is turned into Python
source by :mod:`armdyn.symbolic.codegen`,
written once to ``<cache dir>/fast/<key>.py`` and imported with importlib (and kept in
memory per robot). The key is a SHA-256 of the arm's parameters, the robot's gravity,
armdyn's version and the sources of the modules that derive and print the code, so a
changed arm, gravity or generator never reuses old code. For an arm the symbolic (seed-like,
angle sums) and the numeric (per-joint sines and cosines) derivation are both printed and the
faster single and the faster batch of the two (timed here; the batch both with per-joint
cos/sin and with the half-angle tangent, see :func:`armdyn.symbolic.codegen.batch_lines`) are kept.

The generated code is never used when it could be wrong: after import it is compared
with Pinocchio at several configurations (1e-11 relative per term, single and batch; form
exactly against single); any failure — derivation, generation, import, mismatch —
leaves the robot on Pinocchio. A batch also checks that the model's gravity is still the
one the code was made for.
Measured derivation times (cold cache, this machine): 0.1 s (3 links), 1.9 s (6 links
symbolic, 0.4 s numeric), 4 s (8 links numeric) — hence the limit of 6 links.
"""

from __future__ import annotations

import hashlib
import importlib.util
import json
import os
import time
import weakref
from pathlib import Path
from typing import Any

import numpy as np

from armdyn.engine.eligibility import eligible

FORMAT = 4  # of the generated source (armdyn.symbolic.codegen); bump when it changes
CHECK_SAMPLES = 5  # configurations the generated code is checked at
RTOL = 1e-11  # relative tolerance of that check (per term, against its largest entry)

_MEMORY: weakref.WeakKeyDictionary[Any, ClosedForm | None] = weakref.WeakKeyDictionary()
_SOURCES = ("symbolic/codegen.py", "symbolic/derivation.py", "symbolic/treeform.py",
            "symbolic/trigpoly.py", "engine/fast.py", "symbolic/vectorcode.py",
            "symbolic/treecode.py")


class ClosedForm:
    """A robot's imported, checked generated code."""

    def __init__(self, module: Any, n: int, gravity: np.ndarray, path: Path,
                 fast_single: bool = True) -> None:
        """Wrap the generated ``module`` of an ``n``-joint arm made for ``gravity``.

        ``fast_single``: its ``single`` beats the Pinocchio calls (arms from parameters;
        for URDF robots only the batch does).
        """
        self.module, self.n, self.path = module, n, path
        self.gravity = tuple(float(x) for x in gravity)
        self.values = module.single  # values(q1, …, qn) -> flat tuple M, B, C, G
        self._batch = module.batch
        self.rows = int(module.N_ROWS)  # workspace rows of one batch call
        self.total = n * n * 2 + n * (n * (n - 1) // 2) + n
        self.fast_single = fast_single  # whether single configurations use it too

    def single(self, qs: list[float]) -> np.ndarray:
        """Return the flat array M (row-major), B, C, G at one configuration."""
        return np.fromiter(self.values(*qs), float, self.total)

    def batch_into(self, Q: np.ndarray, M: np.ndarray, B: np.ndarray, C: np.ndarray,
                   G: np.ndarray, W: np.ndarray | None = None) -> None:
        """Fill the zero-filled chunk views M, B, C, G at the rows of ``Q``.

        ``W``, a workspace from :meth:`workspace` (at least len(Q) columns), is made here
        when not given.
        """
        self._batch(Q, M, B, C, G, None if W is None else W[:, : len(Q)])

    def chunk(self, temp_bytes: int) -> int:
        """Return the rows per chunk that keep the workspace under ``temp_bytes`` [B]."""
        return int(max(256, min(4096, temp_bytes // (8 * (self.rows + 8)))))

    def workspace(self, chunk: int) -> np.ndarray:
        """Return an uninitialised workspace for chunks of up to ``chunk`` configurations.

        Its rows are padded by 64 B so that they do not all start at the same offset
        modulo 4 KiB (loads and stores of different rows would then alias).
        """
        return np.empty((self.rows, chunk + 8))[:, :chunk]

    def gravity_matches(self, model: Any) -> bool:
        """Return whether ``model``'s gravity is the one this code was generated for."""
        return tuple(float(x) for x in model.gravity.linear) == self.gravity


def batch_arrays(rows: int, n: int) -> tuple[np.ndarray, ...]:
    """Return zero-filled q, M, B, C, G for ``rows`` configurations, batch axis last in memory.

    Shapes (rows, n), (rows, n, n), (rows, n, n(n−1)/2), (rows, n, n), (rows, n): views of
    one block, so each entry's rows are contiguous (the generated code writes every entry
    as one run) and the result is one large allocation (the kernel maps it in huge pages
    where it can, far fewer page faults than five separate arrays).
    """
    p = n * (n - 1) // 2
    block = np.zeros((n + 2 * n * n + n * p + n, rows))
    cuts = np.cumsum([n, n * n, n * p, n * n])
    q, M, B, C, G = np.split(block, cuts)
    return (q.T, M.reshape(n, n, rows).transpose(2, 0, 1),
            B.reshape(n, p, rows).transpose(2, 0, 1), C.reshape(n, n, rows).transpose(2, 0, 1),
            G.T)


def cache_folder() -> Path:
    """Return the folder of generated code: ``fast/`` in :func:`armdyn.util.cache_dir`."""
    from armdyn.util import cache_dir

    return cache_dir() / "fast"


def key(robot: Any) -> str:
    """Return the cache key of a robot's generated code (see the module docstring)."""
    from armdyn import __version__

    here = Path(__file__).parent.parent
    sources = [hashlib.sha256((here / name).read_bytes()).hexdigest() for name in _SOURCES]
    what = repr(robot.arm) if robot.arm is not None else robot.urdf  # the URDF fixes the model
    text = json.dumps({"arm": what, "n": robot.n,
                       "gravity": [float(x) for x in robot.gravity], "version": __version__,
                       "format": FORMAT, "sources": sources})
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def _import(path: Path, name: str) -> Any:
    """Import generated code: only a file of this user's that others cannot write."""
    info = path.stat()
    if (hasattr(os, "getuid") and info.st_uid != os.getuid()) or info.st_mode & 0o022:
        raise PermissionError(f"{path}: not this user's own file, or writable by others")
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _timed(lines: list[str], name: str, call: Any) -> float:
    """Return the best of 5 timings [s] of ``call(function)`` for the printed function."""
    import math

    namespace = {"cos": math.cos, "sin": math.sin, "tan": math.tan, "sqrt": math.sqrt, "_np": np}
    exec(compile("\n".join(lines), "<armdyn generated>", "exec"), namespace)  # our own code
    best = float("inf")
    for _ in range(5):
        t = time.perf_counter()
        call(namespace[name])
        best = min(best, time.perf_counter() - t)
    return best


def _generate(robot: Any, progress: Any = None) -> str:
    """Derive both forms and print the faster single and the faster batch of the two.

    A URDF robot has only the numeric form. ``progress`` is called with each step.
    """
    from armdyn.symbolic.codegen import batch_variants, module_source, single_lines
    from armdyn.symbolic.derivation import derive

    n, rows = robot.n, 4096
    Q = np.random.default_rng(0).uniform(-np.pi, np.pi, (rows, n))
    out = batch_arrays(rows, n)[1:]
    qs = [Q[s].tolist() for s in range(200)]
    singles, batches = [], []
    for symbolic in (True, False) if robot.arm is not None else (False,):
        d = derive(robot, symbolic=symbolic, progress=progress)
        if progress is not None:
            progress(f"generating the {'symbolic' if symbolic else 'numeric'} code")
        one = single_lines(d)
        singles.append((_timed(one, "single", lambda f: [f(*q) for q in qs]), symbolic, one))
        for half, many in batch_variants(d).items():
            batches.append((_timed(many[0], "batch", lambda f: f(Q, *out)),
                            (symbolic, half), many))
    one, many = min(singles, key=lambda c: c[0]), min(batches, key=lambda c: c[0])
    kind = {True: "symbolic", False: "numeric"}
    trig = "tan(q/2)" if many[1][1] else "cos and sin"
    header = (f"single from the {kind[one[1]]} derivation, batch from the {kind[many[1][0]]} "
              f"one (per-joint {trig}); gravity {[float(x) for x in robot.gravity]} m/s².")
    return module_source(robot.name, n, one[2], many[2], header)


def build_progress(name: str, after: float = 1.0) -> Any:
    """Return progress(message): each step on stderr once the build has taken ``after`` s."""
    import sys

    start = time.perf_counter()

    def progress(message: str) -> None:
        elapsed = time.perf_counter() - start
        if elapsed > after:
            print(f"armdyn: building the closed form of {name} ({elapsed:.1f} s): {message}",
                  file=sys.stderr, flush=True)

    return progress


def _check(robot: Any, form: ClosedForm) -> bool:
    """Compare the generated code with Pinocchio at CHECK_SAMPLES configurations.

    ``single`` and ``batch`` against Pinocchio, ``form`` against ``single`` (exactly).
    """
    import pinocchio as pin

    from armdyn.engine.singles import bind_form

    model, data, n = robot.model, robot.model.createData(), robot.n
    bound = bind_form(form.module, np.zeros(3))
    rng = np.random.default_rng(12345)
    Q = np.vstack([np.zeros(n), rng.uniform(-np.pi, np.pi, (CHECK_SAMPLES - 1, n))])
    p = n * (n - 1) // 2
    _, M, B, C, G = batch_arrays(len(Q), n)
    form.batch_into(Q, M, B, C, G)
    refs, got = [], []
    for q in Q:
        ref_m = pin.crba(model, data, q)
        ref_m = np.triu(ref_m) + np.triu(ref_m, 1).T
        b = np.stack([pin.computeCoriolisMatrix(model, data, q, e) for e in np.eye(n)], -1)
        refs.append((ref_m, np.array([[2 * b[i, j, k] for j in range(n) for k in range(j + 1, n)]
                                      for i in range(n)]).reshape(n, p),
                     np.array([[b[i, j, j] for j in range(n)] for i in range(n)]),
                     pin.computeGeneralizedGravity(model, data, q)))
        flat = form.single(q.tolist())
        f = bound(q, q.tolist())
        if not np.array_equal(np.concatenate([f.M.ravel(), f.B.ravel(), f.C.ravel(), f.G]), flat):
            return False  # form() must hold exactly what single() returns
        got.append(np.split(flat, np.cumsum([n * n, n * p, n * n])))
    # Each term against its largest magnitude over the samples (at q = 0 a term may be
    # round-off only, e.g. an upright arm's G).
    for t, batch in enumerate((M, B, C, G)):
        exp = np.array([r[t] for r in refs])
        tol = RTOL * max(np.abs(exp).max(initial=0.0), 1e-9)
        single = np.array([g[t] for g in got]).reshape(exp.shape)
        if (np.abs(batch - exp).max(initial=0.0) > tol
                or np.abs(single - exp).max(initial=0.0) > tol):
            return False
    return True


def closed_form(robot: Any, *, build: bool) -> ClosedForm | None:
    """Return the robot's checked generated code, or None (then Pinocchio is used).

    Args:
        robot: A :class:`~armdyn.model.Robot`.
        build: Derive and generate when the code is not on disk yet (about 0.1–2 s);
            otherwise only the memory and disk caches are looked at.
    """
    if robot in _MEMORY:
        return _MEMORY[robot]
    if not eligible(robot):
        _MEMORY[robot] = None
        return None
    try:
        k = key(robot)
        path = cache_folder() / f"{k}.py"
        if not path.is_file():
            if not build:
                return None
            from armdyn.util import atomic_write_text

            progress = build_progress(robot.name)
            source = _generate(robot, progress)
            progress("written to the cache")
            path.parent.mkdir(parents=True, exist_ok=True)
            atomic_write_text(path, source)
        module = _import(path, f"armdyn_generated_{k[:20]}")
        form = ClosedForm(module, robot.n, robot.gravity, path, robot.arm is not None)
        if module.N_JOINTS != robot.n or not _check(robot, form):
            form = None
            path.unlink(missing_ok=True)  # a later build derives it again
    except Exception:  # noqa: BLE001 - any failure keeps the robot on Pinocchio
        form = None
    _MEMORY[robot] = form
    return form
