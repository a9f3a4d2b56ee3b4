"""Choosing and building engines: :func:`explicit_form`, :func:`compile_closed_form`.

``engine`` is one of :data:`ENGINES`:

- ``"pinocchio"``: :class:`~armdyn.engine.reference.PinocchioEngine`, the reference;
- ``"closed-form"``: :class:`~armdyn.engine.closed.ClosedFormEngine` of the robot's
  derivation (:func:`compile_closed_form`: derived, generated and compiled on first use,
  then kept in memory with the robot; robots that
  :func:`armdyn.engine.eligibility.eligible` admits by their joint count and types);
- ``"auto"`` (the default): ``"closed-form"`` for a batch of at least :data:`AUTO_BATCH_N`
  configurations of an arm from a parameters file, or
  :data:`~armdyn.engine.eligibility.TREE_BUILD_N` of another eligible robot (URDF, erd:,
  DH), when sympy is installed;
  ``"pinocchio"`` otherwise. The rule reads only the robot, the shape of q and what is
  installed, never call counts, timings or cache contents, so the same call gives the
  same engine (and the same numbers) whatever ran before.

Where a C compiler is on PATH (:func:`armdyn.engine.native.compiler`), the closed form
is compiled: its ``batch`` program, generated with each joint's cos and sin, is
translated to C and evaluates single configurations and batches (threads share a batch).
Without one, the generated Python and numpy functions evaluate it (one tangent per joint
in the batch). Both are the closed form (``engine == "closed-form"``), equal to
Pinocchio's numbers to round-off; whether a compiler is installed is part of what
"installed" means above.

Building a closed form checks it against Pinocchio at :data:`CHECK_SAMPLES`
configurations (q = 0 and fresh random ones in [−4, 4] per joint; 1e-10 relative per
term) and refuses it otherwise.
"""

from __future__ import annotations

import importlib.util
import math
import sys
import threading
import time
import warnings
import weakref
from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np

from armdyn.engine import eligibility
from armdyn.engine.base import Engine
from armdyn.engine.closed import ClosedFormEngine, zero_rows
from armdyn.engine.loader import ClosedFormModule, load_closed_form
from armdyn.engine.parallel import workers_for
from armdyn.engine.reference import PinocchioEngine
from armdyn.errors import ArmdynError, ModelError, NativeError
from armdyn.form import ExplicitForm, as_configuration
from armdyn.limits import shown
from armdyn.model import Robot, load

if TYPE_CHECKING:
    from armdyn.engine import native

ENGINES = ("auto", "pinocchio", "closed-form")
AUTO_BATCH_N = 20_000  # batches from this size get the closed form under "auto"
CHECK_SAMPLES = 3  # configurations a new closed form is checked at
CHECK_RTOL = 1e-10  # relative to each term's largest magnitude
BUILD_NOTE_SECONDS = 1.0  # [s], a build's steps are printed on stderr from then on

_CLOSED: weakref.WeakKeyDictionary[Robot, ClosedFormEngine] = weakref.WeakKeyDictionary()
_LOCK = threading.Lock()
_LOCAL = threading.local()
_F64 = np.dtype(np.float64)


class EngineError(ArmdynError):
    """An engine that does not exist, or that the robot cannot have."""


def closed_form_possible(robot: Robot) -> bool:
    """Return whether ``robot`` can have a closed form (:func:`eligibility.eligible`)."""
    return eligibility.eligible(robot)


def auto_batch_n(robot: Robot) -> int:
    """Return the batch size from which "auto" uses the closed form of ``robot``."""
    return AUTO_BATCH_N if robot.arm is not None else eligibility.TREE_BUILD_N


def auto_engine(robot: Robot, shape: tuple[int, ...]) -> str:
    """Return the engine "auto" picks for ``robot`` and q of ``shape`` (see module doc)."""
    if (
        len(shape) == 2
        and shape[0] >= auto_batch_n(robot)
        and closed_form_possible(robot)
        and importlib.util.find_spec("sympy") is not None
    ):
        return "closed-form"
    return "pinocchio"


