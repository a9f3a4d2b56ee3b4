"""The symbolic operational space J, Λ, p of a planar arm, in the course's notation.

The task frame is the tip, (L_n, 0, 0) in frame n: x = Σ L_k c_{1…k}, y = Σ L_k s_{1…k}
and, for ``xyphi``, φ = q1 + … + qn; J is the Jacobian of those rows (DESIGN.md,
Operational space). M and G come from :func:`armdyn.symbolic.derivation.derive`. Where the
task has as many rows as the arm has joints (m = n), Λ = J⁻ᵀ M J⁻¹ and p = J⁻ᵀ G in closed
form: adj(J)ᵀ M adj(J) / det(J)², products of sines and cosines written as sums
(sympy's TR8) and grouped by mass. Otherwise (m < n) Λ = (J M⁻¹ Jᵀ)⁻¹ is the inverse of
the symbolic J M⁻¹ Jᵀ as adjugate over determinant (:func:`_adjugate_form`), long (the
3-link arm's xy task: about 10,000 characters an entry) but right wherever it is regular.
Arms of up to :data:`OPSPACE_MAX_DOF` joints are derived.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from itertools import accumulate

import sympy as sp
from sympy.simplify.fu import TR8

from armdyn.errors import ModelError, near_names
from armdyn.robot.model import Robot, load
from armdyn.symbolic.derivation import derive
from armdyn.symbolic.formats import to_solution_syntax
from armdyn.symbolic.notation import parameter_symbols, q_symbols, symbol

TASK_ROWS = {"xy": (0, 1), "xyphi": (0, 1, 5)}  # rows of the 6-row frame Jacobian
TASK_LABELS = {"xy": ("x", "y"), "xyphi": ("x", "y", "φ")}
OPSPACE_TERMS = ("J", "Lambda", "p")
OPSPACE_MAX_DOF = 3  # joints of the largest arm derived (adjugate forms grow fast)

__all__ = [
    "OPSPACE_TERMS",
    "TASK_ROWS",
    "OpspaceDerivation",
    "derive_opspace",
    "opspace_name",
    "opspace_task",
]


@dataclass(frozen=True, eq=False)
class OpspaceDerivation:
    """J, Λ and p of a planar arm's tip for one task, in sympy.

    Attributes:
        n: Number of joints.
        task: ``xy`` or ``xyphi`` (m = 2 or 3 rows).
        J: Task Jacobian, m × n, ẋ = J q̇ [m or 1].
        Lambda: Task-space inertia, m × m [kg, kg·m, kg·m²].
        p: Task-space gravity force, m × 1 [N or N·m].
        closed: Whether Λ and p are in closed form (m = n) rather than adjugate over
            determinant of J M⁻¹ Jᵀ.
        parameters: {symbol: value} of the symbolic parameters.
        robot_name: The robot's name.
        gravity: Gravity used [m/s²].
        source: Where the robot came from.
    """

    n: int
    task: str
    J: sp.Matrix
    Lambda: sp.Matrix
    p: sp.Matrix
    closed: bool
    parameters: dict
    robot_name: str
    gravity: tuple[float, float, float]
    source: str

    @property
    def m(self) -> int:
        """Number of task rows."""
        return len(TASK_ROWS[self.task])

    @property
    def labels(self) -> tuple[str, ...]:
        """The task rows' names (x, y, φ)."""
        return TASK_LABELS[self.task]

    @property
    def g_symbolic(self) -> bool:
        """Whether p is written with the solution set's symbol g (gravity along y)."""
        return symbol("g") in self.parameters


