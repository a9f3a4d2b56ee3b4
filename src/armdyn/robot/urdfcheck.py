"""URDF text as data: parsed without entities, its tree, numbers and inertias checked.

A URDF is a user's file: no DTD, entity or network access is ever resolved (a document
with a DOCTYPE, in any encoding, is refused), its size is capped (armdyn.limits), its
kinematic tree is validated before Pinocchio sees it (one root, every link reached once,
no loops, no missing links), every number armdyn relies on must be finite, inertias must
be physical (positive semidefinite, triangle inequality), limits ordered, and every joint
must move some inertia, so that M is positive definite. Pinocchio's own parser would
otherwise turn an unreadable ``<mass>`` into a massless link silently, or crash on a loop.
What urdfdom (Pinocchio's URDF parser) refuses or complains about on stderr is refused
here first with a one-line message (:func:`check_urdfdom`): missing attributes, unknown
joint or shape types, numbers it cannot read, an unsupported ``version``.
"""

from __future__ import annotations

import math
import re

import numpy as np
import pinocchio as pin
from lxml import etree

from armdyn.errors import ModelError
from armdyn.limits import check_joint_count, check_urdf_size, clip, shown

INERTIA_TOL = 1e-6  # relative to the largest principal moment (URDFs round to ~6 digits)

