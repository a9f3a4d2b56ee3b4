"""The numeric operational-space form at one configuration or a batch.

With M from CRBA, the nonlinear effects c = C(q, q̇) q̇ = B[q̇q̇] + C[q̇²] and G from
Pinocchio, the task Jacobian J (m × n, rows of :mod:`armdyn.opspace.tasks`) and
J̇q̇ (the frame's classical acceleration at q̈ = 0, LOCAL_WORLD_ALIGNED)::

    Λ = (J M⁻¹ Jᵀ + λ² I)⁻¹      J̄ = M⁻¹ Jᵀ Λ      N = I − J̄ J
    μ = J̄ᵀ c − Λ J̇q̇              p = J̄ᵀ G

(Khatib 1987, "A unified approach for motion and force control of robot manipulators:
the operational space formulation"). Without damping (λ = 0) a singular J M⁻¹ Jᵀ
(σ_min/σ_max below :data:`SINGULAR`, or rank J < m) is refused.
"""

from __future__ import annotations

import math
import threading
import weakref
from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin

from armdyn.dynamics.form import as_configuration, as_samples
from armdyn.errors import ArmdynError, ConfigurationError
from armdyn.opspace.batch import batch_values
from armdyn.opspace.frames import frame_id
from armdyn.opspace.tasks import task_rows
from armdyn.robot.model import Robot, load

SINGULAR = 1e-12  # σ_min/σ_max of J M⁻¹ Jᵀ below this is singular
WORLD = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED

__all__ = ["SINGULAR", "OperationalSpace", "SingularTaskError", "operational_space"]


class SingularTaskError(ArmdynError):
    """J M⁻¹ Jᵀ is singular at a configuration and no damping was asked for."""


@dataclass(frozen=True, eq=False)
class OperationalSpace:
    """Λ(q) ẍ + μ(q, q̇) + p(q) = F of one task frame; a batch has a leading count axis.

    Attributes:
        robot: The robot's name.
        frame: The task frame's name (a frame of the Pinocchio model, or ``tip``).
        task: The task: xy, xyphi, position or pose (m = 2, 3, 3, 6 rows).
        q: Positions, (n,) or (count, n) [rad or m].
        qd: Velocities of the same shape [rad/s or m/s].
        gravity: Gravity in the base frame [m/s²].
        damping: λ of the damped inverse (0: none).
        J: Task Jacobian (m, n), ẋ = J q̇, rows in base axes at the frame origin.
        Jdot_qd: J̇ q̇ (m,) [m/s² or rad/s²].
        Lambda: Task-space inertia (m, m) [kg, kg·m, kg·m²].
        Jbar: Dynamically consistent inverse M⁻¹ Jᵀ Λ (n, m).
        N: Null-space projector I − J̄ J (n, n); τ = Jᵀ F + Nᵀ τ₀ leaves the task alone.
        mu: Task-space Coriolis and centrifugal force J̄ᵀ c − Λ J̇q̇ (m,) [N or N·m].
        p: Task-space gravity force J̄ᵀ G (m,) [N or N·m].
    """

    robot: str
    frame: str
    task: str
    q: np.ndarray
    qd: np.ndarray
    gravity: np.ndarray
    damping: float
    J: np.ndarray
    Jdot_qd: np.ndarray
    Lambda: np.ndarray
    Jbar: np.ndarray
    N: np.ndarray
    mu: np.ndarray
    p: np.ndarray


def _conditioning(A: np.ndarray) -> float:
    """Return σ_min/σ_max of A (0 for a zero matrix)."""
    s = np.linalg.svd(A, compute_uv=False)
    return float(s[-1] / s[0]) if s[0] > 0 else 0.0


@dataclass(frozen=True)
class _Plan:
    """What one (robot, frame, task) needs at each call, resolved once per thread."""

    name: str
    fid: int
    task: str
    rows: tuple[int, ...]
    picks: list[int] | None  # rows to keep of the 6-row Jacobian (None: all six)
    data: pin.Data
    lower: tuple[np.ndarray, np.ndarray]  # indices below M's diagonal
    eye: np.ndarray  # the n × n identity


_LOCAL = threading.local()


REACH_SAMPLES = 5  # random configurations at which the task Jacobian's rank is taken


