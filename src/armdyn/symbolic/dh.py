"""The symbolic closed form M, B, C, G of an arm given by a DH table, in parameter symbols.

Symbols (DESIGN.md, :mod:`armdyn.symbolic.notation`): q1…qn, a_i and d_i (the table's
offsets), m_i, rx_i, ry_i, rz_i (the centre of mass in frame i), Ixx_i … Iyz_i (the inertia
about it) and g (gravity's component along the one base axis it lies on; an oblique gravity
stays a numeric vector); a parameter equal to 0 is 0, not a symbol. Twists α and offsets θ
that are multiples of π/2 are exact (cos and sin 0 or ±1), other angles floats. A prismatic joint
adds q_i to d_i, so it appears as a polynomial (q3, q3**2). The armature Jm·gear² is a
number on M's diagonal.

Each m_ij (i ≤ j) is computed in the body of joint i (the frame that moves with it), where
joint i's axis is z through the origin: m_ij = Σ_{k ≥ j} m_k J_vk,iᵀ J_vk,j + J_ωk,iᵀ I_k J_ωk,j
with every vector of links i…n in that body's coordinates, so it holds only q_{i+1} … q_n.
G_i = −Σ_{k ≥ i} m_k J_vk,iᵀ g with g turned into the same body. The arithmetic runs in a
polynomial ring over cos q_i, sin q_i, the prismatic q_i and the parameters (fast, and
exact cancellation); the Christoffel symbols
``b_ijk = ½(∂m_ij/∂q_k + ∂m_ik/∂q_j − ∂m_jk/∂q_i)`` are taken there too. Each entry is
then written as a sum of cosines and sines of joint-angle sums (the course's shorthands c23, s123),
each with its polynomial coefficient.
"""

from __future__ import annotations

import math

import sympy as sp
from sympy.polys.domains import QQ, RR
from sympy.polys.rings import ring

from armdyn.dynamics.form import pairs
from armdyn.robot.dh import DHArm
from armdyn.symbolic.derived import Derivation
from armdyn.symbolic.fourier import product_to_sum, trig_function
from armdyn.symbolic.notation import q_symbols, symbol

ANGLE_TOL = 1e-12  # [rad], angles this close to a multiple of π/2 are taken as exact
CHOP = 1e-14  # float coefficients (inexact angles only) below CHOP × largest are dropped


def exact_angle(x: float) -> tuple[sp.Expr, sp.Expr] | None:
    """Return (cos, sin) of x exactly when x is a multiple of π/2, else None."""
    k = round(x / (math.pi / 2))
    if abs(k * math.pi / 2 - x) > ANGLE_TOL:
        return None
    return [(1, 0), (0, 1), (-1, 0), (0, -1)][k % 4]


def gravity_axis(gravity: tuple[float, float, float]) -> int | None:
    """Return the base axis (0, 1, 2) gravity lies along (z when it is 0), None if oblique."""
    nonzero = [k for k, x in enumerate(gravity) if x != 0.0]
    if not nonzero:
        return 2
    return nonzero[0] if len(nonzero) == 1 else None


def _fields(link) -> list[tuple[str, float]]:
    return [
        ("a", link.a),
        ("d", link.d),
        ("m", link.m),
        ("rx", link.com[0]),
        ("ry", link.com[1]),
        ("rz", link.com[2]),
        ("Ixx", link.Ixx),
        ("Iyy", link.Iyy),
        ("Izz", link.Izz),
        ("Ixy", link.Ixy),
        ("Ixz", link.Ixz),
        ("Iyz", link.Iyz),
    ]


def table_values(arm: DHArm, gravity: tuple[float, float, float]) -> dict[sp.Symbol, float]:
    """Return {symbol: value} of every parameter of a DH arm (zeros too) and g, if defined."""
    values = {
        symbol(f"{kind}{i}"): float(value)
        for i, link in enumerate(arm.links, start=1)
        for kind, value in _fields(link)
    }
    axis = gravity_axis(gravity)
    if axis is not None:
        values[symbol("g")] = float(gravity[axis])
    return values


