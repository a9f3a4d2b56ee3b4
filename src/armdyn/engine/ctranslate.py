"""The generated ``batch`` program translated to C, statement by statement.

The generated module's ``batch`` (:mod:`armdyn.engine.loader`, already checked) is a
straight line of numpy calls on workspace rows ``wK``: ``add``, ``subtract``,
``multiply``, ``divide``, ``negative``, ``tan``, ``cos``, ``sin``, ``sqrt``, ``copyto``
and stores into ``M``, ``B``, ``C``, ``G``. :func:`translate` writes the same program as C,
one ``double`` per row and one loop over the configurations, and refuses any other
statement: its text holds only the names ``wK``, the block indices and the program's
numbers, printed from finite floats, never a string of the source. The same operations
in the same order on IEEE doubles (compiled with ``-ffp-contract=off``: no fused
multiply-adds) give the numpy program's numbers, bit for bit where numpy's cos and sin
are libm's. With ``lanes`` > 1 the cos and sin of each joint angle (while its row still
holds q) come from glibc's vector math library (:data:`VECTOR_MATH`, at most 4 ulp from
the exact value), ``lanes`` configurations a call; each lane is computed alone, so a
configuration gets the same bits whichever others share its call.

The function ``armdyn_batch(block, q, ld, start, stop)`` reads the configurations
``start ≤ r < stop`` from q (count, n) in C order and writes them into the block's first
n rows, and the entries of M, B, C, G into the others (the layout of
:func:`armdyn.engine.closed.batch_block`, ``ld`` configurations a row).
"""

from __future__ import annotations

import ast
import math

from armdyn.errors import NativeError

SYMBOL = "armdyn_batch"
_BINARY = {"add": "+", "subtract": "-", "multiply": "*", "divide": "/"}
_UNARY = {"negative": "-", "tan": "tan", "cos": "cos", "sin": "sin", "sqrt": "sqrt"}
# lanes: glibc libmvec's (cos, sin) of that many doubles (x86-64: SSE2 for 2, AVX2 for 4)
VECTOR_MATH = {2: ("_ZGVbN2v_cos", "_ZGVbN2v_sin"), 4: ("_ZGVdN4v_cos", "_ZGVdN4v_sin")}


def _refuse(node: ast.AST, what: str) -> NativeError:
    return NativeError(
        f"generated batch code holds {what} (line {getattr(node, 'lineno', '?')}); "
        "only numpy arithmetic on workspace rows can be compiled",
        value=what,
        allowed="the generator's batch statements",
    )


