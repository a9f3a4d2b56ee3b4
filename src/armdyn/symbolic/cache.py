"""On-disk cache of derivations, so a second ``derive`` of the same robot is fast.

Folder: ``$ARMDYN_CACHE_DIR``, else ``$XDG_CACHE_HOME/armdyn``, else ``~/.cache/armdyn``.
Key: a SHA-256 of the robot's URDF text (an arm's parameters), its gravity, whether
symbolic, armdyn's version and this format's version. Expressions are stored as JSON
trees of a few node kinds (Add, Mul, Pow, cos, sin, symbols, integers, rationals,
floats) and rebuilt by a reader
that knows only those: nothing is ever evaluated. An unreadable or stale entry is ignored
and derived again; a cache folder that cannot be written is skipped silently.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Callable
from typing import Any

import sympy as sp

from armdyn.util import cache_dir

FORMAT = 1
_FUNCS = {"cos": sp.cos, "sin": sp.sin}
_OPS = {"Add": sp.Add, "Mul": sp.Mul, "Pow": sp.Pow}


def key(robot: Any, symbolic: bool) -> str:
    """Return the cache key of a robot's derivation."""
    from armdyn import __version__

    # An arm's parameters fix its URDF; hashing them avoids generating the URDF text.
    what = repr(robot.arm) if robot.arm is not None else robot.urdf
    text = json.dumps({"robot": what, "gravity": [float(x) for x in robot.gravity],
                       "symbolic": bool(symbolic), "version": __version__, "format": FORMAT})
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def encode(expr: sp.Expr, memo: dict | None = None) -> Any:
    """Return a JSON tree of ``expr``; raise ValueError for a node kind it does not know."""
    if memo is not None:
        if expr not in memo:
            memo[expr] = _encode(expr, memo)
        return memo[expr]
    return _encode(expr, None)


def _encode(expr: sp.Expr, memo: dict | None) -> Any:
    if isinstance(expr, sp.Symbol):
        return ["S", expr.name]
    if isinstance(expr, sp.Integer):
        return ["I", str(int(expr))]
    if isinstance(expr, sp.Rational):
        return ["R", str(expr.p), str(expr.q)]
    if isinstance(expr, sp.Float):
        return ["F", repr(float(expr))]
    if expr is sp.pi:
        return ["pi"]
    for name, op in _OPS.items():
        if isinstance(expr, op):
            return [name, *[encode(a, memo) for a in expr.args]]
    for name, func in _FUNCS.items():
        if isinstance(expr, func):
            return [name, encode(expr.args[0], memo)]
    raise ValueError(f"cannot cache {type(expr).__name__}")


def decode(tree: Any, memo: dict | None = None) -> sp.Expr:
    """Rebuild an expression from :func:`encode`'s tree; raise ValueError on anything else."""
    if not isinstance(tree, list) or not tree or not isinstance(tree[0], str):
        raise ValueError("malformed cache node")
    if memo is None or tree[0] in ("Add", "Mul"):
        return _decode(tree, memo)
    leaf = json.dumps(tree)
    if leaf not in memo:
        memo[leaf] = _decode(tree, memo)
    return memo[leaf]


def _decode(tree: list, memo: dict | None) -> sp.Expr:
    from armdyn.symbolic.notation import symbol

    kind, args = tree[0], tree[1:]
    if kind == "S" and len(args) == 1 and isinstance(args[0], str):
        try:
            return symbol(args[0])
        except KeyError:
            return sp.Symbol(args[0])
    if kind == "I" and len(args) == 1:
        return sp.Integer(int(args[0]))
    if kind == "R" and len(args) == 2:
        return sp.Rational(int(args[0]), int(args[1]))
    if kind == "F" and len(args) == 1:
        return sp.Float(float(args[0]))
    if kind == "pi" and not args:
        return sp.pi
    if kind in ("Add", "Mul") and len(args) >= 2:
        # Written by encode in sympy's canonical order: rebuilt as is, not re-evaluated.
        return _OPS[kind]._from_args([decode(a, memo) for a in args])
    if kind == "Pow" and len(args) == 2:
        return sp.Pow(decode(args[0], memo), decode(args[1], memo))
    if kind in _FUNCS and len(args) == 1:
        return _FUNCS[kind](decode(args[0], memo))
    raise ValueError(f"unknown cache node {kind!r}")


def _matrix(rows: list[list[Any]], cols: int, memo: dict) -> sp.Matrix:
    return sp.Matrix(len(rows), cols, [decode(x, memo) for row in rows for x in row])


def store(cache_key: str, d: Any) -> None:
    """Write a derivation to the cache (silently skipped when it cannot be written)."""
    from armdyn.util import atomic_write_text

    memo: dict = {}
    try:
        data = {"format": FORMAT, "n": d.n, "symbolic": d.symbolic, "robot": d.robot_name,
                "source": d.source, "gravity": list(d.gravity),
                "parameters": [[s.name, v] for s, v in d.parameters.items()],
                **{name: [[encode(x, memo) for x in getattr(d, name).row(i)]
                          for i in range(d.n)] for name in ("M", "B", "C", "G")}}
        folder = cache_dir()
        folder.mkdir(parents=True, exist_ok=True)
        atomic_write_text(folder / f"{cache_key}.json", json.dumps(data))
    except Exception:  # noqa: BLE001 - the cache is best effort, never an error
        return


def load(cache_key: str, build: Callable[..., Any]) -> Any:
    """Return ``build(**fields)`` of the cached derivation of ``cache_key``, or None.

    ``build`` is the derivation type (:class:`armdyn.symbolic.derivation.Derivation`).
    """
    from armdyn.form import pairs
    from armdyn.symbolic.notation import q_symbols, symbol

    path = cache_dir() / f"{cache_key}.json"
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
        if not isinstance(data, dict) or data.get("format") != FORMAT:
            return None
        n = int(data["n"])
        memo: dict = {}
        params = {}
        for name, value in data["parameters"]:
            params[symbol(name)] = float(value)
        return build(
            n=n, q=q_symbols(n), M=_matrix(data["M"], n, memo),
            B=_matrix(data["B"], len(pairs(n)), memo),
            C=_matrix(data["C"], n, memo), G=_matrix(data["G"], 1, memo), parameters=params,
            symbolic=bool(data["symbolic"]), robot_name=str(data["robot"]),
            gravity=tuple(float(x) for x in data["gravity"]), source=str(data["source"]))
    except (OSError, ValueError, KeyError, TypeError, AttributeError, RecursionError):
        return None
