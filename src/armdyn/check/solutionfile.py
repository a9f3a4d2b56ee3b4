"""Solution files (DESIGN.md): TOML, or JSON as ``armdyn derive --format json`` prints.

Any non-empty subset of the keys M, B, C, J, Lambda (arrays of arrays), G and p (flat
arrays) of expression strings, each parsed by :func:`armdyn.check.solution.parse_expression`
(data, never code); only the keys present are judged. J, Lambda and p are of the task
(``xy``: 2 rows, ``xyphi``: 3) given to the check, else the file's ``task``, else xy;
``robot``, ``gravity`` and ``parameters`` (derive's JSON) are ignored.
"""

from __future__ import annotations

import json
import os
import tomllib
from pathlib import Path
from typing import Any

from armdyn.check.solution import (
    ALL_TERMS,
    VECTORS,
    Solution,
    SolutionEntry,
    parse_expression,
    term_entry_name,
)
from armdyn.dynamics.form import pairs
from armdyn.errors import InputFileError, SolutionError, near_names
from armdyn.files import plural, read_user_text
from armdyn.limits import MAX_SOLUTION_FILE_BYTES, shown
from armdyn.robot.paramfile import json_load
from armdyn.symbolic.opspace import OPSPACE_TERMS, TASK_ROWS

TERMS = ALL_TERMS
METADATA = ("robot", "gravity", "parameters", "task")  # keys of derive's JSON, not judged


def _label(term: str, row: int, col: int | None, n: int) -> str:
    index = f"[{row + 1}]" + ("" if col is None else f"[{col + 1}]")
    return f"{term}{index} ({term_entry_name(term, row, col or 0, n)})"


def _rows(value: Any, term: str, rows: int, cols: int, n: int, src: str) -> list[list[Any]]:
    shape = f"{rows}×{cols}"
    what = (
        f"{src}: {term} must be {shape} ({plural(rows, 'row')} of "
        f"{plural(cols, 'expression')}) for {plural(n, 'joint')}"
    )
    if cols == 0 and value == []:
        return [[] for _ in range(rows)]
    if not isinstance(value, list) or len(value) != rows:
        got = plural(len(value), "row") if isinstance(value, list) else type(value).__name__
        raise SolutionError(f"{what}; it has {got}", value=term, allowed=shape)
    for i, row in enumerate(value):
        if not isinstance(row, list) or len(row) != cols:
            got = (
                plural(len(row), "entry", "entries")
                if isinstance(row, list)
                else f"a {type(row).__name__}"
            )
            raise SolutionError(f"{what}; row {term}[{i + 1}] has {got}", value=term, allowed=shape)
    return value


def _matrix(data: dict, term: str, rows: int, cols: int, n: int, src: str) -> list[SolutionEntry]:
    """Return the parsed entries of one matrix term (M, B, C, J, Lambda)."""
    out = []
    for i, row in enumerate(_rows(data[term], term, rows, cols, n, src)):
        for j, text in enumerate(row):
            expr = parse_expression(text, n, where=f"{src}: {_label(term, i, j, n)}")
            out.append(SolutionEntry(term, i, j, term_entry_name(term, i, j, n), str(text), expr))
    return out


def _vector(data: dict, term: str, rows: int, n: int, src: str) -> list[SolutionEntry]:
    """Return the parsed entries of one flat term (G, p)."""
    v = data[term]
    if not isinstance(v, list) or len(v) != rows or any(isinstance(x, list) for x in v):
        got = f"{len(v)} items" if isinstance(v, list) else f"a {type(v).__name__}"
        what = f"{n} joints" if term == "G" else f"{rows} task rows"
        raise SolutionError(
            f"{src}: {term} must be a flat array of {rows} expressions for {what}; it has {got}",
            value=term,
            allowed=f"{rows} expressions",
        )
    out = []
    for i, text in enumerate(v):
        expr = parse_expression(text, n, where=f"{src}: {_label(term, i, None, n)}")
        out.append(SolutionEntry(term, i, 0, term_entry_name(term, i, 0, n), str(text), expr))
    return out


def _task(data: dict, task: str | None, source: str) -> str:
    """Return the task of J, Lambda, p: ``task``, else the file's ``task``, else xy."""
    written = data.get("task")
    if written is not None and (not isinstance(written, str) or written not in TASK_ROWS):
        raise SolutionError(
            f"{source}: task {shown(written)} is not allowed; allowed: {', '.join(TASK_ROWS)}",
            value=written,
            allowed=list(TASK_ROWS),
        )
    if task is not None and task not in TASK_ROWS:
        raise SolutionError(
            f"task {shown(task)}{near_names(str(task), TASK_ROWS)} is not allowed for a "
            f"solution's J, Lambda, p; allowed: {', '.join(TASK_ROWS)}",
            value=task,
            allowed=list(TASK_ROWS),
        )
    if task is not None and written is not None and written != task:
        raise SolutionError(
            f"{source}: the file is for task {written} and the check for task {task}; "
            f"allowed: --task {written} (or the file's task = {json.dumps(task)})",
            value=task,
            allowed=[written],
        )
    return task or written or "xy"