class _Translator:
    """Statement-by-statement translation of one ``batch`` function (module docstring)."""

    def __init__(self, n: int, skip: frozenset[int], lanes: int) -> None:
        p, nn = n * (n - 1) // 2, n * n
        self.n, self.skip, self.lanes = n, skip, lanes
        self.written: set[int] = set()  # rows assigned so far (q rows still hold q before)
        self.names: set[str] = set()  # the statements that only name rows (:meth:`naming`)
        self.trig: set[tuple[str, int]] = set()  # (cos | sin, joint) taken from vectors
        # term: (first block row, entries per index of the second axis, axes after the first)
        self.terms = {"M": (n, n, 2), "B": (n + nn, p, 2), "C": (n + nn + n * p, n, 2)}
        self.terms["G"] = (n + 2 * nn + n * p, 1, 1)
        self.rows: set[int] = set()

    def row(self, node: ast.AST) -> str:
        name = node.id if type(node) is ast.Name else ""
        digits = name[1:]
        if name[:1] == "w" and 0 < len(digits) <= 7 and digits.isascii() and digits.isdigit():
            name = name if name == f"w{int(digits)}" else ""
        else:
            name = ""
        if name:
            self.rows.add(int(name[1:]))
            return name
        raise _refuse(node, "an operand that is not a workspace row")

    def value(self, node: ast.AST) -> str:
        sign = ""
        if type(node) is ast.UnaryOp and type(node.op) is ast.USub:
            sign, node = "-", node.operand
        if type(node) is ast.Constant and type(node.value) in (int, float):
            try:
                number = float(node.value)
            except OverflowError:  # an int beyond any double
                number = math.inf
            if not math.isfinite(number):
                raise _refuse(node, "a number that is not finite")
            return f"({sign}{number!r})"
        if sign:
            raise _refuse(node, "a negated operand")
        return self.row(node)

    def target(self, node: ast.AST) -> str | None:
        """Return the C lvalue of ``node``, or None for a structurally zero entry."""
        if type(node) is not ast.Subscript:
            return self.row(node)
        term = node.value.id if type(node.value) is ast.Name else None
        index = node.slice.elts if type(node.slice) is ast.Tuple else ()
        if term not in self.terms or len(index) != 1 + self.terms[term][2]:
            raise _refuse(node, "a store into something other than M, B, C, G")
        first, width, axes = self.terms[term]
        if type(index[0]) is not ast.Slice or any(
            v is not None for v in (index[0].lower, index[0].upper, index[0].step)
        ):
            raise _refuse(node, "a store into part of the batch")
        ks = [
            e.value if type(e) is ast.Constant and type(e.value) is int else -1 for e in index[1:]
        ]
        if any(k < 0 for k in ks) or ks[0] >= self.n or (axes == 2 and ks[1] >= width):
            raise _refuse(node, "an entry index out of range")
        row = first + (ks[0] * width + ks[1] if axes == 2 else ks[0])
        return None if row in self.skip else f"b[{row} * ld + r]"

    def naming(self, rows: int) -> None:
        """Accept the generator's naming statements of ``rows`` workspace rows, and no other.

        ``w0, …, w(rows−1), *_ = W`` (up to 200 rows) or ``wK = W[K]`` for each row.
        """
        names = ", ".join(f"w{k}" for k in range(rows))
        self.names = {ast.dump(ast.parse(f"{names}, *_ = W").body[0])}
        self.names |= {ast.dump(ast.parse(f"w{k} = W[{k}]").body[0]) for k in range(rows)}

    def mark(self, node: ast.AST) -> None:
        """Note that the row ``node`` (if it is one) has been assigned."""
        if type(node) is ast.Name:
            self.written.add(int(self.row(node)[1:]))

    def statement(self, node: ast.stmt) -> str | None:
        if type(node) is ast.Assign and len(node.targets) == 1:
            target, value = node.targets[0], node.value
            if ast.dump(node) in self.names:  # wK = W[K] or w0, w1, …, *_ = W: names only
                return None
            lhs, rhs = self.target(target), self.value(value)
            self.mark(target)
            return None if lhs is None else f"{lhs} = {rhs};"
        if type(node) is ast.Expr and type(node.value) is ast.Call:
            line = self.call(node.value)
            out = node.value.keywords[0].value if node.value.keywords else node.value.args[0]
            self.mark(out)
            return line
        raise _refuse(node, f"a {type(node).__name__} statement")

    def joint_trig(self, name: str, node: ast.AST) -> str | None:
        """Return ``cqK[i]`` / ``sqK[i]`` for cos/sin of joint K's q row, else None."""
        if self.lanes == 1 or name not in ("cos", "sin"):
            return None
        k = int(self.row(node)[1:]) if type(node) is ast.Name else -1
        if not 0 <= k < self.n or k in self.written:
            return None
        self.trig.add((name, k))
        return f"{name[0]}q{k}[i]"

    def call(self, call: ast.Call) -> str | None:
        func = call.func
        if not (type(func) is ast.Attribute and type(func.value) is ast.Name):
            raise _refuse(call, "a call that is not numpy's")
        name = func.attr
        if func.value.id != "_np" or name not in {*_BINARY, *_UNARY, "copyto"}:
            raise _refuse(call, f"the call {name[:40]!r}")
        if name == "copyto":
            if len(call.args) != 2 or call.keywords:
                raise _refuse(call, "copyto with other arguments")
            lhs = self.target(call.args[0])
            return None if lhs is None else f"{lhs} = {self.value(call.args[1])};"
        arity = 2 if name in _BINARY else 1
        if len(call.args) != arity or [k.arg for k in call.keywords] != ["out"]:
            raise _refuse(call, f"{name} with other arguments")
        lhs = self.target(call.keywords[0].value)
        if lhs is None:
            return None
        vector = self.joint_trig(name, call.args[0])
        if vector is not None:
            return f"{lhs} = {vector};"
        args = [self.value(a) for a in call.args]
        if name in _BINARY:
            return f"{lhs} = {args[0]} {_BINARY[name]} {args[1]};"
        op = _UNARY[name]
        return f"{lhs} = -{args[0]};" if op == "-" else f"{lhs} = {op}({args[0]});"


