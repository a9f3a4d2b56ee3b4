"""URDF text as data: parsed without entities, its numbers and inertias checked.

A URDF is a user's file: no DTD, entity or network access is ever resolved (a document
that declares any is refused before parsing), every number armdyn relies on must be finite,
and every joint must move some inertia, so that M is positive definite. Pinocchio's own
parser would otherwise turn an unreadable ``<mass>`` into a massless link, silently.
"""

from __future__ import annotations

import math
import re

import numpy as np
import pinocchio as pin
from lxml import etree

from armdyn.errors import ModelError

_NUMBERS = {  # element: (attribute, count) that must hold finite numbers
    "origin": (("xyz", 3), ("rpy", 3)),
    "axis": (("xyz", 3),),
    "mass": (("value", 1),),
    "inertia": tuple((a, 1) for a in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")),
    "limit": (("lower", 1), ("upper", 1), ("effort", 1), ("velocity", 1)),
}


def parse_urdf(text: str | bytes, where: str) -> etree._ElementTree:
    """Parse URDF XML without expanding entities, DTDs or network access."""
    parser = etree.XMLParser(resolve_entities=False, load_dtd=False, no_network=True,
                             dtd_validation=False, huge_tree=False)
    data = text.encode("utf-8") if isinstance(text, str) else text
    if re.search(rb"<!\s*(DOCTYPE|ENTITY)", data):
        raise ModelError(f"{where}: URDF declares a DOCTYPE or XML entities; entities are "
                         "never expanded, remove the declaration", value=where)
    try:
        tree = etree.ElementTree(etree.fromstring(data, parser))
    except etree.XMLSyntaxError as exc:
        raise ModelError(f"{where}: malformed URDF: {exc}", value=where) from None
    if tree.getroot().tag != "robot":
        raise ModelError(f"{where}: malformed URDF: root element is <{tree.getroot().tag}>, "
                         "<robot> is required", value=where)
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


def _owner(element: etree._Element) -> str:
    """Return ``link 'x'`` / ``joint 'y'`` for the link or joint an element belongs to."""
    node = element
    while node is not None and node.tag not in ("link", "joint"):
        node = node.getparent()
    return "the robot" if node is None else f"{node.tag} '{node.get('name', '?')}'"


def check_numbers(tree: etree._ElementTree, where: str) -> None:
    """Refuse non-numbers, NaN, infinities and negative masses in the URDF's numbers."""
    for tag, attributes in _NUMBERS.items():
        for element in tree.getroot().iter(tag):
            for name, count in attributes:
                text = element.get(name)
                if text is None:
                    continue
                parts = text.split()
                try:
                    values = [float(x) for x in parts]
                except ValueError:
                    values = []
                if len(values) != count or not all(math.isfinite(v) for v in values):
                    raise ModelError(f"{where}: {_owner(element)}: <{tag} {name}=\"{text}\">: "
                                     f"{count} finite number{'s' * (count > 1)} required",
                                     value=text, allowed=f"{count} finite numbers")
                if tag == "mass" and values[0] < 0:
                    raise ModelError(f"{where}: {_owner(element)}: mass {text} is negative; "
                                     "a mass >= 0 is required", value=text, allowed=">= 0")


def check_inertia(model: pin.Model, where: str) -> None:
    """Refuse a model in which a joint moves no mass or inertia (M would be singular)."""
    data = model.createData()
    lo = np.where(np.isfinite(model.lowerPositionLimit), model.lowerPositionLimit, -1.0)
    hi = np.where(np.isfinite(model.upperPositionLimit), model.upperPositionLimit, 1.0)
    samples = [pin.neutral(model), 0.3 * lo + 0.7 * hi]
    diag = np.max([np.diag(pin.crba(model, data, q)) for q in samples], axis=0)
    scale = max(float(np.max(diag)), 1e-300)
    for joint, jmodel in zip(model.names[1:], model.joints[1:]):
        value = diag[jmodel.idx_v]
        if not value > 1e-12 * scale or not math.isfinite(value):
            raise ModelError(f"{where}: joint '{joint}' moves no mass or inertia (links "
                             "without <inertial>?), so M(q) is singular; every joint must "
                             "carry a body with mass", value=joint, allowed="mass > 0")
