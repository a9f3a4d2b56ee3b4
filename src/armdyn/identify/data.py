"""The DATA of ``armdyn identify``: a measured motion, read and checked.

A CSV file with a header (``t``, ``q1…``, optional ``qd1…`` and ``qdd1…``, ``tau1…``;
joint names may replace the numbers: ``q_panda_joint1``) or an .npz file (arrays ``t``,
``q``, ``tau``, optional ``qd``, ``qdd``, one column per joint), in SI units. Rows are in
time order; non-uniform sampling and repeated timestamps are allowed. Joints the CSV
leaves out are locked at 0 (:attr:`Data.locked`). Read like every user file: bounded in
bytes (:data:`~armdyn.limits.MAX_DATA_FILE_BYTES`), rows and cell length; a CSV must be
UTF-8 text (a byte-order mark and CRLF line ends are accepted, a NUL byte is refused as
binary); an .npz is loaded without pickles, holds only the arrays named above, and its
members' sizes and .npy headers (real numbers, a shape that fits the member) are checked
before anything is decompressed (:func:`_npz_members`).
"""

from __future__ import annotations

import io
import math
import re
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from armdyn.errors import InputFileError, near_names
from armdyn.limits import MAX_DATA_CELL_CHARS, MAX_DATA_FILE_BYTES, MAX_DATA_ROWS, clip

KINDS = ("q", "qd", "qdd", "tau")
ARRAYS = ("t", *KINDS)  # the arrays of an .npz
_COLUMN = re.compile(r"^(qdd|qd|q|tau)(?:(\d{1,4})|_(.+))$", re.S)


class DataError(InputFileError):
    """A DATA file that is malformed: a bad cell, a missing column, time running backwards."""


@dataclass(frozen=True, eq=False)
class Data:
    """A measured motion of the joints ``joints``, samples in time order.

    Attributes:
        source: The file it was read from.
        joints: The joints measured, in the robot's order.
        locked: The robot's joints the data leaves out (locked at 0).
        t: Times, (count,) [s], non-decreasing.
        q: Positions, (count, m) [rad or m].
        qd: Velocities, (count, m), or None when not measured.
        qdd: Accelerations, (count, m), or None when not measured.
        tau: Joint torques, (count, m) [N·m or N].
    """

    source: str
    joints: tuple[str, ...]
    locked: tuple[str, ...]
    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray | None
    qdd: np.ndarray | None
    tau: np.ndarray

    def __post_init__(self) -> None:
        """Check that every series has a row per time and a column per joint measured."""
        shape = (self.t.shape[0], len(self.joints))
        for name in ("q", "qd", "qdd", "tau"):
            value = getattr(self, name)
            if value is not None and value.shape != shape:
                raise ValueError(f"{name} has shape {value.shape}; {shape} fits t and joints")

    @property
    def count(self) -> int:
        """The number of samples."""
        return int(self.t.shape[0])


def _fail(source: str, message: str, value: Any = None) -> DataError:
    return DataError(f"{source}: {message}", value=value)


def _joint(source: str, label: str, index: str | None, name: str | None, joints) -> str:
    if index is not None:
        if not 1 <= int(index) <= len(joints):
            raise _fail(source, f"column '{label}': no joint {int(index)}; 1 … {len(joints)}")
        return joints[int(index) - 1]
    if name not in joints:
        hint = near_names(name, joints)
        raise _fail(source, f"column '{clip(label)}': no joint '{clip(name)}'{hint}", name)
    return name


