"""Link and arm parameters: frozen dataclasses, validated on construction.

Files are read by :mod:`armdyn.robot.paramfile`; :func:`planar_arm` and :func:`random_arm` build
arms in Python.
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from armdyn.errors import ParameterError
from armdyn.limits import shown

MAX_LINKS = 64
DEFAULT_GRAVITY = (0.0, -9.81, 0.0)  # [m/s²], y up: planar arms move in the x–y plane
EXTENSIONS = (".toml", ".yaml", ".yml", ".json")
MAGNITUDE = 1e12  # largest |value| of any parameter or gravity component (SI units)
TINY = 1e-12  # smallest length, mass or inertia (SI units): smaller ones underflow M
NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_.-]{0,63}$")  # link names: safe in URDF and meshcat
BASE_LINK = "base_link"  # frame names of generated arms: the base, link1…, the end effector
TIP_LINK = "tip"


def finite_number(value: Any, *, source: str, link: int | None, name: str) -> float:
    """Return ``value`` as a finite float, or raise a ParameterError naming it."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ParameterError(
            f"{shown(value)} is not a number; a finite real number is allowed",
            source=source,
            link=link,
            field=name,
            value=value,
            allowed="a finite number",
        )
    try:
        value = float(value)
    except OverflowError:
        value = math.inf
    if not math.isfinite(value):
        raise ParameterError(
            f"{value} is not finite; a finite real number is allowed",
            source=source,
            link=link,
            field=name,
            value=value,
            allowed="a finite number",
        )
    if abs(value) > MAGNITUDE:
        raise ParameterError(
            f"{value:g} is too large; |value| <= {MAGNITUDE:g} is allowed",
            source=source,
            link=link,
            field=name,
            value=value,
            allowed=f"<= {MAGNITUDE:g}",
        )
    return value


def positive_number(value: Any, *, source: str, link: int | None, name: str, unit: str) -> float:
    """Return ``value`` as a float >= TINY, or raise a ParameterError naming it and ``unit``."""
    number = finite_number(value, source=source, link=link, name=name)
    if number < TINY:
        raise ParameterError(
            f"{number:g} is not allowed; it must be >= {TINY:g} {unit}".rstrip(),
            source=source,
            link=link,
            field=name,
            value=number,
            allowed=f">= {TINY:g}",
        )
    return number


@dataclass(frozen=True)
class JointLimits:
    """Limits of a joint (revolute: rad, N·m, rad/s; prismatic: m, N, m/s)."""

    lower: float = -math.pi  # [rad] or [m]
    upper: float = math.pi  # [rad] or [m]
    effort: float = 100.0  # [N·m] or [N]
    velocity: float = 10.0  # [rad/s] or [m/s]
    source: str = field(default="<python>", compare=False, repr=False)
    link: int | None = field(default=None, compare=False, repr=False)

    def __post_init__(self) -> None:
        """Validate: finite numbers, lower < upper, effort and velocity > 0."""
        kw = {"source": self.source, "link": self.link}
        for name in ("lower", "upper"):
            object.__setattr__(
                self, name, finite_number(getattr(self, name), name=f"limits.{name}", **kw)
            )
        for name in ("effort", "velocity"):
            object.__setattr__(
                self,
                name,
                positive_number(getattr(self, name), name=f"limits.{name}", unit="", **kw),
            )
        if not self.lower < self.upper:
            raise ParameterError(
                f"lower {self.lower:g} is not below upper {self.upper:g}; lower < upper "
                "is required",
                field="limits",
                value=(self.lower, self.upper),
                allowed="lower < upper",
                **kw,
            )


