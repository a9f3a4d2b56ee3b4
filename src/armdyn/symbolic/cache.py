"""On-disk cache of derivations and generated code's parts, as data only.

The files are :mod:`armdyn.symbolic.cachefile`'s: private, bounded and authenticated.
A derivation's key is a SHA-256 of the robot's URDF text (an arm's parameters; a
symbolic planar arm's number of links only), its gravity, whether symbolic, armdyn's
version and :data:`FORMAT`; the eliminated code of a derivation
(:func:`armdyn.symbolic.codegen.reduced`, the explorer's JavaScript parts) is keyed by
the :func:`fingerprint` of the derivation's entries, so it is never taken for other
entries. Expressions are :mod:`armdyn.symbolic.exprdata` node tables, rebuilt by its
reader of hostile data: nothing is ever evaluated, even in an entry that carries its
MAC. An unreadable, refused or stale entry is ignored and derived again (and, where it
is a regular file, overwritten); a cache folder that cannot be written is skipped silently.
"""

from __future__ import annotations

import hashlib
import json
import math
import re
import weakref
from collections import OrderedDict
from collections.abc import Callable
from typing import Any

import sympy as sp

from armdyn.symbolic import exprdata
from armdyn.symbolic.cachefile import read, write

FORMAT = 4
MAX_JOINTS = 64
_ERRORS = (
    OSError,
    ValueError,
    KeyError,
    TypeError,
    AttributeError,
    UnicodeDecodeError,
    ArithmeticError,
    RecursionError,
)
_FINGERPRINTS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()
DECODED_KEEP = 4  # node tables kept decoded in memory (the Panda's derivation: ~16 MB)
_DECODED: OrderedDict = OrderedDict()


def _decode(table: Any, symbols: dict | None = None) -> tuple[list, set]:
    """Return ``exprdata.decode(table, symbols)`` and the symbols found in the table.

    The result is a function of the table's content (and ``symbols``) alone, so the last
    DECODED_KEEP tables are remembered by a SHA-256 of their JSON: a robot derived again
    in the same process (an explorer page, then its closed form) is not rebuilt node by
    node. Each call returns new containers.
    """
    text = json.dumps(table, separators=(",", ":"))
    named = sorted(
        (name, s.name, sorted(s.assumptions0.items())) for name, s in (symbols or {}).items()
    )
    digest = hashlib.sha256(json.dumps([text, named]).encode("utf-8")).digest()
    hit = _DECODED.get(digest)
    if hit is None:
        found: set = set()
        hit = (tuple(exprdata.decode(table, symbols, found=found)), frozenset(found))
        _DECODED[digest] = hit
        while len(_DECODED) > DECODED_KEEP:
            _DECODED.popitem(last=False)
    else:
        _DECODED.move_to_end(digest)
    return list(hit[0]), set(hit[1])


def key(robot: Any, symbolic: bool) -> str:
    """Return the cache key of a robot's derivation."""
    from armdyn import __version__

    # A symbolic planar arm's entries depend only on its number of links (and gravity):
    # every arm of n links shares them, each with its own values. Otherwise an arm's
    # parameters fix its URDF; hashing them avoids generating the URDF text.
    params = robot.arm if robot.arm is not None else robot.dh
    if robot.arm is not None and symbolic:
        what = f"planar arm of {robot.n} links"
    else:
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


def _entries(d: Any) -> list:
    return [*d.M, *d.B, *d.C, *d.G]


def _content(d: Any, table: dict) -> str:
    """Return the JSON of what a derivation's eliminated code depends on."""
    return json.dumps(
        {
            "n": d.n,
            "q": [s.name for s in d.q],
            "parameters": [[s.name, float(v)] for s, v in d.parameters.items()],
            "table": table,
        }
    )


def fingerprint(derivation: Any) -> str:
    """Return a SHA-256 of the derivation's joints, parameters and entries (memoised)."""
    try:
        found = _FINGERPRINTS.get(derivation)
    except TypeError:  # a derivation-like object that cannot be remembered
        found = None
    if found is None:
        found = _remember(derivation, exprdata.encode(_entries(derivation)))
    return found


