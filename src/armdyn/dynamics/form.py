"""The explicit-form type and the facts of its layout (DESIGN.md, "Conventions").

:class:`ExplicitForm` holds M, B, C, G at one configuration or a batch; :func:`pairs` is
the order of [q̇q̇]; :func:`entry_name` the entries' names (m12, 2b_123, b_122, G1); the
conversions between B, C and the Christoffel symbols b_ijk.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from armdyn.errors import ConfigurationError
from armdyn.files import plural
from armdyn.limits import shown
from armdyn.robot.model import Robot


@lru_cache(maxsize=None)
def pairs(n: int) -> tuple[tuple[int, int], ...]:
    """Return the 0-based pairs (j, k), j < k, in the order of [q̇q̇] (DESIGN.md)."""
    return tuple((j, k) for j in range(n) for k in range(j + 1, n))


@lru_cache(maxsize=None)
def pair_index(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Return the 0-based j and k of :func:`pairs` as two index arrays (shared, read-only)."""
    j = np.array([j for j, _ in pairs(n)], dtype=np.intp)
    k = np.array([k for _, k in pairs(n)], dtype=np.intp)
    j.setflags(write=False)
    k.setflags(write=False)
    return j, k


@dataclass(frozen=True, eq=False, slots=True)
class ExplicitForm:
    """The explicit-form terms at one configuration (shape (n,)) or a batch (N, n).

    Attributes:
        q: Joint configuration [rad or m], (n,) or (N, n).
        M: Mass matrix, (n, n) or (N, n, n) [kg·m²].
        B: Coriolis matrix of [q̇q̇], (n, n(n−1)/2) or (N, …) [kg·m²].
        C: Centrifugal matrix of [q̇²], (n, n) or (N, n, n) [kg·m²].
        G: Gravity torques, (n,) or (N, n) [N·m].
        gravity: Gravity vector used [m/s²].
        engine: Name of the engine that computed it ("pinocchio" or "closed-form").

    A batch's arrays need not be C-contiguous: from the closed-form engine they are views
    whose batch axis is last in memory (``np.ascontiguousarray`` gives a copy in C order
    where one is needed).
    """

    q: np.ndarray
    M: np.ndarray
    B: np.ndarray
    C: np.ndarray
    G: np.ndarray
    gravity: np.ndarray
    engine: str

    @property
    def n(self) -> int:
        """Number of joints."""
        return self.M.shape[-1]

    @property
    def pairs(self) -> tuple[tuple[int, int], ...]:
        """The 0-based pairs (j, k) of the columns of B."""
        return pairs(self.n)

    @property
    def batched(self) -> bool:
        """Whether the arrays carry a leading batch axis."""
        return self.M.ndim == 3

    def velocity_torques(self, qd: np.ndarray) -> np.ndarray:
        """Return B[q̇q̇] + C[q̇²] for joint velocities ``qd`` (shape of q)."""
        return velocity_torques(self.B, self.C, qd)

    def coriolis_matrix(self, qd: np.ndarray) -> np.ndarray:
        """Return the Christoffel matrix C(q, q̇) = Σ_k b_ijk q̇_k rebuilt from B and C."""
        return christoffel_matrix(self.B, self.C, qd)

    def christoffel(self) -> np.ndarray:
        """Return the symbols b[i, j, k] (…, n, n, n), symmetric in j and k."""
        return christoffel_from_bc(self.B, self.C)


_SET_Q, _SET_M, _SET_B, _SET_C, _SET_G, _SET_GRAVITY, _SET_ENGINE = (
    getattr(ExplicitForm, name).__set__ for name in ("q", "M", "B", "C", "G", "gravity", "engine")
)


def assemble(
    q: np.ndarray,
    M: np.ndarray,
    B: np.ndarray,
    C: np.ndarray,
    G: np.ndarray,
    gravity: np.ndarray,
    engine: str,
) -> ExplicitForm:
    """Return ``ExplicitForm(q, M, B, C, G, gravity, engine)``, made in half the time.

    For the engines' one-configuration calls: the object is the constructor's, its
    fields set through their slots instead of the frozen dataclass's ``object.__setattr__``.
    """
    form = object.__new__(ExplicitForm)
    _SET_Q(form, q)
    _SET_M(form, M)
    _SET_B(form, B)
    _SET_C(form, C)
    _SET_G(form, G)
    _SET_GRAVITY(form, gravity)
    _SET_ENGINE(form, engine)
    return form


def velocity_torques(B: np.ndarray, C: np.ndarray, qd: np.ndarray) -> np.ndarray:
    """Return B[q̇q̇] + C[q̇²]: the velocity-dependent torques [N·m]."""
    qd = np.asarray(qd, dtype=float)
    j, k = pair_index(C.shape[-1])
    prods = qd[..., j] * qd[..., k]
    return np.einsum("...ip,...p->...i", B, prods) + np.einsum("...ij,...j->...i", C, qd * qd)


def christoffel_from_bc(B: np.ndarray, C: np.ndarray) -> np.ndarray:
    """Rebuild b[..., i, j, k] from B (2 b_ijk, j < k) and C (b_ijj)."""
    n = C.shape[-1]
    j, k = pair_index(n)
    b = np.zeros(C.shape[:-2] + (n, n, n))
    diag = np.arange(n)
    b[..., diag, diag] = C
    b[..., j, k] = 0.5 * B
    b[..., k, j] = 0.5 * B
    return b


