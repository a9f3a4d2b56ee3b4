"""The regressor Y(q, q̇, q̈) of τ = Y π, for one sample or a batch.

The rigid-body block is Pinocchio's ``computeJointTorqueRegressor`` (one call per sample)
for fewer than :data:`armdyn.identify.kernel.MIN_BATCH` samples, and from there the
robot's compiled regressor (:mod:`armdyn.identify.kernel`: the same recursion printed as
C, checked against Pinocchio before use) where it has one (see
:func:`~armdyn.identify.kernel.why_not`; otherwise the Pinocchio loop). The drive
columns (armature q̈_i, viscous q̇_i, Coulomb sign(q̇_i), offset 1) are filled for the
whole batch at once. The parameters' names and
order are :mod:`armdyn.identify.parameters`'; with :func:`standard_parameters` π of the
robot's own model, Y π equals ``pinocchio.rnea`` (armature included).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin

from armdyn.dynamics.form import as_configuration, as_samples
from armdyn.errors import ConfigurationError
from armdyn.identify.kernel import MIN_BATCH, kernel_for
from armdyn.identify.parameters import (
    INERTIAL,
    drive_kinds,
    driven_joints,
    parameter_names,
    standard_parameters,
)
from armdyn.robot.model import Robot, load

__all__ = ["Regressor", "regressor", "standard_parameters"]


@dataclass(frozen=True, eq=False)
class Regressor:
    """Y of τ = Y π at one sample or a batch, with the names of the parameters π.

    Attributes:
        Y: (n, p) for one sample; (count·n, p) for a batch, the samples' n rows one after
            the other (rows of sample k: ``Y[k*n:(k+1)*n]``). Units: those of τ over π's.
        parameters: The names of the p standard parameters (M1, MX1, …, Ia1, Fv1, …).
        q: Positions, (n,) or (count, n) [rad or m].
        qd: Velocities of the same shape [rad/s or m/s].
        qdd: Accelerations of the same shape [rad/s² or m/s²].
    """

    Y: np.ndarray
    parameters: tuple[str, ...]
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray

    def __post_init__(self) -> None:
        """Check the shapes against each other and that the names are unique."""
        if self.qd.shape != self.qdd.shape or self.q.shape[:-1] != self.qd.shape[:-1]:
            raise ValueError(f"q {self.q.shape}, qd {self.qd.shape}, qdd {self.qdd.shape} differ")
        if self.qd.ndim not in (1, 2):
            raise ValueError(f"qd has shape {self.qd.shape}; (n,) or (count, n) is allowed")
        rows = self.qd.size
        if self.Y.shape != (rows, len(self.parameters)):
            raise ValueError(f"Y has shape {self.Y.shape}; ({rows}, {len(self.parameters)}) fits")
        if len(set(self.parameters)) != len(self.parameters):
            raise ValueError("parameter names repeat")

    def tau(self, pi: Any) -> np.ndarray:
        """Return τ = Y π, shaped like q̇ ((n,) or (count, n))."""
        return (self.Y @ np.asarray(pi, dtype=float)).reshape(self.qd.shape)


def regressor(
    robot: Any, q: Any, qd: Any, qdd: Any, friction: Any = (), armature: bool = False
) -> Regressor:
    """Return the regressor of ``robot`` at (q, q̇, q̈): τ = Y π.

    Args:
        robot: A Robot or anything :func:`armdyn.load` takes.
        q: Positions, (n,) for one sample or (count, n) for a batch [rad or m].
        qd: Velocities of the same shape [rad/s or m/s].
        qdd: Accelerations of the same shape [rad/s² or m/s²].
        friction: Friction kinds, any of "viscous", "coulomb", "offset" (an iterable, a
            comma list, or "none").
        armature: Whether the armature of each joint (Ia) is a parameter.

    Raises:
        ConfigurationError: Shapes that differ or are not (n,) / (count, n); values not
            finite; an unknown friction kind.
    """
    kinds = drive_kinds(friction, armature)
    robot = robot if isinstance(robot, Robot) else load(robot)
    model = robot.model
    q = as_configuration(robot, q)  # a floating base's quaternion checked
    qd, qdd = (as_samples(k, v, model.nv) for k, v in (("qd", qd), ("qdd", qdd)))
    if not q.shape[:-1] == qd.shape[:-1] == qdd.shape[:-1]:
        raise ConfigurationError(
            f"q, qd and qdd have shapes {q.shape}, {qd.shape}, {qdd.shape}; "
            "as many samples of each are required",
            value=(q.shape, qd.shape, qdd.shape),
        )
    names = parameter_names(model, friction, armature)
    Q, QD, QDD = (np.atleast_2d(a) for a in (q, qd, qdd))
    count, rigid = Q.shape[0], len(INERTIAL) * (model.njoints - 1)
    Y = np.zeros((count, model.nv, len(names)))
    kernel = kernel_for(robot) if count >= MIN_BATCH else None
    if kernel is not None:
        kernel.fill(Y, np.ascontiguousarray(np.hstack([Q, QD, QDD])))
    else:
        data = model.createData()
        for k in range(count):  # the one loop over samples
            Y[k, :, :rigid] = pin.computeJointTorqueRegressor(model, data, Q[k], QD[k], QDD[k])
    columns = {
        "Ia": lambda v: QDD[:, v],
        "Fv": lambda v: QD[:, v],
        "Fc": lambda v: np.sign(QD[:, v]),
        "Fo": lambda v: 1.0,
    }
    column = rigid
    for _, v in driven_joints(model):
        for kind in kinds:
            Y[:, v, column] = columns[kind](v)
            column += 1
    return Regressor(Y.reshape(count * model.nv, len(names)), names, q, qd, qdd)
