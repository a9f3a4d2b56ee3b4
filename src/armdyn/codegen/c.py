"""C rules of the printer: the runtime kernel and the exported C99 source.

The kernel (:func:`kernel_source`) is ``armdyn_kernel(b, q, ld, start, stop)``: it reads
the configurations ``start ≤ r < stop`` of q (count, n; C order) and writes, for each, q
and the graph's outputs into the block ``b`` (rows, ld), one configuration a column: the
layout of :func:`armdyn.codegen.runtime.block_rows`; every row is written, exact zeros
too. With ``lanes`` > 1 every temporary is a GCC vector of that many configurations
(``stop − start`` a multiple of ``lanes``) and cos/sin come from glibc's vector math
library (at most 4 ulp): each lane computed alone, so a configuration's bits do not
depend on which others share its vector. The library also holds ``armdyn_shape`` (n,
rows, lanes) and ``armdyn_key`` (the cache key it was built for), which a loader checks
before the kernel is ever called.

The export (:func:`export_sources`) is plain C99 with only ``<math.h>``, as DESIGN.md's
"Code export" fixes it: scalar code per configuration, every output array fully written.
"""

from __future__ import annotations

import re

from armdyn.codegen.graph import Graph
from armdyn.codegen.printer import TextPrinter, walk

SYMBOL = "armdyn_kernel"
KEY = re.compile(r"[0-9a-f]{0,64}")
# lanes: glibc libmvec's (cos, sin) of that many doubles (x86-64: SSE2 for 2, AVX2 for 4)
VECTOR_MATH = {2: ("_ZGVbN2v_cos", "_ZGVbN2v_sin"), 4: ("_ZGVdN4v_cos", "_ZGVdN4v_sin")}


class CPrinter(TextPrinter):
    """C statements ``const double tK = …;`` (``vd`` for vectors)."""

    FUNCTIONS = {
        "cos": "cos",
        "sin": "sin",
        "sqrt": "sqrt",
        "abs": "fabs",
        "cosh": "cosh",
        "sinh": "sinh",
    }
    POWER = "pow({a}, {b})"

    def __init__(self, read: str, kind: str = "double", functions: dict | None = None) -> None:
        """Read input k as ``read.format(k=k)``; temporaries of type ``kind``."""
        super().__init__()
        self.read, self.kind = read, kind
        self.FUNCTIONS = {**self.FUNCTIONS, **(functions or {})}

    def input(self, k: int) -> str:
        """Return the C expression of input ``k``."""
        return self.read.format(k=k)

    def statement(self, name: str, expression: str) -> str:
        """Return ``const <kind> name = expression;``."""
        return f"const {self.kind} {name} = {expression};"


SPLIT_OPS = 4000  # graphs from this many operations are compiled as two halves at once


class _KernelPrinter(CPrinter):
    """C statements that also record which node each statement binds."""

    def __init__(self, *args: object, **kwargs: object) -> None:
        """Start as :class:`CPrinter` does."""
        super().__init__(*args, **kwargs)
        self.bound: list[int] = []

    def bind(self, k: int, value: str) -> str:
        """Emit ``t<k> = value``, noting node ``k``."""
        self.bound.append(k)
        return super().bind(k, value)


def kernel_sources(graph: Graph, lanes: int = 1, key: str = "") -> list[str]:
    """Return the C source(s) of the runtime kernel of ``graph`` (module docstring).

    A graph of :data:`SPLIT_OPS` operations or more is printed as two translation units
    (so that two compilers can run at once): ``armdyn_part1`` computes the second half of
    the operations from the values of the first that it reads, which the kernel loop
    passes in a small array ``s``; the first source holds the loop and the first half.

    Raises:
        ValueError: ``lanes`` is not 1 or one of :data:`VECTOR_MATH`, the graph holds a
            power (the closed form has none), or ``key`` is not lowercase hexadecimal.
    """
    if lanes not in (1, *VECTOR_MATH):
        raise ValueError(f"lanes={lanes!r}; allowed: 1, {', '.join(map(str, VECTOR_MATH))}")
    if any(op[0] == "pow" for op in graph.ops):
        raise ValueError("the kernel takes no powers; the closed form has none")
    if not KEY.fullmatch(key):
        raise ValueError("the kernel's key is lowercase hexadecimal, at most 64 digits")
    n, vector = len(graph.inputs), lanes > 1
    kind = "vd" if vector else "double"
    functions = dict(zip(("cos", "sin"), VECTOR_MATH[lanes])) if vector else {}
    printer = _KernelPrinter("x{k}", kind, functions)
    outputs = walk(graph, printer)
    cut = len(graph.ops) // 2 if len(graph.ops) >= SPLIT_OPS else len(graph.ops)
    head = ["double cos(double), sin(double), sqrt(double), fabs(double);"]
    if vector:
        head += [
            f"typedef double vd __attribute__((vector_size({8 * lanes})));",
            f"typedef double vdu __attribute__((vector_size({8 * lanes}), aligned(8)));",
            f"vd {functions['cos']}(vd), {functions['sin']}(vd);",
        ]
    store = "*(vdu *)&b[{row} * ld + r] = {value};" if vector else "b[{row} * ld + r] = {value};"
    inputs = []
    for k in range(n):
        if vector:
            lanes_of = ", ".join(f"q[(r + {i}) * {n} + {k}]" for i in range(lanes))
            inputs.append(f"const vd x{k} = {{{lanes_of}}};")
        else:
            inputs.append(f"const double x{k} = q[r * {n} + {k}];")
    parts: list[list[str]] = [[], []]
    for k, line in zip(printer.bound, printer.lines):
        parts[k >= cut].append(line)
    parts[0][:0] = [
        line for k in range(n) for line in (inputs[k], store.format(row=k, value=f"x{k}"))
    ]
    parts[1][:0] = inputs
    for row, (node, value) in enumerate(zip(graph.outputs, outputs)):
        if value is None or graph.ops[node][0] == "num":
            number = "0.0" if value is None else value
            value = f"(vd){{0}} + {number}" if vector else number  # broadcast to every lane
        late = value is not None and node >= cut and graph.ops[node][0] not in ("in", "num")
        parts[late].append(store.format(row=n + row, value=value))
    spilled = sorted(
        {a for op in graph.ops[cut:] if op[0] not in ("in", "num") for a in op[1:] if a < cut}
        - {k for k, op in enumerate(graph.ops) if op[0] in ("in", "num")}
    )
    spilled = [a for a in spilled if a in set(printer.bound)]
    parts[0] += [f"s[{i}] = t{a};" for i, a in enumerate(spilled)]
    parts[1][:0] = [f"const {kind} t{a} = s[{i}];" for i, a in enumerate(spilled)]
    signature = "(double *restrict b, const double *restrict q, long ld, long r, {} *restrict s)"
    first, second = (f"static void armdyn_part0{signature.format(kind)}", "void armdyn_part1")
    rows = n + len(graph.outputs)
    loop = [
        f"const long armdyn_shape[3] = {{{n}, {rows}, {lanes}}};",
        f'const char armdyn_key[65] = "{key}";',
        f"void {SYMBOL}(double *restrict b, const double *restrict q, long ld, long start,"
        " long stop)",
        "{",
        f"  {kind} s[{max(len(spilled), 1)}];",
        f"  for (long r = start; r < stop; r += {lanes}) {{",
        "    armdyn_part0(b, q, ld, r, s);",
        *(["    armdyn_part1(b, q, ld, r, s);"] if cut < len(graph.ops) else []),
        "  }",
        "}",
        "",
    ]
    one = [*head, first, "{", *("  " + x for x in parts[0]), "}", ""]
    if cut == len(graph.ops):
        return ["\n".join(one + loop)]
    declare = f"void armdyn_part1{signature.format(kind)};"
    two = [*head, f"{second}{signature.format(kind)}", "{", *("  " + x for x in parts[1]), "}", ""]
    return ["\n".join([*one[:-1], declare, *one[-1:], *loop]), "\n".join(two)]