def _reachable_rows(robot: Robot, plan: _Plan) -> int:
    """Return the largest rank of the task Jacobian at a few random configurations."""
    model, data = robot.model, robot.model.createData()
    rng = np.random.default_rng(0)
    best = 0
    for _ in range(REACH_SAMPLES):
        q = pin.randomConfiguration(model, -np.pi * np.ones(model.nq), np.pi * np.ones(model.nq))
        if robot.base == "floating":
            q[3:7] = rng.normal(size=4)
            q[3:7] /= np.linalg.norm(q[3:7])
        J = pin.computeFrameJacobian(model, data, q, plan.fid, WORLD)[list(plan.rows)]
        best = max(best, int(np.linalg.matrix_rank(J)))
    return best


def _plan(robot: Robot, frame: str | None, task: str | None) -> _Plan:
    """Return the kept :class:`_Plan` of (robot, frame, task), made on first use.

    Frames and tasks are checked on every first use (an unknown one is never kept); the
    plan is a function of the robot's model only, never of earlier results.
    """
    plans = getattr(_LOCAL, "plans", None)
    if plans is None:
        plans = _LOCAL.plans = weakref.WeakKeyDictionary()
    kept = plans.get(robot)
    if kept is None:
        kept = plans[robot] = {}
    hashable = isinstance(frame, str | None) and isinstance(task, str | None)
    plan = kept.get((frame, task)) if hashable else None
    if plan is None:
        name, fid = frame_id(robot, frame)
        task_name, rows = task_rows(robot, task)
        n = robot.model.nv
        plan = _Plan(
            name,
            fid,
            task_name,
            rows,
            None if len(rows) == 6 else list(rows),
            robot.model.createData(),
            np.tril_indices(n, -1),
            np.eye(n),
        )
        if hashable:
            kept[(frame, task)] = plan
    return plan


def _one(
    model: pin.Model, plan: _Plan, q: np.ndarray, qd: np.ndarray, damping: float
) -> tuple[dict[str, np.ndarray], bool]:
    """Return the quantities at one (q, q̇) and whether J M⁻¹ Jᵀ is singular there.

    M⁻¹ is Pinocchio's (computeMinverse). A rank-deficient J makes σ_min/σ_max of
    J M⁻¹ Jᵀ round-off small, far below :data:`SINGULAR`, so the conditioning alone
    decides (with m > n always singular).
    """
    data, fid = plan.data, plan.fid
    Minv = pin.computeMinverse(model, data, q)
    Minv[plan.lower] = Minv.T[plan.lower]
    G = pin.computeGeneralizedGravity(model, data, q).copy()
    c = pin.nonLinearEffects(model, data, q, qd) - G
    J = pin.computeFrameJacobian(model, data, q, fid, WORLD)
    pin.forwardKinematics(model, data, q, qd, 0.0 * qd)
    Jdot_qd = pin.getFrameClassicalAcceleration(model, data, fid, WORLD).vector
    if plan.picks is not None:
        J, Jdot_qd = J[plan.picks], Jdot_qd[plan.picks]
    Minv_Jt = Minv @ J.T
    A = J @ Minv_Jt
    m = len(plan.rows)
    if damping == 0.0:
        if m > model.nv:
            return {}, True
        try:
            Lambda = np.linalg.inv(A)
            # 1 / (‖A‖_F ‖A⁻¹‖_F) ≤ σ_min/σ_max: only a small one needs the exact ratio
            sure = float(np.vdot(A, A) * np.vdot(Lambda, Lambda)) <= SINGULAR**-2
        except np.linalg.LinAlgError:
            Lambda, sure = np.linalg.pinv(A), False
        if not sure and _conditioning(A) < SINGULAR:
            return {}, True
    else:
        Lambda = np.linalg.inv(A + damping**2 * np.eye(m))
    Lambda = (Lambda + Lambda.T) / 2
    Jbar = Minv_Jt @ Lambda
    values = {
        "J": J,
        "Jdot_qd": Jdot_qd,
        "Lambda": Lambda,
        "Jbar": Jbar,
        "N": plan.eye - Jbar @ J,
        "mu": Jbar.T @ c - Lambda @ Jdot_qd,
        "p": Jbar.T @ G,
    }
    return values, False


