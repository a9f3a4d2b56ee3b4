"""The benchmark of ``armdyn bench``: every figure against a baseline run in this process.

Each case times armdyn and its baseline alternately (so both see the same machine
load), several repetitions each, and reports the medians per configuration [µs] and
their ratio armdyn / baseline. Baselines: the Pinocchio calls that give the same
information, called directly (one configuration, or a Python loop over a batch), the
planar 3-link arm's closed form written by hand in vectorised numpy (``planar3``),
robotics-toolbox-python (when it is importable; never a dependency), a derivation kept in
memory, and a bare ``import armdyn``.
"""

from __future__ import annotations

import contextlib
import os
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Iterator
from dataclasses import asdict, dataclass

import numpy as np
import pinocchio as pin

from armdyn.bench.opspace import opspace_cases
from armdyn.check.planar3 import SeedParameters, seed_explicit
from armdyn.dynamics.engines import build_closed_form, explicit_form
from armdyn.robot.model import load
from armdyn.robot.params import planar_arm


@dataclass(frozen=True)
class Result:
    """One case's figures (per configuration, medians of the repetitions)."""

    case: str
    n: int
    armdyn_us: float  # [µs]
    baseline: str
    baseline_us: float  # [µs]
    ratio: float  # armdyn_us / baseline_us

    def as_dict(self) -> dict:
        """Return the JSON object of this result."""
        return asdict(self)


def median_us(
    fn: Callable[[], object],
    count: int,
    reps: int,
    other: Callable[[], object] | None = None,
    other_count: int = 1,
) -> tuple[float, float]:
    """Time fn (and other, alternately) reps times; return the medians per call [µs].

    Both are first run for about 50 ms (at least once each), so that caches, the
    allocator and the CPU's clock have settled before anything is timed.
    """
    a, b = [], []
    settle = time.perf_counter() + 0.05
    while True:
        fn()
        if other is not None:
            other()
        if time.perf_counter() > settle:
            break
    for _ in range(reps):
        t = time.perf_counter()
        for _ in range(count):
            fn()
        a.append((time.perf_counter() - t) / count * 1e6)
        if other is not None:
            t = time.perf_counter()
            for _ in range(other_count):
                other()
            b.append((time.perf_counter() - t) / other_count * 1e6)
    return statistics.median(a), (statistics.median(b) if b else float("nan"))


def make_result(case: str, n: int, armdyn_us: float, baseline: str, base_us: float) -> Result:
    """Return the :class:`Result` of a case, its ratio armdyn / baseline computed."""
    return Result(case, n, armdyn_us, baseline, base_us, armdyn_us / base_us)


def direct_calls(robot, unit_velocities: bool) -> Callable[[np.ndarray], None]:
    """Return f(q): CRBA, Coriolis matrix (once, or n times at unit velocities), gravity."""
    model, data, n = robot.model, robot.model.createData(), robot.n
    units = list(np.eye(n)) if unit_velocities else [np.ones(n)]

    def calls(q: np.ndarray) -> None:
        pin.crba(model, data, q)
        for e in units:
            pin.computeCoriolisMatrix(model, data, q, e)
        pin.computeGeneralizedGravity(model, data, q)

    return calls


def _single(
    case: str, robot, unit_velocities: bool, count: int, reps: int, engine: str = "pinocchio"
) -> Result:
    q = np.random.default_rng(1).uniform(-np.pi, np.pi, robot.n)
    base = direct_calls(robot, unit_velocities)
    us, base_us = median_us(
        lambda: explicit_form(robot, q, engine), count, reps, lambda: base(q), count
    )
    name = "crba + coriolis×" + ("n" if unit_velocities else "1") + " + gravity (direct)"
    return make_result(case, robot.n, us, name, base_us)