def _csv(source: str, text: str, joints: tuple[str, ...]) -> tuple[list, np.ndarray]:
    lines = text.splitlines()
    if not lines or not lines[0].strip():
        raise _fail(source, "no header line; t, q1…, tau1… are required")
    header = [cell.strip() for cell in lines[0].split(",")]
    columns: list[tuple[str, str] | None] = []
    for label in header:
        if len(label) > MAX_DATA_CELL_CHARS:
            raise _fail(source, f"header: a column name of {len(label)} characters")
        match = _COLUMN.match(label)
        if label == "t":
            columns.append(None)
        elif match:
            columns.append((match[1], _joint(source, label, match[2], match[3], joints)))
        else:
            allowed = "t, q1…, qd1…, qdd1…, tau1… or q_NAME…"
            raise _fail(source, f"header: unknown column '{clip(label)}'; {allowed}", label)
    if columns.count(None) != 1:
        raise _fail(source, "header: one column 't' is required")
    seen = [c for c in columns if c is not None]
    for c in seen:
        if seen.count(c) > 1:
            raise _fail(source, f"header: column {c[0]} of joint {c[1]} is given twice")
    rows, width = [], len(header)
    for number, line in enumerate(lines[1:], start=2):
        if not line.strip():
            continue
        if len(rows) >= MAX_DATA_ROWS:
            raise _fail(source, f"more than {MAX_DATA_ROWS} rows")
        cells = line.split(",")
        if len(cells) != width or len(line) > width * (MAX_DATA_CELL_CHARS + 1):
            raise _fail(source, f"row {number}: {len(cells)} cells; the header has {width}")
        try:
            rows.append([float(cell) for cell in cells])
        except ValueError:
            k = next(k for k, c in enumerate(cells) if not _is_number(c))
            where = f"row {number}, column '{clip(header[k])}'"
            raise _fail(source, f"{where}: '{clip(cells[k].strip())}' is not a number") from None
    values = np.array(rows, dtype=float).reshape(len(rows), width)
    bad = np.argwhere(~np.isfinite(values))
    if bad.size:
        row, col = bad[0]
        raise _fail(
            source, f"row {row + 2}, column '{header[col]}': not finite ({values[row, col]})"
        )
    return columns, values


def _is_number(cell: str) -> bool:
    try:
        float(cell)
    except ValueError:
        return False
    return True


def _from_csv(source: str, text: str, joints: tuple[str, ...]) -> dict[str, Any]:
    columns, values = _csv(source, text, joints)
    present = [j for j in joints if ("q", j) in columns]
    if not present:
        raise _fail(source, "no q column; q1… (or q_NAME…) are required")
    arrays: dict[str, Any] = {"t": values[:, columns.index(None)]}
    for kind in KINDS:
        have = [j for j in present if (kind, j) in columns]
        if kind in ("q", "tau") or have:
            missing = [j for j in present if j not in have]
            if missing:
                raise _fail(source, f"no {kind} column of joint {missing[0]}", missing[0])
            arrays[kind] = values[:, [columns.index((kind, j)) for j in present]]
    extra = [c for c in columns if c is not None and c[1] not in present]
    if extra:
        raise _fail(source, f"column {extra[0][0]} of joint {extra[0][1]} has no q column")
    arrays["joints"] = tuple(present)
    return arrays


def _npz_members(source: str, archive: zipfile.ZipFile) -> None:
    """Check an .npz's members from the zip directory and .npy headers, decompressing none.

    Every member must be one of :data:`ARRAYS`, the sizes the zip directory declares must
    sum to at most MAX_DATA_FILE_BYTES (a zip bomb is refused before it expands; a member
    that expands past its declared size fails its CRC when read), and each .npy header must
    declare real numbers (no pickled objects, no complex or text) whose shape fits the
    member's declared size (a header claiming a huge shape is refused before numpy
    allocates it).
    """
    infos = archive.infolist()
    total = sum(i.file_size for i in infos)
    if total > MAX_DATA_FILE_BYTES:
        raise _fail(
            source, f"its arrays would decompress to {total} bytes; at most {MAX_DATA_FILE_BYTES}"
        )
    for info in infos:
        key = info.filename.removesuffix(".npy")
        if key not in ARRAYS:
            allowed = ", ".join(ARRAYS)
            raise _fail(source, f"array '{clip(key)}' is not one of {allowed}", key)
        with archive.open(info) as member:
            version = np.lib.format.read_magic(member)
            if version not in ((1, 0), (2, 0)):
                raise _fail(source, f"array '{key}': .npy format version {version}; 1.0 or 2.0")
            read = (
                np.lib.format.read_array_header_1_0
                if version == (1, 0)
                else np.lib.format.read_array_header_2_0
            )
            shape, _, dtype = read(member)
        if dtype.hasobject:
            raise _fail(
                source, f"array '{key}' holds Python objects (a pickle); numbers are required", key
            )
        if dtype.kind not in "fiu":
            raise _fail(source, f"array '{key}' has dtype {dtype}; real numbers are required", key)
        size = math.prod(int(d) for d in shape) * dtype.itemsize
        if size > info.file_size:
            raise _fail(
                source,
                f"array '{key}' declares shape {tuple(shape)} ({size} bytes); its member "
                f"holds {info.file_size}",
                key,
            )