def kernel_source(graph: Graph, lanes: int = 1, key: str = "") -> str:
    """Return :func:`kernel_sources` as one translation unit."""
    return "\n".join(kernel_sources(graph, lanes, key))


def export_sources(graph: Graph, name: str, comment: str) -> tuple[str, str]:
    """Return (NAME.h, NAME.c) of the closed form ``graph`` (DESIGN.md "Code export").

    ``name`` must be a C identifier and ``comment`` comment-safe text (checked by the
    caller, :mod:`armdyn.codegen.export`).
    """
    n = len(graph.inputs)
    npairs = n * (n - 1) // 2
    big = name.upper()
    guard = f"{big}_H"
    proto = (
        f"void {name}_explicit(const double q[], double M[], double B[], double C[], double G[]);",
        f"void {name}_explicit_batch(long count, const double *q, double *M, double *B,\n"
        "                         double *C, double *G);",
        f"void {name}_torques(const double q[], const double qd[], const double qdd[],\n"
        "                  double tau[]);",
    )
    header = "\n".join(
        [
            f"/* {comment} */",
            f"#ifndef {guard}",
            f"#define {guard}",
            f"#define {big}_N {n}",
            f"#define {big}_NPAIRS {npairs}",
            *proto,
            "#endif",
            "",
        ]
    )
    printer = CPrinter("q[{k}]")
    outputs = walk(graph, printer)
    sizes = [("M", n * n), ("B", n * npairs), ("C", n * n), ("G", n)]
    writes, row = [], 0
    for term, size in sizes:
        for k in range(size):
            value = outputs[row]
            writes.append(f"{term}[{k}] = {'0.0' if value is None else value};")
            row += 1
    pair_j = [j for j in range(n) for _ in range(j + 1, n)]
    pair_k = [k for j in range(n) for k in range(j + 1, n)]
    source = [
        f"/* {comment} */",
        "#include <math.h>",
        f'#include "{name}.h"',
        "",
        proto[0][:-1],
        "{",
        "  (void)q; (void)M; (void)B; (void)C; (void)G;",
        *("  " + line for line in printer.lines),
        *("  " + line for line in writes),
        "}",
        "",
        proto[1][:-1],
        "{",
        "  long r;",
        "  for (r = 0; r < count; ++r) {",
        f"    {name}_explicit(q + r * {big}_N, M + r * {big}_N * {big}_N,",
        f"        B + r * {big}_N * {big}_NPAIRS, C + r * {big}_N * {big}_N, G + r * {big}_N);",
        "  }",
        "}",
        "",
        proto[2][:-1],
        "{",
        f"  double M[{big}_N * {big}_N], B[{big}_N * {big}_NPAIRS + 1], C[{big}_N * {big}_N],"
        f" G[{big}_N];",
        "  int i, j;",
        f"  {name}_explicit(q, M, B, C, G);",
        f"  for (i = 0; i < {big}_N; ++i) {{",
        "    double t = G[i];",
        f"    for (j = 0; j < {big}_N; ++j) {{",
        f"      t += M[i * {big}_N + j] * qdd[j] + C[i * {big}_N + j] * qd[j] * qd[j];",
        "    }",
        *(
            f"    t += B[i * {big}_NPAIRS + {p}] * qd[{j}] * qd[{k}];"
            for p, (j, k) in enumerate(zip(pair_j, pair_k))
        ),
        "    tau[i] = t;",
        "  }",
        "}",
        "",
    ]
    return header, "\n".join(source)
