"""The closed form of the planar 3-link arm of the CS223A solution set, written by hand.

An independent reference (``planar3`` in ``armdyn check``): Khatib's explicit form
M, B, C, G as Solution Set #1 writes it (its parts (c)–(f)), using no Pinocchio and no
symbolic derivation. Every function is vectorised over a leading batch axis of ``q``
(shape (3,) or (N, 3)). ``g`` is the solution set's scalar, the y-component of gravity
(−9.81 for the default y-up arm).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from armdyn.robot.params import Arm


@dataclass(frozen=True)
class SeedParameters:
    """The solution set's symbols for a 3-link arm."""

    L1: float  # [m]
    L2: float  # [m]
    L3: float  # [m]
    r1: float  # [m]
    r2: float  # [m]
    r3: float  # [m]
    m1: float  # [kg]
    m2: float  # [kg]
    m3: float  # [kg]
    I1: float  # [kg·m²], C1 Izz1
    I2: float  # [kg·m²], C2 Izz2
    I3: float  # [kg·m²], C3 Izz3
    g: float  # [m/s²], y-component of gravity

    @classmethod
    def from_arm(cls, arm: Arm, gravity: object = None) -> SeedParameters:
        """Take L, r, m, Izz from a 3-link arm and g from gravity's y-component."""
        if arm.n != 3:
            raise ValueError(f"the planar 3-link closed form is for 3 links, not {arm.n}")
        grav = arm.gravity if gravity is None else tuple(gravity)
        a, b, c = arm.links
        return cls(a.L, b.L, c.L, a.r, b.r, c.r, a.m, b.m, c.m, a.Izz, b.Izz, c.Izz, float(grav[1]))


def _trig(q: np.ndarray) -> dict[str, np.ndarray]:
    q1, q2, q3 = q[..., 0], q[..., 1], q[..., 2]
    return {
        "c1": np.cos(q1),
        "c12": np.cos(q1 + q2),
        "c123": np.cos(q1 + q2 + q3),
        "c2": np.cos(q2),
        "c3": np.cos(q3),
        "c23": np.cos(q2 + q3),
        "s2": np.sin(q2),
        "s3": np.sin(q3),
        "s23": np.sin(q2 + q3),
    }


def mass_matrix(p: SeedParameters, q: np.ndarray) -> np.ndarray:
    """Return M(Θ), the kinetic energy matrix: (…, 3, 3)."""
    q = np.asarray(q, dtype=float)
    t = _trig(q)
    c2, c3, c23 = t["c2"], t["c3"], t["c23"]
    L1, L2, r1, r2, r3 = p.L1, p.L2, p.r1, p.r2, p.r3
    m11 = (
        p.m1 * r1**2
        + p.I1
        + p.m2 * (r2**2 + L1**2 + 2 * L1 * r2 * c2)
        + p.I2
        + p.m3 * (r3**2 + L1**2 + L2**2 + 2 * (L1 * L2 * c2 + L1 * r3 * c23 + L2 * r3 * c3))
        + p.I3
    )
    m12 = (
        p.m2 * (r2**2 + L1 * r2 * c2)
        + p.I2
        + p.m3 * (r3**2 + L2**2 + L1 * L2 * c2 + L1 * r3 * c23 + 2 * L2 * r3 * c3)
        + p.I3
    )
    m13 = p.m3 * (r3**2 + L1 * r3 * c23 + L2 * r3 * c3) + p.I3
    m22 = p.m2 * r2**2 + p.I2 + p.m3 * (r3**2 + L2**2 + 2 * L2 * r3 * c3) + p.I3
    m23 = p.m3 * (r3**2 + L2 * r3 * c3) + p.I3
    m33 = p.m3 * r3**2 + p.I3 + 0 * c2
    return np.stack(
        [
            np.stack([m11, m12, m13], -1),
            np.stack([m12, m22, m23], -1),
            np.stack([m13, m23, m33], -1),
        ],
        -2,
    )


def coriolis_matrix(p: SeedParameters, q: np.ndarray) -> np.ndarray:
    """Return B(Θ), the Coriolis matrix: (…, 3, 3), columns q̇1q̇2, q̇1q̇3, q̇2q̇3."""
    t = _trig(np.asarray(q, dtype=float))
    s2, s3, s23 = t["s2"], t["s3"], t["s23"]
    L1, L2, r2, r3 = p.L1, p.L2, p.r2, p.r3
    zero = 0 * s2
    b11 = -2 * (p.m2 * L1 * r2 * s2 + p.m3 * L1 * (L2 * s2 + r3 * s23))
    b12 = -2 * p.m3 * (L1 * r3 * s23 + L2 * r3 * s3)
    b22 = -2 * p.m3 * L2 * r3 * s3
    return np.stack(
        [
            np.stack([b11, b12, b12], -1),
            np.stack([zero, b22, b22], -1),
            np.stack([-b22, zero, zero], -1),
        ],
        -2,
    )


def centrifugal_matrix(p: SeedParameters, q: np.ndarray) -> np.ndarray:
    """Return C(Θ), the centrifugal matrix: (…, 3, 3), columns q̇1², q̇2², q̇3²."""
    t = _trig(np.asarray(q, dtype=float))
    s2, s3, s23 = t["s2"], t["s3"], t["s23"]
    L1, L2, r2, r3 = p.L1, p.L2, p.r2, p.r3
    zero = 0 * s2
    c12 = -p.m2 * L1 * r2 * s2 - p.m3 * L1 * (L2 * s2 + r3 * s23)
    c13 = -p.m3 * (L1 * r3 * s23 + L2 * r3 * s3)
    c23 = -p.m3 * L2 * r3 * s3
    return np.stack(
        [
            np.stack([zero, c12, c13], -1),
            np.stack([-c12, zero, c23], -1),
            np.stack([-c13, -c23, zero], -1),
        ],
        -2,
    )


def gravity_vector(p: SeedParameters, q: np.ndarray) -> np.ndarray:
    """Return G(Θ), the gravity vector, with g = [0 g 0]ᵀ: (…, 3)."""
    t = _trig(np.asarray(q, dtype=float))
    c1, c12, c123 = t["c1"], t["c12"], t["c123"]
    L1, L2, r1, r2, r3 = p.L1, p.L2, p.r1, p.r2, p.r3
    g1 = (
        -(p.m1 * r1 * c1 + p.m2 * (L1 * c1 + r2 * c12) + p.m3 * (L1 * c1 + L2 * c12 + r3 * c123))
        * p.g
    )
    g2 = -(p.m2 * r2 * c12 + p.m3 * (L2 * c12 + r3 * c123)) * p.g
    g3 = -p.m3 * r3 * c123 * p.g
    return np.stack([g1, g2, g3], -1)


def seed_explicit(p: SeedParameters, q: np.ndarray) -> tuple[np.ndarray, ...]:
    """Return (M, B, C, G) of the planar 3-link arm at ``q``."""
    return (
        mass_matrix(p, q),
        coriolis_matrix(p, q),
        centrifugal_matrix(p, q),
        gravity_vector(p, q),
    )
