"""numpy rules of the printer: a module that needs only numpy (and, for JAX, only jax).

:func:`module_source` prints a graph whose inputs are the n joint values (then named
parameters, read from ``PARAMETERS`` by name, each call may override them) as a module
defining ``N_JOINTS``, ``GRAVITY``, ``PAIRS`` (1-based), ``PARAMETERS``,
``explicit(q)`` → (M, B, C, G) for q of shape (n,) or (count, n) and
``torques(q, qd, qdd)`` = M q̈ + B[q̇q̇] + C[q̇²] + G (DESIGN.md "Code export");
``explicit_form`` is ``explicit``. :class:`ArrayPrinter`'s ``module`` is the array
library's name (``np``; :mod:`armdyn.codegen.jax_` prints the same with ``jnp``). Numbers
are printed from floats, names are checked identifiers, and the robot's name appears
only in the docstring, comment-safe.
"""

from __future__ import annotations

import re
from typing import TYPE_CHECKING

from armdyn.codegen.graph import Graph
from armdyn.codegen.printer import TextPrinter, walk

if TYPE_CHECKING:  # sympy: imported only where a derivation is printed
    from armdyn.symbolic.derived import Derivation

IDENTIFIER = re.compile(r"^[A-Za-z_][A-Za-z0-9_]{0,63}$")
_SAFE = re.compile(r"[^A-Za-z0-9 _.,:;()+\-=/\[\]]")


def comment_safe(text: object, most: int = 120) -> str:
    """Return ``text`` with every character outside a plain set replaced by '?'.

    The set holds no quote, backslash, ``*``, ``#`` or newline, so the result cannot end
    a C comment (``*/``) or a Python docstring; a run of replaced characters is one '?',
    so no C trigraph (``??/``) can form either.
    """
    return re.sub(r"\?+", "?", _SAFE.sub("?", str(text)))[:most]


class ArrayPrinter(TextPrinter):
    """Statements ``tK = …`` on arrays of the library ``module`` (``np`` or ``jnp``)."""

    def __init__(self, module: str, reads: list[str]) -> None:
        """Read input k as ``reads[k]``; functions from ``module``."""
        super().__init__()
        self.reads = reads
        self.FUNCTIONS = {
            kind: f"{module}.{kind}" for kind in ("cos", "sin", "sqrt", "abs", "cosh", "sinh")
        }
        self.POWER = f"{module}.power({{a}}, {{b}})"

    def input(self, k: int) -> str:
        """Return the expression of input ``k``."""
        return self.reads[k]

    def statement(self, name: str, expression: str) -> str:
        """Return ``    name = expression``."""
        return f"    {name} = {expression}"


