"""Native kernels: the generated ``batch`` program translated to C and compiled.

The generated module's ``batch`` (:mod:`armdyn.engine.loader`, already checked) is a
straight line of numpy calls on workspace rows ``wK``: ``add``, ``subtract``,
``multiply``, ``divide``, ``negative``, ``tan``, ``cos``, ``sin``, ``sqrt``, ``copyto``
and stores into ``M``, ``B``, ``C``, ``G``. :func:`translate` writes the same program as C,
one ``double`` per row and one loop over the configurations, and refuses any other
statement: its text holds only the names ``wK``, the block indices and the
program's numbers, printed from finite floats, never a string of the source. The same
operations in the same order on IEEE doubles (``-ffp-contract=off``: no fused
multiply-adds) give the numpy program's numbers bit for bit, with libm's tan, cos, sin.

:func:`build` compiles it with the C compiler found on PATH (:func:`compiler`) in a
private temporary folder, loads the shared library with :mod:`ctypes` and removes the
folder; nothing compiled is kept on disk or read back from a cache. The compiler runs with
a time limit and a memory limit. The kernel
``armdyn_batch(block, ld, start, stop)`` reads q from the block's first n rows and
writes the entries of M, B, C, G (the layout of :func:`armdyn.engine.closed.batch_block`,
``ld`` configurations a row) for the configurations ``start ≤ r < stop``; a ctypes call
releases the GIL, so threads share a batch.
"""

from __future__ import annotations

import ast
import ctypes
import functools
import hashlib
import itertools
import math
import os
import shutil
import subprocess
import tempfile
import threading
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from armdyn.errors import ArmdynError

COMPILERS = ("cc", "gcc", "clang")  # looked up on PATH, in this order
# no libc headers or start files are needed: libm's functions are declared in the source
# and resolved when the library is loaded into Python (which has libm loaded)
FLAGS = ("-O1", "-fPIC", "-shared", "-nostdlib", "-ffp-contract=off", "-fno-math-errno", "-w")
COMPILE_SECONDS = 300  # [s], the compiler's time limit
COMPILE_BYTES = 4 * 2**30  # [B], the compiler's address-space limit
SYMBOL = "armdyn_batch"
KEPT = 32  # kernels kept in memory, by source (:func:`build`)
_BINARY = {"add": "+", "subtract": "-", "multiply": "*", "divide": "/"}
_UNARY = {"negative": "-", "tan": "tan", "cos": "cos", "sin": "sin", "sqrt": "sqrt"}


_BUILT: dict[tuple[str, int, str], NativeKernel] = {}
_BUILT_LOCK = threading.Lock()


class NativeError(ArmdynError):
    """A generated program that cannot be translated, or a compiler that failed."""


@dataclass(frozen=True, eq=False)
class NativeKernel:
    """A compiled ``armdyn_batch`` (see the module docstring).

    Attributes:
        function: The ctypes function (block address, ld, start, stop).
        library: The loaded shared library (kept alive with the function).
        source_bytes: Size of the C source [B].
        rows: Rows of the blocks it reads and writes (n + 2n² + n·n(n−1)/2 + n); a block
            of another size is refused before the kernel can touch it.
    """

    function: ctypes._CFuncPtr
    library: ctypes.CDLL
    source_bytes: int
    rows: int

    def _refuse_other(self, block: np.ndarray, ndim: int) -> None:
        if not (
            block.ndim == ndim
            and block.shape[0] == self.rows
            and block.flags.c_contiguous
            and block.flags.writeable
            and block.dtype == np.float64
        ):
            raise NativeError(
                f"a kernel block must be a writable C-ordered float64 array of {self.rows} "
                f"rows and {ndim} dimension(s), not {block.dtype} {block.shape}",
                value=block.shape,
                allowed=self.rows,
            )

    def single_call(self, block: np.ndarray) -> Callable[[], None]:
        """Return a call of the kernel on the one column of ``block`` (kept alive by it).

        Its arguments are made once as ctypes objects (the cheapest call ctypes has).
        """
        self._refuse_other(block, 1)
        function = self.library[SYMBOL]  # a function object of its own: no argtypes
        function.restype = None
        one, zero = ctypes.c_long(1), ctypes.c_long(0)
        return functools.partial(function, ctypes.c_void_p(block.ctypes.data), one, zero, one)

    def run(self, block: np.ndarray, workers: int = 1, chunk: int = 8192) -> None:
        """Evaluate every column of ``block`` (rows, count; C order), on ``workers`` threads.

        The caller takes chunks of ``chunk`` columns as the other threads do; each
        column is computed by the same code whoever takes it, so the numbers do not
        depend on ``workers``. An exception in the caller (Ctrl-C) stops the threads
        after the chunk in hand, before it propagates.
        """
        self._refuse_other(block, 2)
        address, count = block.ctypes.data, block.shape[1]
        if workers <= 1 or count <= chunk:
            self.function(address, count, 0, count)
            return
        starts = itertools.count(0, chunk)  # next() of a count is atomic under the GIL
        stop = threading.Event()

        def work() -> None:
            while not stop.is_set():
                start = next(starts)
                if start >= count:
                    return
                self.function(address, count, start, min(count, start + chunk))

        threads = [threading.Thread(target=work, daemon=True) for _ in range(workers - 1)]
        for thread in threads:
            thread.start()
        try:
            work()
        finally:
            stop.set()
            for thread in threads:
                thread.join()


