"""Joint torques along a trajectory, split into M q̈, B[q̇q̇], C[q̇²] and G.

τ = M(q) q̈ + B(q)[q̇q̇] + C(q)[q̇²] + G(q) at every sample, from one batch of
:func:`armdyn.explicit_form` (the closed form where the robot has one); a floating base's
τ has nv rows, the base's wrench (force, then moment) then the joints. Trajectory files
(``armdyn torques ROBOT TRAJ``) are read by :mod:`armdyn.dynamics.trajectory_file`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from armdyn.dynamics.base import ENGINE_NAMES
from armdyn.dynamics.engines import explicit_form
from armdyn.dynamics.form import as_samples, pair_index
from armdyn.dynamics.trajectory_file import MAX_BYTES, read_trajectory
from armdyn.errors import ConfigurationError
from armdyn.robot.model import Robot, load

__all__ = ["MAX_BYTES", "PARTS", "Torques", "read_trajectory", "torques"]
PARTS = ("tau", "M_qdd", "B_qdqd", "C_qdsq", "G")  # column groups of a written result


@dataclass(frozen=True, eq=False)
class Torques:
    """Torques along a trajectory; every array has shape (N, n) (or (n,) for one sample).

    Attributes:
        q: Positions [rad or m].
        qd: Velocities [rad/s or m/s].
        qdd: Accelerations [rad/s² or m/s²].
        inertial: M(q) q̈ [N·m or N].
        coriolis: B(q)[q̇q̇] [N·m or N].
        centrifugal: C(q)[q̇²] [N·m or N].
        gravity_torque: G(q) [N·m or N].
        tau: The sum of the four [N·m or N].
        gravity: Gravity used [m/s²].
        engine: The engine that computed M, B, C, G ("pinocchio" or "closed-form").
    """

    q: np.ndarray  # [rad or m]
    qd: np.ndarray  # [rad/s or m/s]
    qdd: np.ndarray  # [rad/s² or m/s²]
    inertial: np.ndarray  # [N·m or N]
    coriolis: np.ndarray  # [N·m or N]
    centrifugal: np.ndarray  # [N·m or N]
    gravity_torque: np.ndarray  # [N·m or N]
    tau: np.ndarray  # [N·m or N]
    gravity: tuple[float, float, float]  # [m/s²]
    engine: str

    def __post_init__(self) -> None:
        """Check that every array has the shape of q, and the engine's name."""
        if self.engine not in ENGINE_NAMES:
            raise ValueError(f"engine {self.engine!r}; allowed: {', '.join(ENGINE_NAMES)}")
        shape = self.q.shape[:-1] + self.qd.shape[-1:]  # a floating base's q is nq wide
        for name in ("qd", "qdd", "inertial", "coriolis", "centrifugal", "gravity_torque", "tau"):
            if getattr(self, name).shape != shape:
                raise ValueError(f"{name} has shape {getattr(self, name).shape}, q {self.q.shape}")

    def table(self) -> np.ndarray:
        """Return (N, 5n): τ, M q̈, B[q̇q̇], C[q̇²], G side by side (the columns of PARTS)."""
        parts = (self.tau, self.inertial, self.coriolis, self.centrifugal, self.gravity_torque)
        return np.hstack([np.atleast_2d(p) for p in parts])


def torques(
    robot: object, q: object, qd: object, qdd: object, *, workers: int | None = None
) -> Torques:
    """Return τ and its split at every sample of (q, q̇, q̈).

    Args:
        robot: A Robot or anything :func:`armdyn.load` takes.
        q: Positions, (nq,) or (N, nq) [rad or m] (nq = n for a fixed base).
        qd: Velocities, (nv,) or (N, nv) (a floating base's twist first).
        qdd: Accelerations of qd's shape.
        workers: Workers of the batch (see :func:`armdyn.explicit_form`).

    Raises:
        ConfigurationError: Shapes that differ or are not (n,) / (N, n); values not finite.
    """
    robot = robot if isinstance(robot, Robot) else load(robot)
    n = robot.n  # nv; a floating base's q has nq = nv + 1 values (its quaternion)
    q = as_samples("q", q, robot.model.nq)
    qd, qdd = (as_samples(k, v, n) for k, v in (("qd", qd), ("qdd", qdd)))
    if not q.shape[:-1] == qd.shape[:-1] == qdd.shape[:-1]:
        raise ConfigurationError(
            f"q, qd and qdd have shapes {q.shape}, {qd.shape}, "
            f"{qdd.shape}; the same shape is required",
            value=(q.shape, qd.shape, qdd.shape),
        )
    Q, QD, QDD = (np.atleast_2d(a) for a in (q, qd, qdd))
    form = explicit_form(robot, Q, workers=workers)
    j, k = pair_index(n)
    products = QD[:, j] * QD[:, k]  # [q̇q̇], (N, n(n−1)/2)
    inertial = np.einsum("sij,sj->si", form.M, QDD)
    coriolis = np.einsum("sip,sp->si", form.B, products)
    centrifugal = np.einsum("sij,sj->si", form.C, QD * QD)
    G = np.array(form.G, dtype=float)
    tau = inertial + coriolis + centrifugal + G
    one = q.ndim == 1
    arrays = [a[0] if one else a for a in (inertial, coriolis, centrifugal, G, tau)]
    return Torques(
        q, qd, qdd, *arrays, gravity=tuple(float(x) for x in robot.gravity), engine=form.engine
    )
