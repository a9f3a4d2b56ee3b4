"""The closed-form engine: a robot's kernel (:mod:`armdyn.codegen.runtime`), built and checked.

:func:`build` makes a robot's kernel: loaded from the kernel cache where an entry of its
model is there, otherwise its closed-form graph (:mod:`armdyn.codegen.closed`) printed
as C and compiled (or, with no C compiler, evaluated with numpy), then checked against
Pinocchio at :data:`CHECK_SAMPLES` fresh configurations (1e-10 relative to each term's
largest entry, or to 1e-4 of the largest of all terms where a term is all round-off); a
new kernel is kept in the cache once it has passed, and a cached one that fails is built
again from the model. A build that takes over :data:`BUILD_NOTE_SECONDS` prints its steps
on stderr.

:class:`ClosedFormEngine` evaluates one configuration with one kernel call on a
per-thread block, and a batch into one block (q, M, B, C, G; the batch axis last in
memory) filled on threads.
"""

from __future__ import annotations

import ctypes
import functools
import sys
import threading
import time
import warnings
from collections.abc import Callable

import numpy as np
import pinocchio as pin

from armdyn.codegen import cache
from armdyn.codegen.c import SYMBOL
from armdyn.codegen.closed import closed_form_graph
from armdyn.codegen.compiler import compile_flags, compiler, vector_lanes
from armdyn.codegen.runtime import Kernel, block_rows, kernel_for_graph, numpy_kernel
from armdyn.dynamics.base import Engine, workers_for
from armdyn.dynamics.engines import ClosedFormProvider, register_closed_form
from armdyn.dynamics.form import ExplicitForm, assemble, pairs
from armdyn.dynamics.reference import pinocchio_terms
from armdyn.errors import ModelError, NativeError
from armdyn.limits import shown
from armdyn.robot.model import Robot

CHECK_SAMPLES = 3  # configurations a new kernel is checked at
CHECK_RTOL = 1e-10  # relative to each term's largest magnitude
BUILD_NOTE_SECONDS = 1.0  # [s], a build's steps are printed on stderr from then on
NATIVE_CHUNK = 8192  # configurations a thread takes at a time at least


def term_views(block: np.ndarray, n: int) -> tuple[np.ndarray, ...]:
    """Return M, B, C, G as views of ``block``'s term rows (one configuration a column)."""
    rows, p = block.shape[1], n * (n - 1) // 2
    M, B, C, G = np.split(block, np.cumsum([n * n, n * p, n * n]))
    return (
        M.reshape(n, n, rows).transpose(2, 0, 1),
        B.reshape(n, p, rows).transpose(2, 0, 1),
        C.reshape(n, n, rows).transpose(2, 0, 1),
        G.T,
    )


class ClosedFormEngine(Engine):
    """One robot's kernel as an engine."""

    name = "closed-form"

    def __init__(self, robot: Robot, kernel: Kernel) -> None:
        """Wrap ``kernel``, made for ``robot``.

        Raises:
            ModelError: The kernel is for another number of joints.
        """
        if kernel.n != robot.n:
            raise ModelError(
                f"a kernel of {kernel.n} joints given for {robot.name} ({robot.n} joints)",
                value=kernel.n,
                allowed=robot.n,
            )
        self.robot, self.kernel, self.n = robot, kernel, robot.n
        n = self.n
        p = self.p = len(pairs(n))
        self.cuts = (n + n * n, n + n * n + n * p, n + 2 * n * n + n * p, block_rows(n))
        self._shapes = ((n, n), (n, p))
        self.gravity = np.array(robot.gravity, dtype=float)
        self._motion = robot.model.gravity  # the model's own gravity, not a copy
        self._code_motion = pin.Motion(np.array([*self.gravity, 0.0, 0.0, 0.0]))
        self.gravity.flags.writeable = False
        self._local = threading.local()

    @property
    def native(self) -> bool:
        """Whether compiled code evaluates this closed form."""
        return self.kernel.native

    def _check_gravity(self) -> None:
        if self._motion != self._code_motion:
            raise ModelError(
                f"the closed form of {self.robot.name} was built for gravity "
                f"{tuple(self.gravity)} m/s², the robot has {tuple(self.robot.gravity)}; "
                "build it again",
                value=tuple(self.robot.gravity),
                allowed=tuple(self.gravity),
            )

    def _scratch(self) -> tuple:
        """Return this thread's (block, q, call) for one configuration."""
        scratch = getattr(self._local, "scratch", None)
        if scratch is None:
            kernel, lanes = self.kernel, self.kernel.lanes
            block, q = np.zeros((kernel.rows, lanes)), np.zeros((lanes, self.n))
            if kernel.native:
                # a function object of its own without argtypes, its arguments made once as
                # ctypes objects: the cheapest call ctypes has
                function = kernel.library[SYMBOL]
                function.restype = None
                call = functools.partial(
                    function,
                    ctypes.c_void_p(block.ctypes.data),
                    ctypes.c_void_p(q.ctypes.data),
                    ctypes.c_long(lanes),
                    ctypes.c_long(0),
                    ctypes.c_long(lanes),
                )
            else:

                def call() -> None:
                    kernel.run(block, q)

            scratch = self._local.scratch = (block, q, call)
        return scratch

    def single(self, q: np.ndarray) -> ExplicitForm:
        """Return the explicit form at one configuration ``q`` (n,)."""
        if self._motion != self._code_motion:
            self._check_gravity()
        try:
            block, into, call = self._local.scratch
        except AttributeError:
            block, into, call = self._scratch()
        into[0] = q
        call()
        col = block[:, 0].copy()
        n, (a, b, c, _), shapes = self.n, self.cuts, self._shapes
        return assemble(
            col[:n],
            col[n:a].reshape(shapes[0]),
            col[a:b].reshape(shapes[1]),
            col[b:c].reshape(shapes[0]),
            col[c:],
            self.gravity,
            self.name,
        )

    def batch(self, Q: np.ndarray, workers: int | None = None) -> ExplicitForm:
        """Return the explicit form at every row of ``Q`` (N, n), on ``workers`` threads.

        Every row is computed by the same code whichever thread takes it, so the results
        do not depend on ``workers`` (None: all cores from PARALLEL_N rows).
        """
        self._check_gravity()
        Q = np.ascontiguousarray(Q, dtype=float)
        N, n = Q.shape[0], self.n
        threads = workers_for(N, workers)
        block = np.empty((self.kernel.rows, N))
        self.kernel.run(block, Q, threads if self.kernel.native else 1, NATIVE_CHUNK)
        M, B, C, G = term_views(block[n:], n)
        return ExplicitForm(block[:n].T, M, B, C, G, self.gravity.copy(), self.name)