def _batch(
    case: str, robot, unit_velocities: bool, N: int, reps: int, engine: str = "pinocchio"
) -> list[Result]:
    Q = np.random.default_rng(2).uniform(-np.pi, np.pi, (N, robot.n))
    base = direct_calls(robot, unit_velocities)
    loop_rows = Q[: max(1, N // 10)]

    def loop() -> None:
        for q in loop_rows:
            base(q)

    us, loop_us = median_us(lambda: explicit_form(robot, Q, engine), 1, reps, loop, 1)
    us, loop_us = us / N, loop_us / len(loop_rows)
    name = "crba + coriolis×" + ("n" if unit_velocities else "1") + " + gravity, Python loop"
    results = [make_result(case, robot.n, us, name, loop_us)]
    if robot.arm is not None and robot.n == 3:
        p = SeedParameters.from_arm(robot.arm, robot.gravity)
        us, seed_us = median_us(
            lambda: explicit_form(robot, Q, engine), 1, reps, lambda: seed_explicit(p, Q), 1
        )
        results.append(
            make_result(case, robot.n, us / N, "planar3 closed form, numpy (by hand)", seed_us / N)
        )
    return results


@contextlib.contextmanager
def empty_cache() -> Iterator[None]:
    """Run the block with ARMDYN_CACHE_DIR set to a fresh temporary folder (then restored)."""
    old = os.environ.get("ARMDYN_CACHE_DIR")
    try:
        with tempfile.TemporaryDirectory(prefix="armdyn-bench-") as tmp:
            os.environ["ARMDYN_CACHE_DIR"] = tmp
            yield
    finally:
        if old is None:
            os.environ.pop("ARMDYN_CACHE_DIR", None)
        else:
            os.environ["ARMDYN_CACHE_DIR"] = old


def _derive(case: str, n: int, reps: int) -> Result:
    """A symbolic derivation from nothing kept against one kept in memory."""
    # imports sympy (~1 s), only for derivations
    from armdyn.symbolic.derivation import derive, forget

    cold, warm = [], []
    for _ in range(reps):
        forget()
        robot = load(planar_arm(n))
        t = time.perf_counter()
        derive(robot)
        cold.append((time.perf_counter() - t) * 1e6)
        t = time.perf_counter()
        derive(robot)
        warm.append((time.perf_counter() - t) * 1e6)
    return make_result(
        case, n, statistics.median(cold), "derive, kept in memory", statistics.median(warm)
    )


def _wall_us(argv: list[str], reps: int) -> float:
    times = []
    for _ in range(reps):
        t = time.perf_counter()
        subprocess.run(argv, capture_output=True, check=False, timeout=600)
        times.append((time.perf_counter() - t) * 1e6)
    return statistics.median(times)


def _main_job(reps: int) -> Result:
    with tempfile.TemporaryDirectory(prefix="armdyn-bench-out-") as tmp:
        us = _wall_us([sys.executable, "-m", "armdyn", "--out-dir", tmp], reps)
    base = _wall_us([sys.executable, "-c", "import armdyn"], reps)
    return make_result("main-job", 3, us, "python -c 'import armdyn' (start-up)", base)


def _rtb(robot, count: int, reps: int) -> Result | None:
    """robotics-toolbox-python's inertia + coriolis + gravload on the same planar arm."""
    try:
        import roboticstoolbox as rtb  # roboticstoolbox: optional peer of the benchmark
    except Exception:  # noqa: BLE001 - optional: any import failure skips the case
        return None

    g = robot.gravity
    links = [
        rtb.RevoluteDH(a=lk.L, m=lk.m, r=[lk.r - lk.L, 0, 0], I=[lk.Ixx, lk.Iyy, lk.Izz, 0, 0, 0])
        for lk in robot.arm.links
    ]
    arm = rtb.DHRobot(links, gravity=[float(x) for x in g])
    q = np.random.default_rng(3).uniform(-np.pi, np.pi, robot.n)
    qd = np.zeros(robot.n)

    def baseline() -> None:
        arm.inertia(q)
        arm.coriolis(q, qd)
        arm.gravload(q)

    us, base_us = median_us(
        lambda: explicit_form(robot, q), count, reps, baseline, max(1, count // 20)
    )
    return make_result(
        "rtb-3link", robot.n, us, "roboticstoolbox inertia + coriolis + gravload", base_us
    )


def reference_cases(robot, tag: str, quick: bool = False) -> list[Result]:
    """Return ``TAG-single-pin`` and ``TAG-batch-pin``: the Pinocchio engine against direct calls.

    One configuration against CRBA, the Coriolis matrix at each unit velocity and the
    gravity called directly; a batch (2,000 configurations, 100 with ``quick``) against
    the same calls in a Python loop.
    """
    count, reps = (20, 3) if quick else (50, 101)
    n, breps = (100, 3) if quick else (2000, 5)
    return [
        _single(f"{tag}-single-pin", robot, True, count, reps),
        *_batch(f"{tag}-batch-pin", robot, True, n, breps),
    ]


def run_all(quick: bool = False, progress: Callable[[str], None] | None = None) -> list[Result]:
    """Run every case; ``quick``: smaller N, fewer repetitions, derive-4link (not -6link)."""
    count, reps = (200, 3) if quick else (500, 101)  # short blocks, often alternated
    big_n, breps = (2000, 3) if quick else (100_000, 5)
    say = progress or (lambda _msg: None)
    three = load(None)
    build_closed_form(three)  # built before timing

    results = []
    say("single-3link")
    results.append(_single("single-3link", three, False, count, reps, "auto"))
    say("single-3link-pin")
    results.append(_single("single-3link-pin", three, False, count, reps))
    say("batch-3link")
    results += _batch("batch-3link", three, False, big_n, breps, "auto")
    for n in (6, 12, 24):
        say(f"planar-{n}")
        results.append(
            _single(f"planar-{n}", load(planar_arm(n)), False, max(20, count // n), reps)
        )
    for name in ("ur5", "panda"):
        say(f"{name}-single")
        results += reference_cases(load(f"erd:{name}"), name, quick)
    for n in (3, 4) if quick else (3, 6):
        say(f"derive-{n}link")
        results.append(_derive(f"derive-{n}link", n, 1 if quick else 3))
    results += opspace_cases(quick, say, median_us, make_result)
    say("main-job")
    results.append(_main_job(1 if quick else 3))
    rtb_result = _rtb(three, count, reps)
    if rtb_result is not None:
        results.append(rtb_result)
    return results
