"""The interface every engine implements: one configuration or a batch, and a name.

An engine belongs to one robot and evaluates its explicit form. :meth:`Engine.single`
takes q of shape (n,), :meth:`Engine.batch` a batch (N, n); both return an
:class:`~armdyn.form.ExplicitForm` whose ``engine`` is the engine's :attr:`Engine.name`,
with the structurally zero entries of :mod:`armdyn.engine.structure` exactly 0.0.
Inputs are float arrays already validated (:func:`armdyn.form.as_configuration`).
"""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np

from armdyn.form import ExplicitForm
from armdyn.model import Robot

ENGINE_NAMES = ("pinocchio", "closed-form")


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
    def batch(self, Q: np.ndarray) -> ExplicitForm:
        """Return the explicit form at every row of ``Q`` (N, n) [rad or m]."""

    def __call__(self, q: np.ndarray) -> ExplicitForm:
        """Return :meth:`single` for q of shape (n,), :meth:`batch` for (N, n)."""
        return self.single(q) if np.ndim(q) == 1 else self.batch(q)
