"""CasADi rules of the printer: the closed form as CasADi functions, saved as files.

:class:`CasadiPrinter` is the one printer that prints no text: its values are CasADi SX
expressions, made by :func:`armdyn.codegen.printer.walk` over the graph (a node shared
in the graph is one shared SX node). :func:`functions` builds

- ``NAME_explicit``: q (n) → M (n × n), B (n × n(n−1)/2), C (n × n), G (n × 1), dense;
- ``NAME_torques``: q, qd, qdd (n each) → tau = M qdd + B [qd_j qd_k] + C [qd²] + G,

and :func:`writers` gives the functions that save them as ``NAME_explicit.casadi`` and
``NAME_torques.casadi``, files that ``casadi.Function.load`` reads (DESIGN.md "Code
export"); :func:`armdyn.codegen.export.write_files` saves them to temporary files in the
folder and renames them. CasADi is an optional dependency, imported inside
:func:`functions`.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable
from typing import Any

from armdyn.codegen.c import CPrinter
from armdyn.codegen.graph import Graph, GraphError
from armdyn.codegen.printer import Printer, walk

# CasADi's rule for function names: a letter, then letters, digits and single underscores
NAME = re.compile(r"^[A-Za-z](?:_?[A-Za-z0-9])*$")
NAME_RULE = "a letter, then letters, digits and single underscores, not ending in _"
FILES = ("{}_explicit.casadi", "{}_torques.casadi")  # NAME as {}
FUNCTIONS = CPrinter.FUNCTIONS  # casadi names them as C does


class CasadiPrinter(Printer):
    """Values are CasADi SX expressions; input k is the k-th entry of the symbol ``q``."""

    def __init__(self, casadi: Any, q: Any) -> None:
        """Print with the module ``casadi`` over the SX column ``q``."""
        self.casadi, self.q = casadi, q

    def number(self, x: float) -> float:
        """Return ``x`` (a Python float mixes with SX).

        Raises:
            GraphError: ``x`` is not finite.
        """
        if not math.isfinite(x):
            raise GraphError(f"the number {x!r} cannot be printed; finite numbers can")
        return float(x)

    def input(self, k: int) -> Any:
        """Return the SX entry q[k]."""
        return self.q[k]

    def unary(self, kind: str, a: Any) -> Any:
        """Return −a or CasADi's function of ``a``."""
        return -a if kind == "neg" else getattr(self.casadi, FUNCTIONS[kind])(a)

    def binary(self, kind: str, a: Any, b: Any) -> Any:
        """Return a + b, a − b, a · b, a / b or a to the power b."""
        if kind == "add":
            return a + b
        if kind == "sub":
            return a - b
        if kind == "mul":
            return a * b
        if kind == "div":
            return a / b
        return self.casadi.power(a, b)


def functions(graph: Graph, name: str) -> tuple[Any, Any]:
    """Return the CasADi functions (NAME_explicit, NAME_torques) of the closed form.

    Args:
        graph: Inputs q1…qn; outputs M (row-major), B, C, G flat.
        name: NAME, matching :data:`NAME` (checked by the caller).
    """
    import casadi  # casadi: optional (armdyn[export]), only for this format

    n = len(graph.inputs)
    npairs = n * (n - 1) // 2
    q = casadi.SX.sym("q", n)
    values = iter(walk(graph, CasadiPrinter(casadi, q)))
    terms = []
    for rows, cols in ((n, n), (n, npairs), (n, n), (n, 1)):
        term = casadi.SX.zeros(rows, cols)
        for i in range(rows):
            for j in range(cols):
                value = next(values)
                if value is not None:
                    term[i, j] = value
        terms.append(casadi.densify(term))
    explicit = casadi.Function(f"{name}_explicit", [q], terms, ["q"], ["M", "B", "C", "G"])
    qd, qdd = casadi.SX.sym("qd", n), casadi.SX.sym("qdd", n)
    M, B, C, G = terms
    products = [qd[j] * qd[k] for j in range(n) for k in range(j + 1, n)]
    qq = casadi.vertcat(*products) if products else casadi.SX(0, 1)
    tau = casadi.mtimes(M, qdd) + casadi.mtimes(B, qq) + casadi.mtimes(C, qd * qd) + G
    torques = casadi.Function(f"{name}_torques", [q, qd, qdd], [tau], ["q", "qd", "qdd"], ["tau"])
    return explicit, torques


def writers(graph: Graph, name: str, *_: object) -> dict[str, Callable[[str], None]]:
    """Return {file name: function saving it at a path} for the CasADi export.

    Further arguments (the header and gravity of the text formats) are ignored: a
    ``.casadi`` file holds no comment.
    """
    explicit, torques = functions(graph, name)
    first, second = (file.format(name) for file in FILES)
    return {first: explicit.save, second: torques.save}