@dataclass(frozen=True)
class Link:
    """One link of a planar arm, in the notation of the CS223A solution set (DESIGN.md frames).

    Link i's frame sits at joint i with x along the link; joint i+1 is at (L, 0, 0) and
    the centre of mass at (r, 0, 0). Inertias are about the centre of mass.
    """

    L: float  # [m], length: joint i to joint i+1
    r: float  # [m], joint i to centre of mass, along the link
    m: float  # [kg]
    Izz: float  # [kg·m²], about the centre of mass (the solution set's C_i I_zz)
    Ixx: float | None = None  # [kg·m²]; default Izz
    Iyy: float | None = None  # [kg·m²]; default Izz
    name: str | None = None
    limits: JointLimits = field(default_factory=JointLimits)
    color: tuple[float, float, float, float] | None = None  # RGBA in [0, 1]
    width: float | None = None  # [m], visual thickness; default from the arm's size
    source: str = field(default="<python>", compare=False, repr=False)
    index: int | None = field(default=None, compare=False, repr=False)

    def __post_init__(self) -> None:
        """Validate every field; fill Ixx and Iyy so the inertia stays physical."""
        kw = {"source": self.source, "link": self.index}
        object.__setattr__(self, "L", positive_number(self.L, name="L", unit="m", **kw))
        object.__setattr__(self, "r", finite_number(self.r, name="r", **kw))
        object.__setattr__(self, "m", positive_number(self.m, name="m", unit="kg", **kw))
        object.__setattr__(self, "Izz", positive_number(self.Izz, name="Izz", unit="kg·m²", **kw))
        for name in ("Ixx", "Iyy"):
            value = getattr(self, name)
            value = (
                self.Izz if value is None else positive_number(value, name=name, unit="kg·m²", **kw)
            )
            object.__setattr__(self, name, value)
        moments = {"Ixx": self.Ixx, "Iyy": self.Iyy, "Izz": self.Izz}
        for name, value in moments.items():
            others = sum(v for k, v in moments.items() if k != name)
            if value > others * (1.0 + 1e-12):
                raise ParameterError(
                    f"{value:g} exceeds the sum of the other two moments ({others:g}); "
                    "the triangle inequality Ixx + Iyy >= Izz (and cyclic) is required",
                    field=name,
                    value=value,
                    allowed=f"<= {others:g}",
                    **kw,
                )
        validate_looks(self, kw)


@dataclass(frozen=True)
class Arm:
    """A serial planar arm: links base to tip, revolute joints about z."""

    links: tuple[Link, ...]
    name: str = "arm"
    gravity: tuple[float, float, float] = DEFAULT_GRAVITY  # [m/s²], base frame
    source: str = field(default="<python>", compare=False, repr=False)

    def __post_init__(self) -> None:
        """Validate the number of links, the name and the gravity vector."""
        validate_chain(self, Link)

    @property
    def n(self) -> int:
        """Number of links (and joints)."""
        return len(self.links)

    def link_names(self) -> list[str]:
        """Return each link's name, ``link1`` … where none was given."""
        return [link.name or f"link{i}" for i, link in enumerate(self.links, start=1)]


def parse_gravity(value: Any, *, source: str = "<python>") -> tuple[float, float, float]:
    """Return a gravity 3-vector of finite floats (from a sequence or a numpy array)."""
    if hasattr(value, "tolist") and getattr(value, "ndim", None) == 1:
        value = value.tolist()
    if isinstance(value, (str, bytes)) or not isinstance(value, Sequence) or len(value) != 3:
        raise ParameterError(
            f"{shown(value)} is not 3 numbers; [gx, gy, gz] in m/s² is allowed",
            source=source,
            field="gravity",
            value=value,
            allowed="[gx, gy, gz]",
        )
    return tuple(finite_number(v, source=source, link=None, name="gravity") for v in value)