def module_source(
    graph: Graph,
    n: int,
    gravity: tuple[float, float, float],
    header: list[str],
    parameters: dict[str, float] | None = None,
    module: str = "np",
    imports: tuple[str, ...] = ("import numpy as np",),
    notes: tuple[str, ...] = (),
) -> str:
    """Return the module's text (module docstring).

    Args:
        graph: Inputs q1…qn, then the parameters in the order of ``parameters``; outputs
            M (row-major), B, C, G flat.
        n: Number of joints.
        gravity: The gravity the graph was made for [m/s²].
        header: Lines of the module docstring (made comment-safe here, 400 characters each).
        parameters: {name: value} of the inputs after the joints (names identifiers).
        module: The array library's name in the text.
        imports: The module's import lines.
        notes: Lines of armdyn's own text appended to the docstring as they are (no
            triple quote, backslash or newline).

    Raises:
        ValueError: A parameter name that is not an identifier, or a note that could end
            the docstring.
    """
    if any('"""' in note or "\\" in note or "\n" in note for note in notes):
        raise ValueError("a note holds a triple quote, a backslash or a newline")
    parameters = dict(parameters or {})
    for name in parameters:
        if not IDENTIFIER.match(name):
            raise ValueError(f"parameter name {name[:40]!r} is not an identifier")
    reads = [f"q[..., {k}]" for k in range(n)] + [f"P[{name!r}]" for name in parameters]
    printer = ArrayPrinter(module, reads)
    outputs = walk(graph, printer)
    p = n * (n - 1) // 2
    entries = ", ".join("zero" if v is None else f"zero + {v}" for v in outputs)
    pairs = tuple((j + 1, k + 1) for j in range(n) for k in range(j + 1, n))
    values = {name: float(v) for name, v in parameters.items()}
    doc = [comment_safe(line, 400) for line in header]
    lines = [
        '"""' + (doc[0] if doc else "Khatib's explicit form."),
        *doc[1:],
        "",
        "explicit(q) -> (M, B, C, G), q of shape (N_JOINTS,) or (count, N_JOINTS);",
        "torques(q, qd, qdd) -> tau = M qdd + B [qd_j qd_k] + C [qd^2] + G.",
        *notes,
        '"""',
        "",
        *imports,
        "",
        f"N_JOINTS = {n}",
        f"N = {n}",
        f"GRAVITY = {tuple(float(x) for x in gravity)!r}",
        f"PAIRS = {pairs!r}",
        f"PARAMETERS = {values!r}",
        "",
        "",
        "def explicit(q, **overrides):",
        '    """Return (M, B, C, G) at q; ``overrides`` replace PARAMETERS by name."""',
        "    unknown = sorted(set(overrides) - set(PARAMETERS))",
        "    if unknown:",
        '        raise TypeError(f"unknown parameters {unknown}; allowed: {sorted(PARAMETERS)}")',
        "    P = dict(PARAMETERS, **overrides)",
        f"    q = {module}.asarray(q)",
        "    if q.ndim not in (1, 2) or q.shape[-1] != N_JOINTS:",
        '        raise ValueError(f"q has shape {q.shape}; (N_JOINTS,) or (count, N_JOINTS)")',
        f"    zero = {module}.zeros(q.shape[:-1], dtype=q.dtype)",
        *printer.lines,
        f"    out = {module}.stack([{entries}], axis=-1)",
        "    lead = q.shape[:-1]",
        f"    M = out[..., :{n * n}].reshape(lead + ({n}, {n}))",
        f"    B = out[..., {n * n}:{n * n + n * p}].reshape(lead + ({n}, {p}))",
        f"    C = out[..., {n * n + n * p}:{2 * n * n + n * p}].reshape(lead + ({n}, {n}))",
        f"    G = out[..., {2 * n * n + n * p}:]",
        "    return M, B, C, G",
        "",
        "",
        "explicit_form = explicit",
        "",
        "",
        "def torques(q, qd, qdd, **overrides):",
        '    """Return tau = M qdd + B [qd_j qd_k] + C [qd^2] + G at q (same shapes as q)."""',
        "    M, B, C, G = explicit(q, **overrides)",
        f"    qd, qdd = {module}.asarray(qd), {module}.asarray(qdd)",
        f"    tau = {module}.einsum('...ij,...j->...i', M, qdd) + G",
        f"    tau = tau + {module}.einsum('...ij,...j->...i', C, qd * qd)",
        "    if PAIRS:",
        "        qq = [qd[..., j - 1] * qd[..., k - 1] for j, k in PAIRS]",
        f"        qq = {module}.stack(qq, axis=-1)",
        f"        tau = tau + {module}.einsum('...ip,...p->...i', B, qq)",
        "    return tau",
        "",
    ]
    return "\n".join(lines)


def derivation_module(d: Derivation) -> str:
    """Return a self-contained numpy module defining PARAMETERS and explicit_form(q).

    The derivation's entries as one graph (:func:`armdyn.codegen.sympy_.from_sympy`,
    shared subexpressions once) printed by :mod:`armdyn.codegen.numpy_`; the parameters
    are read from PARAMETERS by name, so a call may override them.
    """
    from armdyn.codegen.sympy_ import from_sympy  # sympy: only for derivations

    n = d.n
    entries = [d.M[min(i, j), max(i, j)] for i in range(n) for j in range(n)]
    entries += [*d.B, *d.C, *d.G]
    graph = from_sympy(entries, [*d.q, *d.parameters])
    header = [
        "Khatib's explicit form M(q) qdd + B(q) [qd qd] + C(q) [qd^2] + G(q) = tau.",
        "",
        f"Generated by armdyn from {d.robot_name}; needs only numpy. GRAVITY is the",
        "gravity used [m/s^2], PAIRS the 1-based (j, k) of the columns of B.",
    ]
    params = {s.name: float(v) for s, v in d.parameters.items()}
    return module_source(graph, n, tuple(d.gravity), header, params)