_NUMBERS = {  # element: (attribute, count) that must hold finite numbers
    "origin": (("xyz", 3), ("rpy", 3)),
    "axis": (("xyz", 3),),
    "mass": (("value", 1),),
    "inertia": tuple((a, 1) for a in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")),
    "limit": (("lower", 1), ("upper", 1), ("effort", 1), ("velocity", 1)),
}
# urdfdom's numbers: C++ stream syntax, blanks before a single number but not after it
_NUMBER = re.compile(r"[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?")
_URDFDOM_NUMBERS = {  # path below <robot>: (attribute, count) that urdfdom reads as numbers
    "joint/limit": (("acceleration", 1), ("deceleration", 1), ("jerk", 1)),
    "joint/dynamics": (("damping", 1), ("friction", 1)),
    "joint/calibration": (("rising", 1), ("falling", 1)),
    "joint/mimic": (("multiplier", 1), ("offset", 1)),
    "joint/safety_controller": tuple(
        (a, 1) for a in ("soft_lower_limit", "soft_upper_limit", "k_position", "k_velocity")
    ),
    "material/color": (("rgba", 4),),
    "link/visual/material/color": (("rgba", 4),),
    **{
        f"link/{kind}/geometry/{shape}": attributes
        for kind in ("visual", "collision")
        for shape, attributes in (
            ("sphere", (("radius", 1),)),
            ("box", (("size", 3),)),
            ("cylinder", (("radius", 1), ("length", 1))),
            ("capsule", (("radius", 1), ("length", 1))),
            ("mesh", (("scale", 3),)),
        )
    },
    **{
        f"{path}/origin": (("quat_xyzw", 4),)
        for path in ("joint", "link/inertial", "link/visual", "link/collision")
    },
}


def parse_urdf(text: str | bytes, where: str) -> etree._ElementTree:
    """Parse URDF XML without expanding entities, DTDs or network access."""
    parser = etree.XMLParser(
        resolve_entities=False,
        load_dtd=False,
        no_network=True,
        dtd_validation=False,
        huge_tree=False,
    )
    data = text.encode("utf-8") if isinstance(text, str) else text
    refusal = ModelError(
        f"{where}: URDF declares a DOCTYPE or XML entities; entities are "
        "never expanded, remove the declaration",
        value=where,
    )
    if re.search(rb"<!\s*(DOCTYPE|ENTITY)", data):
        raise refusal
    try:
        tree = etree.ElementTree(etree.fromstring(data, parser))
    except etree.XMLSyntaxError as exc:
        raise ModelError(f"{where}: malformed URDF: {clip(str(exc))}", value=where) from None
    info = tree.docinfo
    if (
        info.doctype
        or info.internalDTD is not None
        or info.externalDTD is not None
        or any(isinstance(node, etree._Entity) for node in tree.iter())
    ):
        raise refusal
    if tree.getroot().tag != "robot":
        raise ModelError(
            f"{where}: malformed URDF: root element is <{tree.getroot().tag}>, <robot> is required",
            value=where,
        )
    return tree


def revolute_continuous(tree: etree._ElementTree) -> list[str]:
    """Make continuous joints revolute (q is then the angle, nq == nv) and list them."""
    changed = []
    for joint in tree.getroot().iter("joint"):
        if joint.get("type") == "continuous":
            joint.set("type", "revolute")
            limit = joint.find("limit")
            if limit is None:
                limit = etree.SubElement(joint, "limit", effort="0", velocity="0")
            limit.set("lower", repr(-math.pi))
            limit.set("upper", repr(math.pi))
            changed.append(joint.get("name", "?"))
    return changed


def element_owner(element: etree._Element) -> str:
    """Return ``link 'x'`` / ``joint 'y'`` for the link or joint an element belongs to."""
    node = element
    while node is not None and node.tag not in ("link", "joint"):
        node = node.getparent()
    return "the robot" if node is None else f"{node.tag} '{clip(node.get('name', '?'))}'"


def _numbers(text: str, count: int) -> list[float]:
    """Return the numbers of an attribute as urdfdom reads them, or [] if it cannot."""
    parts = text.split() if count > 1 else [text.lstrip()]
    if not all(_NUMBER.fullmatch(x) for x in parts):
        return []
    return [float(x) for x in parts]


def check_numbers(tree: etree._ElementTree, where: str) -> None:
    """Refuse non-numbers, NaN, infinities and negative masses in the URDF's numbers."""
    root = tree.getroot()
    found = [(e, attributes) for tag, attributes in _NUMBERS.items() for e in root.iter(tag)]
    found += [
        (e, attributes)
        for path, attributes in _URDFDOM_NUMBERS.items()
        for e in root.iterfind(path)
    ]
    for element, attributes in found:
        for name, count in attributes:
            text = element.get(name)
            if text is None:
                continue
            values = _numbers(text, count)
            if len(values) != count or not all(math.isfinite(v) for v in values):
                raise ModelError(
                    f"{where}: {element_owner(element)}: <{element.tag} "
                    f'{name}="{clip(text)}">: {count} finite '
                    f"number{'s' * (count > 1)} required",
                    value=text,
                    allowed=f"{count} finite numbers",
                )
            if element.tag == "mass" and values[0] < 0:
                raise ModelError(
                    f"{where}: {element_owner(element)}: mass {clip(text)} is negative; "
                    "a mass >= 0 is required",
                    value=text,
                    allowed=">= 0",
                )


def check_inertia(model: pin.Model, where: str) -> None:
    """Refuse a model in which a joint moves no mass or inertia (M would be singular)."""
    data = model.createData()
    lower, upper = model.lowerPositionLimit, model.upperPositionLimit
    lo = np.where(np.isfinite(lower) & (np.abs(lower) < 1e6), lower, -1.0)
    hi = np.where(np.isfinite(upper) & (np.abs(upper) < 1e6), upper, 1.0)
    samples = [pin.neutral(model), pin.normalize(model, 0.3 * lo + 0.7 * hi)]
    diag = np.max([np.diag(pin.crba(model, data, q)) for q in samples], axis=0)
    scale = max(float(np.max(diag)), 1e-300)
    for joint, jmodel in zip(model.names[1:], model.joints[1:]):
        value = diag[jmodel.idx_v]
        if not value > 1e-12 * scale or not math.isfinite(value):
            raise ModelError(
                f"{where}: joint '{joint}' moves no mass or inertia (links "
                "without <inertial>?), so M(q) is singular; every joint must "
                "carry a body with mass",
                value=joint,
                allowed="mass > 0",
            )


def _named(root: etree._Element, tag: str, where: str) -> dict[str, etree._Element]:
    """Return the ``tag`` children of the robot by name; refuse missing or repeated names."""
    out: dict[str, etree._Element] = {}
    for element in root.iterfind(tag):
        name = element.get("name")
        if not name:
            raise ModelError(
                f"{where}: a <{tag}> has no name; every {tag} needs a unique name", value=tag
            )
        if name in out:
            raise ModelError(
                f"{where}: {tag} {shown(name)} is defined twice; names must be unique", value=name
            )
        out[name] = element
    return out


def check_tree(tree: etree._ElementTree, where: str) -> None:
    """Refuse a URDF that is not one tree: one root, every link reached once, no loops.

    Also refuses, before anything is built, a URDF above MAX_URDF_ELEMENTS elements or
    with more than MAX_JOINTS movable joints.

    Raises:
        ModelError: Missing or repeated links, a link with two parents, a loop, several
            roots or too many joints.
    """
    root = tree.getroot()
    check_urdf_size(sum(1 for e in root if e.tag in ("link", "joint")), where)
    links = _named(root, "link", where)
    joints = _named(root, "joint", where)
    check_joint_count(sum(j.get("type") != "fixed" for j in joints.values()), where)
    if not links:
        raise ModelError(f"{where}: the URDF has no <link>", value=where)
    children: dict[str, list[str]] = {name: [] for name in links}
    parent_of: dict[str, str] = {}
    for name, joint in joints.items():
        ends = []
        for end in ("parent", "child"):
            element = joint.find(end)
            link = None if element is None else element.get("link")
            if link not in links:
                raise ModelError(
                    f"{where}: joint {shown(name)}: {end} link {shown(link)} is "
                    "not defined; every joint joins two <link>s of the robot",
                    value=link,
                    allowed=sorted(links)[:10],
                )
            ends.append(link)
        parent, child = ends
        if child in parent_of:
            raise ModelError(
                f"{where}: link {shown(child)} is the child of joints "
                f"{shown(parent_of[child])} and {shown(name)}; a link has at most "
                "one parent joint (closed loops are not supported)",
                value=child,
            )
        parent_of[child] = name
        children[parent].append(child)
    roots = [name for name in links if name not in parent_of]
    if len(roots) != 1:
        what = (
            "no root link (the joints form a loop)"
            if not roots
            else (f"{len(roots)} root links ({', '.join(shown(r) for r in roots[:4])})")
        )
        raise ModelError(
            f"{where}: the URDF has {what}; one tree with one root link is required",
            value=len(roots),
            allowed="one root link",
        )
    seen, stack = set(), [roots[0]]
    while stack:
        link = stack.pop()
        seen.add(link)
        stack += children[link]
    if len(seen) != len(links):
        loop = sorted(set(links) - seen)
        raise ModelError(
            f"{where}: links {', '.join(shown(x) for x in loop[:4])} are not "
            f"reached from the root link {shown(roots[0])} (a kinematic loop); "
            "one tree is required",
            value=loop[0],
            allowed="one tree",
        )


def check_physics(tree: etree._ElementTree, where: str, *, inertias: bool = True) -> None:
    """Refuse unphysical inertias (not PSD, triangle inequality) and lower > upper limits.

    A massless body with a zero inertia (example-robot-data's dummy links) is allowed.
    Call after :func:`check_numbers`. ``inertias=False`` checks the limits only (for
    example-robot-data's own files, some of whose hands carry unphysical inertias).

    Raises:
        ModelError: The first offending link or joint.
    """
    for link in tree.getroot().iterfind("link") if inertias else ():
        element = link.find("inertial/inertia")
        if element is None:
            continue
        get = {k: float(element.get(k, "0")) for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")}
        inertia = np.array(
            [
                [get["ixx"], get["ixy"], get["ixz"]],
                [get["ixy"], get["iyy"], get["iyz"]],
                [get["ixz"], get["iyz"], get["izz"]],
            ]
        )
        moments = np.linalg.eigvalsh(inertia)
        tol = INERTIA_TOL * max(float(np.max(np.abs(moments))), 1e-300)
        if moments[0] < -tol or moments[0] + moments[1] < moments[2] - tol:
            problem = (
                "is not positive semidefinite"
                if moments[0] < -tol
                else "breaks the triangle inequality (I1 + I2 >= I3)"
            )
            raise ModelError(
                f"{where}: {element_owner(element)}: inertia with principal moments "
                f"{', '.join(f'{m:.6g}' for m in moments)} kg·m² {problem}; a "
                "physical inertia is required",
                value=moments.tolist(),
                allowed="PSD with I1 + I2 >= I3",
            )
    for joint in tree.getroot().iterfind("joint"):
        limit = joint.find("limit")
        if joint.get("type") in ("revolute", "prismatic") and limit is not None:
            lower, upper = float(limit.get("lower", "0")), float(limit.get("upper", "0"))
            if lower > upper:
                raise ModelError(
                    f"{where}: {element_owner(limit)}: limit lower {lower:g} > upper "
                    f"{upper:g}; lower <= upper is required",
                    value=(lower, upper),
                    allowed="lower <= upper",
                )
