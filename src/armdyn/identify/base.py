"""Base parameters: the combinations of the standard parameters that the torques determine.

Some columns of Y are zero at every motion (a parameter that moves nothing) and others are
linear combinations of the rest (ZZ1 and the parameters of the links it carries turn
together), so π is not identifiable, but β = K π is, with β's columns of Y a basis
(Gautier, *Numerical calculation of the base inertial parameters of robots*, 1991).

Found numerically: W, Y stacked at :data:`SAMPLES` random samples (fixed seed: positions
uniform within the joint limits, or in [−π, π] where a limit is infinite; velocities and
accelerations standard normal), replaced by its R-factor (:func:`r_factor`: the same
inner products of columns, so the same rank, choices and K, from a p × p matrix), then:

- The rank r, from a QR decomposition with column pivoting W P = Q R (``scipy.linalg.qr``):
  the number of |R_kk| above :data:`TOLERANCE` · |R_00|. For the arms shipped and
  example-robot-data's, |R_kk| / |R_00| is above 1e-2 before the gap and below 1e-14 after.
- r independent columns, chosen in Khalil's order of preference so that the result reads
  as his regrouping rules (Khalil, Dombre, *Modeling, Identification and Control of
  Robots*, 2002, § 12.5): link by link from the base, in a link XX, XY, XZ, YZ, ZZ, MX, MY
  before MZ, YY, M (those his rules regroup into others), the drive parameters last. A
  column is kept when its part orthogonal to the columns kept before it is above
  TOLERANCE · |R_00| (the rank's test); should that not give r columns, the pivoted QR's
  first r are used.
- K from W = W_independent K (least squares, exact up to rounding): β = K π, and
  Y π = Y_independent β for every sample.

Each base parameter is named for its independent standard parameter, with Khalil's suffix
R where others are regrouped into it (ZZ1R = ZZ1 + 0.64 M2 + …). Needs scipy
(``pip install "armdyn[identify]"``).
"""

from __future__ import annotations

import importlib
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from armdyn.errors import ArmdynError, ModelError
from armdyn.identify.parameters import INERTIAL, parameter_names
from armdyn.identify.regressor import regressor
from armdyn.robot.model import Robot, load

SAMPLES = 200  # random samples stacked, at least (and at least 10 rows per parameter)
SEED = 0
TOLERANCE = 1e-8  # rank: |R_kk| > TOLERANCE · |R_00|
ZERO = 1e-10  # coefficients below this are 0 (in the text; below 1e-12 in the matrix)
DIGITS = 9  # coefficients within ZERO of a number of this many decimals are shown as it
INSTALL = 'pip install "armdyn[identify]"'
PREFERENCE = ("XX", "XY", "XZ", "YZ", "ZZ", "MX", "MY", "MZ", "YY", "M")  # kept first
ROWS = 64  # rows added to an R-factor per LAPACK call (:func:`r_factor`)
PANEL = 8  # the block size of those calls


class MissingDependencyError(ArmdynError):
    """An optional library that a computation needs is not installed."""


def require(module: str, needs: str) -> Any:
    """Return the optional ``module``, or raise MissingDependencyError with the install hint.

    ``needs`` begins the message: "base parameters need" gives "base parameters need scipy,
    which is not installed; install it with pip install "armdyn[identify]"".
    """
    top = module.split(".")[0]
    try:
        return importlib.import_module(module)
    except ImportError:
        raise MissingDependencyError(
            f"{needs} {top}, which is not installed; install it with {INSTALL}", value=top
        ) from None


def _qr():
    linalg = require("scipy.linalg", "base parameters need")
    return linalg.qr, linalg.solve_triangular


def _lapack():
    return require("scipy.linalg.lapack", "identification needs").dtpqrt


