"""Trajectory files of ``armdyn torques ROBOT TRAJ``: q, q̇, q̈ per sample.

A trajectory file is a ``.csv`` or ``.npy`` table, one row per sample:

- 3n columns q1…qn, qd1…qdn, qdd1…qdn (positions [rad or m], velocities, accelerations), or
- n + 1 columns t, q1…qn (time [s], strictly increasing; positions): q̇ and q̈ are then
  ``numpy.gradient(·, t, edge_order=2)`` applied once and twice (second-order central
  differences inside, second-order one-sided at both ends; at least 3 samples).

A floating base (DESIGN.md, "Floating-base robots") has nq position columns q1…q_nq (base
position, unit quaternion x, y, z, w, joints) and nv velocity and acceleration columns
qd1…qd_nv, qdd1…qdd_nv (base twist in the local frame, joints), or t then the nq positions:
v and v̇ then come from tangent vectors ``pinocchio.difference(q_i, q_j)`` at each sample,
put through numpy.gradient's weights (the same numbers for the joints); every
quaternion must have norm 1 within 1e-6. A ``.csv`` may have a header naming those
columns (in any order); without one, and in a ``.npy`` (a 2-D float array), the columns
are in the order above. Files are read through
:func:`armdyn.files.read_user_text` / :func:`armdyn.files.read_user_bytes` with a cap of
:data:`MAX_BYTES`, never unpickled.
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
import pinocchio as pin

from armdyn.dynamics.form import QUATERNION_TOL, first_bad_quaternion
from armdyn.errors import InputFileError, near_names
from armdyn.files import read_user_bytes, read_user_text
from armdyn.robot.model import Robot

MAX_BYTES = 512 * 2**20  # [B], largest trajectory file read


def _header_columns(
    names: list[str], n: int, source: str, nq: int | None = None
) -> tuple[list[str], list[str]]:
    """Return (names, the allowed layout they match), or raise InputFileError."""
    qs = [f"q{i}" for i in range(1, (nq or n) + 1)]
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


def _layout(robot: Robot | int) -> tuple[int, int, str]:
    """Return nq, nv and the words naming a robot's columns (for the column-count error)."""
    if isinstance(robot, int):
        return robot, robot, f"this {robot}-joint robot"
    nq, nv = robot.model.nq, robot.n
    if robot.base != "floating":
        return nq, nv, f"this {nv}-joint robot"
    what = (
        f"{robot.name}, a floating base: nq = {nq} positions (base x, y, z, quaternion x, y, "
        f"z, w, then {nq - 7} joints), nv = {nv} velocities and {nv} accelerations (base "
        f"twist, linear then angular in the base frame, then the joints)"
    )
    return nq, nv, what


def _gradient_weights(t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Return (a, b, c) with numpy.gradient(f, t, edge_order=2)[i] = Σ of them times f.

    Row i weighs f at the samples (i−1, i, i+1) inside, (0, 1, 2) at 0 and (N−3, N−2, N−1)
    at N−1 (numpy's second-order formulas for non-uniform steps).
    """
    h = np.diff(t)
    hs, hd = h[:-1], h[1:]
    a, b, c = np.empty((3, len(t)))
    a[1:-1] = -hd / (hs * (hs + hd))
    b[1:-1] = (hd - hs) / (hd * hs)
    c[1:-1] = hs / (hd * (hs + hd))
    d1, d2 = h[0], h[1]
    a[0], b[0], c[0] = (
        -(2 * d1 + d2) / (d1 * (d1 + d2)),
        (d1 + d2) / (d1 * d2),
        -d1 / (d2 * (d1 + d2)),
    )
    d1, d2 = h[-2], h[-1]
    a[-1], b[-1], c[-1] = (
        d2 / (d1 * (d1 + d2)),
        -(d1 + d2) / (d1 * d2),
        (2 * d2 + d1) / (d2 * (d1 + d2)),
    )
    return a, b, c


def lie_gradient(model: pin.Model, t: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Return v (N, nv) along q (N, nq) at the times t (N,) [s], differentiated on the group.

    At each sample the neighbours' tangent vectors ``pinocchio.difference(model, q_i, q_j)``
    (the sample's own is 0) take numpy.gradient's second-order weights
    (:func:`_gradient_weights`), so the joints' columns are numpy.gradient's and the
    base's twist is the local (body) velocity Pinocchio uses, never a quaternion's rate.
    """
    a, b, c = _gradient_weights(t)
    N = len(t)
    v = np.empty((N, model.nv))
    for i in range(N):
        lo = min(max(i - 1, 0), N - 3)  # the three samples of row i's formula
        step = [pin.difference(model, q[i], q[lo + m]) for m in range(3)]
        v[i] = a[i] * step[0] + b[i] * step[1] + c[i] * step[2]
    return v


def read_trajectory(
    path: str | Path, robot: Robot | int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Return (q, q̇, q̈) of a trajectory file: (N, nq), (N, nv), (N, nv) (module docstring).

    Args:
        path: The .csv or .npy file.
        robot: The robot (its nq, nv and base), or n for a fixed base of n joints.

    Raises:
        InputFileError: A file that cannot be read, of another type, with a wrong number or
            name of columns, a value that is not finite, a quaternion whose norm is not 1,
            or t not strictly increasing.
    """
    nq, n, what = _layout(robot)
    floating = nq != n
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
    if width not in (nq + 2 * n, nq + 1):
        raise InputFileError(
            f"{source}: {width} columns; {nq + 2 * n} (q, qd, qdd) or {nq + 1} "
            f"(t, q) are allowed for {what}",
            value=width,
            allowed=[nq + 2 * n, nq + 1],
        )
    if header is not None:
        names, layout = _header_columns(header, n, source, nq)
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
    timed = width == nq + 1
    if floating:
        _check_quaternions(table[:, 4:8] if timed else table[:, 3:7], source)
    if not timed:
        return table[:, :nq], table[:, nq : nq + n], table[:, nq + n :]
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
    if floating:
        qd = lie_gradient(robot.model, t, q)
    else:
        qd = np.gradient(q, t, axis=0, edge_order=2)
    return q, qd, np.gradient(qd, t, axis=0, edge_order=2)


def _check_quaternions(quat: np.ndarray, source: str) -> None:
    """Refuse the first sample whose base quaternion (x, y, z, w) is not of norm 1."""
    bad = first_bad_quaternion(quat)
    if bad is not None:
        row = quat[bad]
        raise InputFileError(
            f"{source}: sample {bad + 1}: the base's quaternion (x, y, z, w) = "
            f"({', '.join(f'{x:.9g}' for x in row)}) has norm {np.linalg.norm(row):.9g}; "
            f"a unit quaternion (norm 1 within {QUATERNION_TOL:g}) is required",
            value=tuple(float(x) for x in row),
            allowed="norm 1",
        )