class _Chain:
    """The ring, the generators and the symbolic table of one DH arm."""

    def __init__(self, arm: DHArm, gravity: tuple[float, float, float]) -> None:
        self.arm = arm
        self.n = arm.n
        self.prismatic = [link.prismatic for link in arm.links]
        self.values = {
            s: v for s, v in table_values(arm, gravity).items() if v != 0.0 or s == symbol("g")
        }
        params = list(self.values)
        self.axis = gravity_axis(gravity)
        q = q_symbols(self.n)
        self.trig = []  # (cos, sin) dummies of each revolute joint, or None
        gens: list[sp.Symbol] = []
        for i in range(self.n):
            if self.prismatic[i]:
                self.trig.append(None)
                gens.append(q[i])
            else:
                pair = (sp.Dummy(f"c{i + 1}"), sp.Dummy(f"s{i + 1}"))
                self.trig.append(pair)
                gens.extend(pair)
        angles = [x for link in arm.links for x in (link.alpha, link.theta)]
        exact = all(exact_angle(x) is not None for x in angles) and self.axis is not None
        self.exact = exact  # exact rational arithmetic; floats for other angles or gravity
        self.ring, *elements = ring([*gens, *params], QQ if exact else RR)
        others = [g for g in [*gens, *params] if not isinstance(g, sp.Dummy)]
        self.params_ring = ring(others, self.ring.domain)[0]
        self.gen = dict(zip([*gens, *params], elements))
        self.trig_gens = [g for pair in self.trig if pair for g in pair]
        self.gravity = gravity

    def p(self, kind: str, i: int):
        """Return the ring element of parameter kind{i+1} (0 when the parameter is 0)."""
        return self.gen.get(symbol(f"{kind}{i + 1}"), self.ring.zero)

    def num(self, x: float):
        """Return a number as a ring element."""
        return self.ring(x if self.exact else float(x))

    def cos_sin(self, angle: float):
        """Return (cos, sin) of a constant angle as ring elements."""
        exact = exact_angle(angle)
        if exact is not None:
            return self.ring(exact[0]), self.ring(exact[1])
        return self.num(math.cos(angle)), self.num(math.sin(angle))


def _mul(a: list, b: list) -> list:
    return [
        [sum((a[i][k] * b[k][j] for k in range(4)), a[0][0].ring.zero) for j in range(4)]
        for i in range(4)
    ]


def _eye(r) -> list:
    return [[r.one if i == j else r.zero for j in range(4)] for i in range(4)]


def _rot(r, c, s, axis: str) -> list:
    t = _eye(r)
    if axis == "x":
        t[1][1], t[1][2], t[2][1], t[2][2] = c, -s, s, c
    else:
        t[0][0], t[0][1], t[1][0], t[1][1] = c, -s, s, c
    return t


def _trans(r, x=None, z=None) -> list:
    t = _eye(r)
    if x is not None:
        t[0][3] = x
    if z is not None:
        t[2][3] = z
    return t


def _origin(ch: _Chain, i: int) -> list:
    """Joint i's placement in the body of joint i−1, times joint i's motion."""
    r, link = ch.ring, ch.arm.links[i]
    if ch.arm.convention == "mdh":
        t = _mul(
            _mul(_rot(r, *ch.cos_sin(link.alpha), "x"), _trans(r, x=ch.p("a", i))),
            _mul(_rot(r, *ch.cos_sin(link.theta), "z"), _trans(r, z=ch.p("d", i))),
        )
    else:
        t = _offset(ch, i - 1) if i > 0 else _eye(r)
    if ch.prismatic[i]:
        motion = _trans(r, z=ch.gen[q_symbols(ch.n)[i]])
    else:
        motion = _rot(r, ch.gen[ch.trig[i][0]], ch.gen[ch.trig[i][1]], "z")
    return _mul(t, motion)


