"""Khatib's explicit form M(q) q̈ + B(q)[q̇q̇] + C(q)[q̇²] + G(q) = τ from Pinocchio.

M comes from CRBA, G from ``computeGeneralizedGravity`` and B, C from the Christoffel
symbols b_ijk = ½(∂m_ij/∂q_k + ∂m_ik/∂q_j − ∂m_jk/∂q_i). Pinocchio's Coriolis matrix is
Christoffel-consistent, C(q, q̇)[i, j] = Σ_k b_ijk q̇_k, so C(q, e_k)[i, j] = b_ijk.
B[i, (j,k)] = 2 b_ijk for the pairs j < k in lexicographic order; C[i, j] = b_ijj.

Speed (issue 6): each robot gets one :class:`~armdyn.engine.batch.Work` (its own Pinocchio Data
and preallocated buffers). Arms built from parameters switch to generated closed-form
code (:mod:`armdyn.engine.fast`) once it pays; :mod:`armdyn.engine.batch` evaluates
batches in chunks.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from armdyn.form import ExplicitForm, as_configuration
from armdyn.model import Robot, load

_F64 = np.dtype(np.float64)
WORKS: dict[int, Any] = {}  # id(robot) -> armdyn.engine.batch.Work, dropped when the robot is


def explicit_form(robot: object, q: object, *, workers: int | None = None) -> ExplicitForm:
    """Return M, B, C, G of ``robot`` at ``q`` (one configuration (n,) or a batch (N, n)).

    One configuration costs the Pinocchio calls it needs (CRBA, n Coriolis matrices,
    gravity) plus little else; a batch is evaluated in chunks of bounded memory, with
    generated closed-form code for arms built from parameters (see :mod:`armdyn.engine.fast`).

    Args:
        robot: A :class:`~armdyn.model.Robot` or anything :func:`armdyn.load` takes.
        q: Joint configuration(s) [rad for revolute, m for prismatic joints].
        workers: Threads of a closed-form batch (None: all available cores for large
            batches; :mod:`armdyn.engine.parallel`). Results do not depend on it.
    """
    work = WORKS.get(id(robot))  # only a live Robot can have the id of a key
    if work is None:
        if type(robot) is not Robot:
            robot = robot if isinstance(robot, Robot) else load(robot)
        from armdyn.engine.batch import work_of

        work = work_of(robot)
    if (type(q) is np.ndarray and q.dtype is _F64 and q.shape == work.shape1
            and math.isfinite(sum(qs := q.tolist()))):
        return work.single(q.copy(), qs)
    q = as_configuration(robot, q)
    if q.ndim == 1:
        return work.single(q.copy(), q.tolist())
    return work.batch(q, workers)