def validate_looks(link: Any, kw: dict[str, Any]) -> None:
    """Validate a link's name, limits, colour and width in place (shared by every link type).

    Args:
        link: A frozen link dataclass with ``name``, ``limits``, ``color`` and ``width``.
        kw: ``source`` and ``link`` (its 1-based index) for the error messages.
    """
    if link.name is not None and (not isinstance(link.name, str) or not NAME.match(link.name)):
        raise ParameterError(
            f"{shown(link.name)} is not allowed; a name of letters, digits, "
            "'_', '.' or '-' (starting with a letter or '_', at most 64) "
            "is",
            field="name",
            value=link.name,
            allowed=NAME.pattern,
            **kw,
        )
    if not isinstance(link.limits, JointLimits):
        raise ParameterError(
            "must be a JointLimits", field="limits", value=link.limits, allowed="JointLimits", **kw
        )
    if link.color is not None:
        rgba = tuple(finite_number(c, name="visual.color", **kw) for c in link.color)
        if len(rgba) == 3:
            rgba += (1.0,)
        if len(rgba) != 4 or not all(0.0 <= c <= 1.0 for c in rgba):
            raise ParameterError(
                f"{list(link.color)} is not 3 or 4 numbers in [0, 1]",
                field="visual.color",
                value=link.color,
                allowed="[r, g, b] or [r, g, b, a] in [0, 1]",
                **kw,
            )
        object.__setattr__(link, "color", rgba)
    if link.width is not None:
        object.__setattr__(
            link, "width", positive_number(link.width, name="visual.width", unit="m", **kw)
        )


def validate_chain(arm: Any, link_type: type) -> None:
    """Validate an arm's links, their names, its name and gravity in place (every arm type).

    Args:
        arm: A frozen arm dataclass with ``links``, ``name``, ``gravity``, ``source`` and
            ``link_names()``.
        link_type: The class every link must be.
    """
    links = tuple(arm.links) if isinstance(arm.links, (list, tuple)) else None
    if links is None or not 1 <= len(links) <= MAX_LINKS:
        count = len(links) if links is not None else arm.links
        raise ParameterError(
            f"{count} links given; 1 to {MAX_LINKS} links are allowed",
            source=arm.source,
            field="links",
            value=count,
            allowed=f"1..{MAX_LINKS}",
        )
    for i, link in enumerate(links, start=1):
        if not isinstance(link, link_type):
            raise ParameterError(
                f"is not a {link_type.__name__}",
                source=arm.source,
                link=i,
                value=link,
                allowed=link_type.__name__,
            )
    object.__setattr__(arm, "links", links)
    taken = {BASE_LINK, TIP_LINK, "tip_joint"} | {f"joint{i}" for i in range(1, len(links) + 1)}
    for i, name in enumerate(arm.link_names(), start=1):
        if name in taken:
            raise ParameterError(
                f"'{name}' is taken (by another link, a joint or the "
                f"frames {BASE_LINK}, {TIP_LINK}); link names must be "
                "unique",
                source=arm.source,
                link=i,
                field="name",
                value=name,
                allowed="a unique name",
            )
        taken.add(name)
    if (
        not isinstance(arm.name, str)
        or not arm.name
        or len(arm.name) > 100
        or not arm.name.isprintable()
    ):
        raise ParameterError(
            f"{shown(arm.name)} is not a printable name of 1 to 100 characters",
            source=arm.source,
            field="name",
            value=arm.name,
            allowed="a printable name",
        )
    object.__setattr__(arm, "gravity", parse_gravity(arm.gravity, source=arm.source))


def planar_arm(
    n: int,
    *,
    L: float = 1.0,
    r: float | None = None,
    m: float = 1.0,
    Izz: float | None = None,
    name: str | None = None,
) -> Arm:
    """Return an n-link arm of identical uniform rods (r = L/2, Izz = m L²/12 by default)."""
    r = L / 2 if r is None else r
    Izz = m * L * L / 12 if Izz is None else Izz
    links = tuple(Link(L=L, r=r, m=m, Izz=Izz) for _ in range(n))
    return Arm(links=links, name=name or f"planar_{n}")


def random_arm(n: int, seed: int) -> Arm:
    """Return an n-link arm with random physical parameters (reproducible from ``seed``)."""
    rng = np.random.default_rng(seed)
    links = []
    for _ in range(n):
        L = float(rng.uniform(0.2, 1.5))
        m = float(rng.uniform(0.5, 5.0))
        links.append(
            Link(
                L=L,
                r=float(rng.uniform(0.1, 0.9)) * L,
                m=m,
                Izz=float(rng.uniform(0.02, 0.2)) * m * L * L,
            )
        )
    return Arm(links=tuple(links), name=f"random_{n}_{seed}")