def _damping(damping: Any) -> float:
    try:
        value = float(damping)
    except (TypeError, ValueError):
        value = float("nan")
    if isinstance(damping, bool) or not np.isfinite(value) or value < 0:
        raise ConfigurationError(
            f"damping {damping!r} is not allowed; a finite number ≥ 0 is allowed",
            value=damping,
            allowed="a finite number ≥ 0",
        )
    return value


def operational_space(
    robot: Any,
    q: Any,
    qd: Any = None,
    frame: str | None = None,
    task: str | None = None,
    damping: float = 0.0,
) -> OperationalSpace:
    """Return the operational-space form of ``robot`` at (q, q̇) for one task frame.

    Args:
        robot: A Robot or anything :func:`armdyn.load` takes.
        q: Positions, (n,) for one configuration or (count, n) for a batch [rad or m].
        qd: Velocities of the same shape (None: zero) [rad/s or m/s].
        frame: A frame or link name of the model (None: the default tip).
        task: "xy", "xyphi", "position" or "pose" (None: xy for planar parameter files,
            pose otherwise).
        damping: λ ≥ 0 of Λ = (J M⁻¹ Jᵀ + λ² I)⁻¹; with λ > 0 nothing is singular.

    Raises:
        ConfigurationError: q or q̇ of the wrong shape, or a negative damping.
        FrameNotFoundError: An unknown frame.
        TaskError: An unknown task, or xyphi on a spatial robot.
        SingularTaskError: J M⁻¹ Jᵀ singular without damping (the configurations named).
    """
    lam = _damping(damping)
    robot = robot if isinstance(robot, Robot) else load(robot)
    model = robot.model
    plan = _plan(robot, frame, task)
    n = model.nv
    if type(q) is np.ndarray and q.dtype == np.float64 and q.shape == (n,):
        q = q.copy()
        if not math.isfinite(sum(q.tolist())):
            q = as_configuration(robot, q)
    else:
        q = as_configuration(robot, q)  # a floating base's quaternion checked
    velocities = q.shape[:-1] + (model.nv,)  # nv: a floating base's nq is nv + 1
    qd = np.zeros(velocities) if qd is None else as_samples("qd", qd, model.nv)
    if qd.shape != velocities:
        raise ConfigurationError(
            f"qd has shape {qd.shape}; q has shape {q.shape}, and qd must have {velocities}",
            value=qd.shape,
            allowed=velocities,
        )
    if q.shape[0] == 0:
        raise ConfigurationError(
            f"q has shape {q.shape}: no configuration; (n,) or (count, n) with count ≥ 1 "
            "is allowed",
            value=q.shape,
        )
    if q.ndim == 1:
        arrays, bad = _one(model, plan, q, qd, lam)
        singular = [0] if bad else []
    else:
        arrays, where = batch_values(robot, plan.fid, plan.rows, q, qd, lam, SINGULAR)
        singular = where.tolist()
    if singular:
        where = (
            "q = (" + ", ".join(f"{x:g}" for x in q) + ")"
            if q.ndim == 1
            else "rows "
            + ", ".join(map(str, singular[:20]))
            + (" …" if len(singular) > 20 else "")
            + f" of the batch ({len(singular)} of {q.shape[0]})"
        )
        reach = _reachable_rows(robot, plan)
        advice = (
            "a damping λ > 0 (--damping λ, e.g. --damping 0.01) gives the damped inverse"
            if reach >= len(plan.rows)
            else f"the frame moves in at most {reach} of the task's {len(plan.rows)} "
            "directions at any configuration (J has rank "
            f"{reach}); a task of at most {reach} rows, or another frame, is needed"
        )
        raise SingularTaskError(
            f"{robot.source}: J M⁻¹ Jᵀ of frame '{plan.name}', task {plan.task} "
            f"({len(plan.rows)} rows, {model.nv} joints) is singular at {where}; {advice}",
            value=singular,
        )
    return OperationalSpace(
        robot=robot.name,
        frame=plan.name,
        task=plan.task,
        q=q,
        qd=qd,
        gravity=robot.gravity,
        damping=lam,
        **arrays,
    )