def opspace_task(robot: Robot, task: str | None) -> str:
    """Return the task of a symbolic operational space of ``robot`` (None: ``xy``).

    Raises:
        ModelError: ``robot`` is not a planar arm from a parameters file (all joints free).
        ModelError: an unknown task, or one not defined symbolically (position, pose).
    """
    if robot.arm is None or robot.n != robot.arm.n:
        raise ModelError(
            f"{robot.source}: the symbolic operational space is for planar parameter files "
            "(.toml/.yaml/.json arms, no joint locked); allowed: a planar parameters file, "
            "or `armdyn opspace ROBOT --q …` for the numeric one",
            value=robot.source,
            allowed="a planar parameters file",
        )
    name = "xy" if task is None else task
    if name not in TASK_ROWS:
        raise ModelError(
            f"task '{name}'{near_names(str(name), TASK_ROWS)} is not derived symbolically; "
            f"allowed: {', '.join(TASK_ROWS)}",
            value=name,
            allowed=list(TASK_ROWS),
        )
    if len(TASK_ROWS[name]) > robot.n:
        fit = [t for t, r in TASK_ROWS.items() if len(r) <= robot.n]
        raise ModelError(
            f"{robot.source}: task {name} has {len(TASK_ROWS[name])} rows and the arm has "
            f"{robot.n} joint{'s' if robot.n > 1 else ''}: J M⁻¹ Jᵀ is singular everywhere; "
            f"allowed: {', '.join(fit) if fit else 'arms of at least 2 joints'}",
            value=name,
            allowed=fit,
        )
    if robot.n > OPSPACE_MAX_DOF:
        raise ModelError(
            f"{robot.source}: the symbolic operational space is derived for arms of up to "
            f"{OPSPACE_MAX_DOF} joints; this one has {robot.n}; allowed: `armdyn opspace` "
            "(numeric) for it",
            value=robot.n,
            allowed=f"1…{OPSPACE_MAX_DOF} joints",
        )
    return name


def task_jacobian(n: int, task: str) -> sp.Matrix:
    """Return the symbolic J (m × n) of the tip of a planar n-link arm for ``task``."""
    q = q_symbols(n)
    L = parameter_symbols(n)["L"]
    theta = list(accumulate(q))
    rows = [
        sum(L[k] * sp.cos(theta[k]) for k in range(n)),
        sum(L[k] * sp.sin(theta[k]) for k in range(n)),
    ]
    if task == "xyphi":
        rows.append(theta[-1])
    return sp.Matrix(rows).jacobian(q)


def _closed(J: sp.Matrix, M: sp.Matrix, G: sp.Matrix, masses) -> tuple[sp.Matrix, sp.Matrix]:
    """Return (Λ, p) = (J⁻ᵀ M J⁻¹, J⁻ᵀ G) of a square J, over det(J)² and det(J)."""
    det = sp.factor(tidy_trig(J.det()))
    adj = J.adjugate()
    top = adj.T * M * adj
    m = J.shape[0]
    Lambda = sp.zeros(m, m)
    for i in range(m):
        for j in range(i, m):
            Lambda[i, j] = Lambda[j, i] = sp.factor_terms(shortest(top[i, j], masses) / det**2)
    p = (adj.T * G).applyfunc(lambda e: sp.factor_terms(shortest(e, masses) / det))
    return Lambda, p


def shortest(expr: sp.Expr, masses) -> sp.Expr:
    """Return the shortest of a few equal forms of a trigonometric polynomial, by mass.

    Products of sines and cosines of the angle sums as they come (c1*c12*c2, as by hand),
    with sin² → 1 − cos² or cos² → 1 − sin² of each angle (the cancellations), or written
    as sums of sines and cosines (:func:`tidy_trig`). Every form is the same function.
    """
    expanded = sp.expand(expr)
    forms = [tidy_trig(expanded)]
    for kind, other in ((sp.sin, sp.cos), (sp.cos, sp.sin)):
        squares = {f**2: 1 - other(f.args[0]) ** 2 for f in expanded.atoms(kind)}
        forms.append(sp.expand(expanded.xreplace(squares)) if squares else expanded)
    grouped = [_by_mass(f, masses) for f in forms]
    return min(grouped, key=lambda f: len(to_solution_syntax(f, len(masses))))


def tidy_trig(expr: sp.Expr) -> sp.Expr:
    """Return expr with products of sines and cosines of angle sums written as sums."""
    return sp.expand(TR8(sp.expand(expr)))


