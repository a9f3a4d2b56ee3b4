"""The identified robot: physical consistency, the Robot and its URDF.

A body's ten standard parameters (:mod:`armdyn.identify.parameters`: M, MX…MZ, XX…ZZ
about the joint frame's origin in its axes) are its pseudo-inertia
J = [[Σ, h], [hᵀ, m]] (h = m c, Σ = ½ tr(I_o) 1 − I_o, the second moment of its mass);
the body is physically consistent when m > 0 and its inertia about the centre of mass is
positive definite and meets the triangle inequalities (equivalently J is positive
definite). :func:`identified_robot` puts identified parameters into a Robot;
:func:`identified_urdf` writes them into a URDF, splitting each body among the URDF links
Pinocchio merged into it (fixed or locked joints): link k gets w_k J expressed in its own
frame, w_k its share of the body's nominal mass (equal shares when the body had none), so
every link is consistent when the body is and the links sum to the body. The result
files (.urdf, .json, .toml) are written by :mod:`armdyn.identify.results`.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import pinocchio as pin
from lxml import etree

from armdyn.errors import ArmdynError
from armdyn.identify.parameters import INERTIAL, driven_joints
from armdyn.robot.model import Robot
from armdyn.robot.urdfcheck import parse_urdf

TRIANGLE_TOL = 1e-12  # relative slack of the triangle inequalities (round-off of a fit)


def by_name(names: Sequence[str], values: Any) -> dict[str, float]:
    """Return {name: value} of parameter names and their values (the same count)."""
    values = np.asarray(values, dtype=float).reshape(-1)
    if len(names) != values.shape[0]:
        raise ArmdynError(
            f"{len(names)} parameter names and {values.shape[0]} values", value=len(names)
        )
    return {name: float(v) for name, v in zip(names, values)}


def _bodies(table: Mapping[str, float]) -> dict[int, np.ndarray]:
    """Return {body number: its ten parameters} of every body the names cover."""
    out, i = {}, 1
    while all(f"{p}{i}" in table for p in INERTIAL):
        out[i] = np.array([table[f"{p}{i}"] for p in INERTIAL])
        i += 1
    return out


def pseudo_inertia(params: np.ndarray) -> np.ndarray:
    """Return the 4×4 pseudo-inertia [[Σ, h], [hᵀ, m]] of a body's ten parameters."""
    m, h = params[0], params[1:4]
    xx, xy, yy, xz, yz, zz = params[4:]
    inertia = np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])
    J = np.empty((4, 4))
    J[:3, :3] = 0.5 * np.trace(inertia) * np.eye(3) - inertia
    J[:3, 3] = J[3, :3] = h
    J[3, 3] = m
    return J


