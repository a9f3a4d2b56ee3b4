"""On-disk cache of derivations, so a second ``derive`` of the same robot is fast.

Folder: ``$ARMDYN_CACHE_DIR``, else ``$XDG_CACHE_HOME/armdyn``, else ``~/.cache/armdyn``.
Key: a SHA-256 of the robot's URDF text (an arm's parameters), its gravity, whether
symbolic, armdyn's version and this format's version. Expressions are stored as JSON
trees of a few node kinds (Add, Mul, Pow, cos, sin, symbols, integers, rationals,
floats) and rebuilt by a reader that knows only those, with symbol names of
:data:`SYMBOL_NAME`, integers of at most :data:`MAX_DIGITS` digits, integer powers of
numbers with exponents of at most :data:`MAX_EXPONENT` and at most :data:`MAX_NODES`
nodes: nothing is ever evaluated. A file is read only when it is a regular file owned by
this user, opened without following a symlink, in folders owned by this user that no
one else can write; a cache root that others can write is refused (one line on stderr,
then no cache). An unreadable, refused or stale entry is ignored and derived again
(and overwritten); a cache folder that cannot be written is skipped silently.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import stat
import sys
from collections.abc import Callable
from typing import Any

import sympy as sp

from armdyn.util import cache_dir

FORMAT = 2
# q1, L2, Izz3, g, rx1; x120, _c12; treecode's power products _p2_1_1_0
SYMBOL_NAME = re.compile(r"_?[A-Za-z]{1,4}[0-9]{0,6}(?:_[0-9]{1,4}){0,12}")
MAX_DIGITS = 40  # of an integer, numerator or denominator
MAX_EXPONENT = 64  # |exponent| of an integer power
MAX_NODES = 2_000_000  # nodes decoded from one file
MAX_BYTES = 256 * 2**20  # [B], size of one file
MAX_JOINTS = 64
_FUNCS = {"cos": sp.cos, "sin": sp.sin, "tan": sp.tan}
_OPS = {"Add": sp.Add, "Mul": sp.Mul, "Pow": sp.Pow}


def key(robot: Any, symbolic: bool) -> str:
    """Return the cache key of a robot's derivation."""
    from armdyn import __version__

    # An arm's parameters fix its URDF; hashing them avoids generating the URDF text.
    params = robot.arm if robot.arm is not None else robot.dh
    what = repr(params) if params is not None else robot.urdf
    text = json.dumps(
        {
            "robot": what,
            "gravity": [float(x) for x in robot.gravity],
            "symbolic": bool(symbolic),
            "version": __version__,
            "format": FORMAT,
        }
    )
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
    if memo is not None:
        memo["#nodes"] = count = memo.get("#nodes", 0) + 1
        if count > MAX_NODES:
            raise ValueError("too many cache nodes")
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
        if not SYMBOL_NAME.fullmatch(args[0]):
            raise ValueError("unknown symbol name in cache")
        try:
            return symbol(args[0])
        except KeyError:
            return sp.Symbol(args[0])
    if kind == "I" and len(args) == 1:
        return sp.Integer(_integer(args[0]))
    if kind == "R" and len(args) == 2:
        return sp.Rational(_integer(args[0]), _integer(args[1]))
    if kind == "F" and len(args) == 1 and isinstance(args[0], str) and len(args[0]) <= 32:
        return sp.Float(float(args[0]))
    if kind == "pi" and not args:
        return sp.pi
    if kind in ("Add", "Mul") and len(args) >= 2:
        # Written by encode in sympy's canonical order: rebuilt as is, not re-evaluated.
        return _OPS[kind]._from_args([decode(a, memo) for a in args])
    if kind == "Pow" and len(args) == 2:
        base, exp = decode(args[0], memo), decode(args[1], memo)
        if exp.is_Number and (
            not exp.is_Rational or abs(exp.p) > MAX_EXPONENT or exp.q > MAX_EXPONENT
        ):
            raise ValueError("cache exponent out of range")
        return sp.Pow(base, exp)
    if kind in _FUNCS and len(args) == 1:
        return _FUNCS[kind](decode(args[0], memo))
    raise ValueError(f"unknown cache node {kind!r}")


def _integer(text: Any) -> int:
    """Return a decimal integer of at most MAX_DIGITS digits, or raise ValueError."""
    if not isinstance(text, str) or not re.fullmatch(rf"-?[0-9]{{1,{MAX_DIGITS}}}", text):
        raise ValueError("cache integer out of range")
    return int(text)