def pinocchio_engine(robot: Robot) -> PinocchioEngine:
    """Return this thread's :class:`PinocchioEngine` of ``robot`` (made on first use)."""
    engines = getattr(_LOCAL, "engines", None)
    if engines is None:
        engines = _LOCAL.engines = weakref.WeakKeyDictionary()
    engine = engines.get(robot)
    if engine is None:
        engine = engines[robot] = PinocchioEngine(robot)
    return engine


def closed_form_source(
    robot: Robot,
    use_cache: bool = True,
    trig: str = "tangent",
    progress: Callable[[str], None] | None = None,
) -> str:
    """Return the generated source of ``robot``'s closed form (parameters as numbers).

    ``use_cache``: read the derivation and its elimination from the cache (False: make
    them again, and overwrite the cache). ``trig``: how its ``batch`` makes the joints'
    cosines and sines (:data:`armdyn.symbolic.codegen.TRIG`). ``progress``: called with
    each step's message.
    """
    from armdyn.symbolic.codegen import module_source
    from armdyn.symbolic.derivation import derive

    derivation = derive(robot, progress=progress, use_cache=use_cache)
    if progress is not None:
        progress("eliminating common subexpressions and printing the code")
    return module_source(derivation, True, use_cache, trig)


class BuildProgress:
    """Messages of a closed-form build on stderr, from :data:`BUILD_NOTE_SECONDS` on.

    A build that ends sooner prints nothing; a longer one prints the step it is at when
    the time is reached, and each later step, as ``armdyn: building the closed form of
    NAME (1.3 s): STEP``.
    """

    def __init__(self, name: str) -> None:
        """Start the clock of the build of the robot ``name``."""
        self.name, self.start, self.step = name, time.monotonic(), ""

    def __call__(self, step: str) -> None:
        """Note that the build is at ``step`` (printed once the time is reached)."""
        self.step = step
        self.show()

    def show(self) -> None:
        """Print the current step if the build has taken :data:`BUILD_NOTE_SECONDS`."""
        elapsed = time.monotonic() - self.start
        if elapsed >= BUILD_NOTE_SECONDS and self.step:
            print(
                f"armdyn: building the closed form of {shown(self.name)} ({elapsed:.1f} s): "
                f"{self.step}",
                file=sys.stderr,
                flush=True,
            )
            self.step = ""


def native_kernel(module: ClosedFormModule) -> native.NativeKernel | None:
    """Return ``module``'s batch compiled by :mod:`armdyn.engine.native`, or None.

    None, with a RuntimeWarning, when the compiler fails: the closed form then runs on
    numpy (the same program, the same numbers to round-off).
    """
    from armdyn.engine import native
    from armdyn.engine.ctranslate import translate

    try:
        return native.build(translate(module.tree, module.n, zero_rows(module.n)), module.n)
    except NativeError as exc:
        warnings.warn(f"{exc}; the closed form runs on numpy", RuntimeWarning, stacklevel=3)
        return None


def _build(robot: Robot, use_cache: bool) -> ClosedFormEngine:
    from armdyn.engine import native

    progress = BuildProgress(robot.name)
    compiled = native.compiler() is not None
    source = closed_form_source(robot, use_cache, "sincos" if compiled else "tangent", progress)
    module = load_closed_form(source)
    kernel = None
    if compiled:
        progress("compiling the C kernel")
        kernel = native_kernel(module)
    progress(f"checking it against Pinocchio at {CHECK_SAMPLES} configurations")
    return _checked(robot, ClosedFormEngine(robot, module, kernel))