def r_factor(*parts: np.ndarray) -> np.ndarray:
    """Return R (w × w, upper triangular) of the tall matrix A = [parts…]: AᵀA = RᵀR.

    The parts (rows,) or (rows, k) are A's columns side by side; R is accumulated
    :data:`ROWS` rows at a time by LAPACK's triangular-pentagonal QR (``dtpqrt``: the QR of
    [R; rows], 2 w² flops a row), so A is never copied whole and every BLAS call inside is
    small enough to run on one thread: the speed does not depend on BLAS threading or on
    other work on the machine. Rows of zeros pad R where A has fewer than w rows.

    Raises:
        MissingDependencyError: scipy is not installed.
    """
    tpqrt = _lapack()
    columns = [np.asarray(a, dtype=float).reshape(len(a), -1) for a in parts]
    count, width = len(columns[0]), sum(a.shape[1] for a in columns)
    R = np.zeros((width, width), order="F")
    panel = min(PANEL, width)
    for first in range(0, count, ROWS):
        block = np.asfortranarray(np.hstack([a[first : first + ROWS] for a in columns]))
        R, _, _, info = tpqrt(0, panel, R, block, overwrite_a=1, overwrite_b=1)
        if info != 0:  # pragma: no cover - LAPACK's argument check
            raise ArmdynError(f"dtpqrt failed (info {info})")
    return np.triu(R)


@dataclass(frozen=True, eq=False)
class BaseParameters:
    """The base parameters β = K π of a robot, each a combination of standard parameters.

    Attributes:
        names: The r base parameters' names (ZZ2R; M3 when nothing is regrouped into it).
        combinations: Each as text, ``"ZZ2 + 0.425 MX3 - 0.180625 M3"``.
        matrix: K, (r, p): β = K π.
        independent: The standard parameters' indices that β's columns of Y are (sorted).
        standard: The names of the p standard parameters.
    """

    names: tuple[str, ...]
    combinations: tuple[str, ...]
    matrix: np.ndarray
    independent: tuple[int, ...]
    standard: tuple[str, ...]

    def __post_init__(self) -> None:
        """Check the sizes and that K is the identity on the independent parameters."""
        r = len(self.names)
        if self.matrix.shape != (r, len(self.standard)):
            raise ValueError(f"matrix {self.matrix.shape}; ({r}, {len(self.standard)}) fits")
        if len(self.combinations) != r or len(self.independent) != r:
            raise ValueError("names, combinations and independent differ in length")
        if list(self.independent) != sorted(set(self.independent)):
            raise ValueError(f"independent {self.independent} is not sorted and unique")
        if not np.array_equal(self.matrix[:, list(self.independent)], np.eye(r)):
            raise ValueError("matrix is not the identity on the independent parameters")

    def values(self, pi: Any) -> np.ndarray:
        """Return β = K π of standard parameters π (p,)."""
        return self.matrix @ np.asarray(pi, dtype=float)

    def columns(self, Y: np.ndarray) -> np.ndarray:
        """Return the base regressor, the independent columns of Y: Y π = Y_base β."""
        return np.asarray(Y)[:, list(self.independent)]


def _magnitude(c: float) -> str:
    """Return |c| as text: rounded to DIGITS decimals where that is exact to ZERO."""
    rounded = round(c, DIGITS)
    if abs(c - rounded) <= ZERO:
        return f"{abs(rounded):.{DIGITS}f}".rstrip("0").rstrip(".")
    return f"{abs(c):.12g}"


def combination(row: np.ndarray, names: tuple[str, ...], first: int) -> str:
    """Return ``"ZZ2 + 0.425 MX3 - …"``: names[first] then the other terms of ``row``."""
    parts = [names[first]]
    for j, c in enumerate(row):
        if j == first or abs(c) < ZERO:
            continue
        sign = "-" if c < 0 else "+"
        magnitude = _magnitude(float(c))
        parts.append(f"{sign} {names[j]}" if magnitude == "1" else f"{sign} {magnitude} {names[j]}")
    return " ".join(parts)