def _by_mass(expr: sp.Expr, masses) -> sp.Expr:
    """Return expr as Σ (products of masses) × (…), each group's common factors pulled out."""
    parts = sp.collect(sp.expand(expr), masses, evaluate=False)
    return sum((key * sp.factor_terms(rest) for key, rest in parts.items()), sp.Integer(0))


def null_vector(J: sp.Matrix) -> sp.Matrix:
    """Return the cofactor vector c of an (n − 1) × n J: c_k = (−1)^k det(J without column k).

    J c = 0 (a row of J appended to J has determinant 0), and c ≠ 0 where J has full rank.
    """
    n = J.shape[1]
    return sp.Matrix(
        [(-1) ** k * J[:, [c for c in range(n) if c != k]].det() for k in range(n)]
    ).applyfunc(tidy_trig)


def _adjugate_form(J: sp.Matrix, M: sp.Matrix, G: sp.Matrix, masses):
    """Return (Λ, p) of a J of n − 1 rows, as adjugate over determinant.

    With A = J adj(M) Jᵀ = det(M) J M⁻¹ Jᵀ, Λ = det(M) adj(A) / det(A); by Cauchy–Binet and
    Jacobi's identity for the minors of adj(M), det(A) = det(M) cᵀ M c with c the null
    vector of J (:func:`null_vector`), so Λ = adj(A) / (cᵀ M c) and
    p = Λ J M⁻¹ G = adj(A) J adj(M) G / (det(M) cᵀ M c). cᵀ M c > 0 wherever J has full
    rank, so the form holds at every regular configuration.
    """
    adj_M = M.adjugate().applyfunc(lambda e: shortest(e, masses))
    det_M = shortest(M.det(method="berkowitz"), masses)
    c = null_vector(J)
    weight = sp.factor_terms(shortest((c.T * M * c)[0, 0], masses))
    A = J * adj_M * J.T  # as multiplied out by hand: shorter than expanded
    adj_A = A.adjugate()
    Lambda = adj_A.applyfunc(lambda e: e / weight)
    force = J * (adj_M * G)
    p = (adj_A * force).applyfunc(lambda e: e / (det_M * weight))
    return Lambda, p


@lru_cache(maxsize=8)
def _terms(
    n: int, gravity: tuple[float, ...], task: str, M: sp.ImmutableMatrix, G: sp.ImmutableMatrix
) -> tuple[sp.ImmutableMatrix, ...]:
    """Return (J, Λ, p) of the planar n-link arm (symbols only: shared by such arms, kept)."""
    J = task_jacobian(n, task)
    masses = parameter_symbols(n)["m"]
    closed = _closed if J.shape[0] == n else _adjugate_form
    Lambda, p = closed(J, M, G, masses)
    return tuple(sp.ImmutableMatrix(t) for t in (J, Lambda, p))


def derive_opspace(robot: object, task: str | None = None) -> OpspaceDerivation:
    """Derive J, Λ and p of the tip of a planar parameter arm symbolically.

    Args:
        robot: A Robot or anything :func:`armdyn.load` takes (a planar parameters file).
        task: ``xy`` (default) or ``xyphi``.

    Raises:
        ModelError: Not a planar parameter arm, or a task other than xy and xyphi.
    """
    robot = robot if isinstance(robot, Robot) else load(robot)
    task = opspace_task(robot, task)
    d = derive(robot)
    n = d.n
    J, Lambda, p = (
        sp.Matrix(t)
        for t in _terms(n, d.gravity, task, sp.ImmutableMatrix(d.M), sp.ImmutableMatrix(d.G))
    )
    m = J.shape[0]
    return OpspaceDerivation(
        n=n,
        task=task,
        J=J,
        Lambda=Lambda,
        p=p,
        closed=m == n,
        parameters=dict(d.parameters),
        robot_name=d.robot_name,
        gravity=d.gravity,
        source=d.source,
    )


def opspace_name(term: str, i: int, j: int = 0) -> str:
    """Return the name of an entry (0-based i, j): J12, Lambda21, p1."""
    return f"p{i + 1}" if term == "p" else f"{term}{i + 1}{j + 1}"
