"""Serial arms from Denavit–Hartenberg tables: frozen link and arm types and their transforms.

Two conventions (DESIGN.md, "Serial arms from DH tables"; the same as
robotics-toolbox-python's ``RevoluteDH``/``PrismaticDH`` and ``RevoluteMDH``/``PrismaticMDH``):

- ``"dh"`` (standard, Spong): T(i−1 → i) = Rz(θ_i) · Tz(d_i) · Tx(a_i) · Rx(α_i); joint i
  moves about (or along) z_{i−1}; frame i sits at the far end of link i.
- ``"mdh"`` (modified, Craig): T(i−1 → i) = Rx(α) · Tx(a) · Rz(θ_i) · Tz(d_i), the row of
  link i holding Craig's α_{i−1}, a_{i−1}; joint i moves about (or along) z_i.

Revolute joints add q_i to ``theta``, prismatic joints to ``d``. Each link's centre of mass
``com`` and inertia (about the centre of mass) are expressed in frame i.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from armdyn.errors import ParameterError
from armdyn.robot.params import (
    TINY,
    JointLimits,
    finite_number,
    positive_number,
    validate_chain,
    validate_looks,
)

CONVENTIONS = ("dh", "mdh")
JOINT_TYPES = ("revolute", "prismatic")
DH_GRAVITY = (0.0, 0.0, -9.81)  # [m/s²], the default of dh and mdh arms
INERTIA_FIELDS = ("Ixx", "Iyy", "Izz", "Ixy", "Ixz", "Iyz")
PHYSICAL_TOL = 1e-12  # relative tolerance of the positive-semidefinite and triangle tests


def rot_x(angle: float) -> np.ndarray:
    """Return the homogeneous rotation about x by ``angle`` [rad]."""
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[1.0, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1.0]])


def rot_z(angle: float) -> np.ndarray:
    """Return the homogeneous rotation about z by ``angle`` [rad]."""
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1.0, 0], [0, 0, 0, 1.0]])


def trans(x: float = 0.0, y: float = 0.0, z: float = 0.0) -> np.ndarray:
    """Return the homogeneous translation by (x, y, z) [m]."""
    t = np.eye(4)
    t[:3, 3] = (x, y, z)
    return t


@dataclass(frozen=True)
class DHLink:
    """One row of a DH table with the link's inertial parameters (frame i)."""

    joint: str = "revolute"  # "revolute" or "prismatic"
    a: float = 0.0  # [m]
    alpha: float = 0.0  # [rad]
    d: float = 0.0  # [m], prismatic: the offset q adds to
    theta: float = 0.0  # [rad], revolute: the offset q adds to
    m: float = 1.0  # [kg]
    com: tuple[float, float, float] = (0.0, 0.0, 0.0)  # [m], centre of mass in frame i
    Ixx: float = 0.0  # [kg·m²], about the centre of mass, axes of frame i
    Iyy: float = 0.0  # [kg·m²]
    Izz: float = 0.0  # [kg·m²]
    Ixy: float = 0.0  # [kg·m²]
    Ixz: float = 0.0  # [kg·m²]
    Iyz: float = 0.0  # [kg·m²]
    name: str | None = None
    limits: JointLimits | None = None  # [rad] or [m]; required for prismatic joints
    color: tuple[float, float, float, float] | None = None  # RGBA in [0, 1]
    width: float | None = None  # [m], visual thickness; default from the arm's size
    Jm: float = 0.0  # [kg·m²], motor inertia
    gear: float = 1.0  # gear ratio: the armature Jm·gear² adds to M's diagonal
    source: str = field(default="<python>", compare=False, repr=False)
    index: int | None = field(default=None, compare=False, repr=False)

    def __post_init__(self) -> None:
        """Validate every field: numbers, joint type, limits and a physical inertia."""
        kw = {"source": self.source, "link": self.index}
        if self.joint not in JOINT_TYPES:
            raise ParameterError(
                f"{self.joint!r} is not a joint type; allowed: " + ", ".join(JOINT_TYPES),
                field="joint",
                value=self.joint,
                allowed=list(JOINT_TYPES),
                **kw,
            )
        for name in ("a", "alpha", "d", "theta", *INERTIA_FIELDS, "Jm", "gear"):
            object.__setattr__(self, name, finite_number(getattr(self, name), name=name, **kw))
        object.__setattr__(self, "m", positive_number(self.m, name="m", unit="kg", **kw))
        com = self.com
        if isinstance(com, (str, bytes)) or not isinstance(com, (list, tuple)) or len(com) != 3:
            raise ParameterError(
                f"{com!r} is not 3 numbers; [x, y, z] in m is allowed",
                field="com",
                value=com,
                allowed="[x, y, z]",
                **kw,
            )
        object.__setattr__(self, "com", tuple(finite_number(c, name="com", **kw) for c in com))
        if self.Jm < 0.0:
            raise ParameterError(
                f"{self.Jm:g} is negative; a motor inertia >= 0 kg·m² is allowed",
                field="Jm",
                value=self.Jm,
                allowed=">= 0",
                **kw,
            )
        self._check_inertia(kw)
        if self.limits is None and self.joint == "prismatic":
            raise ParameterError(
                "missing; a prismatic joint needs limits = {lower, upper} in m (its travel)",
                field="limits",
                allowed="limits = {lower, upper, effort, velocity}",
                **kw,
            )
        if self.limits is None:
            object.__setattr__(self, "limits", JointLimits(source=self.source, link=self.index))
        validate_looks(self, kw)

    def _check_inertia(self, kw: dict) -> None:
        """Refuse an inertia that is not positive semidefinite or breaks the triangle rule."""
        inertia = self.inertia
        scale = max(float(np.max(np.abs(inertia))), TINY)
        principal = np.linalg.eigvalsh(inertia)
        text = ", ".join(f"{k} = {getattr(self, k):g}" for k in INERTIA_FIELDS)
        if principal[0] < -PHYSICAL_TOL * scale:
            raise ParameterError(
                f"the inertia ({text}) is not positive semidefinite (principal moment "
                f"{principal[0]:g}); a physical inertia about the centre of mass is required",
                field="Ixx",
                value=tuple(principal),
                allowed="principal moments >= 0",
                **kw,
            )
        for k in range(3):
            others = float(sum(principal)) - principal[k]
            if principal[k] > others + PHYSICAL_TOL * scale:
                raise ParameterError(
                    f"the inertia ({text}) breaks the triangle inequality: principal moment "
                    f"{principal[k]:g} exceeds the sum of the other two ({others:g}); each "
                    "moment <= the sum of the other two is required",
                    field="Ixx",
                    value=tuple(principal),
                    allowed=f"<= {others:g}",
                    **kw,
                )

    @property
    def inertia(self) -> np.ndarray:
        """The 3 × 3 inertia about the centre of mass in frame i [kg·m²]."""
        return np.array(
            [
                [self.Ixx, self.Ixy, self.Ixz],
                [self.Ixy, self.Iyy, self.Iyz],
                [self.Ixz, self.Iyz, self.Izz],
            ]
        )

    @property
    def armature(self) -> float:
        """Jm·gear² [kg·m²], added to M's diagonal entry of this joint."""
        return self.Jm * self.gear * self.gear

    @property
    def prismatic(self) -> bool:
        """Whether the joint is prismatic."""
        return self.joint == "prismatic"