class BuildProgress:
    """Messages of a build on stderr, from :data:`BUILD_NOTE_SECONDS` on."""

    def __init__(self, name: str) -> None:
        """Start the clock of the build of the robot ``name``."""
        self.name, self.start = name, time.monotonic()

    def __call__(self, step: str) -> None:
        """Note that the build is at ``step``; print it once the time is reached."""
        elapsed = time.monotonic() - self.start
        if elapsed >= BUILD_NOTE_SECONDS:
            print(
                f"armdyn: building the closed form of {shown(self.name)} ({elapsed:.1f} s): {step}",
                file=sys.stderr,
                flush=True,
            )


def make_kernel(
    robot: Robot, progress: Callable[[str], None], use_cache: bool = True
) -> tuple[Kernel, Callable[[bool], None]]:
    """Return the kernel of ``robot`` (cached, compiled, or numpy) and how to keep it.

    The second, called with whether the kernel passed its check, keeps a newly compiled
    kernel in the cache if it did and removes its temporary library either way (a no-op
    for one read from the cache or evaluated with numpy).
    """
    cc = compiler()
    if cc is None:
        return numpy_kernel(closed_form_graph(robot, progress)), lambda passed: None
    lanes = vector_lanes()
    key = cache.model_key(robot, lanes, (cc, *compile_flags(cc, lanes)))
    found = cache.load(key, robot.n, lanes) if use_cache else None
    if found is not None:
        return found, lambda passed: None
    graph = closed_form_graph(robot, progress)
    progress(f"compiling the C kernel ({len(graph.ops)} operations)")
    library = cache.temporary_library(key)
    try:
        kernel, source = kernel_for_graph(graph, library, cc, lanes, key)
    except NativeError as exc:
        cache.discard(library)
        warnings.warn(f"{exc}; the closed form runs on numpy", RuntimeWarning, stacklevel=3)
        return numpy_kernel(graph), lambda passed: None

    def keep(passed: bool) -> None:
        if passed:
            cache.store(key, kernel, source, library, robot.name)
        cache.discard(library)

    return kernel, keep


def build(robot: Robot, use_cache: bool = True) -> ClosedFormEngine:
    """Return the checked closed-form engine of ``robot`` (module docstring).

    Raises:
        ModelError: A freshly built kernel disagrees with Pinocchio.
    """
    progress = BuildProgress(robot.name)
    kernel, keep = make_kernel(robot, progress, use_cache)
    engine = ClosedFormEngine(robot, kernel)
    progress(f"checking it against Pinocchio at {CHECK_SAMPLES} configurations")
    passed = agrees(robot, engine)
    keep(passed)
    if passed:
        return engine
    if kernel.graph is None:  # from the cache: made again from the model
        return build(robot, use_cache=False)
    raise ModelError(
        f"the closed form of {shown(robot.name)} disagrees with Pinocchio; use engine='pinocchio'",
        value=robot.name,
        allowed="pinocchio",
    )


def agrees(robot: Robot, engine: ClosedFormEngine) -> bool:
    """Return whether ``engine`` agrees with Pinocchio (single and batch) at fresh q."""
    rng = np.random.default_rng()
    Q = np.vstack([np.zeros(robot.n), rng.uniform(-4.0, 4.0, (CHECK_SAMPLES - 1, robot.n))])
    want = pinocchio_terms(robot, Q)
    got = engine.batch(Q, 1)
    singles = [engine.single(q) for q in Q]
    largest = max(float(np.abs(ref).max(initial=0.0)) for ref in want)
    for term, ref in zip("MBCG", want):
        tol = CHECK_RTOL * max(float(np.abs(ref).max(initial=0.0)), 1e-4 * largest, 1e-300)
        for values in (getattr(got, term), np.array([getattr(f, term) for f in singles])):
            if not float(np.abs(values - ref).max(initial=0.0)) <= tol:
                return False
    return True


register_closed_form(ClosedFormProvider(build=build, compiled=lambda: compiler() is not None))
