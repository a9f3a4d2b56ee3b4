"""Benchmark cases of closed-form code for real robots (part of ``armdyn bench``).

For each robot (:data:`ROBOTS`: erd:ur5, erd:panda and the PUMA 560 in standard DH; the
robots named on the command line; a 2-joint robot with ``quick``), the robot's closed
form (:func:`armdyn.build_closed_form`) against

- ``closed``: a batch of N configurations against the Pinocchio calls giving the same
  information (CRBA, the Coriolis matrix at each unit velocity, the gravity) in a Python
  loop over N/20 of them;
- ``lambdify``: the batch on one thread against ``sympy.lambdify(..., cse=True)`` (numpy)
  of armdyn's own derivation of the robot (the same entries), on N/20 rows;
- ``symengine``: the batch on one thread against symengine's ``Lambdify`` of the same
  entries compiled by LLVM with common subexpressions eliminated (``backend="llvm"``,
  ``cse=True``), its peer at its best (when symengine is importable; never a
  dependency);
- ``write``: the batch against the memory-write bound of its output: ``np.empty`` and
  ``fill`` of arrays of the sizes of M, B, C, G for N configurations;
- ``single``: one configuration with the default engine against the same Pinocchio
  calls, direct.

Also ``3link-write`` (the 3-link arm's batch against its write bound), ``workers``:
N = 10⁶ (10⁴ with ``quick``) on all available cores against ``workers=1`` (3-link arm
and erd:ur5; the pendulum with ``quick``), and ``build``: the first build of a robot's
closed form in an empty cache (the graph derived, printed and compiled) against loading
its kernel from the cache in a new process's way (cold vs warm), for erd:ur5 and erd:panda.
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable, Sequence
from importlib import resources

import numpy as np

from armdyn.bench.cases import Result, direct_calls, empty_cache, make_result, median_us
from armdyn.codegen import closed
from armdyn.codegen.engine import build
from armdyn.dynamics.base import available_workers
from armdyn.dynamics.engines import build_closed_form, explicit_form
from armdyn.robot.model import Robot, load

PUMA560 = str(resources.files("armdyn") / "data" / "puma560.toml")  # urdf/puma560.toml
ROBOTS = ("erd:ur5", "erd:panda", PUMA560)  # the default robots of the closed-form cases


def short(name: str) -> str:
    """Return the case prefix of a robot: ``erd:ur5`` → ``ur5``, the 2-joint pendulum ``dpend``."""
    name = name.removeprefix("erd:")
    return "dpend" if name in ("double_pendulum", "2dof_planar") else name


def _closed(robot):
    """Return the closed-form engine of ``robot`` (built if needed)."""
    return build_closed_form(robot)


def _entries(robot) -> tuple[list, list]:
    """Return (q symbols, every entry of armdyn's derivation of ``robot`` with its numbers)."""
    import sympy as sp  # sympy: ~1 s to import, only for derivations

    from armdyn.symbolic.derivation import derive  # imports sympy (~1 s), only for derivations

    d = derive(robot, symbolic=False)
    return list(d.q), [sp.sympify(e) for e in list(d.M) + list(d.B) + list(d.C) + list(d.G)]


def _lambdified(robot) -> Callable[[np.ndarray], list]:
    """Return f(Q) evaluating every entry of armdyn's derivation with sympy.lambdify."""
    import sympy as sp  # sympy: ~1 s to import, only for derivations

    q, entries = _entries(robot)
    f = sp.lambdify(q, entries, "numpy", cse=True)
    return lambda Q: f(*Q.T)


def _symengine(robot) -> Callable[[np.ndarray], np.ndarray] | None:
    """Return f(Q) of symengine's LLVM Lambdify (cse on) of the entries, or None."""
    try:
        import symengine as se  # symengine: optional peer of the benchmark
    except Exception:  # noqa: BLE001 - optional: any import failure skips the case
        return None
    q, entries = _entries(robot)
    f = se.Lambdify(
        [se.sympify(s) for s in q], [se.sympify(e) for e in entries], backend="llvm", cse=True
    )
    return lambda Q: f(Q)


def _write_bound(N: int, n: int) -> Callable[[], None]:
    p = n * (n - 1) // 2

    def write() -> None:
        for shape in ((N, n, n), (N, n, p), (N, n, n), (N, n)):
            np.empty(shape).fill(0.5)

    return write


def robot_cases(robot: object, N: int, reps: int, count: int = 200) -> list[Result]:
    """Return the ``closed``, ``lambdify``, ``write`` and ``single-closed`` cases of a robot.

    Args:
        robot: A Robot or anything :func:`armdyn.load` takes.
        N: Configurations of the batch.
        reps: Repetitions of each timing (the medians are reported).
        count: Calls per repetition of the single-configuration case.
    """
    robot = robot if isinstance(robot, Robot) else load(robot)
    engine = _closed(robot)
    n, tag = robot.n, short(robot.name)
    Q = np.random.default_rng(4).uniform(-np.pi, np.pi, (N, n))
    batch = lambda: explicit_form(robot, Q)  # noqa: E731
    one = lambda: engine.batch(Q, workers=1)  # noqa: E731
    base = direct_calls(robot, True)
    rows = Q[: max(1, N // 20)]

    def loop() -> None:
        for q in rows:
            base(q)

    lam = _lambdified(robot)
    us, loop_us = median_us(batch, 1, reps, loop, 1)
    results = [
        make_result(
            f"{tag}-closed",
            n,
            us / N,
            "crba + coriolis×n + gravity, Python loop",
            loop_us / len(rows),
        )
    ]
    us, lam_us = median_us(one, 1, reps, lambda: lam(rows), 1)
    results.append(
        make_result(
            f"{tag}-lambdify",
            n,
            us / N,
            "sympy.lambdify(cse=True) of the derivation, numpy",
            lam_us / len(rows),
        )
    )
    peer = _symengine(robot)
    if peer is not None:
        us, se_us = median_us(one, 1, reps, lambda: peer(Q), 1)
        results.append(
            make_result(
                f"{tag}-symengine",
                n,
                us / N,
                "symengine Lambdify(llvm, cse=True), 1 thread",
                se_us / N,
            )
        )
    results.append(write_case(tag, robot, N, reps, Q))
    q = Q[0].copy()
    us, base_us = median_us(lambda: explicit_form(robot, q), count, reps, lambda: base(q), count)
    results.append(
        make_result(f"{tag}-single", n, us, "crba + coriolis×n + gravity (direct)", base_us)
    )
    return results


def write_case(tag: str, robot, N: int, reps: int, Q: np.ndarray | None = None) -> Result:
    """Return ``TAG-write``: a closed-form batch of N configurations against its write bound.

    The bound: ``np.empty`` + ``fill`` of arrays of the sizes of M, B, C, G for N rows.
    """
    _closed(robot)
    if Q is None:
        Q = np.random.default_rng(4).uniform(-np.pi, np.pi, (N, robot.n))
    us, write_us = median_us(lambda: explicit_form(robot, Q), 1, reps, _write_bound(N, robot.n), 1)
    return make_result(
        f"{tag}-write", robot.n, us / N, "np.empty + fill of M, B, C, G", write_us / N
    )


def workers_case(name: str, robot, N: int, reps: int) -> Result:
    """Return all available cores against ``workers=1`` on N configurations."""
    engine = _closed(robot)
    Q = np.random.default_rng(5).uniform(-np.pi, np.pi, (N, robot.n))
    cores = available_workers()
    us, one_us = median_us(
        lambda: engine.batch(Q, workers=cores), 1, reps, lambda: engine.batch(Q, workers=1), 1
    )
    return make_result(
        f"{name}-workers", robot.n, us / N, f"workers=1 (armdyn on {cores} cores)", one_us / N
    )


def build_case(name: str, reps: int) -> Result:
    """Return the cold build of a closed form (empty cache) against a warm cache load [µs].

    Each build is of a fresh copy of the robot with every in-process memo cleared, so the
    cold one derives, prints and compiles, and the warm one loads the cached kernel.
    """
    cold, warm = [], []
    for _ in range(reps):
        with empty_cache():
            closed.forget()
            t = time.perf_counter()
            build(load(name))
            cold.append((time.perf_counter() - t) * 1e6)
            t = time.perf_counter()
            build(load(name))
            warm.append((time.perf_counter() - t) * 1e6)
    robot = load(name)
    return make_result(
        f"build-{short(name)}",
        robot.n,
        statistics.median(cold),
        "its kernel loaded from the cache (warm)",
        statistics.median(warm),
    )


def run(
    quick: bool = False,
    progress: Callable[[str], None] | None = None,
    robots: Sequence[object] | None = None,
    extras: bool = True,
) -> list[Result]:
    """Run the cases of this module.

    Args:
        quick: Tiny N and few repetitions; the 2-joint pendulum unless ``robots`` are given.
        progress: Called with each case's name before it runs.
        robots: Robots of the closed-form cases (Robots or ROBOT arguments; default
            :data:`ROBOTS`).
        extras: Also the ``workers`` and ``build`` cases.
    """
    say = progress or (lambda _msg: None)
    if robots is None:
        robots = ("erd:double_pendulum",) if quick else ROBOTS
    robots = [r if isinstance(r, Robot) else load(r) for r in robots]
    N, big, reps, count = (2000, 10_000, 3, 50) if quick else (100_000, 1_000_000, 5, 200)
    results: list[Result] = []
    for robot in robots:
        say(f"{short(robot.name)}-closed")
        results += robot_cases(robot, N, reps, count)
    if not extras:
        return results
    say("3link-write")
    results.append(write_case("3link", load(None), N, reps))
    for name in ("erd:double_pendulum",) if quick else ("3link", "erd:ur5"):
        tag = short(name)
        say(f"{tag}-workers")
        results.append(workers_case(tag, load(None if name == "3link" else name), big, reps))
    for name in ("erd:double_pendulum",) if quick else ("erd:ur5", "erd:panda"):
        say(f"build-{short(name)}")
        results.append(build_case(name, 1 if quick else 3))
    return results
