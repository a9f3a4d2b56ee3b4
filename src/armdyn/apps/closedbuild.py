"""Building a robot's closed form: derived, generated, compiled where possible, checked.

:func:`build` generates the closed form of a robot (:func:`closed_form_source`), loads it
(:func:`armdyn.engine.loader.load_closed_form`) and, where a C compiler is on PATH
(:func:`armdyn.engine.native.compiler`), compiles its ``batch`` program, generated with
each joint's cos and sin, to a native kernel that then evaluates single configurations
and batches (:func:`native_kernel`). Without a compiler the generated Python and numpy
functions evaluate it (one tangent per joint in the batch). Both are the closed form
(``engine == "closed-form"``), equal to Pinocchio's numbers to round-off.

Every build is checked against Pinocchio at :data:`CHECK_SAMPLES` configurations (q = 0
and fresh random ones in [−4, 4] per joint; 1e-10 relative per term) and refused
otherwise. A build that takes over :data:`BUILD_NOTE_SECONDS` prints its steps on stderr
(:class:`BuildProgress`).
"""

from __future__ import annotations

import sys
import time
import warnings
from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np

from armdyn.engine.closed import ClosedFormEngine, zero_rows
from armdyn.engine.loader import ClosedFormModule, load_closed_form
from armdyn.engine.reference import pinocchio_terms
from armdyn.errors import ModelError, NativeError
from armdyn.limits import shown
from armdyn.model import Robot

if TYPE_CHECKING:
    from armdyn.engine import native

CHECK_SAMPLES = 3  # configurations a new closed form is checked at
CHECK_RTOL = 1e-10  # relative to each term's largest magnitude
BUILD_NOTE_SECONDS = 1.0  # [s], a build's steps are printed on stderr from then on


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

    A build that ends sooner prints nothing; a longer one prints each step it reaches
    after that time, as ``armdyn: building the closed form of NAME (1.3 s): STEP``.
    """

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


def native_kernel(module: ClosedFormModule) -> native.NativeKernel | None:
    """Return ``module``'s batch compiled by :mod:`armdyn.engine.native`, or None.

    None, with a RuntimeWarning, when the compiler fails: the closed form then runs on
    numpy (the same program, the same numbers to round-off).
    """
    from armdyn.engine import native
    from armdyn.engine.ctranslate import translate

    try:
        lanes = native.vector_lanes()
        source = translate(module.tree, module.n, zero_rows(module.n), lanes)
        return native.build(source, module.n, lanes=lanes)
    except NativeError as exc:
        warnings.warn(f"{exc}; the closed form runs on numpy", RuntimeWarning, stacklevel=3)
        return None


def build(robot: Robot, use_cache: bool = True) -> ClosedFormEngine:
    """Return the checked closed form of ``robot`` (module docstring).

    Args:
        robot: The robot.
        use_cache: Read the derivation and its elimination from the cache (False: make
            them again, and overwrite the cache).

    Raises:
        ModelError: The generated code disagrees with Pinocchio.
    """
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
    return checked(robot, ClosedFormEngine(robot, module, kernel))


def checked(robot: Robot, engine: ClosedFormEngine) -> ClosedFormEngine:
    """Return ``engine`` if it agrees with Pinocchio (single and batch), else raise."""
    # Fresh configurations at every build, beyond ±π too: code made from a tampered cache
    # cannot be fitted to points known in advance (the engine's results do not depend on
    # them: an honest closed form agrees everywhere to ~1e-14).
    rng = np.random.default_rng()
    Q = np.vstack([np.zeros(robot.n), rng.uniform(-4.0, 4.0, (CHECK_SAMPLES - 1, robot.n))])
    want = dict(zip("MBCG", pinocchio_terms(robot, Q)))
    got = engine.batch(Q)
    singles = [engine.single(q) for q in Q]
    for term in "MBCG":
        ref = want[term]
        tol = CHECK_RTOL * max(float(np.abs(ref).max(initial=0.0)), 1e-9)
        for label, values in (
            ("batch", getattr(got, term)),
            ("single", np.array([getattr(f, term) for f in singles])),
        ):
            err = float(np.abs(values - ref).max(initial=0.0))
            if not err <= tol:
                raise ModelError(
                    f"the generated closed form of {shown(robot.name)} disagrees with "
                    f"Pinocchio ({label} {term}: error {err:.3g} > {tol:.3g}); "
                    "use engine='pinocchio'",
                    value=term,
                    allowed="pinocchio",
                )
    return engine
