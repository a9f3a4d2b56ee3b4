"""The interface every engine implements: one configuration or a batch, and a name.

An engine belongs to one robot and evaluates its explicit form. :meth:`Engine.single`
takes q of shape (n,), :meth:`Engine.batch` a batch (N, n); both return an
:class:`~armdyn.dynamics.form.ExplicitForm` whose ``engine`` is the engine's :attr:`Engine.name`,
with the structurally zero entries of :mod:`armdyn.dynamics.structure` exactly 0.0.
Inputs are float arrays already validated (:func:`armdyn.dynamics.form.as_configuration`).
"""

from __future__ import annotations

import os
from abc import ABC, abstractmethod

import numpy as np

from armdyn.dynamics.form import ExplicitForm
from armdyn.errors import ArmdynError
from armdyn.robot.model import Robot

ENGINE_NAMES = ("pinocchio", "closed-form")
PARALLEL_N = 32_768  # configurations from which a batch takes every core (workers=None)


class Engine(ABC):
    """One robot's evaluator of M, B, C, G.

    Attributes:
        name: The engine's name, one of :data:`ENGINE_NAMES`.
        robot: The robot it evaluates.
    """

    name: str
    robot: Robot

    @abstractmethod
    def single(self, q: np.ndarray) -> ExplicitForm:
        """Return the explicit form at one configuration ``q`` (n,) [rad or m]."""

    @abstractmethod
    def batch(self, Q: np.ndarray, workers: int | None = None) -> ExplicitForm:
        """Return the explicit form at every row of ``Q`` (N, n) [rad or m].

        ``workers``: threads the engine may use (:func:`workers_for`); the numbers do not
        depend on it.
        """

    def __call__(self, q: np.ndarray) -> ExplicitForm:
        """Return :meth:`single` for q of shape (n,), :meth:`batch` for (N, n)."""
        return self.single(q) if np.ndim(q) == 1 else self.batch(q)


def available_workers() -> int:
    """Return the number of cores this process may run on."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return max(1, os.cpu_count() or 1)


def workers_for(count: int, workers: int | None) -> int:
    """Return the threads a batch of ``count`` uses (None: all cores from PARALLEL_N).

    Raises:
        ArmdynError: ``workers`` is not a positive integer or None.
    """
    if workers is None:
        return available_workers() if count >= PARALLEL_N else 1
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ArmdynError(
            f"workers={workers!r} is not allowed; a positive integer or None "
            "(all available cores) is",
            value=workers,
            allowed="a positive integer or None",
        )
    return workers