def _from_npz(source: str, raw: bytes, joints: tuple[str, ...]) -> dict[str, Any]:
    try:
        with zipfile.ZipFile(io.BytesIO(raw)) as archive:
            _npz_members(source, archive)
        with np.load(io.BytesIO(raw), allow_pickle=False) as npz:
            arrays = {k: np.asarray(npz[k]) for k in ARRAYS if k in npz}
    except (zipfile.BadZipFile, ValueError, OSError, EOFError, NotImplementedError) as exc:
        if isinstance(exc, DataError):
            raise
        raise _fail(source, f"not a readable .npz ({clip(str(exc))})") from None
    for key in ("t", "q", "tau"):
        if key not in arrays:
            raise _fail(source, f"no array '{key}'; t, q and tau are required", key)
    count, n = arrays["t"].shape[0] if arrays["t"].ndim == 1 else -1, len(joints)
    for key, a in arrays.items():
        shape = (count,) if key == "t" else (count, n)
        if a.shape != shape or a.dtype.kind not in "fiu":
            raise _fail(source, f"array '{key}' has shape {a.shape} ({a.dtype}); {shape} numbers")
        arrays[key] = a.astype(float)
    if count > MAX_DATA_ROWS:
        raise _fail(source, f"more than {MAX_DATA_ROWS} samples")
    for key, a in arrays.items():
        bad = np.argwhere(~np.isfinite(a))
        if bad.size:
            raise _fail(source, f"array '{key}', sample {bad[0][0]}: not finite", key)
    arrays["joints"] = joints
    return arrays


def read_data(path: str | Path, joints: tuple[str, ...] | list[str]) -> Data:
    """Read DATA (module docstring) for a robot with the joints ``joints`` (q's order).

    Raises:
        InputFileError: The file is missing, unreadable or too large.
        DataError: A bad header or cell, a NaN or inf, a missing column, an unknown joint,
            mismatched array lengths, or time running backwards.
    """
    from armdyn.files import read_user_bytes

    source, joints = str(path), tuple(joints)
    raw = read_user_bytes(path, max_bytes=MAX_DATA_FILE_BYTES)
    if source.lower().endswith(".npz"):
        arrays = _from_npz(source, raw, joints)
    else:
        if b"\x00" in raw:
            at = raw.index(b"\x00")
            raise _fail(source, f"a binary file (a NUL at byte {at}); CSV text is required")
        try:
            text = raw.decode("utf-8-sig")
        except UnicodeDecodeError as exc:
            raise _fail(source, f"not UTF-8 text (byte {exc.start})") from None
        arrays = _from_csv(source, text, joints)
    t = arrays["t"]
    back = np.flatnonzero(np.diff(t) < 0)
    if back.size:
        k = int(back[0]) + 1
        raise _fail(source, f"sample {k + 1}: time runs backwards ({t[k]} after {t[k - 1]})")
    if t.size < 2 or t[-1] <= t[0]:
        span = 0 if t.size < 2 else t[-1] - t[0]
        raise _fail(source, f"{t.size} samples over {span:g} s; 2 or more over a time span")
    present = arrays["joints"]
    return Data(
        source=source,
        joints=present,
        locked=tuple(j for j in joints if j not in present),
        t=t,
        q=arrays["q"],
        qd=arrays.get("qd"),
        qdd=arrays.get("qdd"),
        tau=arrays["tau"],
    )