@dataclass(frozen=True)
class DHArm:
    """A serial arm given by a DH table, base to tip."""

    links: tuple[DHLink, ...]
    convention: str = "dh"  # "dh" (standard) or "mdh" (modified)
    name: str = "arm"
    gravity: tuple[float, float, float] = DH_GRAVITY  # [m/s²], base frame
    source: str = field(default="<python>", compare=False, repr=False)

    def __post_init__(self) -> None:
        """Validate the convention, the links, their names, the name and the gravity."""
        if self.convention not in CONVENTIONS:
            raise ParameterError(
                f"{self.convention!r} is not a DH convention; allowed: " + ", ".join(CONVENTIONS),
                source=self.source,
                field="convention",
                value=self.convention,
                allowed=list(CONVENTIONS),
            )
        validate_chain(self, DHLink)

    @property
    def n(self) -> int:
        """Number of links (and joints)."""
        return len(self.links)

    def link_names(self) -> list[str]:
        """Return each link's name, ``link1`` … where none was given."""
        return [link.name or f"link{i}" for i, link in enumerate(self.links, start=1)]

    def joint_origin(self, i: int) -> np.ndarray:
        """Return joint i's placement (0-based) in the frame of link i−1's body.

        The body of link i is the frame that moves with joint i: frame i for ``mdh``;
        frame i−1 turned by q_i about (or moved along) z_{i−1} for ``dh``.
        """
        link = self.links[i]
        if self.convention == "mdh":
            return rot_x(link.alpha) @ trans(x=link.a) @ rot_z(link.theta) @ trans(z=link.d)
        return self.frame_offset(i - 1) if i > 0 else np.eye(4)

    def frame_offset(self, i: int) -> np.ndarray:
        """Return frame i's placement (0-based link) in the body of link i (fixed part)."""
        if self.convention == "mdh":
            return np.eye(4)
        link = self.links[i]
        return rot_z(link.theta) @ trans(z=link.d) @ trans(x=link.a) @ rot_x(link.alpha)

    def body_inertia(self, i: int) -> tuple[np.ndarray, np.ndarray]:
        """Return link i's (0-based) centre of mass [m] and inertia [kg·m²] in its body's axes.

        The body is the frame that moves with joint i (:meth:`joint_origin`); frame i sits
        at :meth:`frame_offset` in it.
        """
        link = self.links[i]
        post = self.frame_offset(i)
        com = post[:3, :3] @ np.array(link.com) + post[:3, 3]
        inertia = post[:3, :3] @ link.inertia @ post[:3, :3].T
        return com, (inertia + inertia.T) / 2

    def forward(self, q: np.ndarray) -> list[np.ndarray]:
        """Return the placements of frames 1…n in frame 0 at q, straight from the table."""
        out = []
        t = np.eye(4)
        for link, qi in zip(self.links, np.asarray(q, dtype=float)):
            theta = link.theta + (0.0 if link.prismatic else qi)
            d = link.d + (qi if link.prismatic else 0.0)
            if self.convention == "dh":
                step = rot_z(theta) @ trans(z=d) @ trans(x=link.a) @ rot_x(link.alpha)
            else:
                step = rot_x(link.alpha) @ trans(x=link.a) @ rot_z(theta) @ trans(z=d)
            t = t @ step
            out.append(t)
        return out