def _com_inertia(J: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
    """Return (m [kg], c [m], I_c [kg·m²]) of a pseudo-inertia (m > 0)."""
    m, h = float(J[3, 3]), J[:3, 3]
    c = h / m
    second = J[:3, :3] - m * np.outer(c, c)  # the second moment about the centre of mass
    inertia = np.trace(second) * np.eye(3) - second
    return m, c, 0.5 * (inertia + inertia.T)


def problems(names: Sequence[str], values: Any, joints: Sequence[str] | None = None) -> list[str]:
    """Return what is not physically consistent, body by body (empty: every body is).

    Args:
        names: The standard parameters' names (``Identification.parameters``).
        values: Their values, in that order.
        joints: The joint names of the bodies (body i is moved by joints[i - 1]), to name
            them in the messages.
    """
    out = []
    for i, params in _bodies(by_name(names, values)).items():
        body = f"body {i}" + (f" (joint '{joints[i - 1]}')" if joints else "")
        m = params[0]
        if not m > 0:
            out.append(f"{body}: mass M{i} = {m:.6g} kg is not positive")
            continue
        _, _, inertia = _com_inertia(pseudo_inertia(params))
        moments = np.linalg.eigvalsh(inertia)
        shown = ", ".join(f"{x:.6g}" for x in moments)
        if not moments[0] > 0:
            out.append(
                f"{body}: inertia about the centre of mass has principal moments {shown} "
                "kg·m², not positive definite"
            )
        elif moments[0] + moments[1] < moments[2] * (1 - TRIANGLE_TOL):
            out.append(
                f"{body}: principal moments {shown} kg·m² break the triangle inequality "
                "(I1 + I2 >= I3)"
            )
    return out


def identified_robot(robot: Robot, names: Sequence[str], values: Any) -> Robot:
    """Return ``robot`` with the identified inertias (and armature Ia, when a parameter).

    Friction is not part of a Robot (it stays in the result). The URDF text is the
    identified URDF (:func:`identified_urdf`) when every body is physically consistent
    with a positive mass; otherwise the robot's own URDF text (its geometry, for ``view``;
    its inertials are then the nominal ones).

    Args:
        robot: The robot the fit used (joints the data left out already locked).
        names: The standard parameters' names.
        values: Their identified values.
    """
    table = by_name(names, values)
    model = pin.Model(robot.model)
    bodies = _bodies(table)
    if len(bodies) != model.njoints - 1:
        raise ArmdynError(
            f"{robot.name}: {len(bodies)} bodies in the parameters, {model.njoints - 1} "
            "in the model",
            value=len(bodies),
        )
    for i, params in bodies.items():
        model.inertias[i] = pin.Inertia.FromDynamicParameters(params)
    armature = model.armature.copy()
    for i, v in driven_joints(model):
        if f"Ia{i}" in table:
            armature[v] = table[f"Ia{i}"]
    model.armature = armature
    urdf = robot.urdf
    if not problems(names, values):
        urdf = identified_urdf(robot, robot, names, values)
    return dataclasses.replace(
        robot,
        name=f"{robot.name} (identified)",
        model=model,
        source=f"{robot.source}; identified",
        urdf_text=urdf,
        arm=None,
        dh=None,
    )


def _link_masses(tree: Any) -> dict[str, float]:
    out = {}
    for link in tree.getroot().iterfind("link"):
        mass = link.find("inertial/mass")
        out[link.get("name")] = float(mass.get("value", "0")) if mass is not None else 0.0
    return out


def _pieces(robot_used: Robot, masses: Mapping[str, float], table: Mapping[str, float]) -> dict:
    """Return {link name: its pseudo-inertia in its own frame, or None (no inertial)}."""
    model = robot_used.model
    members: dict[int, list[tuple[str, pin.SE3]]] = {}
    for frame in model.frames:
        if frame.type == pin.FrameType.BODY and frame.parentJoint > 0:
            members.setdefault(frame.parentJoint, []).append((frame.name, frame.placement))
    bodies = _bodies(table)
    out: dict[str, np.ndarray | None] = {}
    for i, links in members.items():
        J = pseudo_inertia(bodies[i])
        nominal = np.array([max(masses.get(name, 0.0), 0.0) for name, _ in links])
        total = nominal.sum()
        weights = nominal / total if total > 0 else np.full(len(links), 1.0 / len(links))
        for (name, placement), w in zip(links, weights):
            T_inv = placement.inverse().homogeneous
            out[name] = w * (T_inv @ J @ T_inv.T) if w > 0 else None
    return out


def identified_urdf(
    robot_used: Robot, original_robot: Robot, names: Sequence[str], values: Any
) -> str:
    """Return the original robot's URDF with every link's <inertial> the identified one.

    Each body of ``robot_used`` (the model the fit used: joints locked, links merged) is
    split among its links (module docstring): a link without nominal mass in a body that
    has some gets no <inertial>; links on the world body keep theirs. A URDF has no field
    for the armature Ia, nor for friction: those stay in the result. The inertials are
    written by yourdfpy (mass, origin at the centre of mass with rpy 0, the full inertia
    about it, at full precision); the rest of the URDF is the original's, unchanged, so
    loading it with the same locks reproduces the bodies.

    Raises:
        ArmdynError: A body with mass ≤ 0 (no URDF inertial can hold it), or a link of
            ``robot_used`` missing from the original URDF.
    """
    import yourdfpy  # ~1.5 s to import: only when a URDF is written

    table = by_name(names, values)
    bad = [i for i, p in _bodies(table).items() if not p[0] > 0]
    if bad:
        raise ArmdynError(
            f"{robot_used.name}: bodies {', '.join(map(str, bad))} have mass <= 0; a URDF "
            "cannot hold them (try --method consistent)",
            value=bad,
        )
    where = original_robot.source
    tree = parse_urdf(original_robot.urdf, where)
    links = {link.get("name"): link for link in tree.getroot().iterfind("link")}
    pieces = _pieces(robot_used, _link_masses(tree), table)
    missing = sorted(set(pieces) - set(links))
    if missing:
        raise ArmdynError(
            f"{where}: links {', '.join(missing)} of {robot_used.name} are not in its URDF",
            value=missing,
        )
    written = []
    for name, J in pieces.items():
        if J is None:
            continue
        m, c, inertia = _com_inertia(J)
        origin = np.eye(4)
        origin[:3, 3] = c
        inertial = yourdfpy.Inertial(origin=origin, mass=m, inertia=inertia)
        written.append(yourdfpy.Link(name=name, inertial=inertial))
    urdf = yourdfpy.URDF(
        robot=yourdfpy.Robot(name="inertials", links=written),
        build_scene_graph=False,
        load_meshes=False,
    )
    new = {link.get("name"): link.find("inertial") for link in urdf.write_xml().iter("link")}
    for name in pieces:
        link = links[name]
        old = link.find("inertial")
        if name in new:
            if old is not None:
                link.replace(old, new[name])
            else:
                link.insert(0, new[name])
        elif old is not None:
            link.remove(old)
    return etree.tostring(tree, encoding="unicode")
