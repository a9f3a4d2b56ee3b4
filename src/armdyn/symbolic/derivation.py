"""The symbolic closed form M, B, C, G of a robot, derived with sympy from first principles.

Arms from parameters get symbolic L, r, m, Izz (armdyn.symbolic.notation) and g, the y-component
of gravity, ``g = [0 g 0]ᵀ`` as in the CS223A solution set; when the gravity given has an x or z
component the G terms carry the numeric vector instead (no ``g`` symbol). Every centre
of mass is ``P_Ck = Σ_{l<k} L_l (c_{1…l}, s_{1…l}) + r_k (c_{1…k}, s_{1…k})``; its
Jacobian J_vk gives ``M = Σ m_k J_vkᵀ J_vk + J_ωkᵀ R_k I_k R_kᵀ J_ωk`` and
``G = −Σ m_k J_vkᵀ g``, products of sines and cosines turned into cosines of joint-angle
sums (the course's shorthands c23 …). URDF and erd: robots keep the URDF's numbers
(:mod:`armdyn.symbolic.treeform`). B and C come from the Christoffel symbols
``b_ijk = ½(∂m_ij/∂q_k + ∂m_ik/∂q_j − ∂m_jk/∂q_i)``: B[i,(j,k)] = 2 b_ijk, C[i,j] = b_ijj.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace
from functools import lru_cache
from itertools import accumulate

import sympy as sp
from sympy.simplify.fu import TR8

from armdyn.dynamics.eligibility import require_fixed_base
from armdyn.dynamics.form import pairs
from armdyn.errors import ModelError
from armdyn.limits import shown
from armdyn.memo import Memo
from armdyn.robot.digest import model_digest
from armdyn.robot.model import Robot, load
from armdyn.symbolic.derived import Derivation
from armdyn.symbolic.dh import derive_dh
from armdyn.symbolic.notation import parameter_symbols, q_symbols, symbol
from armdyn.symbolic.treeform import explicit_polynomials
from armdyn.symbolic.trigsympy import to_sympy

Progress = Callable[[str], None] | None
DH_SYMBOLIC_MAX = 6  # DH tables with more joints derive with their numbers by default
KEPT = 16  # derivations kept in memory
_DERIVED = Memo(KEPT)


def gravity_along_y(gravity: object) -> bool:
    """Return whether a gravity vector has no x and z component (the solution set's [0 g 0]ᵀ)."""
    gx, _, gz = (float(x) for x in gravity)
    return gx == 0.0 and gz == 0.0


def _number(x: float) -> sp.Expr:
    return sp.Integer(int(x)) if float(x).is_integer() else sp.Float(float(x))


def _trig_sums(expr: sp.Expr) -> sp.Expr:
    """Rewrite products of sin/cos of angle sums as cosines/sines of differences."""
    return sp.expand(TR8(sp.expand(expr)))


def _group_by_mass(expr: sp.Expr, masses: tuple[sp.Symbol, ...]) -> sp.Expr:
    """Return expr as Σ m_k (…) + rest, each group's common factors pulled out."""
    parts = sp.collect(sp.expand(expr), masses, evaluate=False)
    total = sum((m * sp.factor_terms(parts[m]) for m in masses if m in parts), sp.Integer(0))
    return sp.factor_terms(total + parts.get(sp.Integer(1), 0))


def _planar(n: int, gravity: tuple[float, float, float]):
    """Return (M, G, parameters-without-values) of the planar arm (DESIGN.md frames)."""
    q = q_symbols(n)
    ps = parameter_symbols(n)
    L, r, m, Izz = ps["L"], ps["r"], ps["m"], ps["Izz"]
    theta = list(accumulate(q))
    if gravity_along_y(gravity):
        gvec = sp.Matrix([0, symbol("g"), 0])
    else:
        gvec = sp.Matrix([_number(x) for x in gravity])
    M = sp.zeros(n, n)
    G = sp.zeros(n, 1)
    for k in range(n):
        pc = sp.Matrix(
            [
                sum((L[a] * sp.cos(theta[a]) for a in range(k)), r[k] * sp.cos(theta[k])),
                sum((L[a] * sp.sin(theta[a]) for a in range(k)), r[k] * sp.sin(theta[k])),
                0,
            ]
        )
        jv = pc.jacobian(q)
        jw = sp.zeros(3, n)
        jw[2, : k + 1] = sp.ones(1, k + 1)
        rot = sp.rot_ccw_axis3(theta[k])  # base-from-link rotation about z by θ_1…k
        inertia = sp.diag(sp.Symbol(f"_Ixx{k + 1}"), sp.Symbol(f"_Iyy{k + 1}"), Izz[k])
        jtj = jv.T * jv
        rotational = jw.T * rot * inertia * rot.T * jw
        for i in range(n):
            for j in range(i, n):
                term = m[k] * _trig_sums(jtj[i, j]) + _trig_sums(rotational[i, j])
                M[i, j] += term
        G += -m[k] * (jv.T * gvec).applyfunc(sp.expand)
    for i in range(n):
        for j in range(i):
            M[i, j] = M[j, i]
    G = G.applyfunc(lambda e: _group_by_mass(e, m))
    return M, G


def christoffel(M: sp.Matrix, q: tuple[sp.Symbol, ...], tidy: Callable[[sp.Expr], sp.Expr]):
    """Return (B, C) of M: B[i,(j,k)] = 2 b_ijk, C[i,j] = b_ijj, each entry tidied."""
    n = len(q)
    dm = [M.diff(qk) for qk in q]

    def b(i: int, j: int, k: int) -> sp.Expr:
        return (dm[k][i, j] + dm[j][i, k] - dm[i][j, k]) / 2

    B = sp.Matrix(n, len(pairs(n)), lambda i, p: tidy(2 * b(i, *pairs(n)[p])))
    C = sp.Matrix(n, n, lambda i, j: tidy(b(i, j, j)))
    return B, C


def _arm_values(robot: Robot) -> dict[sp.Symbol, float]:
    """Return {symbol: value} of a planar arm's L, r, m, Izz (and g along y)."""
    ps = parameter_symbols(robot.n)
    values = {}
    for kind in ("L", "r", "m", "Izz"):
        values.update({s: float(getattr(link, kind)) for s, link in zip(ps[kind], robot.arm.links)})
    if gravity_along_y(robot.gravity):
        values[symbol("g")] = float(robot.gravity[1])
    return values


@lru_cache(maxsize=8)
def _planar_terms(n: int, gravity: tuple[float, float, float]) -> tuple[sp.ImmutableMatrix, ...]:
    """Return (M, B, C, G) of the symbolic planar arm of n links under ``gravity``.

    They depend on n and gravity alone (every arm of n links shares them, with its own
    values), so the last 8 asked for are kept, immutable; each derivation copies them.
    """
    M, G = _planar(n, gravity)
    masses = parameter_symbols(n)["m"]
    B, C = christoffel(M, q_symbols(n), lambda e: _group_by_mass(e, masses))
    return tuple(sp.ImmutableMatrix(t) for t in (M, B, C, G))


def _derive_arm(robot: Robot, values: dict[sp.Symbol, float]) -> Derivation:
    """Return the symbolic planar arm's derivation with ``values`` (:func:`_arm_values`)."""
    n = robot.arm.n
    gravity = tuple(float(x) for x in robot.gravity)
    M, B, C, G = (sp.Matrix(t) for t in _planar_terms(n, gravity))
    return Derivation(
        n=n,
        q=q_symbols(n),
        M=M,
        B=B,
        C=C,
        G=G,
        parameters=values,
        symbolic=True,
        robot_name=robot.name,
        gravity=gravity,
        source=robot.source,
    )


def _derive_urdf(robot: Robot, progress: Progress) -> Derivation:
    """Return the derivation of ``robot`` with its model's numbers (armature included)."""
    n, p = robot.n, len(pairs(robot.n))
    q = q_symbols(n)
    _, entries = explicit_polynomials(robot, progress)
    if progress is not None:
        progress("converting to sympy")
    flat = [sp.Integer(0) if e is None else to_sympy(e, q) for e in entries]
    cuts = (n * n, n * n + n * p, 2 * n * n + n * p)
    M = sp.Matrix(n, n, flat[: cuts[0]])
    B = sp.Matrix(n, p, flat[cuts[0] : cuts[1]])
    C = sp.Matrix(n, n, flat[cuts[1] : cuts[2]])
    G = sp.Matrix(flat[cuts[2] :])
    return Derivation(
        n=n,
        q=q,
        M=M,
        B=B,
        C=C,
        G=G,
        parameters={},
        symbolic=False,
        robot_name=robot.name,
        gravity=tuple(float(x) for x in robot.gravity),
        source=robot.source,
    )


def derive(
    robot: object,
    *,
    symbolic: bool | None = None,
    progress: Progress = None,
    use_cache: bool = True,
) -> Derivation:
    """Derive the closed form of ``robot``; the last :data:`KEPT` are kept in memory.

    Kept by the robot's model digest (:func:`armdyn.robot.digest.model_digest`), its kind
    (planar parameters, DH table, URDF: their symbols differ) and ``symbolic``; each call
    gets matrices of its own, named for its robot.

    Args:
        robot: A Robot or anything :func:`armdyn.load` takes.
        symbolic: Symbolic parameters (L, r, m, Izz, g; for DH tables a, d, m, rx …, g),
            only for arms from parameters files; ``None``: symbolic for planar arms and DH
            tables of up to DH_SYMBOLIC_MAX joints, the URDF's numbers otherwise.
        progress: Called with a message at each step of a long derivation.
        use_cache: Reuse a kept derivation (False: derive again; it is kept either way).

    Raises:
        ModelError: ``symbolic=True`` for a robot without parameters, or an unsupported joint.
    """
    robot = robot if isinstance(robot, Robot) else load(robot)
    require_fixed_base(robot)  # a floating base has no symbolic derivation
    has_params = robot.arm is not None or robot.dh is not None
    if symbolic is None:
        symbolic = robot.arm is not None or (robot.dh is not None and robot.n <= DH_SYMBOLIC_MAX)
    if symbolic and not has_params:
        raise ModelError(
            f"{robot.source}: symbolic parameters need an arm from a parameters "
            "file; a URDF robot derives with its own numbers",
            value=robot.source,
            allowed="a parameters file (.toml/.yaml/.json)",
        )
    kind = "planar" if robot.arm is not None else "dh" if robot.dh is not None else "urdf"
    key = (model_digest(robot, kind), symbolic)
    if progress is not None:
        progress(f"deriving the closed form of {shown(robot.name)} (n = {robot.n})")
        if use_cache and key in _DERIVED:
            progress("the same derivation was kept in memory from an earlier one")
    kept = _DERIVED.get(key, lambda: _derived(robot, symbolic, progress), reuse=use_cache)
    own = _matrices(kept, sp.Matrix)
    return replace(
        own, parameters=dict(kept.parameters), robot_name=robot.name, source=robot.source
    )


def _matrices(d: Derivation, kind: type) -> Derivation:
    """Return ``d`` with its M, B, C, G made matrices of ``kind`` (copies)."""
    return replace(d, **{term: kind(getattr(d, term)) for term in "MBCG"})


def forget() -> None:
    """Drop every kept derivation (for timing a cold one)."""
    _DERIVED.clear()
    _planar_terms.cache_clear()


def _derived(robot: Robot, symbolic: bool, progress: Progress) -> Derivation:
    """Return the derivation of ``robot`` (its matrices kept immutable)."""
    if robot.dh is not None:
        result = derive_dh(robot) if symbolic else _derive_urdf(robot, progress)
    elif symbolic:
        result = _derive_arm(robot, _arm_values(robot))
    else:
        result = _derive_urdf(robot, progress)
    return _matrices(result, sp.ImmutableMatrix)