def _offset(ch: _Chain, i: int) -> list:
    """Frame i's placement in the body of joint i (identity for mdh)."""
    r, link = ch.ring, ch.arm.links[i]
    if ch.arm.convention == "mdh":
        return _eye(r)
    return _mul(
        _mul(_rot(r, *ch.cos_sin(link.theta), "z"), _trans(r, z=ch.p("d", i))),
        _mul(_trans(r, x=ch.p("a", i)), _rot(r, *ch.cos_sin(link.alpha), "x")),
    )


def _matvec(t: list, v: list, translate: bool) -> list:
    return [
        sum((t[i][k] * v[k] for k in range(3)), t[i][3] if translate else t[0][0].ring.zero)
        for i in range(3)
    ]


def _cross(a: list, b: list) -> list:
    return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]


def _dot(a: list, b: list):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _body(ch: _Chain, i: int) -> tuple[list, list]:
    """Return link i's centre of mass and inertia (3 × 3 rows) in the body of joint i."""
    post = _offset(ch, i)
    com = _matvec(post, [ch.p("rx", i), ch.p("ry", i), ch.p("rz", i)], True)
    p = lambda kind: ch.p(kind, i)  # noqa: E731
    inertia = [
        [p("Ixx"), p("Ixy"), p("Ixz")],
        [p("Ixy"), p("Iyy"), p("Iyz")],
        [p("Ixz"), p("Iyz"), p("Izz")],
    ]
    return com, _turn(post, inertia)


def _turn(t: list, inertia: list) -> list:
    """Return R I Rᵀ for the rotation of t."""
    ri = [
        [sum((t[a][k] * inertia[k][b] for k in range(3)), t[0][0].ring.zero) for b in range(3)]
        for a in range(3)
    ]
    return [
        [sum((ri[a][k] * t[b][k] for k in range(3)), t[0][0].ring.zero) for b in range(3)]
        for a in range(3)
    ]


def _forms(ch: _Chain) -> tuple[list, list]:
    """Return M (n × n rows, i ≤ j filled) and G as ring elements."""
    n, r = ch.n, ch.ring
    origins = [_origin(ch, i) for i in range(n)]
    bodies = [_body(ch, i) for i in range(n)]
    g = [r.zero] * 3
    if ch.axis is not None:
        g[ch.axis] = ch.gen[symbol("g")]
    else:
        g = [ch.num(x) for x in ch.gravity]
    M = [[r.zero] * n for _ in range(n)]
    G = [r.zero] * n
    to_base = _eye(r)
    for i in range(n):
        to_base = _mul(to_base, origins[i])
        g_body = [sum((to_base[k][a] * g[k] for k in range(3)), r.zero) for a in range(3)]
        rel = [_eye(r)]
        for k in range(i + 1, n):
            rel.append(_mul(rel[-1], origins[k]))
        axes = [[t[0][2], t[1][2], t[2][2]] for t in rel]
        points = [[t[0][3], t[1][3], t[2][3]] for t in rel]
        for k in range(i, n):
            t = rel[k - i]
            com = _matvec(t, bodies[k][0], True)
            inertia = _turn(t, bodies[k][1])
            mass = ch.p("m", k)

            def jv(j: int, com: list = com) -> list:
                if ch.prismatic[j]:
                    return axes[j - i]
                return _cross(axes[j - i], [c - p for c, p in zip(com, points[j - i])])

            col_i = jv(i)
            G[i] -= mass * _dot(col_i, g_body)
            for j in range(i, k + 1):
                term = mass * _dot(col_i, jv(j))
                if not ch.prismatic[i] and not ch.prismatic[j]:
                    term += _dot(axes[0], _matvec(inertia, axes[j - i], False))
                M[i][j] += term
    return M, G


