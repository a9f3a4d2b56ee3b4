"""Joint torques along a trajectory, split into M q̈, B[q̇q̇], C[q̇²] and G.

τ = M(q) q̈ + B(q)[q̇q̇] + C(q)[q̇²] + G(q) at every sample, from one batch of
:func:`armdyn.explicit_form` (the closed form where the robot has one). A trajectory file
(``armdyn torques ROBOT TRAJ``) is a ``.csv`` or ``.npy`` table, one row per sample:

- 3n columns q1…qn, qd1…qdn, qdd1…qdn (positions [rad or m], velocities, accelerations), or
- n + 1 columns t, q1…qn (time [s], strictly increasing; positions): q̇ and q̈ are then
  ``numpy.gradient(·, t, edge_order=2)`` applied once and twice (second-order central
  differences inside, second-order one-sided at both ends; at least 3 samples).

A ``.csv`` may have a header naming those columns (in any order); without one, and in a
``.npy`` (a 2-D float array), the columns are in the order above. Files are read through
:func:`armdyn.files.read_user_text` / :func:`armdyn.files.read_user_bytes` with a cap of
:data:`MAX_BYTES`, never unpickled.
"""

from __future__ import annotations

import io
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from armdyn.dynamics.base import ENGINE_NAMES
from armdyn.dynamics.engines import explicit_form
from armdyn.dynamics.form import as_samples, pair_index
from armdyn.errors import ConfigurationError, InputFileError, near_names
from armdyn.files import read_user_bytes, read_user_text
from armdyn.robot.model import Robot, load

MAX_BYTES = 512 * 2**20  # [B], largest trajectory file read
PARTS = ("tau", "M_qdd", "B_qdqd", "C_qdsq", "G")  # column groups of a written result


@dataclass(frozen=True, eq=False)
class Torques:
    """Torques along a trajectory; every array has shape (N, n) (or (n,) for one sample).

    Attributes:
        q: Positions [rad or m].
        qd: Velocities [rad/s or m/s].
        qdd: Accelerations [rad/s² or m/s²].
        inertial: M(q) q̈ [N·m or N].
        coriolis: B(q)[q̇q̇] [N·m or N].
        centrifugal: C(q)[q̇²] [N·m or N].
        gravity_torque: G(q) [N·m or N].
        tau: The sum of the four [N·m or N].
        gravity: Gravity used [m/s²].
        engine: The engine that computed M, B, C, G ("pinocchio" or "closed-form").
    """

    q: np.ndarray  # [rad or m]
    qd: np.ndarray  # [rad/s or m/s]
    qdd: np.ndarray  # [rad/s² or m/s²]
    inertial: np.ndarray  # [N·m or N]
    coriolis: np.ndarray  # [N·m or N]
    centrifugal: np.ndarray  # [N·m or N]
    gravity_torque: np.ndarray  # [N·m or N]
    tau: np.ndarray  # [N·m or N]
    gravity: tuple[float, float, float]  # [m/s²]
    engine: str

    def __post_init__(self) -> None:
        """Check that every array has the shape of q, and the engine's name."""
        if self.engine not in ENGINE_NAMES:
            raise ValueError(f"engine {self.engine!r}; allowed: {', '.join(ENGINE_NAMES)}")
        shape = self.q.shape[:-1] + self.qd.shape[-1:]  # a floating base's q is nq wide
        for name in ("qd", "qdd", "inertial", "coriolis", "centrifugal", "gravity_torque", "tau"):
            if getattr(self, name).shape != shape:
                raise ValueError(f"{name} has shape {getattr(self, name).shape}, q {self.q.shape}")

    def table(self) -> np.ndarray:
        """Return (N, 5n): τ, M q̈, B[q̇q̇], C[q̇²], G side by side (the columns of PARTS)."""
        parts = (self.tau, self.inertial, self.coriolis, self.centrifugal, self.gravity_torque)
        return np.hstack([np.atleast_2d(p) for p in parts])


