"""The standard parameters π of τ = Y(q, q̇, q̈) π: their names, the drive kinds, their values.

Body by body in Pinocchio's joint order, ten inertial parameters in Pinocchio's order
(``Inertia.toDynamicParameters()``) with Khalil's names and a 1-based joint suffix:
M (mass [kg]), MX, MY, MZ (m c [kg·m], c the centre of mass in the joint's frame) and
XX, XY, YY, XZ, YZ, ZZ (the inertia [kg·m²] about the joint frame's origin, in its axes:
I_c + m (|c|² 1 − c cᵀ)). So a planar link of the default arm has MX = m r and
ZZ = Izz + m r². After all bodies come the enabled drive parameters, joint by joint,
each kind in this order: Ia (armature [kg·m²], on M's diagonal: column q̈_i), Fv (viscous
friction [N·m·s/rad]: q̇_i), Fc (Coulomb friction [N·m]: sign(q̇_i)) and Fo (offset [N·m]:
1). Prismatic joints have the same columns in N, kg and m.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

import numpy as np

from armdyn.errors import ConfigurationError, near_names
from armdyn.robot.model import Robot, load

INERTIAL = ("M", "MX", "MY", "MZ", "XX", "XY", "YY", "XZ", "YZ", "ZZ")
FRICTION = ("viscous", "coulomb", "offset")  # the kinds, in the order of their columns
DRIVE_NAMES = {"armature": "Ia", "viscous": "Fv", "coulomb": "Fc", "offset": "Fo"}
NONE = "none"  # the friction list that enables no kind


def friction_kinds(value: Any = (), *, what: str = "friction") -> tuple[str, ...]:
    """Return the friction kinds of ``value`` in column order (viscous, coulomb, offset).

    Args:
        value: Kinds as an iterable of names, a comma list (``"viscous,coulomb"``),
            ``"none"``, ``""`` or ``None`` (no friction). Each kind at most once.
        what: How to name the value in an error (``"--friction"`` on the command line).

    Raises:
        ConfigurationError: An unknown or repeated kind, or ``none`` with another kind.
    """
    if value is None:
        return ()
    text = value if isinstance(value, str) else None
    if text is not None:
        items = [part.strip() for part in text.split(",")] if text.strip() else []
    elif isinstance(value, Iterable):
        items = list(value)
    else:
        items = [value]
    shown = text if text is not None else ",".join(str(x) for x in items)
    allowed = f"{', '.join(FRICTION)} or {NONE}"
    if items == [NONE]:
        return ()
    for item in items:
        if not isinstance(item, str) or item not in FRICTION:
            name = str(item)[:40]
            if item == NONE:
                why = "cannot be combined with a kind"
            else:
                hint = near_names(name, [*FRICTION, NONE]) if isinstance(item, str) else ""
                why = f"is not a friction kind{hint}"
            raise ConfigurationError(
                f"{what} '{shown[:80]}': '{name}' {why}; {allowed} are allowed",
                value=item,
                allowed=[*FRICTION, NONE],
            )
    repeated = sorted({x for x in items if items.count(x) > 1})
    if repeated:
        raise ConfigurationError(
            f"{what} '{shown[:80]}': '{repeated[0]}' is given twice; each kind once",
            value=repeated[0],
        )
    return tuple(kind for kind in FRICTION if kind in items)


def drive_kinds(friction: Any = (), armature: bool = False) -> tuple[str, ...]:
    """Return the drive parameters' prefixes of one joint, in column order (Ia, Fv, Fc, Fo)."""
    kinds = (("armature",) if armature else ()) + friction_kinds(friction)
    return tuple(DRIVE_NAMES[kind] for kind in kinds)


def driven_joints(model: Any) -> list[tuple[int, int]]:
    """Return (joint number, velocity index) of the model's 1-dof joints, in joint order."""
    return [(i, model.joints[i].idx_v) for i in range(1, model.njoints) if model.joints[i].nv == 1]


def parameter_names(model: Any, friction: Any = (), armature: bool = False) -> tuple[str, ...]:
    """Return the names of the standard parameters of a Pinocchio model (module docstring)."""
    names = [f"{name}{i}" for i in range(1, model.njoints) for name in INERTIAL]
    kinds = drive_kinds(friction, armature)
    names += [f"{kind}{i}" for i, _ in driven_joints(model) for kind in kinds]
    return tuple(names)


def standard_parameters(robot: Any, friction: Any = (), armature: bool = False) -> np.ndarray:
    """Return π of the robot's own model, so that Y π is its inverse dynamics.

    The inertial parameters are its bodies' (Pinocchio's inertias, fixed links merged),
    Ia its ``model.armature``, the friction parameters 0 (a model has none in its dynamics).

    Args:
        robot: A Robot or anything :func:`armdyn.load` takes.
        friction: The friction kinds enabled (see :func:`friction_kinds`).
        armature: Whether the armature Ia is a parameter.
    """
    model = (robot if isinstance(robot, Robot) else load(robot)).model
    values = [model.inertias[i].toDynamicParameters() for i in range(1, model.njoints)]
    kinds = drive_kinds(friction, armature)
    for _, v in driven_joints(model):
        values.append([float(model.armature[v]) if k == "Ia" else 0.0 for k in kinds])
    return np.concatenate([np.asarray(x, dtype=float) for x in values])