def store(cache_key: str, d: Any) -> None:
    """Write a derivation to the cache (and remember its :func:`fingerprint`)."""
    try:
        table = exprdata.encode(_entries(d))
    except ValueError:
        return
    _remember(d, table)
    write(
        cache_key,
        {
            "format": FORMAT,
            "n": d.n,
            "symbolic": d.symbolic,
            "gravity": list(d.gravity),
            "parameters": [[s.name, float(v)] for s, v in d.parameters.items()],
            "table": table,
        },
    )


def _remember(d: Any, table: dict) -> str:
    """Return the fingerprint of ``d`` from its table, remembered where ``d`` allows."""
    found = hashlib.sha256(_content(d, table).encode("utf-8")).hexdigest()
    try:
        _FINGERPRINTS[d] = found
    except TypeError:
        pass
    return found


def load(
    cache_key: str,
    build: Callable[..., Any],
    expect: dict[str, Any] | None = None,
    parameters: dict | None = None,
    **fields: Any,
) -> Any:
    """Return ``build(**entries, **fields)`` of the cached derivation ``cache_key``, or None.

    ``build`` is the derivation type (:class:`armdyn.symbolic.derived.Derivation`);
    ``expect`` the robot's ``n``, ``gravity`` and ``symbolic`` (the entry must hold
    them); ``parameters`` the robot's own {symbol: value}, used instead of the entry's
    values (a symbolic planar arm's entries serve every arm of its size), the entry
    naming the same symbols; ``fields`` the ones not cached (robot_name, source).
    Parameter values must be finite and the entries may hold only the joint and
    parameter symbols.
    """
    from armdyn.form import pairs
    from armdyn.symbolic.notation import q_symbols, symbol

    data = read(cache_key)
    try:
        if not isinstance(data, dict) or data.get("format") != FORMAT:
            return None
        n, gravity, symbolic = data["n"], data["gravity"], data["symbolic"]
        if type(n) is not int or not 1 <= n <= MAX_JOINTS or type(symbolic) is not bool:
            return None
        if not (isinstance(gravity, list) and len(gravity) == 3):
            return None
        gravity = tuple(float(x) for x in gravity)
        stored = {symbol(name): float(value) for name, value in data["parameters"]}
        if parameters is None:
            parameters = stored
        elif set(parameters) != set(stored):
            return None
        if not all(math.isfinite(x) for x in (*gravity, *stored.values(), *parameters.values())):
            return None
        wanted = expect or {}
        if any(
            (key, value) != (key, wanted.get(key, value))
            for key, value in (("n", n), ("gravity", gravity), ("symbolic", symbolic))
        ):
            return None
        counts = (n * n, n * len(pairs(n)), n * n, n)
        values, found = _decode(data["table"])
        q = q_symbols(n)
        if len(values) != sum(counts) or not found <= set(q) | set(parameters):
            return None
        M, B, C, G = (values[sum(counts[:k]) : sum(counts[: k + 1])] for k in range(4))
        result = build(
            n=n,
            q=q,
            M=sp.Matrix(n, n, M),
            B=sp.Matrix(n, len(pairs(n)), B),
            C=sp.Matrix(n, n, C),
            G=sp.Matrix(n, 1, G),
            parameters=parameters,
            symbolic=symbolic,
            gravity=gravity,
            **fields,
        )
    except _ERRORS:
        return None
    _remember(result, data["table"])
    return result


def store_parts(name: str, definitions: list, outputs: list) -> None:
    """Write eliminated code: definitions (symbol, expression), then output expressions."""
    try:
        table = exprdata.encode([e for _, e in definitions] + list(outputs))
    except ValueError:
        return
    write(name, {"format": FORMAT, "names": [s.name for s, _ in definitions], "table": table})


def load_parts(
    name: str, symbol_name: re.Pattern, symbols: dict | None = None
) -> tuple[list, list] | None:
    """Return cached (definitions, outputs) of :func:`store_parts`, or None.

    Every definition's name must match ``symbol_name``; ``symbols``: {name: symbol} of
    the names to read as those symbols (:func:`exprdata.decode`).
    """
    data = read(name)
    try:
        if not isinstance(data, dict) or data.get("format") != FORMAT:
            return None
        names = list(data["names"])
        if not all(isinstance(s, str) and symbol_name.fullmatch(s) for s in names):
            return None
        values, _ = _decode(data["table"], symbols)
        if len(values) < len(names):
            return None
    except _ERRORS:
        return None
    return [(sp.Symbol(s), v) for s, v in zip(names, values)], values[len(names) :]
