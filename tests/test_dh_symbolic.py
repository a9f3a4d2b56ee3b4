"""The symbolic closed form of DH arms: a Lagrangian derived here from scratch with sympy,
agreement with Pinocchio, the symbols of DESIGN.md, and ``check --solution`` on DH arms.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import sympy as sp

import armdyn
from armdyn.check.crosscheck import evaluate_derivation
from armdyn.check.solution import parse_expression
from armdyn.cli import main
from armdyn.robot.dh import DHArm, DHLink, random_dh_arm
from armdyn.robot.params import JointLimits
from armdyn.symbolic.derivation import derive
from armdyn.symbolic.formats import to_solution_syntax
from armdyn.symbolic.notation import symbol

SPATIAL = DHArm(
    links=(  # an elbow arm with full inertias: every symbol kind appears
        DHLink(
            joint="revolute",
            d=0.4,
            alpha=math.pi / 2,
            m=3.0,
            com=(0.0, -0.15, 0.02),
            Ixx=0.05,
            Iyy=0.04,
            Izz=0.03,
            Ixy=0.002,
            Ixz=-0.001,
            Iyz=0.003,
        ),
        DHLink(
            joint="revolute",
            a=0.5,
            m=2.0,
            com=(-0.25, 0.01, 0.0),
            Ixx=0.01,
            Iyy=0.05,
            Izz=0.045,
            Ixy=0.001,
        ),
        DHLink(
            joint="revolute",
            a=0.35,
            alpha=-math.pi / 2,
            theta=math.pi / 2,
            m=1.0,
            com=(-0.15, 0.0, 0.02),
            Ixx=0.008,
            Iyy=0.02,
            Izz=0.018,
            Iyz=-0.001,
        ),
    ),
    convention="dh",
    name="elbow",
)
REPO = Path(__file__).resolve().parents[1]
RP_STANDARD = REPO / "urdf" / "rp_arm.toml"


def lagrangian(arm: DHArm):
    """Return (M, B, C, G) of a DH arm from its energies, derived here with sympy.

    The table's nonzero numbers become the symbols of DESIGN.md; frames follow the
    convention's T(i−1 → i). The kinetic energy T = ½ Σ m vᵀv + ½ ωᵀ I ω is ½ q̇ᵀ M q̇ with
    v = Jv q̇, Jv = ∂p/∂q, and the body angular velocity ω = Jω q̇ read from Rᵀ ∂R/∂q_k; so
    M = Σ m Jvᵀ Jv + Jωᵀ I Jω. Then the Christoffel symbols of M, and G = ∂V/∂q with
    V = −Σ m gᵀ p.
    """
    n = arm.n
    q = sp.symbols(f"q1:{n + 1}", real=True)

    def sym(kind, i, value):
        return symbol(f"{kind}{i}") if value != 0.0 else 0

    def angle(x):
        return sp.nsimplify(x / sp.pi.evalf(30), rational=True, tolerance=1e-12) * sp.pi

    def rx(a):
        return sp.Matrix(
            [
                [1, 0, 0, 0],
                [0, sp.cos(a), -sp.sin(a), 0],
                [0, sp.sin(a), sp.cos(a), 0],
                [0, 0, 0, 1],
            ]
        )

    def rz(a):
        return sp.Matrix(
            [
                [sp.cos(a), -sp.sin(a), 0, 0],
                [sp.sin(a), sp.cos(a), 0, 0],
                [0, 0, 1, 0],
                [0, 0, 0, 1],
            ]
        )

    def tr(x, z):
        return sp.Matrix([[1, 0, 0, x], [0, 1, 0, 0], [0, 0, 1, z], [0, 0, 0, 1]])

    g = symbol("g")
    frame = sp.eye(4)
    M, potential = sp.zeros(n, n), 0
    for i, link in enumerate(arm.links, start=1):
        theta = angle(link.theta) + (0 if link.prismatic else q[i - 1])
        d = sym("d", i, link.d) + (q[i - 1] if link.prismatic else 0)
        a = sym("a", i, link.a)
        if arm.convention == "dh":
            frame = frame * rz(theta) * tr(0, d) * tr(a, 0) * rx(angle(link.alpha))
        else:
            frame = frame * rx(angle(link.alpha)) * tr(a, 0) * rz(theta) * tr(0, d)
        com = sp.Matrix([sym(k, i, v) for k, v in zip(("rx", "ry", "rz"), link.com)] + [1])
        p = (frame * com)[:3, 0]
        rot = frame[:3, :3]
        jv = p.jacobian(q)
        jw = sp.zeros(3, n)
        for k in range(n):
            w = rot.T * rot.diff(q[k])  # body angular velocity per unit q̇_k, skew
            jw[:, k] = sp.Matrix([w[2, 1], w[0, 2], w[1, 0]])
        names = ("Ixx", "Ixy", "Ixz", "Ixy", "Iyy", "Iyz", "Ixz", "Iyz", "Izz")
        inertia = sp.Matrix(3, 3, [sym(k, i, getattr(link, k)) for k in names])
        m = symbol(f"m{i}")
        M += m * jv.T * jv + jw.T * inertia * jw
        potential += -m * g * p[2] if arm.gravity[2] else -m * g * p[1]
    M = M.applyfunc(sp.expand)
    G = sp.Matrix([sp.diff(potential, qi) for qi in q])
    pairs = [(j, k) for j in range(n) for k in range(j + 1, n)]

    dM = {(i, j, k): M[i, j].diff(q[k]) for i in range(n) for j in range(i, n) for k in range(n)}

    def D(i, j, k):  # ∂m_ij/∂q_k
        return dM[(min(i, j), max(i, j), k)]

    def b(i, j, k):
        return (D(i, j, k) + D(i, k, j) - D(j, k, i)) / 2

    B = sp.Matrix(n, len(pairs), lambda i, p: 2 * b(i, *pairs[p]))
    C = sp.Matrix(n, n, lambda i, j: b(i, j, j))
    return M, B, C, G


def zero(expr) -> bool:
    """Whether expr is 0 as a polynomial in cos q_i, sin q_i modulo cos² + sin² = 1.

    cos/sin of sums and multiples become products of each angle's; then, with c_i, s_i
    for cos q_i, sin q_i, each s_i² is rewritten 1 − c_i² (the remainder of a division
    by s_i² + c_i² − 1 in s_i, monic there): what is left, of degree ≤ 1 in every s_i, is
    zero exactly when the function is (c^a, c^a s are independent functions).
    """
    trig = {f: sp.expand_trig(f) for f in expr.atoms(sp.sin, sp.cos) if not f.args[0].is_Symbol}
    expr = expr.xreplace(trig)
    angles = sorted({f.args[0] for f in expr.atoms(sp.sin, sp.cos)}, key=str)
    cs = [(sp.Dummy(), sp.Dummy()) for _ in angles]
    gens = [v for pair in cs for v in pair]
    if not gens:
        return sp.expand(expr) == 0
    poly = sp.Poly(
        expr.xreplace(
            {f(x): v for x, (c, s) in zip(angles, cs) for f, v in ((sp.cos, c), (sp.sin, s))}
        ),
        *gens,
    )
    for c, s in cs:
        order = [s, *(g for g in gens if g != s)]
        poly = poly.reorder(*order).rem(sp.Poly(s**2 + c**2 - 1, *order))
    return poly.is_zero


@pytest.mark.parametrize(
    "case",
    [
        "rp_arm",
        pytest.param("elbow", marks=pytest.mark.slow),
        "elbow_mdh",
    ],
)
def test_derivation_equals_a_lagrangian_derived_from_scratch(case):
    if case == "rp_arm":
        robot = armdyn.load(RP_STANDARD)
    else:
        arm = SPATIAL if case == "elbow" else DHArm(links=SPATIAL.links, convention="mdh")
        robot = armdyn.load(arm)
    d = derive(robot)
    ref = lagrangian(robot.dh)
    for name, expected in zip("MBCG", ref):
        got = getattr(d, name)
        for idx in np.ndindex(*expected.shape):
            assert zero(got[idx] - expected[idx]), (
                f"{case}: {name}{[i + 1 for i in idx]} differs symbolically: "
                f"{sp.expand(sp.expand_trig(got[idx] - expected[idx]))}"
            )
    # and numerically against armdyn's engine at the arm's values
    values = {s: v for s, v in d.parameters.items()}
    q = np.array([0.3, 0.6, -0.4][: robot.n])
    form = armdyn.explicit_form(robot, q)
    at = {**values, **{symbol(f"q{i + 1}"): x for i, x in enumerate(q)}}
    at = {s: sp.Float(float(v)) for s, v in at.items()}  # numbers: xreplace evaluates
    for name, expected in zip("MBCG", ref):
        got = np.array(expected.xreplace(at), dtype=float).reshape(getattr(form, name).shape)
        assert np.allclose(
            got, getattr(form, name), rtol=0, atol=1e-12 * max(np.max(np.abs(got)), 1.0)
        ), f"{case}: {name} value"


def agree_with_pinocchio(robot, seed: int = 0):
    d = derive(robot)
    rng = np.random.default_rng(seed)
    arm = robot.dh
    lo = np.array([max(link.limits.lower, -3.0) for link in arm.links])
    hi = np.array([min(link.limits.upper, 3.0) for link in arm.links])
    q = lo + (hi - lo) * rng.random((20, arm.n))
    got = evaluate_derivation(d, q)
    ref = armdyn.explicit_form(robot, q)
    for name, value in zip("MBCG", got):
        expected = getattr(ref, name)
        if not expected.size:
            continue
        scale = max(float(np.max(np.abs(expected))), 1e-300)
        err = float(np.max(np.abs(np.asarray(value) - expected)))
        assert err <= 1e-10 * scale + 1e-14 * float(np.max(np.abs(ref.M))), (
            f"{robot.name}: symbolic {name} off by {err:.3g} (largest {scale:.3g})"
        )
    return d


@pytest.mark.parametrize("name", ["rp_arm", "scara", "three_link_dh"])
def test_shipped_derivations_agree_with_pinocchio(name):
    agree_with_pinocchio(armdyn.load(REPO / "urdf" / f"{name}.toml"))


@pytest.mark.slow
@pytest.mark.parametrize("name", ["stanford", "puma560"])
def test_six_joint_derivations_agree_with_pinocchio(name):
    d = agree_with_pinocchio(armdyn.load(REPO / "urdf" / f"{name}.toml"))
    assert d.symbolic and symbol("Izz6") in d.M.free_symbols, f"{name}: in symbols"


@pytest.mark.parametrize("convention", ["dh", "mdh"])
@pytest.mark.parametrize("n", [1, 2, 3, 4])
def test_random_derivations_agree_with_pinocchio(convention, n):
    arm = random_dh_arm(n, 7 + n, convention)
    agree_with_pinocchio(armdyn.load(arm), seed=n)


def test_symbols_of_design():
    d = derive(armdyn.load(REPO / "urdf" / "three_link_dh.toml"))
    names = {s.name for s in d.M.free_symbols | d.G.free_symbols}
    assert names == {
        "q1",
        "q2",
        "q3",
        "a1",
        "a2",
        "a3",
        "m1",
        "m2",
        "m3",
        "rx1",
        "rx2",
        "rx3",
        "Izz1",
        "Izz2",
        "Izz3",
        "g",
    }, f"zeros dropped, only rx: {sorted(names)}"
    text = to_solution_syntax(d.M[0, 0], 3)
    assert "c23" in text and "c2" in text and "cos(" not in text, f"seed shorthands: {text}"
    assert not any(isinstance(a, sp.Float) for a in sp.preorder_traversal(d.M)), "exact"
    rp = derive(armdyn.load(RP_STANDARD))
    assert sp.degree(rp.M[0, 0], symbol("q2")) == 2, f"prismatic q2 polynomial: {rp.M[0, 0]}"
    assert d.parameters[symbol("g")] == -9.81, "g: gravity's y component"
    assert d.parameters[symbol("a2")] == 0.8 and symbol("d1") not in d.parameters, "values"


def test_armature_and_oblique_gravity():
    links = list(SPATIAL.links)
    links[1] = DHLink(
        joint="prismatic",
        a=0.1,
        m=1.0,
        com=(0.0, 0.0, -0.1),
        Ixx=0.01,
        Iyy=0.01,
        Izz=0.002,
        Jm=1e-4,
        gear=30.0,
        limits=JointLimits(lower=0.1, upper=0.6),
    )
    arm = DHArm(links=tuple(links), convention="mdh", gravity=(1.0, -2.0, -9.81))
    d = agree_with_pinocchio(armdyn.load(arm))
    assert symbol("g") not in d.parameters, "oblique gravity: a numeric vector"


def test_check_solution_reports_a_wrong_dh_entry(tmp_path, capsys):
    path = tmp_path / "derived.json"
    robot = str(RP_STANDARD)
    assert main(["derive", robot, "--format", "json", "--quiet", "-o", str(path)]) == 0, (
        f"derive {robot} --format json: exit 0"
    )
    capsys.readouterr()
    assert main(["check", robot, "--solution", str(path), "--samples", "10"]) == 0, (
        "rp_arm: its own derivation passes"
    )
    data = json.loads(path.read_text())
    data["M"][0][0] = data["M"][0][0].replace("m2*q2**2", "2*m2*q2**2")
    path.write_text(json.dumps(data))
    assert main(["check", robot, "--solution", str(path), "--samples", "10"]) == 1, "caught"
    out = capsys.readouterr().out
    lines = [x for x in out.splitlines() if "m11: yours − expected = " in x]
    assert len(lines) == 1, f"symbolic difference of m11:\n{out}"
    diff = parse_expression(lines[0].split(" = ", 1)[1], 2)
    assert sp.expand(diff - parse_expression("m2*q2**2", 2)) == 0, f"difference: {diff}"


def test_a_planar_arm_of_the_same_numbers_lends_no_symbols():
    """urdf/three_link.toml and three_link_dh.toml are one model (one digest): each one's
    derivation has its own file's symbols, whichever was derived first."""
    planar, dh = (
        derive(armdyn.load(REPO / "urdf" / f"{n}.toml")) for n in ("three_link", "three_link_dh")
    )
    for case, d, own, other in (("planar", planar, "L1", "a1"), ("dh", dh, "a1", "L1")):
        names = {s.name for s in d.M.free_symbols}
        assert own in names and other not in names, f"three_link {case}: {sorted(names)}"