def christoffel_matrix(B: np.ndarray, C: np.ndarray, qd: np.ndarray) -> np.ndarray:
    """Return Pinocchio's C(q, q̇)[i, j] = Σ_k b_ijk q̇_k from the explicit-form B and C."""
    return np.einsum("...ijk,...k->...ij", christoffel_from_bc(B, C), np.asarray(qd, float))


QUATERNION_TOL = 1e-6  # a floating base's quaternion may have |norm − 1| up to this


def base_part(robot: Robot) -> str:
    """Return how q is laid out, for messages: the base's 7 values, then the joints."""
    if robot.base != "floating":
        return f"{plural(robot.n, 'joint')}"
    joints = robot.model.nq - 7
    return (
        f"a floating base, so nq = {robot.model.nq}: 7 for the base (position x, y, z; "
        f"quaternion x, y, z, w), then {plural(joints, 'joint')}"
    )


def as_configuration(robot: Robot, q: object) -> np.ndarray:
    """Return ``q`` as a float array of shape (nq,) or (N, nq), or raise ConfigurationError.

    nq is n for a fixed base; a floating base's q starts with the base's position and unit
    quaternion (x, y, z, w), whose norm must be 1 within :data:`QUATERNION_TOL`.
    """
    nq = robot.model.nq
    if _has_bool(q):
        raise ConfigurationError(
            f"q {shown(q)} holds True/False; joint angles [rad] or "
            f"positions [m] are allowed, {nq} numbers",
            value=q,
            allowed=f"{nq} numbers",
        )
    try:
        arr = np.asarray(q, dtype=float)
    except (TypeError, ValueError):
        raise ConfigurationError(
            f"q {shown(q)} is not numeric; {nq} numbers are allowed",
            value=q,
            allowed=f"{nq} numbers",
        ) from None
    if arr.ndim not in (1, 2) or arr.shape[-1] != nq:
        raise ConfigurationError(
            f"q has shape {arr.shape}; {robot.name} has {base_part(robot)}, so (nq,) = "
            f"({nq},) or (N, {nq}) is allowed",
            value=arr.shape,
            allowed=f"({nq},) or (N, {nq})",
        )
    if not np.all(np.isfinite(arr)):
        raise ConfigurationError(
            "q has a NaN or infinite entry; finite numbers are allowed",
            value=q,
            allowed="finite numbers",
        )
    if robot.base == "floating":
        check_quaternion(arr)
    return arr


def first_bad_quaternion(quat: np.ndarray) -> int | None:
    """Return the index of the first row of ``quat`` (N, 4) not of norm 1, or None."""
    off = np.abs(np.linalg.norm(quat, axis=1) - 1.0)
    bad = np.flatnonzero(~(off <= QUATERNION_TOL))
    return int(bad[0]) if bad.size else None


def check_quaternion(q: np.ndarray) -> None:
    """Refuse a floating base's q (…, nq) whose quaternion q[3:7] is not of norm 1."""
    quat = np.asarray(q)[..., 3:7].reshape(-1, 4)
    bad = first_bad_quaternion(quat)
    if bad is not None:
        row = quat[bad]
        where = f" (configuration {bad + 1})" if np.ndim(q) == 2 else ""
        raise ConfigurationError(
            f"the base's quaternion (x, y, z, w) = ({', '.join(f'{x:.9g}' for x in row)})"
            f"{where} has norm {np.linalg.norm(row):.9g}; a unit quaternion (norm 1 within "
            f"{QUATERNION_TOL:g}) is allowed",
            value=tuple(float(x) for x in row),
            allowed="norm 1",
        )


def _has_bool(q: object) -> bool:
    """Whether ``q`` is a bool array, or a list/tuple (of lists/tuples) holding a bool."""
    if isinstance(q, np.ndarray):
        return q.dtype == np.bool_
    if not isinstance(q, (list, tuple)):
        return isinstance(q, (bool, np.bool_))
    kinds = set(map(type, q))
    if list in kinds or tuple in kinds:  # rows of a batch
        rows = [x for x in q if isinstance(x, (list, tuple))]
        kinds |= set(map(type, itertools.chain.from_iterable(rows)))
    return bool(kinds & {bool, np.bool_})


def entry_name(term: str, i: int, col: int, n: int) -> str:
    """Return the name of an entry (0-based i, col): m12, 2b_123, b_122, G1."""
    if term == "M":
        return f"m{i + 1}{col + 1}" if n < 10 else f"m{i + 1},{col + 1}"
    if term == "B":
        j, k = pairs(n)[col]
        return f"2b_{i + 1}{j + 1}{k + 1}" if n < 10 else f"2b_{i + 1},{j + 1},{k + 1}"
    if term == "C":
        return f"b_{i + 1}{col + 1}{col + 1}" if n < 10 else f"b_{i + 1},{col + 1},{col + 1}"
    return f"G{i + 1}"


def as_samples(name: str, value: object, n: int) -> np.ndarray:
    """Return ``value`` as a finite float array (n,) or (N, n), a copy; else raise."""
    try:
        a = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise ConfigurationError(
            f"{name} is not an array of numbers; ({n},) or (N, {n}) numbers are allowed",
            value=name,
        ) from None
    if a.ndim not in (1, 2) or a.shape[-1] != n:
        raise ConfigurationError(
            f"{name} has shape {a.shape}; ({n},) or (N, {n}) is allowed",
            value=a.shape,
            allowed=f"({n},) or (N, {n})",
        )
    if not np.all(np.isfinite(a)):
        raise ConfigurationError(
            f"{name} holds a value that is not finite; finite numbers are allowed", value=name
        )
    return a