def _random_samples(model: Any, count: int, rng: np.random.Generator):
    lower, upper = np.array(model.lowerPositionLimit), np.array(model.upperPositionLimit)
    bounded = np.isfinite(lower) & np.isfinite(upper) & (upper > lower)
    lower, upper = np.where(bounded, lower, -math.pi), np.where(bounded, upper, math.pi)
    q = lower + (upper - lower) * rng.random((count, model.nq))
    return q, rng.standard_normal((count, model.nv)), rng.standard_normal((count, model.nv))


def _priority(count: int, bodies: int) -> list[int]:
    """Return the standard parameters' indices in the order they are chosen independent."""
    rigid = len(INERTIAL) * bodies
    rank = {kind: k for k, kind in enumerate(PREFERENCE)}
    inertial = sorted(range(rigid), key=lambda i: (i // len(INERTIAL), rank[INERTIAL[i % 10]]))
    return inertial + list(range(rigid, count))


def _choose(W: np.ndarray, order: list[int], rank: int, scale: float) -> list[int] | None:
    """Return the first ``rank`` columns of W, in ``order``, independent of those before.

    A column is independent when its part orthogonal to the columns chosen before it
    (Gram–Schmidt, twice) has a norm above TOLERANCE · ``scale`` (|R_00| of the rank's
    QR), the rank's own test. None when fewer than ``rank`` are.
    """
    basis = np.zeros((W.shape[0], rank))
    chosen: list[int] = []
    for j in order:
        if len(chosen) == rank:
            break
        c = W[:, j]
        for _ in range(2):
            c = c - basis @ (basis.T @ c)
        residual = float(np.linalg.norm(c))
        if residual > TOLERANCE * scale:
            basis[:, len(chosen)] = c / residual
            chosen.append(j)
    return sorted(chosen) if len(chosen) == rank else None


def base_parameters(
    robot: Any,
    friction: Any = (),
    armature: bool = False,
    *,
    samples: int | None = None,
    seed: int = SEED,
) -> BaseParameters:
    """Return the base parameters of ``robot`` (module docstring).

    Args:
        robot: A Robot or anything :func:`armdyn.load` takes.
        friction: Friction kinds enabled (see :func:`armdyn.identify.regressor.regressor`).
        armature: Whether the armature Ia is a parameter.
        samples: Random samples stacked (default: SAMPLES, or 10 rows per parameter).
        seed: Seed of the random samples.

    Raises:
        MissingDependencyError: scipy is not installed.
        ModelError: A robot with a floating base.
    """
    qr, solve_triangular = _qr()
    robot = robot if isinstance(robot, Robot) else load(robot)
    model = robot.model
    if model.nq != model.nv:
        raise ModelError(
            f"{robot.name}: has joints with nq != nv (a floating base); base parameters "
            "are found for fixed bases only",
            value=robot.name,
        )
    names = parameter_names(model, friction, armature)
    if samples is None:
        samples = max(SAMPLES, math.ceil(10 * len(names) / model.nv))
    q, qd, qdd = _random_samples(model, samples, np.random.default_rng(seed))
    W = r_factor(regressor(robot, q, qd, qdd, friction, armature).Y)  # same Gram matrix
    _, R, pivots = qr(W, mode="economic", pivoting=True)
    diagonal = np.abs(np.diag(R))
    rank = int(np.sum(diagonal > TOLERANCE * diagonal[0])) if diagonal.size else 0
    order = _priority(W.shape[1], model.njoints - 1)
    chosen = _choose(W, order, rank, float(diagonal[0])) if rank else []
    independent = chosen or sorted(int(i) for i in pivots[:rank])
    Q, Rk = np.linalg.qr(W[:, independent])  # W = W_independent K, by least squares
    K = solve_triangular(Rk, Q.T @ W)
    K[np.abs(K) < 1e-12] = 0.0
    K[:, independent] = np.eye(rank)
    texts = tuple(combination(K[k], names, i) for k, i in enumerate(independent))
    labels = tuple(names[i] + ("R" if " " in text else "") for i, text in zip(independent, texts))
    return BaseParameters(labels, texts, K, tuple(independent), names)
