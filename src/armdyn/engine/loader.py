"""The one loader of generated closed-form code: source checked node by node, then compiled.

armdyn writes the source of a closed form itself (:mod:`armdyn.symbolic.codegen`) and
compiles it in memory with :func:`compile`; nothing is ever imported from a file. Before
compiling, the syntax tree is checked against what the generator writes: plain
arithmetic, calls of math's cos/sin/tan/sqrt and of a fixed list of numpy functions,
assignments, subscripts, ``def``, ``if``, ``return``, docstrings and literals. A name that
nothing in the source defines, an attribute outside the list, any dunder, any import but
``math`` and ``numpy`` is refused, so even a mistake in the generator cannot turn data
into code. The module runs with a few builtins only.

The module contract (the names :class:`~armdyn.engine.closed.ClosedFormEngine` reads):
``N_JOINTS`` (n), ``N_ROWS`` (workspace rows of ``batch``), ``GRAVITY`` (the gravity the
numbers were made for [m/s²]), ``single(q1, …, qn)`` returning the flat tuple M
(row-major), B, C, G, and ``batch(q, M, B, C, G, W=None)`` filling zero-filled arrays
(m, n, n), (m, n, p), (m, n, n), (m, n) at the rows of q (m, n), with W a workspace of at
least (N_ROWS, m).
"""

from __future__ import annotations

import ast
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from armdyn.errors import ArmdynError

NUMPY_NAMES = frozenset(
    {
        "add",
        "subtract",
        "multiply",
        "divide",
        "negative",
        "power",
        "sqrt",
        "cos",
        "sin",
        "tan",
        "copyto",
        "empty",
        "zeros",
        "ones",
        "array",
        "arange",
        "asarray",
        "float64",
        "intp",
    }
)
ATTRIBUTES = NUMPY_NAMES | {"T", "shape", "ndim", "reshape", "tolist", "at"}
MATH_NAMES = frozenset({"cos", "sin", "tan", "sqrt"})
BUILTINS = {
    "len": len,
    "float": float,
    "tuple": tuple,
    "sorted": sorted,
    "set": set,
    "dict": dict,
    "ValueError": ValueError,
    "TypeError": TypeError,
}
_NODES = (
    ast.Module,
    ast.Expr,
    ast.Constant,
    ast.Import,
    ast.ImportFrom,
    ast.alias,
    ast.Assign,
    ast.AugAssign,
    ast.FunctionDef,
    ast.arguments,
    ast.arg,
    ast.Return,
    ast.Tuple,
    ast.List,
    ast.Dict,
    ast.Name,
    ast.Load,
    ast.Store,
    ast.BinOp,
    ast.UnaryOp,
    ast.Call,
    ast.keyword,
    ast.Attribute,
    ast.Subscript,
    ast.Slice,
    ast.Starred,
    ast.If,
    ast.Compare,
    ast.IfExp,
    ast.BoolOp,
    ast.Raise,
    ast.JoinedStr,
    ast.FormattedValue,
    ast.operator,
    ast.unaryop,
    ast.cmpop,
    ast.boolop,
)


class GeneratedCodeError(ArmdynError):
    """Generated source that does not have the form armdyn's generator writes."""


@dataclass(frozen=True, eq=False)
class ClosedFormModule:
    """A compiled closed form (see the module docstring for the contract).

    Attributes:
        n: Number of joints.
        rows: Workspace rows of ``batch``.
        gravity: Gravity the code was generated for [m/s²].
        single: single(q1, …, qn) -> flat tuple M, B, C, G.
        batch: batch(q, M, B, C, G, W=None) filling the arrays.
        namespace: Everything the source defined.
        tree: The checked syntax tree of the source (:mod:`armdyn.engine.native` reads it).
    """

    n: int
    rows: int
    gravity: tuple[float, float, float]
    single: Callable[..., tuple]
    batch: Callable[..., None]
    namespace: dict[str, Any]
    tree: ast.Module


