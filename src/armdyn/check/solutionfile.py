"""Solution files (DESIGN.md): TOML, or JSON as ``armdyn derive --format json`` prints.

Keys M, B, C (arrays of arrays) and G (a flat array) of expression strings, each parsed by
:func:`armdyn.check.solution.parse_expression` (data, never code); ``robot``, ``gravity`` and
``parameters`` (derive's JSON) are ignored.
"""

from __future__ import annotations

import os
import tomllib
from pathlib import Path
from typing import Any

from armdyn.check.solution import Solution, SolutionEntry, parse_expression
from armdyn.dynamics.form import entry_name, pairs
from armdyn.errors import InputFileError, SolutionError, near_names
from armdyn.files import plural, read_user_text
from armdyn.limits import MAX_SOLUTION_FILE_BYTES, shown
from armdyn.robot.paramfile import json_load

TERMS = ("M", "B", "C", "G")
METADATA = ("robot", "gravity", "parameters")  # keys of derive's JSON, ignored


def _label(term: str, row: int, col: int | None, n: int) -> str:
    index = f"[{row + 1}]" + ("" if col is None else f"[{col + 1}]")
    return f"{term}{index} ({entry_name(term, row, col or 0, n)})"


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


def solution_from_dict(data: Any, n: int, *, source: str = "<python>") -> Solution:
    """Build a :class:`Solution` from parsed TOML (keys M, B, C, G) for an n-joint arm.

    Raises:
        SolutionError: Unknown or missing keys, wrong shapes, or a bad entry.
    """
    if not isinstance(data, dict):
        raise SolutionError(f"{source}: must be a table with keys M, B, C, G", value=source)
    for key in data:
        if key not in TERMS and key not in METADATA:
            raise SolutionError(
                f"{source}: unknown key {shown(key)}"
                f"{near_names(str(key)[:40], TERMS)}; "
                "allowed: M, B, C, G (and robot, gravity, parameters, which "
                "are ignored)",
                value=key,
                allowed=list(TERMS),
            )
    for key in TERMS:
        if key not in data:
            raise SolutionError(
                f"{source}: {key} is missing; M, B, C and G are required",
                value=key,
                allowed=list(TERMS),
            )
    entries = []
    cols = {"M": n, "B": len(pairs(n)), "C": n}
    for term in ("M", "B", "C"):
        for i, row in enumerate(_rows(data[term], term, n, cols[term], n, source)):
            for j, text in enumerate(row):
                expr = parse_expression(text, n, where=f"{source}: {_label(term, i, j, n)}")
                entries.append(
                    SolutionEntry(term, i, j, entry_name(term, i, j, n), str(text), expr)
                )
    G = data["G"]
    if not isinstance(G, list) or len(G) != n or any(isinstance(x, list) for x in G):
        got = f"{len(G)} items" if isinstance(G, list) else f"a {type(G).__name__}"
        raise SolutionError(
            f"{source}: G must be a flat array of {n} expressions for {n} joints; it has {got}",
            value="G",
            allowed=f"{n} expressions",
        )
    for i, text in enumerate(G):
        expr = parse_expression(text, n, where=f"{source}: {_label('G', i, None, n)}")
        entries.append(SolutionEntry("G", i, 0, entry_name("G", i, 0, n), str(text), expr))
    return Solution(source=source, n=n, entries=tuple(entries))


def read_solution(path: str | os.PathLike[str], n: int) -> Solution:
    """Read and parse a solution file for an n-joint arm.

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
    return solution_from_dict(data, n, source=str(path))
