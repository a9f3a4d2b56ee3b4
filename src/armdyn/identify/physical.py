"""The identified robot: physical consistency, the Robot, its URDF and the result files.

A body's ten standard parameters (:mod:`armdyn.identify.parameters`: M, MX…MZ, XX…ZZ
about the joint frame's origin in its axes) are its pseudo-inertia
J = [[Σ, h], [hᵀ, m]] (h = m c, Σ = ½ tr(I_o) 1 − I_o, the second moment of its mass);
the body is physically consistent when m > 0 and its inertia about the centre of mass is
positive definite and meets the triangle inequalities (equivalently J is positive
definite). :func:`identified_robot` puts identified parameters into a Robot;
:func:`identified_urdf` writes them into a URDF, splitting each body among the URDF links
Pinocchio merged into it (fixed or locked joints): link k gets w_k J expressed in its own
frame, w_k its share of the body's nominal mass (equal shares when the body had none), so
every link is consistent when the body is and the links sum to the body. :func:`write`
writes a result as .urdf, .json or .toml.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import re
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
from lxml import etree

from armdyn.errors import ArmdynError, ConfigurationError
from armdyn.files import atomic_write_text, check_target
from armdyn.identify.parameters import INERTIAL, driven_joints
from armdyn.robot.model import Robot
from armdyn.robot.urdfcheck import parse_urdf

SUFFIXES = (".urdf", ".toml", ".json")
TRIANGLE_TOL = 1e-12  # relative slack of the triangle inequalities (round-off of a fit)


def _by_name(names: Sequence[str], values: Any) -> dict[str, float]:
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
    for i, params in _bodies(_by_name(names, values)).items():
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
    table = _by_name(names, values)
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

    table = _by_name(names, values)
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


def check_output(path: str | os.PathLike[str]) -> Path:
    """Refuse now (before a fit) an output path of an unknown suffix or a missing folder.

    Raises:
        ConfigurationError: The suffix is not .urdf, .toml or .json.
        InputFileError: The folder is missing or the target is not a regular file.
    """
    suffix = Path(path).suffix.lower()
    if suffix not in SUFFIXES:
        raise ConfigurationError(
            f"-o {path}: unknown kind '{suffix or path}'; {', '.join(SUFFIXES)} are allowed",
            value=str(path),
            allowed=list(SUFFIXES),
        )
    return check_target(path)


def result_dict(result: Any) -> dict[str, Any]:
    """Return the ``--json`` object of a result plus "values" and "nominal" by name."""
    out = dict(result.as_dict())
    names = result.parameters
    out["values"] = _by_name(names, result.values)
    out["nominal"] = _by_name(names, result.nominal)
    return out


_BARE = re.compile(r"^[A-Za-z0-9_-]+$")


def _toml_string(text: str) -> str:
    # json's escapes are TOML's (\" \\ \n \t \uXXXX …); DEL must be escaped in TOML too
    return json.dumps(text, ensure_ascii=False).replace("\x7f", "\\u007f")


def _toml_key(key: str) -> str:
    return key if _BARE.match(key) else _toml_string(key)


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    if isinstance(value, (float, np.floating)):
        x = float(value)
        return "nan" if math.isnan(x) else repr(x)
    if isinstance(value, str):
        return _toml_string(value)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml_value(v) for v in value if v is not None) + "]"
    raise ArmdynError(f"cannot write {type(value).__name__} to TOML", value=str(value)[:40])


def toml_text(obj: Mapping[str, Any]) -> str:
    """Return ``obj`` as TOML: strings, numbers, lists, tables and lists of tables.

    None values (JSON's null: a singular condition number, an undetermined σ %) are left
    out, TOML having no null.
    """
    plain, tables, arrays = [], [], []
    for key, value in obj.items():
        if value is None:
            continue
        if isinstance(value, Mapping):
            tables.append((key, value))
        elif isinstance(value, list) and value and all(isinstance(v, Mapping) for v in value):
            arrays.append((key, value))
        else:
            plain.append(f"{_toml_key(key)} = {_toml_value(value)}")
    lines = plain
    for key, table in tables:
        lines += ["", f"[{_toml_key(key)}]"]
        lines += [f"{_toml_key(k)} = {_toml_value(v)}" for k, v in table.items() if v is not None]
    for key, items in arrays:
        for item in items:
            lines += ["", f"[[{_toml_key(key)}]]"]
            lines += [
                f"{_toml_key(k)} = {_toml_value(v)}" for k, v in item.items() if v is not None
            ]
    return "\n".join(lines) + "\n"


def write(path: str | os.PathLike[str], result: Any, robot: Robot | None = None) -> Path:
    """Write an identification result to ``path`` by its suffix, atomically.

    ``.urdf``: the robot's URDF with the identified inertials (:func:`identified_urdf`;
    every body must be physically consistent); ``.json``: the ``--json`` object plus
    "values" and "nominal" ({standard name: value}); ``.toml``: the same keys as TOML.

    Args:
        path: The file to write.
        result: An :class:`~armdyn.identify.fit.Identification`.
        robot: The robot as loaded, before joints left out of the data were locked (its
            URDF is written, those joints still moving); default ``result.model_robot``.

    Raises:
        ConfigurationError: An unknown suffix.
        ArmdynError: A .urdf of a result with a body that is not physically consistent.
    """
    path = check_output(path)
    suffix = path.suffix.lower()
    if suffix == ".urdf":
        used = result.model_robot
        bad = problems(result.parameters, result.values, used.joint_names)
        if bad:
            raise ArmdynError(
                f"{path}: not written: the identified bodies are not physically consistent "
                f"({'; '.join(bad)}); --method consistent keeps every body physical",
                value=bad,
            )
        text = identified_urdf(used, robot or used, result.parameters, result.values)
    elif suffix == ".json":
        text = json.dumps(result_dict(result), indent=1) + "\n"
    else:
        text = toml_text(result_dict(result))
    return atomic_write_text(path, text)