def _checked(robot: Robot, engine: ClosedFormEngine) -> ClosedFormEngine:
    """Return ``engine`` if it agrees with Pinocchio (single and batch), else raise."""
    # Fresh configurations at every build, beyond ±π too: code made from a tampered cache
    # cannot be fitted to points known in advance (the engine's results do not depend on
    # them: an honest closed form agrees everywhere to ~1e-14).
    rng = np.random.default_rng()
    Q = np.vstack([np.zeros(robot.n), rng.uniform(-4.0, 4.0, (CHECK_SAMPLES - 1, robot.n))])
    want = PinocchioEngine(robot).batch(Q)
    got = engine.batch(Q)
    singles = [engine.single(q) for q in Q]
    for term in "MBCG":
        ref = getattr(want, term)
        tol = CHECK_RTOL * max(float(np.abs(ref).max(initial=0.0)), 1e-9)
        for label, values in (
            ("batch", getattr(got, term)),
            ("single", np.array([getattr(f, term) for f in singles])),
        ):
            err = float(np.abs(values - ref).max(initial=0.0))
            if not err <= tol:
                raise ModelError(
                    f"the generated closed form of {robot.name} disagrees with "
                    f"Pinocchio ({label} {term}: error {err:.3g} > {tol:.3g}); "
                    "use engine='pinocchio'",
                    value=term,
                    allowed="pinocchio",
                )
    return engine


def compile_closed_form(robot: object) -> ClosedFormEngine:
    """Return the robot's :class:`ClosedFormEngine`, built and checked on first use.

    Args:
        robot: A Robot or anything :func:`armdyn.load` takes.

    Raises:
        EngineError: The robot cannot have a closed form.
        ModelError: The generated code disagrees with Pinocchio.
    """
    robot = robot if isinstance(robot, Robot) else load(robot)
    engine = _CLOSED.get(robot)
    if engine is not None:
        return engine
    with _LOCK:
        engine = _CLOSED.get(robot)
        if engine is not None:
            return engine
        if not closed_form_possible(robot):
            raise EngineError(
                f"{robot.name} cannot have a closed form: {eligibility.why_not(robot)}; "
                "use engine='pinocchio'",
                value=robot.name,
                allowed="pinocchio",
            )
        try:
            engine = _build(robot, use_cache=True)
        except (ArmdynError, ArithmeticError, NotImplementedError, TypeError, ValueError):
            # Made from cached data that armdyn did not write: made again from scratch
            # (the cache is overwritten); a failure then is the code's own.
            engine = _build(robot, use_cache=False)
        _CLOSED[robot] = engine
        return engine


def install_closed_form(robot: Robot, engine: ClosedFormEngine) -> None:
    """Make ``engine`` the closed form :func:`compile_closed_form` returns for ``robot``."""
    with _LOCK:
        _CLOSED[robot] = engine


def engine_for(robot: Robot, engine: str, shape: tuple[int, ...]) -> Engine:
    """Return the engine named ``engine`` ("auto" resolved for q of ``shape``)."""
    if engine == "auto":
        engine = auto_engine(robot, shape)
    if engine == "pinocchio":
        return pinocchio_engine(robot)
    if engine == "closed-form":
        return compile_closed_form(robot)
    raise EngineError(
        f"engine {engine!r} does not exist; allowed: {', '.join(ENGINES)}",
        value=engine,
        allowed=ENGINES,
    )


def explicit_form(
    robot: object, q: object, engine: str = "auto", *, workers: int | None = None
) -> ExplicitForm:
    """Return M, B, C, G of ``robot`` at ``q`` (one configuration (n,) or a batch (N, n)).

    Args:
        robot: A :class:`~armdyn.model.Robot` or anything :func:`armdyn.load` takes.
        q: Joint configuration(s) [rad for revolute, m for prismatic joints].
        engine: "auto", "pinocchio" or "closed-form" (see the module docstring).
        workers: Processes of a closed-form batch (None: all available cores from
            :data:`armdyn.engine.parallel.PARALLEL_N` rows); the results do not depend on it.

    Raises:
        ConfigurationError: q is not of shape (n,) or (N, n), or not finite numbers.
        EngineError: An unknown engine, or a closed form the robot cannot have.
    """
    if not isinstance(robot, Robot):
        robot = load(robot)
    if not (
        type(q) is np.ndarray
        and q.dtype is _F64
        and q.shape == (robot.n,)
        and math.isfinite(sum(q.tolist()))
    ):
        q = as_configuration(robot, q)
    chosen = engine_for(robot, engine, q.shape)
    if q.ndim == 1:
        return chosen.single(q)
    if isinstance(chosen, ClosedFormEngine):
        return chosen.batch(q, workers)
    workers_for(q.shape[0], 1, workers)  # a bad value is refused on every engine
    return chosen.batch(q)