def compiler() -> str | None:
    """Return the path of the first C compiler of :data:`COMPILERS` on PATH, or None."""
    for name in COMPILERS:
        path = shutil.which(name)
        if path is not None:
            return path
    return None


def _refuse(node: ast.AST, what: str) -> NativeError:
    return NativeError(
        f"generated batch code holds {what} (line {getattr(node, 'lineno', '?')}); "
        "only numpy arithmetic on workspace rows can be compiled",
        value=what,
        allowed="the generator's batch statements",
    )


class _Translator:
    """Statement-by-statement translation of one ``batch`` function (module docstring)."""

    def __init__(self, n: int, skip: frozenset[int]) -> None:
        p, nn = n * (n - 1) // 2, n * n
        self.n, self.skip = n, skip
        # term: (first block row, entries per index of the second axis, axes after the first)
        self.terms = {"M": (n, n, 2), "B": (n + nn, p, 2), "C": (n + nn + n * p, n, 2)}
        self.terms["G"] = (n + 2 * nn + n * p, 1, 1)
        self.rows: set[int] = set()

    def row(self, node: ast.AST) -> str:
        name = node.id if type(node) is ast.Name else ""
        if name[:1] == "w" and name[1:].isdecimal() and name == f"w{int(name[1:])}":
            self.rows.add(int(name[1:]))
            return name
        raise _refuse(node, "an operand that is not a workspace row")

    def value(self, node: ast.AST) -> str:
        sign = ""
        if type(node) is ast.UnaryOp and type(node.op) is ast.USub:
            sign, node = "-", node.operand
        if type(node) is ast.Constant and type(node.value) in (int, float):
            number = float(node.value)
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

    def statement(self, node: ast.stmt) -> str | None:
        if type(node) is ast.Assign and len(node.targets) == 1:
            target, value = node.targets[0], node.value
            if type(value) is ast.Subscript and type(value.value) is ast.Name:
                if value.value.id == "W":  # wK = W[K]: the row's name, nothing computed
                    return None
            if type(target) is ast.Tuple:  # w0, w1, … = W
                return None
            lhs = self.target(target)
            return None if lhs is None else f"{lhs} = {self.value(value)};"
        if type(node) is ast.Expr and type(node.value) is ast.Call:
            return self.call(node.value)
        raise _refuse(node, f"a {type(node).__name__} statement")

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