def solution_from_dict(
    data: Any, n: int, *, source: str = "<python>", task: str | None = None
) -> Solution:
    """Build a :class:`Solution` from a parsed file: any non-empty subset of the terms.

    Args:
        data: The parsed TOML or JSON (keys among M, B, C, G, J, Lambda, p; ``robot``,
            ``gravity``, ``parameters`` and ``task`` besides).
        n: Number of joints.
        source: The file's name, for messages.
        task: The task of J, Lambda and p (``xy``: 2 rows, ``xyphi``: 3); None: the file's
            ``task`` key, else ``xy``.

    Raises:
        SolutionError: Unknown keys, none of the terms, wrong shapes, a task that is not
            allowed or differs from the file's, or a bad entry.
    """
    allowed = ", ".join(TERMS)
    if not isinstance(data, dict):
        raise SolutionError(
            f"{source}: must be a table with some of the keys {allowed}", value=source
        )
    for key in data:
        if key not in TERMS and key not in METADATA:
            raise SolutionError(
                f"{source}: unknown key {shown(key)}"
                f"{near_names(str(key)[:40], TERMS)}; "
                f"allowed: {allowed} (and {', '.join(METADATA)}, which are not judged)",
                value=key,
                allowed=list(TERMS),
            )
    if not any(key in data for key in TERMS):
        raise SolutionError(
            f"{source}: none of the keys {allowed}; a solution holds at least one of them",
            value=source,
            allowed=list(TERMS),
        )
    has_task = any(key in data for key in OPSPACE_TERMS)
    name = _task(data, task, source) if has_task or "task" in data else None
    m = len(TASK_ROWS[name]) if name else 0
    if m > n:
        raise SolutionError(
            f"{source}: task {name} has {m} rows and the arm has {n} joints: J M⁻¹ Jᵀ is singular "
            "everywhere; allowed: "
            + (", ".join(t for t, r in TASK_ROWS.items() if len(r) <= n) or "none"),
            value=name,
            allowed=[t for t, r in TASK_ROWS.items() if len(r) <= n],
        )
    shapes = {"M": (n, n), "B": (n, len(pairs(n))), "C": (n, n), "J": (m, n), "Lambda": (m, m)}
    entries: list[SolutionEntry] = []
    for term in TERMS:
        if term not in data:
            continue
        if term in VECTORS:
            entries += _vector(data, term, n if term == "G" else m, n, source)
        else:
            entries += _matrix(data, term, *shapes[term], n, source)
    return Solution(source=source, n=n, entries=tuple(entries), task=name if has_task else None)


def read_solution(path: str | os.PathLike[str], n: int, *, task: str | None = None) -> Solution:
    """Read and parse a solution file for an n-joint arm (``task``: of J, Lambda, p).

    TOML, or JSON for a ``.json`` file (what ``armdyn derive --format json`` prints), read
    through :func:`armdyn.files.read_user_text` (a regular file of at most
    MAX_SOLUTION_FILE_BYTES); duplicate keys are refused in both.

    Raises:
        InputFileError: The file is missing, unreadable, too large or malformed.
        SolutionError: Unknown or missing keys, wrong shapes, or a bad entry.
    """
    path = Path(path)
    if not path.is_dir() and path.suffix.lower() not in (".toml", ".json"):
        raise InputFileError(
            f"{path}: unknown kind of solution file '{path.suffix}'; allowed: .toml, .json",
            value=str(path),
            allowed=[".toml", ".json"],
        )
    text = read_user_text(path, max_bytes=MAX_SOLUTION_FILE_BYTES)
    kind = "JSON" if path.suffix.lower() == ".json" else "TOML"
    try:
        data = json_load(text) if kind == "JSON" else tomllib.loads(text)
    except RecursionError:
        raise InputFileError(
            f"{path}: malformed {kind}: nested too deeply", value=str(path)
        ) from None
    except (ValueError, tomllib.TOMLDecodeError) as exc:
        detail = " ".join(str(exc).split())[:200]
        raise InputFileError(f"{path}: malformed {kind}: {detail}", value=str(path)) from None
    return solution_from_dict(data, n, source=str(path), task=task)
