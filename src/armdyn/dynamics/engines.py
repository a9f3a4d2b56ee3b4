"""Choosing and building engines: :func:`explicit_form`, :func:`build_closed_form`.

``engine`` is one of :data:`ENGINES`:

- ``"pinocchio"``: :class:`~armdyn.dynamics.reference.PinocchioEngine`, the reference;
- ``"closed-form"``: :class:`~armdyn.codegen.engine.ClosedFormEngine`, the robot's kernel
  (:func:`build_closed_form`: built on first use, or loaded from the kernel cache, then
  kept in memory with the robot; robots that :func:`armdyn.dynamics.eligibility.eligible`
  admits by their joint count and types);
- ``"auto"`` (the default): ``"closed-form"`` for an eligible robot that is quick to build
  (:func:`armdyn.dynamics.eligibility.why_slow`), for one configuration when a C compiler
  is installed and for every batch of at least :data:`AUTO_BATCH_N` configurations
  (compiled, or evaluated with numpy without a compiler); ``"pinocchio"`` otherwise
  (:func:`auto_reason` says why). The rule reads only the robot, the shape of q and what
  is installed, never call counts, timings or cache contents, so the same call gives the
  same engine (and the same numbers) whatever ran before.
"""

from __future__ import annotations

import math
import threading
import weakref
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from armdyn.dynamics import eligibility
from armdyn.dynamics.base import Engine, workers_for
from armdyn.dynamics.form import ExplicitForm, as_configuration
from armdyn.dynamics.reference import PinocchioEngine
from armdyn.errors import ArmdynError
from armdyn.robot.model import Robot, load

ENGINES = ("auto", "pinocchio", "closed-form")
AUTO_BATCH_N = 1_000  # batches from this size get the closed form under "auto"

_CLOSED: weakref.WeakKeyDictionary[Robot, Engine] = weakref.WeakKeyDictionary()
# id(robot): (weak reference to it, the thread of a Pinocchio engine or None, the engine)
_SINGLE: dict[int, tuple] = {}
_REFUSED: weakref.WeakKeyDictionary[Robot, str | None] = weakref.WeakKeyDictionary()
_LOCK = threading.Lock()
_LOCAL = threading.local()
_F64 = np.dtype(np.float64)


class EngineError(ArmdynError):
    """An engine that does not exist, or that the robot cannot have."""


@dataclass(frozen=True)
class ClosedFormProvider:
    """How closed-form engines are made: registered by :mod:`armdyn.codegen.engine`.

    The closed form's code sits in a layer above this one, so it registers itself here
    when imported (``import armdyn`` imports it).

    Attributes:
        build: A robot's checked closed-form engine, built (or loaded from the cache).
        compiled: Whether a C compiler is installed (the closed form then runs compiled).
    """

    build: Callable[[Robot], Engine]
    compiled: Callable[[], bool]


_PROVIDER: list[ClosedFormProvider] = []


def register_closed_form(provider: ClosedFormProvider) -> None:
    """Make ``provider`` the maker of closed-form engines."""
    _PROVIDER[:] = [provider]


def _provider() -> ClosedFormProvider:
    if not _PROVIDER:
        raise EngineError(
            "no closed-form engine is registered (import armdyn first); use engine='pinocchio'",
            value="closed-form",
            allowed="pinocchio",
        )
    return _PROVIDER[0]


def closed_form_possible(robot: Robot) -> bool:
    """Return whether ``robot`` can have a closed form (:func:`eligibility.eligible`)."""
    return eligibility.eligible(robot)


def auto_reason(robot: Robot, shape: tuple[int, ...]) -> tuple[str, str]:
    """Return (engine, why) of "auto" for ``robot`` and q of ``shape`` (module docstring)."""
    why = _REFUSED.get(robot, False)
    if why is False:
        why = _REFUSED[robot] = eligibility.why_not(robot) or eligibility.why_slow(robot)
    if why is not None:
        return "pinocchio", why
    if _provider().compiled():
        return "closed-form", "the robot's closed form, compiled to C"
    if len(shape) == 2 and shape[0] >= AUTO_BATCH_N:
        return "closed-form", (
            f"a batch of {AUTO_BATCH_N:,} or more; no C compiler, so the closed form runs on numpy"
        )
    return "pinocchio", f"no C compiler on PATH, and fewer than {AUTO_BATCH_N:,} configurations"