def torques(
    robot: object, q: object, qd: object, qdd: object, *, workers: int | None = None
) -> Torques:
    """Return τ and its split at every sample of (q, q̇, q̈).

    Args:
        robot: A Robot or anything :func:`armdyn.load` takes.
        q: Positions, (n,) or (N, n) [rad or m].
        qd: Velocities of the same shape.
        qdd: Accelerations of the same shape.
        workers: Workers of the batch (see :func:`armdyn.explicit_form`).

    Raises:
        ConfigurationError: Shapes that differ or are not (n,) / (N, n); values not finite.
    """
    robot = robot if isinstance(robot, Robot) else load(robot)
    n = robot.n  # nv; a floating base's q has nq = nv + 1 values (its quaternion)
    q = as_samples("q", q, robot.model.nq)
    qd, qdd = (as_samples(k, v, n) for k, v in (("qd", qd), ("qdd", qdd)))
    if not q.shape[:-1] == qd.shape[:-1] == qdd.shape[:-1]:
        raise ConfigurationError(
            f"q, qd and qdd have shapes {q.shape}, {qd.shape}, "
            f"{qdd.shape}; the same shape is required",
            value=(q.shape, qd.shape, qdd.shape),
        )
    Q, QD, QDD = (np.atleast_2d(a) for a in (q, qd, qdd))
    form = explicit_form(robot, Q, workers=workers)
    j, k = pair_index(n)
    products = QD[:, j] * QD[:, k]  # [q̇q̇], (N, n(n−1)/2)
    inertial = np.einsum("sij,sj->si", form.M, QDD)
    coriolis = np.einsum("sip,sp->si", form.B, products)
    centrifugal = np.einsum("sij,sj->si", form.C, QD * QD)
    G = np.array(form.G, dtype=float)
    tau = inertial + coriolis + centrifugal + G
    one = q.ndim == 1
    arrays = [a[0] if one else a for a in (inertial, coriolis, centrifugal, G, tau)]
    return Torques(
        q, qd, qdd, *arrays, gravity=tuple(float(x) for x in robot.gravity), engine=form.engine
    )


def _header_columns(names: list[str], n: int, source: str) -> tuple[list[str], list[str]]:
    """Return (names, the allowed layout they match), or raise InputFileError."""
    qs = [f"q{i}" for i in range(1, n + 1)]
    full = qs + [f"qd{i}" for i in range(1, n + 1)] + [f"qdd{i}" for i in range(1, n + 1)]
    timed = ["t"] + qs
    for layout in (full, timed):
        if sorted(names) == sorted(layout) and len(set(names)) == len(names):
            return names, layout
    allowed = set(full) | set(timed)
    for name in names:
        if name not in allowed:
            hint = near_names(name, sorted(allowed))
            raise InputFileError(
                f"{source}: column '{name[:40]}' is not allowed{hint}; "
                f"{', '.join(full)} or t, {', '.join(qs)} are",
                value=name[:40],
                allowed=full + timed,
            )
    raise InputFileError(
        f"{source}: columns {', '.join(names)[:120]} are not a full set; "
        f"{', '.join(full)} or t, {', '.join(qs)} are required",
        value=names,
        allowed=[full, timed],
    )


def _parse_csv(text: str, n: int, source: str) -> tuple[np.ndarray, list[str] | None]:
    """Return (table, header or None) of a CSV text."""
    lines = [line for line in text.splitlines() if line.strip()]
    if not lines:
        raise InputFileError(f"{source}: no samples; one row per sample is required", value=source)
    header = None
    first = [c.strip() for c in lines[0].split(",")]
    try:
        [float(c) for c in first]
    except ValueError:
        header, lines = first, lines[1:]
    rows = []
    for number, line in enumerate(lines, start=2 if header else 1):
        cells = line.split(",")
        try:
            rows.append([float(c) for c in cells])
        except ValueError:
            bad = next(c for c in cells if not _is_float(c))
            raise InputFileError(
                f"{source}: line {number}: '{bad.strip()[:40]}' is not a "
                "number; comma-separated numbers are allowed",
                value=bad.strip()[:40],
            ) from None
        if len(rows[-1]) != len(rows[0]):
            raise InputFileError(
                f"{source}: line {number} has {len(rows[-1])} columns, the "
                f"first row {len(rows[0])}; every row the same is required",
                value=len(rows[-1]),
                allowed=len(rows[0]),
            )
    return np.array(rows, dtype=float).reshape(len(rows), -1), header


