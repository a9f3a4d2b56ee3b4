"""Pinocchio's J, Λ and p of a planar arm's tip, the reference of a solution's J, Lambda, p.

The same formulas as :mod:`armdyn.opspace.space` (which sits above ``check`` in the layers,
so it is not imported here): M from CRBA, G from Pinocchio's generalized gravity, J from
``computeFrameJacobian`` of the frame ``tip`` in LOCAL_WORLD_ALIGNED (the task's rows:
:data:`armdyn.symbolic.opspace.TASK_ROWS`), Λ = (J M⁻¹ Jᵀ)⁻¹ and p = J̄ᵀ G = Λ J M⁻¹ G.
Λ and p are judged only where J M⁻¹ Jᵀ is regular: σ_min/σ_max ≥ :data:`REGULAR`
(DESIGN.md, Operational space); elsewhere they are NaN.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from armdyn.errors import SolutionError
from armdyn.robot.model import Robot
from armdyn.robot.params import TIP_LINK
from armdyn.symbolic.opspace import OPSPACE_TERMS, TASK_ROWS

REGULAR = 1e-8  # σ_min/σ_max of J M⁻¹ Jᵀ from which Λ and p are judged
WORLD = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED

__all__ = ["REGULAR", "TaskReference", "regular_note", "task_reference"]


@dataclass(frozen=True, eq=False)
class TaskReference:
    """J, Λ, p of the tip at N configurations (Λ and p NaN where not regular).

    Attributes:
        task: ``xy`` or ``xyphi``.
        J: (N, m, n) task Jacobians [m or 1].
        Lambda: (N, m, m) task-space inertias [kg, kg·m, kg·m²].
        p: (N, m) task-space gravity forces [N or N·m].
        conditioning: (N,) σ_min/σ_max of J M⁻¹ Jᵀ.
    """

    task: str
    J: np.ndarray
    Lambda: np.ndarray
    p: np.ndarray
    conditioning: np.ndarray

    @property
    def regular(self) -> np.ndarray:
        """(N,) whether Λ and p are judged at each configuration."""
        return self.conditioning >= REGULAR


def task_reference(robot: Robot, q: np.ndarray, task: str) -> TaskReference:
    """Return Pinocchio's J, Λ, p of ``robot``'s tip for ``task`` at q (N, n).

    Raises:
        SolutionError: ``robot`` is not a planar parameter arm (a solution's J, Lambda, p
            are of the tip of one), or an unknown task.
    """
    if robot.arm is None or not robot.model.existFrame(TIP_LINK):
        raise SolutionError(
            f"{robot.source}: a solution's {', '.join(OPSPACE_TERMS)} are judged for planar "
            "parameter files only (the tip, task xy or xyphi); allowed here: M, B, C, G",
            value=robot.source,
            allowed=["M", "B", "C", "G"],
        )
    if task not in TASK_ROWS:
        raise SolutionError(
            f"task '{task}' is not allowed for a solution; allowed: {', '.join(TASK_ROWS)}",
            value=task,
            allowed=list(TASK_ROWS),
        )
    rows = list(TASK_ROWS[task])
    model = robot.model
    data = model.createData()
    fid = model.getFrameId(TIP_LINK)
    count, m, n = len(q), len(rows), model.nv
    J = np.empty((count, m, n))
    Lambda = np.full((count, m, m), np.nan)
    p = np.full((count, m), np.nan)
    conditioning = np.zeros(count)
    for k, qk in enumerate(np.asarray(q, dtype=float)):
        M = pin.crba(model, data, qk)
        M = np.triu(M) + np.triu(M, 1).T
        G = pin.computeGeneralizedGravity(model, data, qk).copy()
        J[k] = pin.computeFrameJacobian(model, data, qk, fid, WORLD)[rows]
        Minv_Jt = np.linalg.solve(M, J[k].T)
        A = J[k] @ Minv_Jt
        s = np.linalg.svd(A, compute_uv=False)
        conditioning[k] = s[-1] / s[0] if s[0] > 0 and m <= n else 0.0
        if conditioning[k] >= REGULAR:
            Lambda[k] = np.linalg.inv(A)
            Lambda[k] = (Lambda[k] + Lambda[k].T) / 2
            p[k] = (Minv_Jt @ Lambda[k]).T @ G
    return TaskReference(task, J, Lambda, p, conditioning)


def regular_note(task: str, terms: list[str], regular: np.ndarray) -> str:
    """Return the check's note on the samples at which Lambda and p (of ``terms``) are judged."""
    which = " and ".join(t for t in terms if t in ("Lambda", "p"))
    skipped = int(np.count_nonzero(~regular))
    return (
        f"task {task}: {which} judged at {int(np.count_nonzero(regular))} of {len(regular)} "
        f"samples; {skipped} skipped where J M⁻¹ Jᵀ is singular (σ_min/σ_max < {REGULAR:g})"
    )