def auto_engine(robot: Robot, shape: tuple[int, ...]) -> str:
    """Return the engine "auto" picks for ``robot`` and q of ``shape`` (see module doc)."""
    return auto_reason(robot, shape)[0]


def _thread_of(engine: Engine) -> object:
    """Return the thread an engine is private to (Pinocchio's), or None (shared)."""
    return threading.current_thread() if isinstance(engine, PinocchioEngine) else None


def pinocchio_engine(robot: Robot) -> PinocchioEngine:
    """Return this thread's :class:`PinocchioEngine` of ``robot`` (made on first use)."""
    engines = getattr(_LOCAL, "engines", None)
    if engines is None:
        engines = _LOCAL.engines = weakref.WeakKeyDictionary()
    engine = engines.get(robot)
    if engine is None:
        engine = engines[robot] = PinocchioEngine(robot)
    return engine


def build_closed_form(robot: object) -> Engine:
    """Return the robot's closed-form engine, built and checked on first use.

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
                "use engine='pinocchio' (--engine pinocchio)",
                value=robot.name,
                allowed="pinocchio",
            )
        engine = _CLOSED[robot] = _provider().build(robot)
        return engine


def install_closed_form(robot: Robot, engine: Engine) -> None:
    """Make ``engine`` the closed form :func:`build_closed_form` returns for ``robot``."""
    with _LOCK:
        _CLOSED[robot] = engine


def engine_for(robot: Robot, engine: str, shape: tuple[int, ...]) -> Engine:
    """Return the engine named ``engine`` ("auto" resolved for q of ``shape``).

    "auto"'s engine of one configuration is kept with the robot (per thread for
    Pinocchio's): a function of the robot and what is installed.
    """
    if engine == "auto":
        if len(shape) == 1:
            kept = _SINGLE.get(id(robot))
            if kept is not None and kept[0]() is robot:
                if kept[1] is None or kept[1] is threading.current_thread():
                    return kept[2]
            chosen = engine_for(robot, auto_engine(robot, shape), shape)
            key = id(robot)
            _SINGLE[key] = (
                weakref.ref(robot, lambda _: _SINGLE.pop(key, None)),
                _thread_of(chosen),
                chosen,
            )
            return chosen
        engine = auto_engine(robot, shape)
    if engine == "pinocchio":
        return pinocchio_engine(robot)
    if engine == "closed-form":
        return build_closed_form(robot)
    raise EngineError(
        f"engine {engine!r} does not exist; allowed: {', '.join(ENGINES)}",
        value=engine,
        allowed=ENGINES,
    )


def explicit_form(
    robot: object, q: object, engine: str = "auto", *, workers: int | None = None
) -> ExplicitForm:
    """Return M, B, C, G of ``robot`` at ``q`` (one configuration (nq,) or a batch (N, nq)).

    A floating base's q is (x, y, z, quaternion x, y, z, w, joints): nq = nv + 1 values.

    Args:
        robot: A :class:`~armdyn.robot.model.Robot` or anything :func:`armdyn.load` takes.
        q: Joint configuration(s) [rad for revolute, m for prismatic joints].
        engine: "auto", "pinocchio" or "closed-form" (see the module docstring).
        workers: Threads of a compiled closed-form batch (None: all available cores from
            :data:`armdyn.dynamics.base.PARALLEL_N` rows); the results do not depend on it.

    Raises:
        ConfigurationError: q is not of shape (nq,) or (N, nq), not finite numbers, or has a
            quaternion whose norm is not 1.
        EngineError: An unknown engine, or a closed form the robot cannot have.
    """
    if not isinstance(robot, Robot):
        robot = load(robot)
    if not (
        type(q) is np.ndarray
        and q.dtype is _F64
        and q.shape == (robot.n,)
        and robot.base == "fixed"
        and math.isfinite(sum(q.tolist()))
    ):
        q = as_configuration(robot, q)
    chosen = engine_for(robot, engine, q.shape)
    if q.ndim == 1:
        if workers is not None:
            workers_for(1, workers)  # a bad value is refused for one configuration too
        return chosen.single(q)
    workers_for(q.shape[0], workers)  # a bad value is refused on every engine
    return chosen.batch(q, workers)