def block_rows(n: int) -> int:
    """Return the rows of a block of ``n`` joints: q, M, B, C, G."""
    return n + 2 * n * n + n * (n * (n - 1) // 2) + n


def _batch_function(tree: ast.Module) -> ast.FunctionDef:
    for node in tree.body:
        if type(node) is ast.FunctionDef and node.name == "batch":
            return node
    raise NativeError("generated code has no batch function", value="batch")


def translate(tree: ast.Module, n: int, skip: frozenset[int] = frozenset(), lanes: int = 1) -> str:
    """Return the C source of the ``batch`` function of the checked module ``tree``.

    Args:
        tree: The generated module's syntax tree (:func:`armdyn.engine.loader.check_source`).
        n: Number of joints (each configuration's q read as w0 … w(n−1)).
        skip: Block rows never written (the structurally zero entries).
        lanes: Configurations whose joints' cos and sin one call of glibc's vector math
            library (libmvec) computes (:data:`VECTOR_MATH`); 1: each by libm's cos and sin.

    Raises:
        NativeError: A statement that is not one of the generator's (module docstring), or
            lanes that libmvec has no functions for.
    """
    if lanes not in (1, *VECTOR_MATH):
        raise NativeError(
            f"lanes={lanes!r}; allowed: 1, {', '.join(map(str, VECTOR_MATH))}",
            value=lanes,
            allowed=(1, *VECTOR_MATH),
        )
    body = _batch_function(tree).body
    if body and type(body[0]) is ast.Expr and type(body[0].value) is ast.Constant:
        body = body[1:]  # the docstring
    # ``if W is None: W = empty(…)`` and ``W[:n] = q.T``: the workspace, here C locals
    q_copy = ast.dump(ast.parse(f"W[:{n}] = q.T").body[0])
    body = [s for s in body if not (_is_workspace(s) or _is_q_copy(s, q_copy))]
    t = _Translator(n, skip, lanes)
    t.naming(_rows_named(body))
    lines = [line for line in map(t.statement, body) if line is not None]
    t.rows.update(range(n))
    declarations = [
        f"double w{k} = {f'q[r * {n} + {k}]' if k < n else '0.0'};" for k in sorted(t.rows)
    ]
    q_rows = [f"b[{k} * ld + r] = w{k};" for k in range(n)]  # the result's q
    inner = [*declarations, *q_rows, *lines]
    head = [
        "double tan(double), cos(double), sin(double), sqrt(double);",
        f"void {SYMBOL}(double *restrict b, const double *restrict q, long ld, long start,"
        " long stop)",
        "{",
    ]
    if not t.trig:
        loop = ["  for (long r = start; r < stop; ++r) {", *("    " + x for x in inner), "  }"]
        return "\n".join([*head, *loop, "}", ""])
    width, (vcos, vsin) = lanes, VECTOR_MATH[lanes]
    joints = sorted({k for _, k in t.trig})
    head[1:1] = [
        f"typedef double armdyn_vd __attribute__((vector_size({8 * width})));",
        f"armdyn_vd {vcos}(armdyn_vd), {vsin}(armdyn_vd);",
    ]
    loop = [
        f"  for (long r0 = start; r0 < stop; r0 += {width}) {{",
        f"    long m = stop - r0 < {width} ? stop - r0 : {width};",
        *(f"    armdyn_vd x{k};" for k in joints),
        f"    for (long i = 0; i < {width}; ++i) {{",
        *(f"      x{k}[i] = i < m ? q[(r0 + i) * {n} + {k}] : 0.0;" for k in joints),
        "    }",
        *(
            f"    armdyn_vd {f[0]}q{k} = {vcos if f == 'cos' else vsin}(x{k});"
            for f, k in sorted(t.trig, key=lambda x: (x[1], x[0]))
        ),
        "    for (long i = 0; i < m; ++i) {",
        "      long r = r0 + i;",
        *("      " + x for x in inner),
        "    }",
        "  }",
    ]
    return "\n".join([*head, *loop, "}", ""])


def _is_workspace(node: ast.stmt) -> bool:
    """Return whether ``node`` is ``if W is None: W = _np.empty(…)``."""
    return (
        type(node) is ast.If
        and not node.orelse
        and len(node.body) == 1
        and ast.dump(node.test) == ast.dump(ast.parse("W is None", mode="eval").body)
        and type(node.body[0]) is ast.Assign
        and [ast.dump(t) for t in node.body[0].targets] == [ast.dump(ast.Name("W", ast.Store()))]
    )


def _rows_named(body: list[ast.stmt]) -> int:
    """Return the workspace rows the body's naming statements name (0 if none)."""
    for node in body:
        if type(node) is ast.Assign and type(node.targets[0]) is ast.Tuple:
            return max(len(node.targets[0].elts) - 1, 0)
    count = 0
    for node in body:
        if type(node) is ast.Assign and type(node.value) is ast.Subscript:
            count += type(node.value.value) is ast.Name and node.value.value.id == "W"
    return min(count, 10**6)


def _is_q_copy(node: ast.stmt, q_copy: str) -> bool:
    """Return whether ``node`` is ``W[:n] = q.T`` (``q_copy``, dumped): q into the first rows."""
    return (
        type(node) is ast.Assign and type(node.value) is ast.Attribute and ast.dump(node) == q_copy
    )