def random_dh_arm(n: int, seed: int, convention: str = "dh") -> DHArm:
    """Return an n-link DH arm of random revolute and prismatic joints (reproducible).

    Twists and offsets mix multiples of π/2 with general angles; inertias are full
    (principal moments of a random mass distribution, turned by a random rotation); some
    links carry a motor inertia.
    """
    rng = np.random.default_rng(seed)
    links = []
    for _ in range(n):
        prismatic = bool(rng.random() < 0.3)
        angles = (0.0, math.pi / 2, -math.pi / 2, float(rng.uniform(-math.pi, math.pi)))
        alpha = angles[int(rng.integers(4))]
        theta = angles[int(rng.integers(4))]
        spread = rng.uniform(0.005, 0.1, 3)  # second moments of the mass along x, y, z
        moments = spread.sum() - spread  # principal moments: the triangle rule holds
        rot, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        inertia = rot @ np.diag(moments) @ rot.T
        links.append(
            DHLink(
                joint="prismatic" if prismatic else "revolute",
                a=float(rng.uniform(0.0, 0.6)) * bool(rng.random() < 0.8),
                alpha=alpha,
                d=float(rng.uniform(-0.3, 0.5)) * bool(rng.random() < 0.7),
                theta=theta,
                m=float(rng.uniform(0.5, 5.0)),
                com=tuple(float(x) for x in rng.uniform(-0.2, 0.2, 3)),
                Ixx=float(inertia[0, 0]),
                Iyy=float(inertia[1, 1]),
                Izz=float(inertia[2, 2]),
                Ixy=float(inertia[0, 1]),
                Ixz=float(inertia[0, 2]),
                Iyz=float(inertia[1, 2]),
                limits=JointLimits(lower=-0.5, upper=0.5) if prismatic else None,
                Jm=float(rng.uniform(0.0, 1e-3)) * bool(rng.random() < 0.3),
                gear=float(rng.uniform(1.0, 50.0)),
            )
        )
    return DHArm(links=tuple(links), convention=convention, name=f"random_{convention}_{n}_{seed}")