def _is_float(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def read_trajectory(path: str | Path, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Return (q, q̇, q̈), each (N, n), of a trajectory file (see the module docstring).

    Raises:
        InputFileError: A file that cannot be read, of another type, with a wrong number or
            name of columns, a value that is not finite, or t not strictly increasing.
    """
    path = Path(path)
    source, suffix = str(path), path.suffix.lower()
    header = None
    if suffix == ".csv":
        table, header = _parse_csv(read_user_text(path, max_bytes=MAX_BYTES), n, source)
    elif suffix == ".npy":
        try:
            table = np.load(
                io.BytesIO(read_user_bytes(path, max_bytes=MAX_BYTES)), allow_pickle=False
            )
        except ValueError as exc:
            raise InputFileError(
                f"{source}: not a numpy array file ({exc}); a 2-D float .npy is allowed",
                value=source,
            ) from None
        if table.ndim != 2 or table.dtype.kind not in "fiu":
            raise InputFileError(
                f"{source}: holds a {table.ndim}-D {table.dtype} array; a "
                "2-D float array is allowed",
                value=str(table.dtype),
            )
        table = table.astype(float)
    else:
        raise InputFileError(
            f"{source}: '{suffix or path.name}' files are not read; .csv or .npy is allowed",
            value=suffix,
            allowed=[".csv", ".npy"],
        )
    if header is not None and len(header) != table.shape[1] and len(table):
        raise InputFileError(
            f"{source}: the header has {len(header)} names, the rows "
            f"{table.shape[1]} columns; as many names as columns are required",
            value=len(header),
            allowed=table.shape[1],
        )
    width = len(header) if header is not None else table.shape[1]
    if width not in (3 * n, n + 1):
        raise InputFileError(
            f"{source}: {width} columns; {3 * n} (q, qd, qdd) or {n + 1} "
            f"(t, q) are allowed for this {n}-joint robot",
            value=width,
            allowed=[3 * n, n + 1],
        )
    if header is not None:
        names, layout = _header_columns(header, n, source)
        table = table[:, [names.index(c) for c in layout]]
    if len(table) == 0:
        raise InputFileError(f"{source}: no samples; one row per sample is required", value=source)
    bad = np.argwhere(~np.isfinite(table))
    if len(bad):
        row, col = bad[0]
        raise InputFileError(
            f"{source}: sample {row + 1}, column {col + 1} is "
            f"{table[row, col]}; finite numbers are allowed",
            value=float(table[row, col]),
        )
    if width == 3 * n:
        return table[:, :n], table[:, n : 2 * n], table[:, 2 * n :]
    t, q = table[:, 0], table[:, 1:]
    if len(t) < 3:
        raise InputFileError(
            f"{source}: {len(t)} samples of t and q; at least 3 are required to differentiate",
            value=len(t),
            allowed=">= 3",
        )
    steps = np.diff(t)
    if np.any(steps <= 0):
        k = int(np.argmax(steps <= 0))
        raise InputFileError(
            f"{source}: t is not strictly increasing at sample {k + 2} "
            f"({t[k + 1]!r} after {t[k]!r}); strictly increasing times are "
            "required",
            value=float(t[k + 1]),
        )
    qd = np.gradient(q, t, axis=0, edge_order=2)
    return q, qd, np.gradient(qd, t, axis=0, edge_order=2)