def check_source(source: str) -> ast.Module:
    """Return the syntax tree of ``source``, or raise GeneratedCodeError naming the node."""
    try:
        tree = ast.parse(source)
    except SyntaxError as exc:
        raise GeneratedCodeError(
            f"generated code does not parse: {exc.msg}", value=exc.lineno
        ) from None
    defined = set(BUILTINS) | {"_np"} | MATH_NAMES
    read: dict[str, ast.Name] = {}  # each name read, at its first node
    for node in ast.walk(tree):
        if type(node) is ast.Name:
            if type(node.ctx) is ast.Store:
                defined.add(node.id)
            else:
                read.setdefault(node.id, node)
            continue
        if isinstance(node, ast.FunctionDef):
            defined.add(node.name)
            defined.update(a.arg for a in node.args.args + node.args.kwonlyargs)
            if node.args.kwarg is not None:
                defined.add(node.args.kwarg.arg)
        _check_node(node, defined)
    for node in read.values():
        _check_node(node, defined)
    for name in sorted(defined):
        if name.startswith("__"):  # a dunder defined, even if never read
            _check_node(ast.Name(id=name, ctx=ast.Load()), set())
    return tree


def _check_node(node: ast.AST, defined: set[str]) -> None:
    def refuse(what: str) -> None:
        raise GeneratedCodeError(
            f"generated code holds {what} (line "
            f"{getattr(node, 'lineno', '?')}); only arithmetic, "
            "math/numpy calls and literals are allowed",
            value=what,
            allowed="the generator's node types",
        )

    if not isinstance(node, _NODES):
        refuse(f"a {type(node).__name__} node")
    if isinstance(node, ast.Import) and [(a.name, a.asname) for a in node.names] != [
        ("numpy", "_np")
    ]:
        refuse("an import other than numpy as _np")
    if isinstance(node, ast.ImportFrom) and (
        node.module != "math"
        or node.level
        or any(a.name not in MATH_NAMES or a.asname for a in node.names)
    ):
        refuse("an import other than math's cos, sin, tan, sqrt")
    if isinstance(node, ast.Name) and (node.id.startswith("__") or node.id not in defined):
        refuse(f"the unknown name {node.id[:40]!r}")
    if isinstance(node, ast.Attribute) and node.attr not in ATTRIBUTES:
        refuse(f"the attribute {node.attr[:40]!r}")
    if (
        isinstance(node, ast.Attribute)
        and isinstance(node.value, ast.Name)
        and (node.value.id == "_np")
        and node.attr not in NUMPY_NAMES
    ):
        refuse(f"numpy's {node.attr[:40]!r}")
    if isinstance(node, ast.FunctionDef) and (node.decorator_list or node.name.startswith("__")):
        refuse(f"the function {node.name[:40]!r}")
    if isinstance(node, ast.Constant) and not isinstance(node.value, (int, float, str, type(None))):
        refuse(f"a {type(node.value).__name__} literal")


def _import(
    name: str, globals_: Any = None, locals_: Any = None, fromlist: Any = (), level: int = 0
) -> Any:
    if level == 0 and name == "numpy":
        return np
    if level == 0 and name == "math":
        return math
    raise ImportError(f"generated code may import math and numpy only, not {name!r}")


def load_closed_form(source: str) -> ClosedFormModule:
    """Check and compile ``source`` in memory; return its :class:`ClosedFormModule`.

    Raises:
        GeneratedCodeError: The source is not of the generator's form, or lacks a name
            of the contract.
    """
    tree = check_source(source)
    code = compile(tree, "<armdyn closed form>", "exec")
    namespace: dict[str, Any] = {
        "__builtins__": {**BUILTINS, "__import__": _import},
        "__name__": "armdyn_closed_form",
    }
    exec(code, namespace)  # checked above: arithmetic and math/numpy calls only
    try:
        n, rows = int(namespace["N_JOINTS"]), int(namespace["N_ROWS"])
        gravity = tuple(float(x) for x in namespace["GRAVITY"])
        single, batch = namespace["single"], namespace["batch"]
    except (KeyError, TypeError, ValueError) as exc:
        raise GeneratedCodeError(
            f"generated code lacks {exc}",
            value=str(exc),
            allowed="N_JOINTS, N_ROWS, GRAVITY, single, batch",
        ) from None
    if len(gravity) != 3:
        raise GeneratedCodeError("generated GRAVITY is not a 3-vector", value=gravity)
    return ClosedFormModule(n, rows, gravity, single, batch, namespace, tree)