def _diff(ch: _Chain, p, k: int):
    """Return ∂p/∂q_k in the ring (d cos = −sin, d sin = cos for revolute joints)."""
    if ch.prismatic[k]:
        return p.diff(ch.gen[q_symbols(ch.n)[k]])
    c, s = (ch.gen[x] for x in ch.trig[k])
    return p.diff(c) * (-s) + p.diff(s) * c


def _to_sympy(ch: _Chain, p) -> sp.Expr:
    """Write a ring element as Σ (polynomial coefficient) · cos/sin(sum of joint angles)."""
    index = {g: k for k, g in enumerate(ch.ring.symbols)}
    revolute = [i for i in range(ch.n) if not ch.prismatic[i]]
    angles = tuple(q_symbols(ch.n)[i] for i in revolute)
    slots = [(index[ch.trig[i][0]], index[ch.trig[i][1]]) for i in revolute]
    other_idx = [k for k, g in enumerate(ch.ring.symbols) if g not in ch.trig_gens]
    basis: dict[tuple, dict[tuple, object]] = {}
    domain = ch.ring.domain
    zero = domain.zero
    ratios: dict[tuple[int, int], object] = {}  # num/den in the domain, made once each
    for monom, coeff in p.terms():
        key = tuple((monom[c], monom[s]) for c, s in slots)
        rest = tuple(monom[k] for k in other_idx)
        for num, den, kind, k in product_to_sum(key):
            ratio = ratios.get((num, den))
            if ratio is None:
                ratio = ratios[(num, den)] = domain(num) / domain(den)
            slot = basis.setdefault((kind, k), {})
            slot[rest] = slot.get(rest, zero) + ratio * coeff
    scale = max((abs(float(c)) for slot in basis.values() for c in slot.values()), default=0.0)
    terms = []
    for (kind, k), slot in basis.items():
        kept = {
            rest: c
            for rest, c in slot.items()
            if c != domain.zero and (ch.exact or abs(float(c)) > CHOP * scale)
        }
        if not kept:
            continue
        common = tuple(min(e) for e in zip(*kept))  # the monomial every term holds
        poly = ch.params_ring.from_dict(
            {tuple(x - y for x, y in zip(rest, common)): c for rest, c in kept.items()}
        )
        factor = ch.params_ring.from_dict({common: domain.one}).as_expr()
        if ch.exact:
            content, poly = poly.primitive()
            factor *= domain.to_sympy(content)
        terms.append(factor * poly.as_expr() * trig_function(kind, k, angles))
    return sp.Add(*terms)


def derive_dh(robot: object) -> Derivation:
    """Return the symbolic closed form of a robot loaded from a DH table."""
    arm: DHArm = robot.dh
    n = arm.n
    gravity = tuple(float(x) for x in robot.gravity)
    ch = _Chain(arm, gravity)
    M, G = _forms(ch)
    for i in range(n):
        for j in range(i):
            M[i][j] = M[j][i]
    dm = [[[_diff(ch, M[i][j], k) for j in range(n)] for i in range(n)] for k in range(n)]

    def b(i: int, j: int, k: int):
        return (dm[k][i][j] + dm[j][i][k] - dm[i][j][k]) * ch.num(0.5)

    convert = lambda p: _to_sympy(ch, p)  # noqa: E731
    Msym = sp.Matrix(n, n, lambda i, j: convert(M[min(i, j)][max(i, j)]))
    for i, link in enumerate(arm.links):
        if link.armature:
            Msym[i, i] += sp.Float(link.armature)
    B = sp.Matrix(n, len(pairs(n)), lambda i, p: convert(b(i, *pairs(n)[p]) * ch.num(2)))
    C = sp.Matrix(n, n, lambda i, j: convert(b(i, j, j)))
    Gsym = sp.Matrix([convert(x) for x in G])
    return Derivation(
        n=n,
        q=q_symbols(n),
        M=Msym,
        B=B,
        C=C,
        G=Gsym,
        parameters=ch.values,
        symbolic=True,
        robot_name=robot.name,
        gravity=gravity,
        source=robot.source,
    )