def translate(tree: ast.Module, n: int, skip: frozenset[int] = frozenset()) -> str:
    """Return the C source of the ``batch`` function of the checked module ``tree``.

    Args:
        tree: The generated module's syntax tree (:func:`armdyn.engine.loader.check_source`).
        n: Number of joints (q is the block's first n rows, read as w0 … w(n−1)).
        skip: Block rows never written (the structurally zero entries).

    Raises:
        NativeError: A statement that is not one of the generator's (module docstring).
    """
    body = _batch_function(tree).body
    if body and type(body[0]) is ast.Expr and type(body[0].value) is ast.Constant:
        body = body[1:]  # the docstring
    # ``if W is None: W = empty(…)`` and ``W[:n] = q.T``: the workspace, here C locals
    body = [s for s in body if not (_is_workspace(s) or _is_q_copy(s))]
    t = _Translator(n, skip)
    lines = [line for line in map(t.statement, body) if line is not None]
    t.rows.update(range(n))
    declarations = [
        f"    double w{k} = {f'b[{k} * ld + r]' if k < n else '0.0'};" for k in sorted(t.rows)
    ]
    return "\n".join(
        [
            "double tan(double), cos(double), sin(double), sqrt(double);",
            f"void {SYMBOL}(double *restrict b, long ld, long start, long stop)",
            "{",
            "  for (long r = start; r < stop; ++r) {",
            *declarations,
            *("    " + line for line in lines),
            "  }",
            "}",
            "",
        ]
    )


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


def _is_q_copy(node: ast.stmt) -> bool:
    return (
        type(node) is ast.Assign
        and len(node.targets) == 1
        and type(node.targets[0]) is ast.Subscript
        and type(node.targets[0].value) is ast.Name
        and node.targets[0].value.id == "W"
    )


def _limits() -> None:  # pragma: no cover - runs in the compiler's child process
    import resource

    resource.setrlimit(resource.RLIMIT_AS, (COMPILE_BYTES, COMPILE_BYTES))


def build(source: str, n: int, cc: str | None = None) -> NativeKernel:
    """Compile the C ``source`` of :func:`translate` and return its loaded kernel.

    The same source, joints and compiler give the kernel already built in this process
    (the last :data:`KEPT` are kept): compiling is a function of them alone.

    Args:
        source: The translated program.
        n: Number of joints it was translated for.
        cc: The compiler (default: :func:`compiler`).

    Raises:
        NativeError: No compiler, or it failed, ran over :data:`COMPILE_SECONDS`, or
            wrote no library with the kernel.
    """
    cc = cc or compiler()
    if cc is None:
        raise NativeError(
            f"no C compiler on PATH; allowed: {', '.join(COMPILERS)}",
            value=None,
            allowed=COMPILERS,
        )
    key = (hashlib.sha256(source.encode("ascii")).hexdigest(), n, cc)
    with _BUILT_LOCK:
        kernel = _BUILT.pop(key, None)
        if kernel is None:
            kernel = _compile(source, n, cc)
        _BUILT[key] = kernel  # the newest last
        while len(_BUILT) > KEPT:
            _BUILT.pop(next(iter(_BUILT)))
    return kernel


def _compile(source: str, n: int, cc: str) -> NativeKernel:
    with tempfile.TemporaryDirectory(prefix="armdyn-native-") as folder:
        c_file, library = os.path.join(folder, "kernel.c"), os.path.join(folder, "kernel.so")
        with open(c_file, "x", encoding="ascii") as handle:
            handle.write(source)
        try:
            done = subprocess.run(
                [cc, *FLAGS, "-o", library, c_file],
                capture_output=True,
                timeout=COMPILE_SECONDS,
                preexec_fn=_limits if os.name == "posix" else None,  # noqa: PLW1509
                check=False,
            )
        except (OSError, subprocess.TimeoutExpired) as exc:
            raise NativeError(f"the C compiler {cc} did not run: {exc}", value=cc) from None
        if done.returncode != 0 or not os.path.isfile(library):
            tail = done.stderr.decode("utf-8", "replace").strip().splitlines()[-1:] or ["-"]
            raise NativeError(
                f"the C compiler {cc} failed (exit {done.returncode}): {tail[0][:200]}",
                value=cc,
            )
        try:
            loaded = ctypes.CDLL(library)
            function = getattr(loaded, SYMBOL)
        except (OSError, AttributeError) as exc:
            raise NativeError(f"the compiled kernel does not load: {exc}", value=cc) from None
    function.restype = None
    function.argtypes = (ctypes.c_void_p, ctypes.c_long, ctypes.c_long, ctypes.c_long)
    return NativeKernel(function, loaded, len(source), block_rows(n))