def _safe_folder(folder: Any) -> bool:
    """Return whether ``folder`` is ours and writable by no one else (no symlink)."""
    try:
        info = os.lstat(folder)
    except OSError:
        return False
    return (
        stat.S_ISDIR(info.st_mode)
        and not info.st_mode & 0o022
        and (not hasattr(os, "getuid") or info.st_uid == os.getuid())
    )


def usable_root() -> Any:
    """Return the cache root if it may be used, else None (a refused root says so once)."""
    root = cache_dir()
    if not os.path.lexists(root):
        return root
    if _safe_folder(root):
        return root
    if str(root) not in _WARNED:
        _WARNED.add(str(root))
        print(
            f"armdyn: warning: cache folder {root} is not this user's own or others can "
            "write it; working without the cache",
            file=sys.stderr,
        )
    return None


_WARNED: set[str] = set()


def _read(path: Any) -> str:
    """Return a cache file's text: a regular file of ours, not written by others."""
    flags = os.O_RDONLY | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_NONBLOCK", 0)
    fd = os.open(path, flags)
    try:
        info = os.fstat(fd)
        if (
            not stat.S_ISREG(info.st_mode)
            or info.st_mode & 0o022
            or (hasattr(os, "getuid") and info.st_uid != os.getuid())
        ):
            raise ValueError("cache file refused")
        data = b""
        while len(data) <= MAX_BYTES:
            chunk = os.read(fd, 1 << 20)
            if not chunk:
                return data.decode("utf-8")
            data += chunk
        raise ValueError("cache file too large")
    finally:
        os.close(fd)


def _matrix(rows: list[list[Any]], cols: int, memo: dict) -> sp.Matrix:
    return sp.Matrix(len(rows), cols, [decode(x, memo) for row in rows for x in row])


def store(cache_key: str, d: Any) -> None:
    """Write a derivation to the cache (silently skipped when it cannot be written)."""
    from armdyn.util import atomic_write_text

    memo: dict = {}
    try:
        data = {
            "format": FORMAT,
            "n": d.n,
            "symbolic": d.symbolic,
            "robot": d.robot_name,
            "source": d.source,
            "gravity": list(d.gravity),
            "parameters": [[s.name, v] for s, v in d.parameters.items()],
            **{
                name: [[encode(x, memo) for x in getattr(d, name).row(i)] for i in range(d.n)]
                for name in ("M", "B", "C", "G")
            },
        }
        folder = usable_root()
        if folder is None:
            return
        folder.mkdir(mode=0o700, parents=True, exist_ok=True)
        if not _safe_folder(folder):
            return
        atomic_write_text(folder / f"{cache_key}.json", json.dumps(data))
    except Exception:  # noqa: BLE001 - the cache is best effort, never an error
        return


def load(cache_key: str, build: Callable[..., Any]) -> Any:
    """Return ``build(**fields)`` of the cached derivation of ``cache_key``, or None.

    ``build`` is the derivation type (:class:`armdyn.symbolic.derivation.Derivation`).
    """
    from armdyn.form import pairs
    from armdyn.symbolic.notation import q_symbols, symbol

    root = usable_root()
    if root is None or not _safe_folder(root):
        return None
    path = root / f"{cache_key}.json"
    try:
        data = json.loads(_read(path))
        if not isinstance(data, dict) or data.get("format") != FORMAT:
            return None
        n = int(data["n"])
        if not 1 <= n <= MAX_JOINTS:
            return None
        memo: dict = {}
        params = {}
        for name, value in data["parameters"]:
            params[symbol(name)] = float(value)
        return build(
            n=n,
            q=q_symbols(n),
            M=_matrix(data["M"], n, memo),
            B=_matrix(data["B"], len(pairs(n)), memo),
            C=_matrix(data["C"], n, memo),
            G=_matrix(data["G"], 1, memo),
            parameters=params,
            symbolic=bool(data["symbolic"]),
            robot_name=str(data["robot"]),
            gravity=tuple(float(x) for x in data["gravity"]),
            source=str(data["source"]),
        )
    except (
        OSError,
        ValueError,
        KeyError,
        TypeError,
        AttributeError,
        RecursionError,
        UnicodeDecodeError,
    ):
        return None
